"""Known-answer tests of the geometric parts of MoCapDeform: ARAP, cotangent weights, raycast, DBSCAN, metrics."""
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.labels import INDOOR_ID
from mono3d_ros.mocap.deform import ArapRegion, cotangent_weights
from mono3d_ros.mocap.metrics import deformation_error_mm, mean_error_mm, non_collision, pa_error_mm, procrustes
from mono3d_ros.mocap.raycast import keep_main_cluster, raycast_contacts
from mono3d_ros.mocap.scene import SceneMesh


def grid(nx: int, ny: int, dx: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """A flat nx x ny vertex grid in the x-y plane, two triangles per cell."""
    x, y = np.meshgrid(np.arange(nx) * dx, np.arange(ny) * dx, indexing="ij")
    v = np.column_stack([x.ravel(), y.ravel(), np.zeros(nx * ny)])
    idx = np.arange(nx * ny).reshape(nx, ny)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    return v, np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def test_cotangent_weights_on_known_triangles():
    # right isosceles triangle: angles 90 (at 0), 45, 45
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    W = cotangent_weights(v, np.array([[0, 1, 2]])).toarray()
    assert W[1, 2] == pytest.approx(0.0, abs=1e-12)  # opposite the right angle: cot 90 = 0
    assert W[0, 1] == pytest.approx(0.5) and W[0, 2] == pytest.approx(0.5)  # cot 45 / 2
    # two equilateral triangles sharing an edge: interior edge gets both cot 60
    h = np.sqrt(3) / 2
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, h, 0], [0.5, -h, 0]])
    W = cotangent_weights(v, np.array([[0, 1, 2], [0, 3, 1]])).toarray()
    assert W[0, 1] == pytest.approx(1 / np.sqrt(3)) and W[0, 2] == pytest.approx(0.5 / np.sqrt(3))
    assert np.allclose(W, W.T)


def test_arap_keeps_a_rigidly_moved_region_rigid():
    v, f = grid(8, 8)
    free = np.zeros(len(v), dtype=bool)
    free[[i * 8 + j for i in range(2, 6) for j in range(2, 6)]] = True
    R = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    t = np.array([0.2, -0.1, 0.3])
    target = v @ R.T + t
    positions = target.copy()
    positions[free] = v[free]  # start the free vertices at rest: the solver must find the rigid motion
    region = ArapRegion(v, f, free)
    errors = [np.abs(region.solve(positions, iterations=n) - target).max() for n in (5, 100)]
    assert errors[1] < 1e-4 < errors[0]  # local/global iterations converge to the rigid motion


def test_arap_bends_a_dragged_bar_smoothly():
    v, f = grid(21, 3, dx=0.05)  # 1 m bar along x
    col = np.repeat(np.arange(21), 3)
    static = col <= 1
    handle = col == 20
    free = ~(static | handle)
    positions = v.copy()
    positions[handle, 2] += 0.3  # drag the far end up
    region = ArapRegion(v, f, free)
    out = region.solve(positions, iterations=15)
    assert np.array_equal(out[static], v[static])  # static vertices unmoved
    assert np.allclose(out[handle], positions[handle])
    lift = np.array([out[col == k, 2].mean() for k in range(21)])
    assert np.all(np.diff(lift) > -1e-9)  # monotone rise from the fixed end to the handle
    assert np.abs(np.diff(lift, 2)).max() < 0.02  # no kinks
    edges = trimesh.Trimesh(v, f, process=False).edges_unique
    stretch = np.linalg.norm(out[edges[:, 0]] - out[edges[:, 1]], axis=1) / np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
    naive = positions.copy()
    naive[free] = v[free]
    assert np.abs(stretch - 1).mean() < 0.05  # nearly isometric, unlike leaving the free part behind:
    naive_stretch = np.linalg.norm(naive[edges[:, 0]] - naive[edges[:, 1]], axis=1) / np.linalg.norm(v[edges[:, 0]] - v[edges[:, 1]], axis=1)
    assert np.abs(stretch - 1).max() < np.abs(naive_stretch - 1).max()


def plane_scene(z: float = 3.0, size: float = 2.0, n: int = 21) -> SceneMesh:
    """A fronto-parallel plane at depth z (normals towards the camera), labelled sofa."""
    v, f = grid(n, n, dx=2 * size / (n - 1))
    v = v - np.array([size, size, 0.0])
    v[:, 2] = z
    f = f[:, ::-1]  # wind so that normals point to -z (towards the camera)
    scene = SceneMesh(v, f, np.full(len(v), INDOOR_ID["sofa"]))
    assert scene.normals[:, 2].mean() < -0.99
    return scene


def test_raycast_hits_a_plane_and_respects_the_mask():
    scene = plane_scene(z=3.0)
    cam = PinholeCamera.from_fov(200, 200, 100.0)
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-0.5, 0.5, 40), rng.uniform(-0.5, 0.5, 40), np.full(40, 2.5)])
    hits = raycast_contacts(pts, np.arange(40), cam, scene, mask=None, min_hits=5)
    assert len(hits) == 40
    assert np.allclose(hits.points[:, 2], 3.0)
    expected = pts[hits.vertex_ids] * (3.0 / 2.5)  # along the ray through each point
    assert np.allclose(hits.points, expected, atol=1e-6)
    mask = np.zeros((200, 200), np.uint8)
    mask[:, 100:] = 255  # only the right half of the image shows the person
    half = raycast_contacts(pts, np.arange(40), cam, scene, mask=mask, min_hits=1)
    assert len(half) > 0 and np.all(pts[half.vertex_ids, 0] > -0.01)


def test_dbscan_keeps_the_cluster_closest_to_the_camera():
    rng = np.random.default_rng(1)
    near = rng.normal([0, 0, 2.0], 0.05, (30, 3))
    far = rng.normal([0, 0, 5.0], 0.05, (30, 3))
    lonely = np.array([[0.0, 0.0, 1.0]])  # an isolated hit nearer than both: noise, dropped
    keep = keep_main_cluster(np.vstack([far, near, lonely]), eps=0.5, min_samples=2)
    assert keep[30:60].all() and not keep[:30].any() and not keep[60]


def test_procrustes_recovers_a_similarity_transform():
    rng = np.random.default_rng(2)
    gt = rng.normal(size=(50, 3))
    R = Rotation.from_rotvec([0.4, 1.0, -0.3]).as_matrix()
    pred = 1.7 * gt @ R.T + np.array([1.0, -2.0, 0.5])
    assert np.allclose(procrustes(pred, gt), gt, atol=1e-9)
    assert pa_error_mm(pred, gt) < 1e-6 and mean_error_mm(pred, gt) > 100
    noisy = gt + rng.normal(scale=0.01, size=gt.shape)
    assert 5.0 < pa_error_mm(noisy, gt) < 20.0  # ~ the 10 mm per-axis noise, not removed


def test_non_collision_and_deformation_error():
    scene = plane_scene(z=3.0)
    before = np.array([[0.0, 0.0, 2.9], [0.1, 0.0, 2.95]])  # in front of the plane
    behind = np.array([[0.0, 0.1, 3.05], [0.2, 0.0, 3.1]])  # behind it
    assert non_collision(np.vstack([before, behind]), scene.vertices, scene.normals) == pytest.approx(0.5)
    assert non_collision(np.array([[0.0, 0.0, 4.0]]), scene.vertices, scene.normals) == 1.0  # far behind: not inside
    rest = scene.vertices
    gt = rest.copy()
    gt[:10, 2] += 0.05
    pred = rest.copy()
    pred[:10, 2] += 0.04
    err, undeformed = deformation_error_mm(pred, gt, rest)
    assert err == pytest.approx(10.0) and undeformed == pytest.approx(50.0)


def test_rings_grow_by_one_edge_per_ring():
    scene = plane_scene(n=11)
    centre = 5 * 11 + 5
    assert scene.rings(np.array([centre]), 0).sum() == 1
    one = scene.rings(np.array([centre]), 1).sum()
    assert one == 7  # the centre and its 6 neighbours in this triangulation
    assert scene.rings(np.array([centre]), 2).sum() > one


def test_bounded_nearest_queries_agree_near_the_scene_and_mark_far_points():
    import torch

    from mono3d_ros.mocap.depth_search import plane_distance
    from mono3d_ros.mocap.losses import unseen_contact
    from mono3d_ros.mocap.scene import local_scene

    scene = plane_scene(z=3.0, n=11)  # vertices 0.4 m apart
    near = np.array([[0.05, 0.1, 2.9], [-0.3, 0.2, 3.1]])  # within 0.3 m of a vertex
    far = np.array([[0.0, 0.0, 1.0]])
    points = np.vstack([near, far])
    local = local_scene(scene, points, margin=0.5)
    d_all, i_all = local.nearest(points)
    d, i = local.nearest(points, max_distance=0.3)
    np.testing.assert_allclose(d[:2], d_all[:2])
    np.testing.assert_array_equal(i[:2], i_all[:2])
    assert np.isinf(d[2]) and i[2] == len(local.ids)

    signed, dist, _ = plane_distance(points, scene, max_distance=0.3)
    np.testing.assert_allclose(signed[:2], plane_distance(near, scene)[0])
    assert signed[0] > 0 > signed[1]  # 0.1 m in front of the plane, 0.1 m behind it
    assert np.isinf(signed[2]) and np.isinf(dist[2])

    targets = torch.as_tensor(local.vertices, dtype=torch.float32)
    v = torch.as_tensor(points, dtype=torch.float32).requires_grad_(True)
    bounded = unseen_contact(v, local, targets, 0.05, max_distance=0.3)
    bounded.backward()
    assert torch.all(v.grad[2] == 0)  # the far point counts as at 0.3 m, a constant
    full = unseen_contact(v[:2].detach(), local, targets, 0.05)
    saturated = 0.3**2 / (0.3**2 + 0.05**2)
    assert float(bounded.detach()) == pytest.approx((2 * float(full) + saturated) / 3, rel=1e-5)


def test_out_of_surface_ratio_slides_the_least_that_clears_the_surface():
    from mono3d_ros.mocap.depth_search import out_of_surface_ratio

    v, f = grid(21, 21)  # a 2 m x 2 m soft surface in the z = 0 plane, normals +z
    v = v - [1.0, 1.0, 0.0]
    if trimesh.Trimesh(v, f, process=False).vertex_normals[:, 2].mean() < 0:
        f = f[:, ::-1]
    scene = SceneMesh(v, f, np.full(len(v), INDOOR_ID["sofa"]))
    pelvis = np.array([0.0, 0.0, -2.0])  # the camera 2 m out along +z: sliding by (s - 1) pelvis moves +z
    rng = np.random.default_rng(0)
    body = np.column_stack([rng.uniform(-0.3, 0.3, (200, 2)), rng.uniform(-0.039, 0.2, 200)])  # <= 3.9 cm inside
    ratio, inside = out_of_surface_ratio(scene, pelvis, body, low=0.95)
    # +2 (1 - s) m in z; points less than 2 cm inside do not count: 1.9 cm need s <= 0.99 on the 0.005 grid
    assert inside == 0.0 and ratio == pytest.approx(0.99, abs=0.0051)
    ratio, inside = out_of_surface_ratio(scene, pelvis, body + [0, 0, 0.05], low=0.95)
    assert (ratio, inside) == (1.0, 0.0)  # nothing inside: no slide
