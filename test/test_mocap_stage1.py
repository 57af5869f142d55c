"""Stage 1 building blocks with known answers, and a synthetic fit from the model's own projected keypoints."""
import math

import numpy as np
import pytest
import roma
import torch

from mono3d_ros.body import JOINTS, POSE_JOINTS, load_body_model
from mono3d_ros.camera import PinholeCamera
from mono3d_ros.mocap.fit_initial import InitialFitter, Stage1Config, initial_orientations
from mono3d_ros.mocap.losses import reprojection_error_px
from mono3d_ros.mocap.priors import PosePrior
from mono3d_ros.mocap.projection import intrinsics, project
from mono3d_ros.mocap.robust import gmof, gmof_unscaled
from mono3d_ros.mocap.rootdepth import box_area, root_depth
from msg_adapters.keypoint_layouts import COCO17


@pytest.fixture(scope="module")
def body():
    torch.set_num_threads(2)
    return load_body_model()


def test_geman_mcclure_values():
    r = torch.tensor([0.0, 100.0, 1e6])
    assert torch.allclose(gmof(r, 100.0), torch.tensor([0.0, 5000.0, 1e4]), rtol=1e-4)
    assert torch.allclose(gmof_unscaled(torch.tensor([0.05, 0.0]), 0.05), torch.tensor([0.5, 0.0]))
    small = torch.tensor(1.0)
    assert abs(float(gmof(small, 100.0)) - 1.0) < 1e-3  # ~ r^2 for small residuals


def test_root_depth_formula_inverts_projection():
    # a 1.7 m x 0.5 m upright box at 4 m seen by fx = fy = 600 spans 255 x 75 px
    fx = fy = 600.0
    area_img = (1.7 * fx / 4.0) * (0.5 * fy / 4.0)
    assert root_depth(area_img, fx, fy, 1.7 * 0.5) == pytest.approx(4.0)
    assert root_depth(area_img, fx, fy, 1.7 * 0.5, gamma_h=1.1, gamma_p=0.9) == pytest.approx(4.0 * 0.99)
    assert box_area(np.array([[0, 0], [2, 0], [2, 3]])) == 6.0
    with pytest.raises(ValueError):
        root_depth(0.0, fx, fy, 1.0)


def test_pose_prior_penalises_hyperextension(body):
    prior = PosePrior(body)
    knee = POSE_JOINTS.index("left_knee")
    flexed = torch.zeros(2, len(POSE_JOINTS), 3)
    flexed[0, knee] = 1.0 * prior.axes[2]
    flexed[1, knee] = -1.0 * prior.axes[2]
    e = prior(flexed)
    b = prior.bending(flexed)
    assert e[1] > 10 * e[0] and b[1] > b[0]
    # the flexion axis bends the shin backwards
    p = body.zero_params()
    p.body_pose[0, knee] = 1.0 * prior.axes[2]
    j = dict(zip(JOINTS, body(p).joints[0]))
    assert (j["left_ankle"] - j["left_knee"])[2] < -0.2


def test_orientation_from_swapped_shoulders():
    kp = np.zeros((17, 3))
    kp[:, 2] = 1.0
    kp[COCO17.index("left_shoulder"), :2] = (360, 200)  # facing the camera: the left shoulder is on the image right
    kp[COCO17.index("right_shoulder"), :2] = (280, 200)
    kp[COCO17.index("left_hip"), :2] = (340, 330)
    kp[COCO17.index("right_hip"), :2] = (300, 330)
    facing = initial_orientations(kp, COCO17, 0.3, 25.0)
    kp[[5, 6]] = kp[[6, 5]]
    away = initial_orientations(kp, COCO17, 0.3, 25.0)
    assert len(facing) == len(away) == 1
    face_dir = lambda rv: roma.rotvec_to_rotmat(rv) @ torch.tensor([0.0, 0.0, 1.0])  # canonical front
    assert face_dir(facing[0])[2] < -0.99 and face_dir(away[0])[2] > 0.99  # towards / away from the camera


def test_stage1_recovers_synthetic_pose(body):
    cam = PinholeCamera.from_fov(640, 480, 500.0)
    K = intrinsics(cam)
    truth = body.zero_params()
    prior = PosePrior(body)
    truth.body_pose[0, POSE_JOINTS.index("left_shoulder")] = torch.tensor([0.0, 0.0, -0.6])
    truth.body_pose[0, POSE_JOINTS.index("left_elbow")] = 1.0 * prior.axes[0]
    truth.body_pose[0, POSE_JOINTS.index("right_hip")] = torch.tensor([-0.5, 0.0, 0.0])
    truth.body_pose[0, POSE_JOINTS.index("right_knee")] = 0.8 * prior.axes[3]
    R = roma.rotvec_to_rotmat(torch.tensor([0.0, 0.4, 0.0])) @ roma.rotvec_to_rotmat(torch.tensor([math.pi, 0, 0]))
    truth.global_orient[0] = roma.rotmat_to_rotvec(R)
    truth.transl[0] = torch.tensor([0.2, 0.1, 3.5])
    out = body(truth)
    kp = torch.cat([project(out.coco17, K)[0], torch.ones(17, 1)], 1).numpy()
    fitter = InitialFitter(body, Stage1Config(shape_iters=0))
    fit = fitter.fit_person(kp, "coco17", cam)
    assert fit.reprojection_px < 3.0
    fitted = body(fit.params)
    assert float((fitted.joints[0, 0] - truth.transl[0]).norm()) < 0.35  # depth is ambiguous only up to the prior
    rel = lambda j: j - j[:, :1]
    assert float((rel(fitted.joints) - rel(out.joints)).norm(dim=-1).mean()) < 0.1  # root-relative joints, m
    warm = fitter.fit_person(kp, "coco17", cam, init=fit.params)
    assert warm.reprojection_px <= fit.reprojection_px + 0.5


def test_refit_at_keeps_the_given_depth_and_refits_the_pose(body):
    """refit_at: a body slid along its ray (as the depth search does) keeps that distance while its pose
    is fitted again to the keypoints; a free warm fit from the same start moves the pelvis instead."""
    cam = PinholeCamera.from_fov(640, 480, 500.0)
    K = intrinsics(cam)
    truth = body.zero_params()
    arm = POSE_JOINTS.index("left_shoulder")
    truth.body_pose[0, arm] = torch.tensor([0.0, 0.0, -0.8])
    truth.global_orient[0] = torch.tensor([math.pi, 0.0, 0.0])
    truth.transl[0] = torch.tensor([0.1, 0.3, 3.0])
    kp = torch.cat([project(body(truth).coco17, K)[0], torch.ones(17, 1)], 1).numpy()
    start = truth.detach()
    start.body_pose.zero_()  # the arm down: the image no longer matches
    start.transl = start.transl * 1.02  # slid 6 cm along the ray, as after a depth search
    fitter = InitialFitter(body, Stage1Config(pose_modes=False))
    before = fitter.refit_at(start, kp, "coco17", cam)
    assert abs(float(before.params.transl[0].norm() - start.transl[0].norm())) < 0.01
    with torch.no_grad():
        err_start = float(reprojection_error_px(body(start).keypoints("coco17"), torch.as_tensor(kp), K)[0])
    assert before.reprojection_px < 0.5 * err_start
    assert float(before.params.body_pose[0, arm, 2]) < -0.15  # the arm is raised again (from 0 towards -0.8)
