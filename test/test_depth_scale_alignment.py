"""Scale alignment: the authors' DDAD numbers, K consistency after crop+resize, depth mapped back."""
from __future__ import annotations

import numpy as np
import pytest

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.depth.scale_alignment import plan_alignment
from mono3d_ros.errors import UserError

KITTI = dict(source_focal_px=720.0, source_height_m=1.65)


def test_ddad_gives_640x384_like_the_authors():
    cam = PinholeCamera.from_fov(1936, 1216, 2180.0)
    plan = plan_alignment(cam, target_height_m=1.63, **KITTI)
    assert plan.input_size == (640, 384)
    assert plan.scale == pytest.approx(720 / 2180 * 1.65 / 1.63)          # 1 / 2.991
    left, top, w, h = plan.crop
    assert (w, h) == (round(640 / plan.scale), round(384 / plan.scale)) == (1914, 1149)
    assert top == 1216 - 1149 and left == (1936 - 1914) // 2               # bottom-aligned, centred
    # f*h at the network equals the source's f*h
    assert plan.net_camera.fx * 1.63 == pytest.approx(720 * 1.65, rel=2e-3)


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


def test_image_and_depth_round_trip_and_errors():
    cam = PinholeCamera.from_fov(640, 192, 360.0)
    plan = plan_alignment(cam, 180.0, 1.65, 1.65)
    assert plan.input_size == (320, 96) and plan.crop == (0, 0, 640, 192)
    img = np.random.default_rng(0).integers(0, 255, (192, 640, 3), dtype=np.uint8)
    x = plan.image_to_input(img)
    assert x.shape == (1, 3, 96, 320) and 0 <= float(x.min()) and float(x.max()) <= 1
    depth = plan.depth_to_image(np.full((96, 320), 7.5, np.float32))
    assert depth.shape == (192, 640) and np.allclose(depth, 7.5)
    high = plan_alignment(cam, 180.0, 1.65, 2.2)           # higher camera: smaller input, crop+NaN
    d = high.depth_to_image(np.ones(high.input_size[::-1], np.float32))
    assert np.isnan(d[0]).all() and np.isfinite(d[-1, 200:400]).all()
    none = plan_alignment(cam, 180.0, 1.65, None, focal=False, height=False, max_size=(600, 160))
    assert none.input_size == (576, 160) and none.crop == (32, 32, 576, 160) and none.net_camera.fx == 360.0
    with pytest.raises(UserError, match="camera_height"):
        plan_alignment(cam, 180.0, 1.65, None)
    with pytest.raises(UserError, match="minimum"):
        plan_alignment(cam, 5.0, 1.65, 1.65)
