"""The faster scene queries (docs/mocap_speed.md) give what the plain ones give."""
import numpy as np
import trimesh
from scipy.spatial import cKDTree

from mono3d_ros.labels import INDOOR_ID
from mono3d_ros.mocap.scene import SceneMesh, VertexTree


def bumpy_scene(n: int = 30) -> SceneMesh:
    """A wavy n x n grid, 5 cm apart, labelled sofa."""
    x, y = np.meshgrid(np.arange(n) * 0.05, np.arange(n) * 0.05, indexing="ij")
    v = np.column_stack([x.ravel(), y.ravel(), 0.03 * np.sin(7 * x.ravel()) * np.cos(5 * y.ravel())])
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return SceneMesh(v, faces, np.full(len(v), INDOOR_ID["sofa"]))


def test_vertex_tree_matches_ckdtree_bounded_and_unbounded():
    rng = np.random.default_rng(0)
    vertices = rng.uniform(-1, 1, (3000, 3))
    points = rng.uniform(-1.5, 1.5, (2000, 3))
    tree, reference = VertexTree(vertices), cKDTree(vertices)
    for bound in (np.inf, 0.05):
        d, i = tree.query(points, bound)
        d_ref, i_ref = reference.query(points, distance_upper_bound=bound)
        np.testing.assert_array_equal(i, i_ref)
        np.testing.assert_allclose(d, d_ref, rtol=1e-12)
        assert i.dtype == np.int64
    assert np.isinf(d).any() and (i[np.isinf(d)] == len(vertices)).all()  # misses as cKDTree marks them
    d, i = tree.query(np.zeros((0, 3)))
    assert d.shape == i.shape == (0,)


def test_deformed_scene_normals_equal_a_full_recomputation():
    scene = bumpy_scene()
    scene.normals  # the undeformed scene's normals are what the deformed one starts from
    v = scene.vertices.copy()
    moved = np.flatnonzero(np.linalg.norm(v[:, :2] - [0.7, 0.7], axis=1) < 0.2)
    v[moved, 2] -= 0.04 * np.random.default_rng(1).uniform(0.5, 1.0, len(moved))
    deformed = scene.deformed(v)
    full = trimesh.Trimesh(v, scene.faces, process=False).vertex_normals
    np.testing.assert_allclose(deformed.normals, full, atol=1e-12)
    assert not np.allclose(deformed.normals[moved], scene.normals[moved], atol=1e-3)  # they did change


def test_arap_local_step_operators_equal_the_per_edge_sums():
    from mono3d_ros.mocap.deform import ArapRegion, _best_rotations

    scene = bumpy_scene(12)
    free = np.zeros(len(scene.vertices), dtype=bool)
    free[np.linalg.norm(scene.vertices[:, :2] - [0.3, 0.3], axis=1) < 0.2] = True
    region = ArapRegion(scene.vertices, scene.faces, free)
    rng = np.random.default_rng(2)
    p = region.rest + rng.normal(0, 0.01, region.rest.shape)
    w, i, j = region.W.data, region.W.row, region.W.col
    r = region.rest[i] - region.rest[j]
    cov = np.zeros((len(p), 3, 3))
    np.add.at(cov, i, w[:, None, None] * np.einsum("ea,eb->eab", r, p[i] - p[j]))
    n = len(p)
    np.testing.assert_allclose((region.cov_op @ p).reshape(3, n, 3).transpose(1, 0, 2), cov, atol=1e-14)
    R = _best_rotations(cov)
    b = np.zeros((n, 3))
    np.add.at(b, i, 0.5 * w[:, None] * np.einsum("eab,eb->ea", R[i] + R[j], r))
    fast = np.einsum("ic,iac->ia", region.rhs_self, R) + region.rhs_op @ R.transpose(2, 0, 1).reshape(3 * n, 3)
    np.testing.assert_allclose(fast, b, atol=1e-14)


def kabsch(S: np.ndarray) -> np.ndarray:
    """The SVD reference: R = V U^T for S = U D V^T, the last column of U flipped where det < 0."""
    U, _, Vt = np.linalg.svd(S)
    flip = np.linalg.det(np.einsum("nji,nkj->nik", Vt, U)) < 0
    U[flip, :, -1] *= -1
    return np.einsum("nji,nkj->nik", Vt, U)


def test_arap_rotations_equal_kabsch_including_flat_rings_and_reflections():
    from mono3d_ros.mocap.deform import _best_rotations

    rng = np.random.default_rng(3)
    flat = rng.normal(size=(300, 6, 3)) * [1.0, 1.0, 0.0]  # rest edges of flat rings: rank-2 covariances
    turn = np.linalg.qr(rng.normal(size=(300, 3, 3)))[0]
    moved = np.einsum("nij,nkj->nki", turn, flat) + rng.normal(0, 0.05, flat.shape)
    iso = np.zeros((5, 3, 3))
    iso[:, 0, 0] = iso[:, 1, 1] = 1.0  # two equal singular values, one zero: R = I
    general = rng.normal(size=(300, 3, 3))
    for S in (general, np.einsum("nka,nkb->nab", flat, moved), iso, general * [[1.0], [1.0], [-1.0]]):
        R = _best_rotations(S)
        np.testing.assert_allclose(R, kabsch(S.copy()), atol=1e-10)
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    np.testing.assert_array_equal(_best_rotations(np.zeros((3, 3, 3))), np.broadcast_to(np.eye(3), (3, 3, 3)))
