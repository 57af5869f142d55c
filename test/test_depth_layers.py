"""Geometry layers, losses and metrics against hand-computed values."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from mono3d_ros.depth.layers import SSIM, Warp, disp_to_depth, transformation_from_parameters
from mono3d_ros.depth.losses import edge_aware_smoothness, min_reprojection, photometric_error, silog_loss
from mono3d_ros.depth.metrics import MetricMean, depth_profile, evaluate_depth


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def K_of(f: float, w: int, h: int) -> torch.Tensor:
    return torch.tensor([[[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]]])


def test_identity_warp_reproduces_image():
    img = torch.rand(1, 3, 12, 20)
    depth = torch.rand(1, 1, 12, 20) * 10 + 1
    out = Warp(12, 20)(img, depth, K_of(15.0, 20, 12), torch.eye(4)[None])
    assert torch.allclose(out, img, atol=1e-5)


def test_translation_warp_shifts_by_f_t_over_z():
    img = torch.rand(1, 1, 8, 16)
    depth = torch.full((1, 1, 8, 16), 10.0)
    T = torch.eye(4)[None]
    T[0, 0, 3] = 0.2                          # source camera sees target points 0.2 m further right
    out = Warp(8, 16)(img, depth, K_of(100.0, 16, 8), T)   # shift f*t/Z = 2 px
    assert torch.allclose(out[..., :-2], img[..., 2:], atol=1e-5)


def test_pose_parameters_and_inverse():
    aa = torch.tensor([[0.1, -0.2, 0.05]])
    t = torch.tensor([[0.3, 0.0, -1.0]])
    M = transformation_from_parameters(aa, t)
    assert torch.allclose(M[0, :3, :3] @ M[0, :3, :3].T, torch.eye(3), atol=1e-6)
    assert math.isclose(torch.linalg.det(M[0, :3, :3]).item(), 1.0, rel_tol=1e-5)
    assert torch.allclose(M @ transformation_from_parameters(aa, t, invert=True), torch.eye(4)[None], atol=1e-6)
    Rz = transformation_from_parameters(torch.tensor([[0, 0, math.pi / 2]]), torch.zeros(1, 3))
    assert torch.allclose(Rz[0, :3, :3] @ torch.tensor([1.0, 0, 0]), torch.tensor([0.0, 1, 0]), atol=1e-6)


def test_disp_to_depth_range():
    scaled, depth = disp_to_depth(torch.tensor([0.0, 1.0]), 0.1, 100)
    assert torch.allclose(depth, torch.tensor([100.0, 0.1])) and torch.allclose(scaled, 1 / depth)


def test_ssim_and_photometric():
    x = torch.rand(2, 5, 9, 11)
    assert SSIM()(x, x).abs().max() < 1e-6
    assert SSIM()(x, 1 - x).mean() > 0.3
    err = photometric_error(x + 0.1, x, alpha=0.0)
    assert err.shape == (2, 1, 9, 11) and torch.allclose(err, torch.full_like(err, 0.1), atol=1e-6)


def test_min_reprojection_automask_hand_values():
    reproj = [torch.tensor([[[[0.2, 0.5]]]]), torch.tensor([[[[0.3, 0.4]]]])]
    ident = [torch.tensor([[[[0.1, 0.9]]]]), torch.tensor([[[[0.8, 0.9]]]])]
    loss, mask = min_reprojection(reproj, ident, noise=0.0)
    assert torch.allclose(loss, torch.tensor([[[[0.1, 0.4]]]]))
    assert mask.tolist() == [[[[False, True]]]]
    loss, mask = min_reprojection(reproj)
    assert torch.allclose(loss, torch.tensor([[[[0.2, 0.4]]]])) and mask.all()


def test_smoothness_edge_aware():
    disp = torch.ones(1, 1, 6, 6)
    img = torch.rand(1, 3, 6, 6)
    assert edge_aware_smoothness(disp, img).item() == pytest.approx(0.0, abs=1e-7)
    step = torch.ones(1, 1, 6, 6)
    step[..., 3:] = 2.0
    flat, edge = torch.zeros(1, 3, 6, 6), torch.zeros(1, 3, 6, 6)
    edge[..., 3:] = 1.0
    assert edge_aware_smoothness(step, edge) < edge_aware_smoothness(step, flat)
    # mean normalisation: scaling the disparity does not change the loss
    assert torch.isclose(edge_aware_smoothness(3 * step, flat), edge_aware_smoothness(step, flat))


def test_silog_hand_values_and_mask():
    gt = torch.tensor([2.0, 4.0, 8.0, 1.0])
    pred = 2.0 * gt
    # d = log 2 everywhere: sqrt(d^2 - 0.85 d^2) * 10
    assert silog_loss(pred, gt).item() == pytest.approx(10 * math.sqrt(0.15) * math.log(2), rel=1e-5)
    assert silog_loss(pred, gt, lam=1.0).item() == pytest.approx(0.0, abs=1e-4)
    pred2 = pred.clone()
    pred2[3] = 100.0
    mask = torch.tensor([True, True, True, False])
    assert silog_loss(pred2, gt, mask).item() == pytest.approx(silog_loss(pred, gt).item(), rel=1e-5)
    p = pred.clone().requires_grad_()
    loss = silog_loss(p, gt, torch.zeros(4, dtype=torch.bool))
    loss.backward()
    assert loss.item() == 0 and p.grad is not None


def test_metrics_hand_values_and_median_scaling():
    gt = np.array([[1.0, 2.0], [4.0, np.nan]])
    pred = np.array([[2.0, 2.0], [2.0, 5.0]])
    m = evaluate_depth(pred, gt)
    assert m["abs_rel"] == pytest.approx((1 + 0 + 0.5) / 3)
    assert m["sq_rel"] == pytest.approx((1 + 0 + 1) / 3)
    assert m["rmse"] == pytest.approx(math.sqrt((1 + 0 + 4) / 3))
    assert m["a1"] == pytest.approx(1 / 3) and m["a3"] == pytest.approx(1 / 3)  # ratios 2, 1, 2 (1.25^3 < 2)
    scaled = evaluate_depth(gt * 3, gt, median_scaling=True)
    assert scaled["abs_rel"] == pytest.approx(0.0, abs=1e-12) and scaled["median_scale"] == pytest.approx(1 / 3)
    assert evaluate_depth(pred, np.full((2, 2), np.nan)) is None
    mean = MetricMean()
    mean.add({"abs_rel": 0.2})
    mean.add({"abs_rel": 0.4})
    mean.add(None)
    assert mean.mean()["abs_rel"] == pytest.approx(0.3) and mean.skipped == 1


# --- the self-supervised objective on a simulated drive with ground-truth depth and poses -----------------------

class _FixedDepth(torch.nn.Module):
    """Depth net stand-in that outputs a given depth map (through the disparity head's own sigmoid mapping)."""

    def __init__(self, depth: torch.Tensor, min_depth: float = 0.1, max_depth: float = 100.0) -> None:
        super().__init__()
        self.range = (min_depth, max_depth)
        d = depth.clamp(min_depth, max_depth)
        self.sigmoid = (1 / d - 1 / max_depth) / (1 / min_depth - 1 / max_depth)

    def forward(self, image: torch.Tensor) -> dict[int, torch.Tensor]:
        return {0: self.sigmoid}

    def to_depth(self, sigmoid: torch.Tensor) -> torch.Tensor:
        return disp_to_depth(sigmoid, *self.range)[1]


class _OraclePose(torch.nn.Module):
    """Pose net stand-in: for frames (first, second) of the drive the ground-truth motion taking points from the
    first camera into the second (``inv(T_world_second) @ T_world_first``), as axis-angle + translation through
    :func:`transformation_from_parameters` (so its ``invert`` is the one under test).  ``flipped`` returns the
    inverse motion instead: the wrong convention, which the test must be able to see."""

    def __init__(self, images: list[torch.Tensor], T_world_cam: list[np.ndarray], flipped: bool = False) -> None:
        super().__init__()
        self.images, self.T_world_cam, self.flipped = images, T_world_cam, flipped

    def _index(self, image: torch.Tensor) -> int:
        return next(i for i, im in enumerate(self.images) if torch.equal(im, image))

    def forward(self, first: torch.Tensor, second: torch.Tensor, invert: bool = False) -> torch.Tensor:
        from scipy.spatial.transform import Rotation

        i, j = self._index(first), self._index(second)
        T = np.linalg.inv(self.T_world_cam[j]) @ self.T_world_cam[i]
        if self.flipped:
            T = np.linalg.inv(T)
        aa = torch.tensor(Rotation.from_matrix(T[:3, :3]).as_rotvec(), dtype=torch.float32)[None]
        t = torch.tensor(T[:3, 3], dtype=torch.float32)[None]
        return transformation_from_parameters(aa, t, invert)


@pytest.fixture(scope="module")
def sim_triplet():
    from mono3d_ros.sim.driving import DriveSimulator
    from mono3d_ros.sim.presets import make_preset

    sim = DriveSimulator(make_preset("source", width=160, height=48, seed=5), frames=3, camera_names=("camera",),
                         lidar=False)
    views = [f.cameras["camera"] for f in sim]
    images = [torch.from_numpy(v.rgb).permute(2, 0, 1)[None].float() / 255.0 for v in views]
    depth = torch.from_numpy(np.nan_to_num(views[1].depth, nan=100.0)).float()[None, None]  # sky: far
    K = torch.tensor(views[1].camera.K, dtype=torch.float32)[None]
    return images, depth, K, [v.T_world_cam for v in views]


def test_photometric_objective_prefers_ground_truth_depth_and_pose(sim_triplet):
    """GT depth + GT motion (pose net called as selfsup.py calls it: temporal order, past pair inverted) must
    reconstruct the target clearly better than a constant or a 10x too small depth, and better than the same
    GT motion in the opposite convention: a convention bug between pose net and warp would fail this."""
    from mono3d_ros.depth.selfsup import PhotometricObjective

    images, depth, K, poses = sim_triplet
    H, W = depth.shape[-2:]
    objective = PhotometricObjective(H, W, smoothness=0.0, automask=False)

    def photometric(d: torch.Tensor, flipped: bool = False) -> float:
        _, stats = objective(_FixedDepth(d), _OraclePose(images, poses, flipped), images[1],
                             {-1: images[0], 1: images[2]}, K)
        return stats["photometric"]

    gt = photometric(depth)
    assert gt < 0.8 * photometric(torch.full_like(depth, 10.0))
    assert gt < 0.8 * photometric(depth / 10)
    assert gt < 0.8 * photometric(depth, flipped=True)


def test_depth_profile_rows_and_percentiles():
    rows = np.array([20.0, 10.0, 5.0, 0.1])[None, :, None] * np.ones((2, 1, 3))   # far top, floor bottom
    p = depth_profile(rows)
    assert (p["row_top"], p["row_mid"], p["row_bottom"]) == (20.0, 5.0, 0.1)
    assert p["depth_p50"] == pytest.approx(7.5)
    assert p["depth_p1"] == pytest.approx(0.1) and p["depth_p99"] == pytest.approx(20.0)
