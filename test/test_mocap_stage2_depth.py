"""Stage 2's prior towards the searched depth: held against the far body's weak keypoints, given to the near one's."""
import math

import numpy as np
import pytest
import torch

from mono3d_ros.body import load_body_model
from mono3d_ros.camera import PinholeCamera
from mono3d_ros.labels import INDOOR_ID
from mono3d_ros.mocap.fit_global import Contacts, GlobalFitter, SceneObjective, Stage2Config
from mono3d_ros.mocap.projection import intrinsics, project
from mono3d_ros.mocap.scene import SceneMesh

CAM = PinholeCamera.from_fov(320, 240, 250.0)


@pytest.fixture(scope="module")
def body():
    torch.set_num_threads(2)
    return load_body_model()


def test_the_depth_term_is_weighted():
    objective = SceneObjective.__new__(SceneObjective)
    objective.c = Stage2Config()
    assert float(objective.weighted({"depth": torch.tensor(1.0)})) == pytest.approx(Stage2Config().w_depth)


def far_floor() -> SceneMesh:
    """A floor 3 m below the camera: no contact term reaches it, so only the keypoints and the prior act."""
    v = np.array([[-5.0, 3.0, 0.0], [5.0, 3.0, 0.0], [5.0, 3.0, 10.0], [-5.0, 3.0, 10.0]])
    return SceneMesh(v, np.array([[0, 2, 1], [0, 3, 2]]), np.full(4, INDOOR_ID["floor"]))


@pytest.mark.parametrize("distance", [1.5, 3.5])
def test_keypoints_move_the_searched_depth_only_where_they_determine_it(body, distance):
    truth = body.zero_params()
    truth.global_orient[0] = torch.tensor([math.pi, 0.0, 0.0])  # upright, facing the camera
    truth.transl[0] = torch.tensor([0.0, 0.0, distance])
    K = intrinsics(CAM)
    with torch.no_grad():
        kp = torch.cat([project(body(truth).coco17, K)[0], torch.ones(17, 1)], 1).numpy()
    start = truth.detach()
    start.transl = truth.transl * 1.03  # 3 % too far on the same ray, as a stage-1 depth within the contact band
    # a seat contact (not feet only): the depth search runs, finds nothing within reach and keeps the depth
    gluteus = np.flatnonzero(body.part_mask("gluteus"))[::8]
    contacts = Contacts(np.zeros(0, np.int64), np.zeros((0, 3)), gluteus)
    result = GlobalFitter(body).fit(start, kp, "coco17", K, contacts, far_floor())
    moved = float(start.transl[0].norm() - result.params.transl[0].norm()) / (0.03 * distance)
    # measured: 0.40 near, 0.016 far; without the prior 0.67 and 0.64, with a hard lock -0.03 and -0.01
    if distance < 2:  # near: the reprojection term is stiffer along the ray than the prior and moves the body
        assert moved > 0.25, moved
    else:  # far: the prior holds it (there the contact terms' bias would move it, not the keypoints)
        assert -0.05 < moved < 0.1, moved
