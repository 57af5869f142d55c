"""The fast body forward pass (docs/mocap_speed.md): same values as the plain formulation, partial rows exact."""
import pytest
import roma
import torch

from mono3d_ros.body import JOINTS, load_body_model
from mono3d_ros.body.rotations import rotvec_to_rotmat


@pytest.fixture(scope="module")
def body():
    torch.set_num_threads(1)
    return load_body_model()


def random_params(body, seed: int, batch: int = 2):
    g = torch.Generator().manual_seed(seed)
    p = body.zero_params(batch)
    p.global_orient = torch.randn(batch, 3, generator=g) * 1.5
    p.body_pose = torch.randn(batch, len(JOINTS) - 1, 3, generator=g) * 0.4
    p.body_pose[:, :4] = 0.0  # joints exactly at rest
    p.betas = torch.randn(batch, body.num_betas, generator=g) * 0.2
    p.transl = torch.randn(batch, 3, generator=g) + torch.tensor([0.0, 0.0, 3.0])
    return p


def test_rotvec_to_rotmat_matches_roma_with_finite_gradients_at_zero():
    g = torch.Generator().manual_seed(0)
    r = torch.cat([torch.randn(200, 3, generator=g) * 1.5, torch.zeros(1, 3), torch.full((1, 3), 1e-4),
                   torch.tensor([[3.1, 0.2, -0.1]])])
    assert torch.allclose(rotvec_to_rotmat(r), roma.rotvec_to_rotmat(r), atol=1e-6)
    x = torch.zeros(5, 3, requires_grad=True)
    y = torch.zeros(5, 3, requires_grad=True)
    w = torch.randn(5, 3, 3, generator=g)
    (rotvec_to_rotmat(x) * w).sum().backward()
    (roma.rotvec_to_rotmat(y) * w).sum().backward()
    assert torch.isfinite(x.grad).all() and torch.allclose(x.grad, y.grad, atol=1e-6)


def sequential_forward(body, params):
    """The plain formulation: one joint after the other down the tree, then the global rotation about the pelvis."""
    rows, landmark_rows, heads = body._reference(params.betas, body.all_ids)
    C, B = body.C, params.batch_size
    R = C.T @ roma.rotvec_to_rotmat(params.body_pose) @ C
    A, t = [torch.eye(3).expand(B, 3, 3)], [torch.zeros(B, 3)]
    for k in range(1, len(JOINTS)):
        p, q = body.joint_parent[k], heads[:, k]
        A.append(A[p] @ R[:, k - 1])
        t.append((A[p] @ (q - (R[:, k - 1] @ q[..., None])[..., 0])[..., None])[..., 0] + t[p])
    A, t = torch.stack(A, 1), torch.stack(t, 1)
    S = torch.cat([A, t[..., None]], -1).transpose(-1, -2).reshape(B, -1, 3) @ C.T
    joints = ((A @ heads[..., None])[..., 0] + t) @ C.T
    Rg, pelvis = roma.rotvec_to_rotmat(params.global_orient), joints[:, :1]
    return [(x - pelvis) @ Rg.transpose(1, 2) + params.transl[:, None] for x in (rows @ S, joints, landmark_rows @ S)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_forward_matches_the_sequential_formulation(body, seed):
    params = random_params(body, seed)
    out = body(params)
    for fast, plain in zip((out.vertices, out.joints, out.landmarks), sequential_forward(body, params)):
        assert (fast - plain).abs().max() < 2e-6  # metres, bodies ~3 m from the origin (float32)


def test_partial_forward_rows_equal_the_full_forward_and_follow_the_shape(body):
    params = random_params(body, 3)
    ids = torch.tensor([5, 17, 4000, 13000, 5])
    full = body(params).vertices
    assert torch.allclose(body(params, vertex_ids=ids).vertices, full[:, ids], atol=1e-6)
    assert torch.equal(body(params, vertex_ids=ids.clone()).vertices, body(params, vertex_ids=ids).vertices)
    other = params.replace(betas=params.betas + 0.1)  # new shape: the kept rows must not be reused
    assert torch.allclose(body(other, vertex_ids=ids).vertices, body(other).vertices[:, ids], atol=1e-6)
    assert not torch.allclose(body(other, vertex_ids=ids).vertices, full[:, ids], atol=1e-3)


def test_vertices_are_skinned_when_read_and_keypoint_gradients_do_not_need_them(body):
    params = random_params(body, 4, batch=1)
    params.body_pose.requires_grad_(True)
    body(params).landmarks.sum().backward()  # vertices never read
    grad = params.body_pose.grad.clone()
    params.body_pose.grad = None
    out = body(params)
    (out.landmarks.sum() + 0.0 * out.vertices.sum()).backward()
    assert torch.allclose(params.body_pose.grad, grad, atol=1e-6)
    assert torch.allclose(out.vertices, sequential_forward(body, params.detach())[0], atol=2e-6)
