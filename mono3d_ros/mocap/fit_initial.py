"""Stage 1 (thesis 5.3.2): fit pose, shape and translation of each person to its 2-D keypoints.

E_1 = E_J + l_theta E_theta + l_alpha E_alpha + l_beta E_beta (eq. 5.1): confidence-weighted Geman-McClure
reprojection (rho = 100 px), the pose prior of :mod:`~mono3d_ros.mocap.priors`, SMPLify's bending prior with
PROX's ratio l_alpha = 3.17 l_theta, and an L2 shape prior; torch L-BFGS with strong-Wolfe line search.

Cold start, per person: orientation from the 2-D torso (upright, facing the camera, rolled to the image
direction hips -> shoulders; turned around when the left/right shoulders are swapped; both tried when the torso
is side-on), root depth from the keypoint box area (:mod:`~mono3d_ros.mocap.rootdepth`), then SMPLify-style
annealing: torso-only camera fit (orientation, translation), pose fit with a strong, then a weak pose prior,
then a short phase that also fits the shape.  Warm start (previous frame's fit of the same person): one
weak-prior pose phase with the shape kept (as MoCapDeform, which fits betas on the first frame only).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import roma
import torch

from mono3d_ros.body import BodyModel, BodyParams
from mono3d_ros.camera import PinholeCamera
from mono3d_ros.mocap.losses import reprojection, reprojection_error_px
from mono3d_ros.mocap.priors import PosePrior, shape_prior
from mono3d_ros.mocap.projection import intrinsics
from mono3d_ros.mocap.rootdepth import box_area, root_depth
from msg_adapters.keypoint_layouts import layout as layout_names

TORSO = ("left_shoulder", "right_shoulder", "left_hip", "right_hip")


@dataclass
class Stage1Config:
    rho_px: float = 100.0
    min_score: float = 0.3
    pose_weights: tuple[float, float] = (400.0, 40.0)  # strong, then weak pose prior (px^2 per unit energy)
    bending_ratio: float = 3.17  # PROX: bending weight = 3.17 x pose-prior weight
    shape_weight: float = 400.0
    torso_iters: int = 15
    strong_iters: int = 15
    weak_iters: int = 20
    shape_iters: int = 8  # cold start only: a shape gradient costs ~10 pose-only evaluations on anny
    warm_iters: int = 10
    side_on_px: float = 25.0  # shoulder distance below which both facing directions are tried (PROX: 25 px)


@dataclass
class PersonFit:
    params: BodyParams  # detached
    reprojection_px: float  # mean distance of the confident keypoints
    loss: float
    seconds: float


def _lbfgs(tensors: list[torch.Tensor], closure_loss, iters: int) -> float:
    opt = torch.optim.LBFGS(tensors, lr=1.0, max_iter=iters, line_search_fn="strong_wolfe",
                            tolerance_grad=1e-7, tolerance_change=1e-9, history_size=20)

    def closure() -> torch.Tensor:
        opt.zero_grad()
        loss = closure_loss()
        loss.backward()
        return loss

    opt.step(closure)
    with torch.no_grad():
        return float(closure_loss())


def _rot(axis: str, angle: float) -> torch.Tensor:
    v = torch.zeros(3)
    v["xyz".index(axis)] = angle
    return roma.rotvec_to_rotmat(v)


def initial_orientations(kp: np.ndarray, names: tuple[str, ...], min_score: float, side_on_px: float
                         ) -> list[torch.Tensor]:
    """Candidate global orientations (axis-angle) from the 2-D torso: upright, facing the camera, rolled."""
    idx = {n: names.index(n) for n in TORSO}
    ok = {n: kp[i, 2] >= min_score for n, i in idx.items()}
    sh = [kp[idx[n], :2] for n in ("left_shoulder", "right_shoulder") if ok[n]]
    hp = [kp[idx[n], :2] for n in ("left_hip", "right_hip") if ok[n]]
    roll = 0.0
    if sh and hp:
        up = np.mean(sh, 0) - np.mean(hp, 0)
        roll = math.atan2(up[0], -up[1])
    base = _rot("z", roll) @ _rot("x", math.pi)  # canonical y up -> image up, face -> camera
    turned = base @ _rot("y", math.pi)
    if not (ok["left_shoulder"] and ok["right_shoulder"]):
        return [roma.rotmat_to_rotvec(base)]
    right = np.array([math.cos(roll), math.sin(roll)])  # image direction of the person's right-to-left when facing us
    side = float((kp[idx["left_shoulder"], :2] - kp[idx["right_shoulder"], :2]) @ right)
    if abs(side) < side_on_px:
        return [roma.rotmat_to_rotvec(base), roma.rotmat_to_rotvec(turned)]
    return [roma.rotmat_to_rotvec(base if side > 0 else turned)]


def initial_translation(body: BodyModel, params: BodyParams, kp: np.ndarray, layout: str, camera: PinholeCamera,
                        min_score: float) -> torch.Tensor:
    """Pelvis position: depth from the box area of the confident keypoints, x/y through the 2-D mid-hip."""
    valid = kp[:, 2] >= min_score
    with torch.no_grad():
        posed = body(params.replace(transl=torch.zeros_like(params.transl))).keypoints(layout)[0].numpy()
    area_img = box_area(kp[valid, :2])
    area_real = box_area(posed[valid])  # this body, face-on to the image plane: gamma_h^2 gamma_p^2 A_ref
    z = root_depth(max(area_img, 1.0), camera.fx, camera.fy, max(area_real, 1e-4))
    names = layout_names(layout)
    hips = [names.index(n) for n in ("left_hip", "right_hip") if kp[names.index(n), 2] >= min_score]
    centre = kp[hips, :2].mean(0) if hips else kp[valid, :2].mean(0)
    pelvis_offset = posed[hips].mean(0) if hips else posed[valid].mean(0)  # pelvis -> that keypoint centre
    x = (centre[0] - camera.cx) / camera.fx * z - pelvis_offset[0]
    y = (centre[1] - camera.cy) / camera.fy * z - pelvis_offset[1]
    return torch.tensor([[x, y, z]], dtype=torch.float32)


class InitialFitter:
    """Stage 1 for every person of a frame; reuse one instance (it holds the prior built from the body model)."""

    def __init__(self, body: BodyModel, config: Stage1Config | None = None) -> None:
        self.body = body
        self.config = config or Stage1Config()
        self.prior = PosePrior(body)

    def energy(self, params: BodyParams, target: torch.Tensor, K: torch.Tensor, layout: str, pose_weight: float,
               keypoint_mask: torch.Tensor | None = None) -> torch.Tensor:
        c = self.config
        t = target if keypoint_mask is None else torch.cat([target[:, :2], target[:, 2:] * keypoint_mask], 1)
        out = self.body(params)
        e = reprojection(out.keypoints(layout), t, K, c.rho_px, c.min_score)
        e = e + pose_weight * (self.prior(params.body_pose) + c.bending_ratio * self.prior.bending(params.body_pose))
        return (e + c.shape_weight * shape_prior(params.betas)).sum()

    def fit_person(self, keypoints: np.ndarray, layout: str, camera: PinholeCamera,
                   init: BodyParams | None = None) -> PersonFit:
        """keypoints (J, 3) u, v, score in ``layout``; ``init``: the previous frame's fit (warm start)."""
        c, start = self.config, time.perf_counter()
        K = intrinsics(camera)
        target = torch.as_tensor(keypoints, dtype=torch.float32)
        names = layout_names(layout)
        if init is not None:
            params = init.detach()
            loss = self._phase(params, target, K, layout, c.pose_weights[1], c.warm_iters, "pose")
        else:
            params = self._cold_start(keypoints, target, K, layout, camera, names)
            self._phase(params, target, K, layout, c.pose_weights[0], c.strong_iters, "pose")
            loss = self._phase(params, target, K, layout, c.pose_weights[1], c.weak_iters, "pose")
            if c.shape_iters:
                loss = self._phase(params, target, K, layout, c.pose_weights[1], c.shape_iters, "shape")
        params = params.detach()
        with torch.no_grad():
            err = reprojection_error_px(self.body(params).keypoints(layout), target, K, c.min_score)
        return PersonFit(params, float(err[0]), loss, time.perf_counter() - start)

    def _cold_start(self, keypoints, target, K, layout, camera, names) -> BodyParams:
        c = self.config
        best, best_loss = None, math.inf
        for orient in initial_orientations(keypoints, names, c.min_score, c.side_on_px):
            params = self.body.zero_params()
            params.global_orient = orient[None].clone()
            params.transl = initial_translation(self.body, params, keypoints, layout, camera, c.min_score)
            loss = self._phase(params, target, K, layout, c.pose_weights[0], c.torso_iters, "torso")
            if loss < best_loss:
                best, best_loss = params, loss
        return best

    def _phase(self, params: BodyParams, target, K, layout, pose_weight: float, iters: int, what: str) -> float:
        """L-BFGS on ``params`` in place.  ``what``: ``torso`` (orientation and translation on the torso
        keypoints), ``pose`` (+ body pose, all keypoints) or ``shape`` (+ betas)."""
        names = layout_names(layout)
        mask = torch.tensor([[1.0] if n in TORSO else [0.0] for n in names]) if what == "torso" else None
        tensors = [params.global_orient, params.transl]
        if what != "torso":
            tensors.append(params.body_pose)
        if what == "shape":
            tensors.append(params.betas)
        for t in tensors:
            t.requires_grad_(True)
        loss = _lbfgs(tensors, lambda: self.energy(params, target, K, layout, pose_weight, mask), iters)
        for t in tensors:
            t.requires_grad_(False)
        return loss

    def fit_frame(self, keypoints: np.ndarray, layout: str, camera: PinholeCamera,
                  previous: list[BodyParams | None] | None = None) -> list[PersonFit]:
        """One fit per person: keypoints (P, J, 3); ``previous[p]`` warm-starts person p when given."""
        previous = previous or [None] * len(keypoints)
        return [self.fit_person(kp, layout, camera, prev) for kp, prev in zip(keypoints, previous)]
