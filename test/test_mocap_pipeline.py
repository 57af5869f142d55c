"""Contacts, stage 2 and stage 3 on small synthetic scenes with known answers (anny body, CPU, a few seconds each)."""
import math

import numpy as np
import pytest
import roma
import torch
import trimesh

from mono3d_ros.body import POSE_JOINTS, load_body_model
from mono3d_ros.camera import PinholeCamera
from mono3d_ros.labels import INDOOR_ID
from mono3d_ros.mocap.contacts import PartPriorContacts, contact_ids
from mono3d_ros.mocap.fit_global import Contacts, GlobalFitter, SceneObjective, Stage2Config
from mono3d_ros.mocap.fit_joint import JointFitter, Stage3Config
from mono3d_ros.mocap.metrics import non_collision
from mono3d_ros.mocap.priors import PosePrior
from mono3d_ros.mocap.projection import intrinsics, project
from mono3d_ros.mocap.raycast import raycast_contacts
from mono3d_ros.mocap.scene import SceneMesh

CAM = PinholeCamera.from_fov(320, 240, 250.0)


@pytest.fixture(scope="module")
def body():
    torch.set_num_threads(2)
    return load_body_model()


def upright(body, depth=3.0, height=0.0):
    """A person facing the camera, pelvis at (0, height, depth) (camera y down)."""
    p = body.zero_params()
    p.global_orient[0] = torch.tensor([math.pi, 0.0, 0.0])
    p.transl[0] = torch.tensor([0.0, height, depth])
    return p


def floor_under(body, params, label="floor", spacing=0.05, size=1.6):
    """A horizontal grid at the height of the body's soles, normals up (camera -y)."""
    with torch.no_grad():
        v = body(params).vertices[0].numpy()
    y = v[:, 1].max()
    n = int(round(2 * size / spacing)) + 1
    xs, zs = np.meshgrid(np.linspace(-size, size, n), np.linspace(-size, size, n) + params.transl[0, 2].item())
    verts = np.column_stack([xs.ravel(), np.full(n * n, y), zs.ravel()])
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    mesh = trimesh.Trimesh(verts, faces, process=False)
    if mesh.vertex_normals[:, 1].mean() > 0:  # make them point up (towards -y)
        faces = faces[:, ::-1]
    return SceneMesh(verts, faces, np.full(len(verts), INDOOR_ID[label]))


def test_contacts_follow_the_pose(body):
    est = PartPriorContacts()
    up = np.array([0.0, -1.0, 0.0])
    standing = upright(body)
    parts = lambda p: set(np.unique(body.part_ids[contact_ids(est(body, p, body(p), up))]))
    ids = {n: i for i, n in enumerate(__import__("mono3d_ros.body", fromlist=["PARTS"]).PARTS)}
    assert parts(standing) == {ids["left_foot"], ids["right_foot"]}
    prior = PosePrior(body)
    sitting = upright(body)
    for side, axis in (("left", 2), ("right", 3)):
        sitting.body_pose[0, POSE_JOINTS.index(f"{side}_hip")] = torch.tensor([-1.5, 0.0, 0.0])
        sitting.body_pose[0, POSE_JOINTS.index(f"{side}_knee")] = 1.5 * prior.axes[axis]
    assert ids["gluteus"] in parts(sitting) and ids["back"] not in parts(sitting)
    lying = upright(body)
    lying.global_orient[0] = roma.rotmat_to_rotvec(roma.rotvec_to_rotmat(torch.tensor([math.pi / 2, 0.0, 0.0])))
    lying_parts = parts(lying)  # facing up (towards -y): the back rests on what is below
    assert ids["back"] in lying_parts and ids["gluteus"] in lying_parts


def test_stage2_recovers_depth_from_foot_contacts(body):
    truth = upright(body, depth=3.0)
    scene = floor_under(body, truth)
    K = intrinsics(CAM)
    with torch.no_grad():
        out = body(truth)
    kp = torch.cat([project(out.coco17, K)[0], torch.ones(17, 1)], 1).numpy()
    # stage-1-like start: same 2-D projection, 15 % too far (scale ambiguity), as a bigger person would be
    start = truth.detach()
    start.transl = truth.transl * 1.15
    with torch.no_grad():
        moved = body(start)
    ids = contact_ids(PartPriorContacts()(body, start, moved, scene.up()))[::2]
    pts = moved.vertices[0, ids].numpy().astype(np.float64)
    hits = raycast_contacts(pts, ids, CAM, scene, mask=None, min_hits=5)
    assert len(hits) > 20
    contacts = Contacts(hits.vertex_ids, hits.points, np.setdiff1d(ids, hits.vertex_ids))
    result = GlobalFitter(body).fit(start, kp, "coco17", K, contacts, scene)
    before = abs(float(start.transl[0, 2] - truth.transl[0, 2]))
    after = abs(float(result.params.transl[0, 2] - truth.transl[0, 2]))
    assert after < 0.4 * before, (before, after)
    assert result.energy_trace[-1] < result.energy_trace[0]


def test_stage3_objective_really_contains_every_term(body):
    c = Stage3Config()
    t = {k: torch.tensor(1.0) for k in ("2d", "seen", "unseen", "transl", "orient", "pose", "pen")}
    objective = SceneObjective.__new__(SceneObjective)
    objective.c = c
    total = float(objective.weighted(t))
    assert total == pytest.approx(c.w_2d + c.w_seen + c.w_unseen + c.w_transl + c.w_orient + c.w_pose + c.w_pen)
    with pytest.raises(KeyError):
        SceneObjective.weighted(objective, {"unknown": torch.tensor(1.0)})


def test_stage3_deforms_a_soft_floor_and_resolves_penetration(body):
    seated = upright(body, depth=3.0)
    scene = floor_under(body, seated, label="sofa", spacing=0.03, size=0.6)
    sunk = seated.detach()
    sunk.transl = seated.transl + torch.tensor([[0.0, 0.04, 0.0]])  # 4 cm into the soft surface
    K = intrinsics(CAM)
    with torch.no_grad():
        out = body(sunk)
    kp = torch.cat([project(out.coco17, K)[0], torch.ones(17, 1)], 1).numpy()
    ids = contact_ids(PartPriorContacts()(body, sunk, out, scene.up()))[::2]
    contacts = Contacts(np.zeros(0, np.int64), np.zeros((0, 3)), ids)
    cfg = Stage3Config(w_unseen=0.0)  # nothing pulls the body back up: deformation has to make room
    result = JointFitter(body, cfg).fit(sunk, kp, "coco17", K, contacts, scene)
    d = result.deformation
    assert len(d.controls) >= 2 and len(d.region) > len(d.controls)
    moved = np.linalg.norm(d.scene.vertices - scene.vertices, axis=1) > 1e-4
    assert moved.any() and np.all(np.isin(np.flatnonzero(moved), d.region))  # only the movable region moves
    assert d.scene.vertices[moved, 1].max() > scene.vertices[0, 1] + 0.01  # pressed down (camera +y)
    with torch.no_grad():
        final = body(result.params).vertices[0].numpy()
    before = non_collision(out.vertices[0].numpy(), scene.vertices, scene.normals)
    after = non_collision(final, d.scene.vertices, d.scene.normals)
    assert after > before


def test_stage3_deformation_with_the_true_body_recovers_the_simulated_dent(body):
    """Oracle: the true body sunk 4 cm into a soft floor; the simulator's (Gaussian, not ARAP) deformation of the
    floor is the ground truth; stage 3's deformation step for the true body must get the dent clearly closer to it
    than leaving the floor undeformed."""
    from mono3d_ros.mocap.metrics import deformation_error_mm
    from mono3d_ros.mocap.scene import local_scene
    from mono3d_ros.sim.indoor_config import DeformConfig
    from mono3d_ros.sim.indoor_deform import SoftFurniture
    from mono3d_ros.sim.indoor_scene import IndoorScene

    standing = upright(body, depth=3.0)
    scene = floor_under(body, standing, label="sofa", spacing=0.03, size=0.6)
    truth = standing.detach()
    truth.transl = standing.transl + torch.tensor([[0.0, 0.04, 0.0]])
    with torch.no_grad():
        points = body(truth).vertices[0].numpy().astype(np.float64)
    faces = len(scene.faces)
    sim = IndoorScene(scene.vertices, scene.faces, scene.labels, np.zeros(len(scene.vertices), np.int64),
                      np.zeros(faces, np.int64), np.zeros((faces, 3), np.uint8))
    gt = SoftFurniture(sim, DeformConfig()).deform(points).vertices
    assert np.linalg.norm(gt - scene.vertices, axis=1).max() > 0.03  # the simulator dents the floor
    ids = contact_ids(PartPriorContacts()(body, truth, body(truth), scene.up()))[::2]
    contacts = Contacts(np.zeros(0, np.int64), np.zeros((0, 3)), ids)
    fitter = JointFitter(body, Stage3Config())
    d = fitter.deformation(scene, local_scene(scene, points), truth, contacts, step=fitter.config.iters)
    assert len(d.controls) >= 2
    # targets lie on the body's lowest points, straight below the rest vertices (pushed along the normal)
    shift = d.scene.vertices[d.controls] - scene.vertices[d.controls]
    assert np.abs(shift[:, [0, 2]]).max() < 1e-6 and shift[:, 1].min() > 0.0
    err, undeformed = deformation_error_mm(d.scene.vertices, gt, scene.vertices)
    assert err < 0.5 * undeformed, (err, undeformed)


def test_floor_scale_gives_the_height_that_keypoints_cannot(body):
    """A 1.85 m person standing 3.5 m away; stage 1 sees only the image, which a neutral-shape (1.63 m) body
    fits as well at 3.5 m / 1.14: the feet on the floor give the scale, :meth:`InitialFitter.rescaled` the shape
    and the pipeline's first frame both (soles on the floor, the height to 2 %, the depth to 5 cm)."""
    from mono3d_ros.mocap.depth_search import floor_scale
    from mono3d_ros.mocap.fit_initial import InitialFitter, Stage1Config
    from mono3d_ros.mocap.pipeline import MoCapPipeline, PipelineConfig

    def height(params):
        with torch.no_grad():
            v = body(params.replace(global_orient=torch.zeros(1, 3), body_pose=torch.zeros_like(params.body_pose)))
        return float(v.vertices[0, :, 1].max() - v.vertices[0, :, 1].min())

    truth = upright(body, depth=3.5, height=0.3)
    truth.betas[0, 4] = 0.22  # anny's height phenotype
    scene = floor_under(body, truth, size=2.0, spacing=0.25)
    with torch.no_grad():
        out = body(truth)
    soles = out.vertices[0, contact_ids(PartPriorContacts()(body, truth, out, scene.up()))].numpy()
    assert floor_scale(scene, soles / 1.14) == pytest.approx(1.14, abs=1e-3)
    assert floor_scale(scene, soles) == pytest.approx(1.0, abs=1e-3)
    unlabelled = SceneMesh(scene.vertices, scene.faces, np.full(len(scene.labels), INDOOR_ID["sofa"]))
    assert floor_scale(unlabelled, soles / 1.14) == 1.0  # no floor, no scale

    small = truth.detach()
    small.betas.zero_()
    tall_m, small_m = height(truth), height(small)
    small.transl = truth.transl * small_m / tall_m
    grown = InitialFitter(body).rescaled(small, tall_m / small_m)
    assert height(grown) == pytest.approx(tall_m, rel=0.02)
    assert float(grown.transl[0, 2]) == pytest.approx(3.5, abs=0.01)

    K = intrinsics(CAM)
    kp = torch.cat([project(out.coco17, K)[0], torch.ones(17, 1)], 1).numpy()[None]
    quick = Stage1Config(warm_iters=5)
    result = {}
    for scaled in (False, True):
        pipe = MoCapPipeline(scene, CAM, body, PipelineConfig(stages=2, floor_scale=scaled, stage1=quick,
                                                              stage2=Stage2Config(transl_iters=3, iters=3)))
        pipe.warm_start(0, small)
        result[scaled] = pipe.process(kp).people[0].stage_params["stage1"]
    assert torch.equal(result[False].betas, small.betas)  # keypoints alone keep the shape
    assert height(result[True]) == pytest.approx(tall_m, rel=0.02)
    assert abs(float(result[True].transl[0].norm() - truth.transl[0].norm())) < 0.05
