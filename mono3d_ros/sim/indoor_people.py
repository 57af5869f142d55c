"""People of the indoor world: shapes sampled per sequence and posed in the room through the shared body model."""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import torch

from mono3d_ros.body import BodyModel, BodyParams, load_body_model
from mono3d_ros.sim.indoor_config import PersonConfig

# Sampling ranges of anny's phenotype offsets: adults of both sexes and varied build, about 1.50-1.95 m tall
# (standing height grows by ~1 m per unit of the height offset and by ~0.8 m per unit of age near neutral).
_SHAPE_RANGES: dict[str, tuple[float, float]] = {
    "gender": (-0.5, 0.5), "age": (-0.02, 0.2), "muscle": (-0.3, 0.3), "weight": (-0.3, 0.3),
    "height": (-0.12, 0.15), "proportions": (-0.3, 0.3),
}

# Canonical body frame (y up, facing +z) -> room frame (z up) for a body facing room +x.
_CANONICAL_TO_ROOM = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def sample_betas(cfg: PersonConfig, rng: np.random.Generator, num_betas: int) -> np.ndarray:
    """Shape coefficients: pinned fields of ``cfg`` kept, the others drawn (in the fixed order of the fields)."""
    betas = np.zeros(num_betas)
    for i, f in enumerate(fields(PersonConfig)):
        low, high = _SHAPE_RANGES[f.name]
        drawn = rng.uniform(low, high)
        value = getattr(cfg, f.name)
        if i < num_betas:
            betas[i] = drawn if value is None else value
    return betas


def body_rotation(yaw: float, tilt: float = 0.0) -> np.ndarray:
    """Room rotation (3, 3) of a body facing ``(cos yaw, sin yaw, 0)``, pitched by ``tilt`` about its left-right
    axis (``-pi/2`` = lying on its back, head towards ``-facing``)."""
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    ct, st = np.cos(tilt), np.sin(tilt)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, ct, -st], [0.0, st, ct]])
    return Rz @ _CANONICAL_TO_ROOM @ Rx


def rotvec(R: np.ndarray) -> np.ndarray:
    """Axis-angle of a rotation matrix (robust near pi)."""
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_rotvec()


@dataclass
class PosedBody:
    """One posed body in the room frame (numpy): vertices (V, 3), joints (J, 3), landmarks (23, 3), parameters."""

    vertices: np.ndarray
    joints: np.ndarray
    landmarks: np.ndarray
    global_orient: np.ndarray
    body_pose: np.ndarray
    betas: np.ndarray
    transl: np.ndarray

    def lifted(self, dz: float) -> "PosedBody":
        """The same body moved up by ``dz`` (room z)."""
        up = np.array([0.0, 0.0, dz])
        return PosedBody(self.vertices + up, self.joints + up, self.landmarks + up, self.global_orient,
                         self.body_pose, self.betas, self.transl + up)


class Poser:
    """Evaluates the body model for room-frame rotations, pelvis positions and joint poses."""

    def __init__(self, model: BodyModel | None = None) -> None:
        self.model = load_body_model() if model is None else model

    @property
    def faces(self) -> np.ndarray:
        return self.model.faces.numpy()

    @property
    def part_ids(self) -> np.ndarray:
        return self.model.part_ids

    def pose(self, betas: np.ndarray, R: np.ndarray, pelvis: np.ndarray, body_pose: np.ndarray) -> PosedBody:
        orient = rotvec(R)
        params = BodyParams(
            global_orient=torch.tensor(orient[None], dtype=torch.float32),
            body_pose=torch.tensor(body_pose[None], dtype=torch.float32),
            betas=torch.tensor(betas[None], dtype=torch.float32),
            transl=torch.tensor(np.asarray(pelvis)[None], dtype=torch.float32),
        )
        with torch.no_grad():
            out = self.model(params)
        return PosedBody(out.vertices[0].double().numpy(), out.joints[0].double().numpy(),
                         out.landmarks[0].double().numpy(), orient, np.asarray(body_pose, dtype=np.float64),
                         np.asarray(betas, dtype=np.float64), np.asarray(pelvis, dtype=np.float64))
