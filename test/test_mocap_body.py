"""Body-model interface on anny: frame conventions, keypoint layouts, parts, normals, gradients.

Cold cost: the first anny construction on a machine builds ~/.cache/anny (1-3 min); later runs load in ~2 s.
"""
import math

import numpy as np
import pytest
import torch

from mono3d_ros.body import JOINTS, LANDMARKS, PARTS, POSE_JOINTS, load_body_model
from msg_adapters.keypoint_layouts import BODY25, COCO17


@pytest.fixture(scope="module")
def body():
    torch.set_num_threads(2)
    return load_body_model()


def test_rest_pose_is_canonical_frame(body):
    out = body(body.zero_params())
    j = dict(zip(JOINTS, out.joints[0]))
    assert torch.allclose(j["pelvis"], torch.zeros(3), atol=1e-6)
    assert j["head"][1] > 0.4  # y up
    assert out.coco17[0, COCO17.index("nose"), 2] > j["head"][2]  # faces +z
    assert j["left_hip"][0] > 0 > j["right_hip"][0]  # x towards the body's left
    height = out.vertices[0, :, 1].max() - out.vertices[0, :, 1].min()
    assert 1.4 < height < 2.0


def test_transl_is_pelvis_and_global_orient_rotates_about_it(body):
    p = body.zero_params()
    rest = body(p)
    p.global_orient[:] = torch.tensor([math.pi, 0.0, 0.0])
    p.transl[:] = torch.tensor([0.3, -0.2, 3.0])
    out = body(p)
    assert torch.allclose(out.joints[0, 0], p.transl[0], atol=1e-5)
    R = torch.diag(torch.tensor([1.0, -1.0, -1.0]))
    assert torch.allclose(out.vertices[0], rest.vertices[0] @ R.T + p.transl[0], atol=1e-4)


def test_knee_flexion_is_positive_x_rotation(body):
    p = body.zero_params()
    i = POSE_JOINTS.index("left_knee")
    p.body_pose[0, i, 0] = 1.5
    j = dict(zip(JOINTS, body(p).joints[0]))
    shin = j["left_ankle"] - j["left_knee"]
    assert shin[2] < -0.25  # the shin swings backwards (-z), as a knee bends
    rest = dict(zip(JOINTS, body(body.zero_params()).joints[0]))
    assert torch.allclose(j["right_ankle"], rest["right_ankle"], atol=1e-5)


def test_layouts(body):
    out = body(body.zero_params(2))
    assert out.coco17.shape == (2, 17, 3) and out.body25.shape == (2, 25, 3) and out.landmarks.shape[1] == len(LANDMARKS)
    b25 = out.keypoints("body25")
    neck = 0.5 * (out.coco17[:, COCO17.index("left_shoulder")] + out.coco17[:, COCO17.index("right_shoulder")])
    assert torch.allclose(b25[:, BODY25.index("neck")], neck)
    assert torch.allclose(b25[:, BODY25.index("left_big_toe")], out.landmarks[:, LANDMARKS.index("left_big_toe")])
    assert torch.allclose(b25[:, BODY25.index("right_wrist")], out.coco17[:, COCO17.index("right_wrist")])
    with pytest.raises(ValueError):
        out.keypoints("mpii")


def test_parts_and_normals(body):
    counts = np.bincount(body.part_ids, minlength=len(PARTS))
    assert (counts > 50).all()
    assert counts[PARTS.index("left_thigh")] == counts[PARTS.index("right_thigh")]
    out = body(body.zero_params())
    n = body.vertex_normals(out.vertices)[0]
    v = out.vertices[0]
    back, glut = body.part_mask("back"), body.part_mask("gluteus")
    assert n[back, 2].mean() < -0.5 and n[glut, 2].mean() < -0.5  # face backwards
    assert v[glut, 1].mean() < v[back, 1].mean()
    assert torch.allclose(n.norm(dim=1), torch.ones(len(n)), atol=1e-4)
    # outward: trunk normals point away from the trunk's vertical axis
    trunk = body.part_mask("torso", "back")
    radial = (v[trunk] - v[trunk].mean(0))[:, [0, 2]]
    assert (radial * n[trunk][:, [0, 2]]).sum(1).gt(0).float().mean() > 0.9


def test_gradients_flow_to_all_parameters(body):
    p = body.zero_params()
    for t in (p.global_orient, p.body_pose, p.betas, p.transl):
        t.requires_grad_(True)
    out = body(p)
    (out.vertices.square().sum() + out.coco17.sum()).backward()
    for t in (p.global_orient, p.body_pose, p.betas, p.transl):
        assert t.grad is not None and torch.isfinite(t.grad).all() and t.grad.abs().sum() > 0


def test_smplx_missing_files_is_a_user_error():
    from mono3d_ros.errors import UserError

    with pytest.raises(UserError):
        load_body_model("smplx", "/nonexistent/models")
    with pytest.raises(UserError):
        load_body_model("mannequin")
