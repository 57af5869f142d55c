"""Known-answer tests of the occupancy building blocks (no training, no simulator)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.labels import SSC_INVALID
from mono3d_ros.occupancy.attention import CrossTaskAttention, linear_attention
from mono3d_ros.occupancy.evaluate import SemanticMetrics2D, VoxelMetrics, additional_invalids, range_slices
from mono3d_ros.occupancy.grid import GridSpec, frustum_mask
from mono3d_ros.occupancy.losses import photometric_loss, semantic_nll
from mono3d_ros.occupancy.rays import balanced_patch_corners, patch_pixels, pixel_rays
from mono3d_ros.occupancy.refine import refine_labels, warp_labels
from mono3d_ros.occupancy.render import lindisp_samples, ray_weights, render_depth, render_semantics
from mono3d_ros.occupancy.sampling import (inverse_depth_code, normalise_intrinsics, point_code,
                                           positional_encoding, project_normalised, sample_features)

K = torch.tensor([[50.0, 0.0, 31.5], [0.0, 40.0, 15.5], [0.0, 0.0, 1.0]])  # 64 x 32 image, centred


def test_positional_encoding_shape_and_values():
    x = torch.tensor([[0.5, -1.0, 0.25]])
    enc = positional_encoding(x, num_freqs=6, freq_factor=1.5)
    assert enc.shape == (1, 39)
    assert torch.equal(enc[0, :3], x[0])
    for k in range(6):
        f = 1.5 * 2 ** k
        block = enc[0, 3 + 6 * k: 3 + 6 * (k + 1)]
        assert torch.allclose(block[:3], torch.sin(f * x[0]), atol=1e-5)
        assert torch.allclose(block[3:], torch.cos(f * x[0]), atol=1e-5)


def test_positional_encoding_batched_without_input_matches_sin_cos():
    x = torch.randn(2, 5, 3)
    enc = positional_encoding(x, num_freqs=4, freq_factor=2.0, include_input=False)
    assert enc.shape == (2, 5, 24)
    expected = torch.cat([f(2.0 * 2 ** k * x) for k in range(4) for f in (torch.sin, torch.cos)], dim=-1)
    assert torch.allclose(enc, expected, atol=1e-5)


def test_inverse_depth_code_maps_near_far_to_plus_minus_one():
    z = torch.tensor([3.0, 80.0, 1.0 / ((1 / 3 + 1 / 80) / 2)])
    assert torch.allclose(inverse_depth_code(z, 3.0, 80.0), torch.tensor([1.0, -1.0, 0.0]), atol=1e-5)
    assert point_code(torch.zeros(1, 4, 2), torch.full((1, 4), 10.0), 3.0, 80.0).shape == (1, 4, 39)


def test_normalised_intrinsics_map_image_edges_to_unit_square():
    Kn = normalise_intrinsics(K, 64, 32)
    # the left/top edges of the first pixel (-0.5) and right/bottom edges of the last (63.5, 31.5)
    corners = torch.tensor([[-0.5, -0.5], [63.5, 31.5], [31.5, 15.5]])
    rays = torch.cat([corners, torch.ones(3, 1)], 1) @ torch.linalg.inv(K).T * 7.0  # points at z = 7
    uv, z, invalid = project_normalised(rays[None], Kn[None])
    assert torch.allclose(uv[0], torch.tensor([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0]]), atol=1e-5)
    assert torch.allclose(z, torch.full((1, 3), 7.0))
    behind = project_normalised(torch.tensor([[[0.0, 0.0, -1.0], [100.0, 0.0, 1.0]]]), Kn[None])[2]
    assert behind.all()


def test_grid_sample_feature_lookup_at_known_pixel():
    fmap = torch.arange(2 * 32 * 64, dtype=torch.float32).reshape(1, 2, 32, 64)
    Kn = normalise_intrinsics(K, 64, 32)
    pix = torch.tensor([[10.0, 5.0], [40.0, 20.0]])
    pts = torch.cat([pix, torch.ones(2, 1)], 1) @ torch.linalg.inv(K).T * 12.0
    uv, _, _ = project_normalised(pts[None], Kn[None])
    f = sample_features(fmap, uv)
    expected = fmap[0, :, [5, 20], [10, 40]].T
    assert torch.allclose(f[0], expected, atol=1e-3)
    half = sample_features(fmap, ((uv[:, :1] + uv[:, :1] + torch.tensor([2 / 64, 0.0])) / 2))  # x = 10.5
    assert torch.allclose(half[0, 0], (fmap[0, :, 5, 10] + fmap[0, :, 5, 11]) / 2, atol=1e-3)


def test_renderer_on_opaque_slab_gives_slab_depth_and_unit_weights():
    t = lindisp_samples(3.0, 80.0, 64, (5,))
    assert torch.allclose(t[:, 0], torch.tensor(3.0)) and torch.allclose(t[:, -1], torch.tensor(80.0))
    assert torch.allclose(torch.diff(1.0 / t[0]), torch.diff(1.0 / t[0])[0].expand(63), atol=1e-6)
    slab = 10.0
    sigma = torch.where(t >= slab, 1e4, 0.0)
    w = ray_weights(sigma, t)
    assert torch.allclose(w.sum(-1), torch.ones(5), atol=1e-5)
    first = (t >= slab).float().argmax(-1)
    assert torch.allclose(render_depth(w, t), t[0, first[0]].expand(5), atol=1e-3)
    logits = torch.zeros(5, 64, 3)
    logits[..., 2] = torch.where(t >= slab, 20.0, -20.0)
    assert render_semantics(w, logits).argmax(-1).eq(2).all()
    empty = ray_weights(torch.zeros(2, 64), t[:2])  # nothing: everything on the last sample (hard cap)
    assert torch.allclose(empty[:, -1], torch.ones(2))


def test_linear_attention_shapes_and_permutation_equivariance():
    torch.manual_seed(0)
    att = CrossTaskAttention(16)
    d, s = torch.randn(3, 5, 8, 16), torch.randn(3, 5, 8, 16)
    out_d, out_s = att(d, s)
    assert out_d.shape == d.shape and out_s.shape == s.shape
    perm = torch.randperm(8)
    pd, ps = att(d[..., perm, :], s[..., perm, :])
    assert torch.allclose(pd, out_d[..., perm, :], atol=1e-5)
    assert torch.allclose(ps, out_s[..., perm, :], atol=1e-5)
    # the other task's keys matter: other semantics change the density output, but a constant shift of
    # the keys over the window does not (keys are normalised over the window's points)
    assert not torch.allclose(att(d, torch.randn_like(s))[0], out_d)
    assert torch.allclose(att(d, s + 1.0)[0], out_d, atol=1e-5)
    # constant keys -> uniform point weights -> every point gets softmax(q) @ (mean of v)
    q, v = torch.randn(8, 4), torch.randn(8, 4)
    out = linear_attention(q, torch.zeros(8, 4), v)
    expected = torch.softmax(q / 2.0, -1) @ v.mean(0, keepdim=True).expand(4, 4)
    assert torch.allclose(out, expected, atol=1e-5)


def test_cross_task_attention_equals_the_written_out_equations():
    """The folded 1/sqrt(D) scale gives eq. 7.8-7.9 exactly: softmax_c(Q/sqrt D) softmax_p(K/sqrt D)^T V."""
    torch.manual_seed(2)
    att = CrossTaskAttention(16)
    d, s = torch.randn(4, 8, 16), torch.randn(4, 8, 16)

    def eq(q, k, v):
        return torch.softmax(q / 4.0, -1) @ (torch.softmax(k / 4.0, -2).transpose(-1, -2) @ v)

    out_d, out_s = att(d, s)
    assert torch.allclose(out_d, d + eq(att.q["density"](d), att.k["semantic"](s), att.v["density"](d)), atol=1e-5)
    assert torch.allclose(out_s, s + eq(att.q["semantic"](s), att.k["density"](d), att.v["semantic"](s)), atol=1e-5)


def test_label_warp_with_identity_pose_keeps_all_labels():
    torch.manual_seed(1)
    labels = torch.randint(0, 16, (32, 64))
    depth = torch.rand(32, 64) * 20 + 2
    warped = warp_labels(labels, depth, K, K, torch.eye(4))
    assert torch.equal(warped, labels)
    assert torch.equal(refine_labels(labels, warped), labels)


def test_label_warp_moves_labels_and_refinement_drops_disagreement():
    labels = torch.zeros(32, 64, dtype=torch.long)
    labels[:, 32:] = 5
    depth = torch.full((32, 64), 10.0)
    T = torch.eye(4)
    T[0, 3] = -2.0  # target points are 2 m further left in the source camera: shift by fx*2/10 = 10 px
    warped = warp_labels(labels, depth, K, K, T)
    assert warped[:, 42:].eq(5).all() and warped[:, 12:22].eq(0).all()
    assert warped[:, :10].eq(SSC_INVALID).all()  # left of the source image
    refined = refine_labels(labels, warped)
    assert refined[:, 32:42].eq(SSC_INVALID).all() and refined[:, 42:].eq(5).all()


def test_balanced_patch_sampling_equalises_classes():
    labels = torch.zeros(64, 64, dtype=torch.long)
    labels[:4, :4] = 3  # a tiny class: 0.4 % of the pixels
    gen = torch.Generator().manual_seed(0)
    corners = balanced_patch_corners(labels, 400, 8, gen)
    centre_labels = labels[corners[:, 1] + 4, corners[:, 0] + 4]
    hits = (corners[:, 0] == 0) & (corners[:, 1] == 0)  # patches clamped onto the small region
    assert 0.35 < hits.float().mean() < 0.65
    assert (centre_labels == 0).float().mean() > 0.3
    assert patch_pixels(corners[:2], 8).shape == (2, 64, 2)


def test_pixel_rays_unit_and_z_per_t():
    pix = torch.tensor([[31.5, 15.5], [0.0, 0.0]])
    pose = torch.eye(4)
    pose[:3, 3] = torch.tensor([1.0, 2.0, 3.0])
    o, d, zpt = pixel_rays(pix, K, pose)
    assert torch.allclose(d.norm(dim=-1), torch.ones(2))
    assert torch.allclose(d[0], torch.tensor([0.0, 0.0, 1.0]), atol=1e-6) and torch.allclose(zpt, d[:, 2])
    assert torch.allclose(o, torch.tensor([1.0, 2.0, 3.0]).expand(2, 3))


def test_photometric_loss_minimum_over_views_and_invalid_policy():
    target = torch.rand(2, 3, 8, 8)
    good = target.clone()
    bad = 1.0 - target
    rendered = torch.stack([bad, good], 1)  # (P, V, 3, 8, 8)
    none = torch.zeros(2, 2, 8, 8, dtype=torch.bool)
    assert photometric_loss(rendered, target, none).item() == pytest.approx(0.0, abs=1e-6)
    good_invalid = none.clone()
    good_invalid[:, 1] = True
    assert photometric_loss(rendered, target, good_invalid).item() > 0.05
    assert photometric_loss(rendered, target, torch.ones_like(none)).item() == 0.0


def test_semantic_nll_ignores_invalid_and_prefers_right_class():
    probs = torch.tensor([[0.9, 0.1], [0.2, 0.8]])
    good = semantic_nll(probs, torch.tensor([0, 1]))
    wrong = semantic_nll(probs, torch.tensor([1, 0]))
    assert good < wrong
    assert semantic_nll(probs, torch.tensor([0, SSC_INVALID])).item() == pytest.approx(-math.log(0.9 + 1e-5), rel=1e-4)


def test_frustum_culling_matches_projection():
    spec = GridSpec(origin=(0.0, -2.0, -1.0), voxel_size=0.5, shape=(16, 8, 4))
    cam = PinholeCamera(np.array([[20.0, 0, 15.5], [0, 20.0, 7.5], [0, 0, 1]]), 32, 16)
    mask = frustum_mask(spec, cam)
    # x = forward: the first slice (centre 0.25 m) sees only |y| <= 0.2 m laterally -> the middle columns
    centres = spec.centres_camera()
    for idx in [(0, 0, 0), (0, 4, 2), (15, 0, 0), (15, 7, 3), (3, 3, 1)]:
        p = centres[idx]
        u, v = 20 * p[0] / p[2] + 15.5, 20 * p[1] / p[2] + 7.5
        assert mask[idx] == (p[2] > 0 and -0.5 <= u < 31.5 and -0.5 <= v < 15.5)
    assert mask[15].all() and not mask[0].all()
    # grid frame: x forward is optical z, y left is optical -x, z up is optical -y
    assert np.allclose(centres[0, 0, 0], [1.75, 0.75, 0.25])


def test_voxel_iou_and_miou_on_hand_made_grid():
    gt = np.zeros((4, 4, 2), np.uint8)
    gt[0, :, 0] = 7           # road row
    gt[1, 1, 1] = 1           # a car voxel
    gt[3, 3, 1] = SSC_INVALID
    pred = np.zeros_like(gt)
    pred[0, :2, 0] = 7        # half of the road
    pred[1, 1, 1] = 9         # car voxel occupied but wrong class
    pred[2, 2, 1] = 1         # false positive car
    fov = np.ones(gt.shape, bool)
    m = VoxelMetrics(voxel_size=1.0, ranges_m=(4.0,), ground_invalids=False)
    m.update(pred, gt, fov)
    r = m.compute()[4.0]
    assert r["iou"] == pytest.approx(3 / 6)            # tp 3 (2 road + car voxel), fp 1, fn 2
    assert r["precision"] == pytest.approx(3 / 4) and r["recall"] == pytest.approx(3 / 5)
    assert r["class_iou"]["road"] == pytest.approx(2 / 4)
    assert r["class_iou"]["car"] == 0.0 and r["class_iou"]["building"] == 0.0
    assert math.isnan(r["class_iou"]["person"])
    assert r["miou"] == pytest.approx((0.5 + 0.0 + 0.0) / 3)
    fov_off = fov.copy()
    fov_off[2] = False                                 # hide the false positive
    m2 = VoxelMetrics(voxel_size=1.0, ranges_m=(4.0,), ground_invalids=False)
    m2.update(pred, gt, fov_off)
    assert m2.compute()[4.0]["iou"] == pytest.approx(3 / 5)


def test_range_crop_and_ground_invalids():
    assert range_slices((256, 256, 32), 0.2, 12.8) == (slice(0, 64), slice(96, 160))
    assert range_slices((256, 256, 32), 0.2, 51.2) == (slice(0, 256), slice(0, 256))
    gt = np.zeros((1, 1, 10), np.uint8)
    gt[0, 0, 3] = 7
    inv = additional_invalids(gt)[0, 0]
    assert inv[:3].all() and not inv[3:].any()


def test_semantic_metrics_2d():
    gt = np.array([[7, 7, 1, 0]])
    m = SemanticMetrics2D()
    m.update(np.array([[7, 1, 1, 0]]), gt)
    res = m.compute()
    assert res["class_iou"]["road"] == pytest.approx(0.5) and res["class_iou"]["car"] == pytest.approx(0.5)
    assert res["miou"] == pytest.approx(0.5)


def test_view_overlap_keeps_overlapping_views_only():
    from mono3d_ros.occupancy.rays import view_overlap

    poses = torch.eye(4).repeat(3, 1, 1)
    poses[1, 0, 3] = 0.5                                                   # stereo partner
    poses[2, :3, :3] = torch.tensor([[-1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]])  # looking backwards
    overlap = view_overlap(K.expand(3, 3, 3), poses, 32, 64)
    assert overlap[0] == 1.0 and overlap[1] > 0.7 and overlap[2] == 0.0
