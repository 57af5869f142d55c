"""MoCap stage 1 on a real annotated COCO photo (the skier, 17 labelled keypoints) and its overlay."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from mono3d_ros.bench.real_mocap import coco_camera, fit_image, render_overlay
from mono3d_ros.datasets import real_data_dir
from mono3d_ros.datasets.coco_keypoints import load_coco_keypoints

ANNOTATIONS = real_data_dir() / "mmpose_coco_val2017" / "test_coco.json"
pytestmark = pytest.mark.skipif(not ANNOTATIONS.exists(), reason=f"real sample data not found at {ANNOTATIONS}")


def test_intrinsics_rule_is_max_side_at_the_centre() -> None:
    cam = coco_camera(640, 425)
    assert cam.fx == cam.fy == 640 and (cam.cx, cam.cy) == (319.5, 212.0)
    assert np.degrees(2 * np.arctan(320 / 640)) == pytest.approx(53.13, abs=0.01)


def test_stage1_fits_a_real_person_within_a_few_pixels() -> None:
    from mono3d_ros.body import load_body_model
    from mono3d_ros.mocap.fit_initial import InitialFitter

    torch.set_num_threads(2)
    image = next(im for im in load_coco_keypoints(ANNOTATIONS) if im.image_path.name == "000000000785.jpg")
    fitter = InitialFitter(load_body_model("anny"))
    res = fit_image(fitter, image, min_keypoints=6, focal_factor=1.0)
    (person,) = res["persons"]
    assert person["labelled"] == 17
    # Seen: 3.6 px on this 640 x 425 photo (5.0 px before the stage-1 changes of 944fa20); the person is ~300 px
    # tall.  12 px (4 % of the body height) still allows for the annotation noise and the body model's joint
    # definitions; a body turned the wrong way, at the wrong depth or with the limbs not fitted is off by tens
    # of pixels.
    assert person["fit"].reprojection_px < 12.0
    dist = np.linalg.norm(person["uv"] - person["annotated"][:, :2], axis=1)
    assert person["fit"].reprojection_px == pytest.approx(dist.mean(), rel=1e-4)
    assert np.median(dist) < 12.0
    # the fitted body stands in front of the camera at a plausible distance for its size in the image
    z = person["vertices"][:, 2]
    assert 2.0 < np.median(z) < 15.0

    rgb = np.full((image.height, image.width, 3), 128, np.uint8)
    overlay = render_overlay(rgb, res["camera"], [(person["vertices"], fitter.body.faces.numpy())],
                             person["annotated"][None], person["uv"][None], width=320)
    assert overlay.shape == (212, 320, 3)
    painted = (np.abs(overlay.astype(int) - 128).sum(-1) > 30).mean()
    assert 0.05 < painted < 0.6  # the body covers part of the image, not nothing and not everything
