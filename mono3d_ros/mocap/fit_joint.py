"""Stage 3 (thesis 5.3.4, IMPLEMENTATION_NOTES §3.4): alternate ARAP scene deformation and pose refinement.

Every ``deform_every`` Adam steps (from step 0): (a) movable region = deformable-class scene vertices within
``rings`` edge rings of the scene vertices nearest to body vertices (those within ``seed_max_m`` of the body;
the code takes every body vertex's nearest vertex and 4 rings, the thesis says 3 rings: we take 3, our simulated
furniture is tessellated at ~3-5 cm like the thesis' scans, and cap the seeds' distance so a far-away body part
does not make a distant cushion movable); (b) control vertices = scene vertices nearest to body vertices that
collide with the *undeformed* scene ((s - v) . n_s > 0), whose normals oppose (n_v . n_s < -0.8), that lie in
the region and, for the first ``contact_only_steps`` steps, are nearest to a contact vertex; targets = the mean
position of those body vertices; at least 2 control vertices; (c) ARAP (cotangent weights, 10 local/global
iterations, from the undeformed scene) moves the region, every other vertex static; once more after the last
step, so the returned scene matches the returned body.  Pose update: Adam on the
full objective E_2 + w_pen E_pen against the current deformed scene; *every* term (temporal and penetration
included) is in the optimised sum, unlike the released code, whose split statement drops them.
Collision tests use every ``body_stride``-th body vertex (plus the contacts) and the scene vertices near the body
(:func:`~mono3d_ros.mocap.scene.local_scene`) to keep a step cheap.  20 steps (the code: 30) with deformations at
steps 0 and 10 and after the last.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from mono3d_ros.body import BodyModel, BodyParams
from mono3d_ros.mocap import losses
from mono3d_ros.mocap.deform import ArapRegion
from mono3d_ros.mocap.fit_global import Contacts, SceneObjective, Stage2Config, _adam
from mono3d_ros.mocap.scene import LocalScene, SceneMesh, behind_surface


@dataclass
class Stage3Config(Stage2Config):
    w_pen: float = 10.0
    iters: int = 20
    lr: float = 0.003
    lr_halve_every: int = 15
    deform_every: int = 10
    contact_only_steps: int = 15
    rings: int = 3
    seed_max_m: float = 0.10
    opposed_normals: float = -0.8
    min_controls: int = 2
    arap_iters: int = 10
    body_stride: int = 4
    deform: bool = True  # False: static-scene refinement (no ARAP), the PROX-style baseline

    def weights(self) -> dict[str, float]:
        return {**super().weights(), "pen": self.w_pen}


@dataclass
class Deformation:
    scene: SceneMesh  # the deformed scene (the input scene when nothing moved)
    region: np.ndarray  # (R,) movable scene vertex ids
    controls: np.ndarray  # (C,) control vertex ids


@dataclass
class Stage3Result:
    params: BodyParams
    deformation: Deformation
    terms: dict[str, float]
    energy_trace: list[float]


def control_vertices(local: LocalScene, body_points: np.ndarray, body_normals: np.ndarray, region: np.ndarray,
                     contact_nearest: np.ndarray | None, opposed: float = -0.8) -> tuple[np.ndarray, np.ndarray]:
    """Control vertex ids (global) and targets from body points/normals against the (undeformed) scene."""
    _, i = local.nearest(body_points)
    s, n, nearest = local.vertices[i], local.normals[i], local.ids[i]
    ok = behind_surface(body_points, s, n) & (np.einsum("ij,ij->i", body_normals, n) < opposed)
    ok &= np.isin(nearest, region)
    if contact_nearest is not None:
        ok &= np.isin(nearest, contact_nearest)
    ids, inverse = np.unique(nearest[ok], return_inverse=True)
    targets = np.zeros((len(ids), 3))
    np.add.at(targets, inverse, body_points[ok])
    return ids, targets / np.bincount(inverse, minlength=len(ids))[:, None]


def movable_region(scene: SceneMesh, local: LocalScene, body_points: np.ndarray, rings: int, seed_max_m: float
                   ) -> np.ndarray:
    """Deformable scene vertices within ``rings`` rings of the nearest vertices (closer than ``seed_max_m``)."""
    dist, i = local.nearest(body_points, seed_max_m)
    seeds = np.unique(local.ids[i[dist < seed_max_m]])
    if len(seeds) == 0:
        return np.zeros(0, np.int64)
    return np.flatnonzero(scene.rings(seeds, rings) & scene.is_deformable)


def deform(scene: SceneMesh, region: np.ndarray, controls: np.ndarray, targets: np.ndarray, iterations: int
           ) -> SceneMesh:
    """ARAP: ``controls`` to ``targets``, the rest of ``region`` free, every other vertex where it is."""
    positions = scene.vertices.copy()
    positions[controls] = targets
    free = np.zeros(len(positions), dtype=bool)
    free[region] = True
    free[controls] = False
    return scene.deformed(ArapRegion(scene.vertices, scene.faces, free).solve(positions, iterations))


class JointFitter:
    def __init__(self, body: BodyModel, config: Stage3Config | None = None) -> None:
        self.body = body
        self.config = config or Stage3Config()
        self.subset = torch.arange(0, body.num_vertices, self.config.body_stride)

    def _deformation(self, scene: SceneMesh, local: LocalScene, params: BodyParams, contacts: Contacts, step: int
                     ) -> Deformation:
        c = self.config
        if not c.deform:
            return Deformation(scene, np.zeros(0, np.int64), np.zeros(0, np.int64))
        with torch.no_grad():
            out = self.body(params)
            normals = self.body.vertex_normals(out.vertices)[0].numpy().astype(np.float64)
        points = out.vertices[0].numpy().astype(np.float64)
        sub = self.subset.numpy()
        region = movable_region(scene, local, points[sub], c.rings, c.seed_max_m)
        contact_nearest = None
        if step < c.contact_only_steps:
            contact_nearest = local.ids[local.nearest(points[contacts.all_ids])[1]] if len(contacts.all_ids) \
                else np.zeros(0, np.int64)
        controls, targets = control_vertices(local, points[sub], normals[sub], region, contact_nearest,
                                             c.opposed_normals)
        if len(controls) < c.min_controls or len(region) <= len(controls):
            return Deformation(scene, region, np.zeros(0, np.int64))
        return Deformation(deform(scene, region, controls, targets, c.arap_iters), region, controls)

    def fit(self, init: BodyParams, keypoints: np.ndarray, layout: str, K: torch.Tensor, contacts: Contacts,
            scene: SceneMesh, previous: BodyParams | None = None) -> Stage3Result:
        c = self.config
        params = init.detach()
        objective = SceneObjective(self.body, c, keypoints, layout, K, contacts, scene, params, previous)
        deformation = Deformation(scene, np.zeros(0, np.int64), np.zeros(0, np.int64))
        trace: list[float] = []

        def energy() -> torch.Tensor:
            t, body_points = objective.terms(params, self.subset)
            pen, _ = losses.penetration(body_points[0], objective.local, objective.scene_vertices,
                                        objective.scene_normals, c.rho_contact, c.query_max_m)
            t["pen"] = pen
            return objective.weighted(t)

        undeformed = objective.local
        for start in range(0, c.iters, c.deform_every):
            deformation = self._deformation(scene, undeformed, params, contacts, start)
            objective.set_scene(deformation.scene)
            _adam([params.transl, params.global_orient, params.body_pose], c.lr * 0.5 ** (start // c.lr_halve_every),
                  min(c.deform_every, c.iters - start), c.lr_halve_every, energy, trace)
        deformation = self._deformation(scene, undeformed, params, contacts, c.iters)  # for the final body
        objective.set_scene(deformation.scene)
        with torch.no_grad():
            terms = {k: float(v) for k, v in objective.terms(params)[0].items()}
        return Stage3Result(params.detach(), deformation, terms, trace)
