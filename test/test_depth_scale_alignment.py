"""Scale alignment: f*h matches the source, the principal point lands on the source's row, K stays consistent
after crop (with padding) + resize, depth maps back, and user mistakes give one-line errors."""
from __future__ import annotations

import numpy as np
import pytest

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.depth.scale_alignment import plan_alignment
from mono3d_ros.errors import UserError

KITTI = dict(source_focal_px=720.0, source_height_m=1.65, source_input_height=352)


def test_ddad_to_kitti_source_keeps_f_h_and_the_principal_row():
    cam = PinholeCamera.from_fov(1936, 1216, 2180.0)
    plan = plan_alignment(cam, target_height_m=1.63, **KITTI)
    assert plan.scale == pytest.approx(720 / 2180 * 1.65 / 1.63)          # 1 / 2.991, as the authors
    assert plan.input_size == (640, 352)                                  # authors' width; the source's height
    left, top, w, h = plan.crop
    assert (w, h) == (round(640 / plan.scale), round(352 / plan.scale)) and left == (1936 - w) // 2
    assert plan.net_camera.fx * 1.63 == pytest.approx(720 * 1.65, rel=2e-3)  # f*h of the source
    assert plan.net_camera.cy == pytest.approx((352 - 1) / 2, abs=0.5)      # principal row of the source input


def test_network_intrinsics_see_the_same_rays():
    cam = PinholeCamera(np.array([[500.0, 0, 300.0], [0, 480.0, 170.0], [0, 0, 1]]), 640, 360)
    plan = plan_alignment(cam, 180.0, 1.5, 1.2, multiple=32)
    left, top, w, h = plan.crop
    # a 3-D point projects to the same place of the crop in both pixel grids (pixel-centre convention)
    X = np.array([[0.7, 0.4, 5.0], [-1.2, 0.9, 12.0]])
    uv_orig, _ = cam.project(X)
    uv_net, _ = plan.net_camera.project(X)
    W, H = plan.input_size
    expect = (uv_orig - [left, top] + 0.5) * [W / w, H / h] - 0.5
    assert np.allclose(uv_net, expect, atol=1e-9)


def test_image_and_depth_round_trip():
    cam = PinholeCamera.from_fov(640, 192, 360.0)
    plan = plan_alignment(cam, 180.0, 1.65, 1.65)
    assert plan.input_size == (320, 96) and plan.crop == (0, 0, 640, 192)
    img = np.random.default_rng(0).integers(0, 255, (192, 640, 3), dtype=np.uint8)
    x = plan.image_to_input(img)
    assert x.shape == (1, 3, 96, 320) and 0 <= float(x.min()) and float(x.max()) <= 1
    depth = plan.depth_to_image(np.full((96, 320), 7.5, np.float32))
    assert depth.shape == (192, 640) and np.allclose(depth, 7.5)
    none = plan_alignment(cam, 180.0, 1.65, None, focal=False, height=False, max_size=(600, 160))
    assert none.input_size == (576, 160) and none.crop == (32, 32, 576, 160) and none.net_camera.fx == 360.0


def test_short_images_are_padded_at_the_top_with_consistent_intrinsics():
    # higher camera: the image shrinks to 72 rows, below the source's 96; the window (principal point on the
    # source's row 47.5) reaches above and below the image
    cam = PinholeCamera.from_fov(640, 192, 360.0)
    high = plan_alignment(cam, 180.0, 1.65, 2.2)
    left, top, w, h = high.crop
    assert high.input_size[1] == 96 and top < 0 and top + h > 192
    assert high.net_camera.cy == pytest.approx(47.5, abs=0.5)
    img = np.zeros((192, 640, 3), np.uint8)
    img[0] = 200                                                      # top image row, replicated into the pad
    x = high.image_to_input(img)
    pad_rows = int(-top * high.input_size[1] / h)
    assert pad_rows >= 1 and np.allclose(x[0, :, : pad_rows].numpy(), 200 / 255)
    d = high.depth_to_image(np.ones(high.input_size[::-1], np.float32))
    assert d.shape == (192, 640) and np.isfinite(d[:, 200:440]).all()   # every row of the image gets depth
    # a wide 1088 x 192 crop aligned to a 185.5 px / 320 px source shrinks to ~317 x 56: padded, not refused
    kitti = PinholeCamera.from_fov(1088, 192, 720.0 * 1088 / 1242 * 1.0)
    p = plan_alignment(kitti, 185.5, 1.65, 1.65)
    assert p.input_size == (288, 96) and p.crop[1] < 0


def test_user_errors():
    cam = PinholeCamera.from_fov(640, 192, 360.0)
    with pytest.raises(UserError, match="camera_height"):
        plan_alignment(cam, 180.0, 1.65, None)
    with pytest.raises(UserError, match="too small"):
        plan_alignment(cam, 5.0, 1.65, 1.65)
    with pytest.raises(UserError, match="minimum"):
        plan_alignment(PinholeCamera.from_fov(50, 40, 60.0), 180.0, 1.65, None, focal=False, height=False)
