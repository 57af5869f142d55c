"""Ground-truth consistency of the driving simulator (must-shows of issue 3)."""
from __future__ import annotations

import numpy as np
import pytest
from trimesh.ray.ray_pyembree import RayMeshIntersector

from mono3d_ros.labels import SSC_ID
from mono3d_ros.sim.driving import DriveSimulator
from mono3d_ros.sim.mesh import SceneMesh
from mono3d_ros.sim.presets import make_preset
from mono3d_ros.sim.voxels import GRID_SHAPE, cam_to_grid, grid_index

STATIC_CLASSES = [SSC_ID[n] for n in ("road", "sidewalk", "building", "fence", "vegetation", "terrain", "pole",
                                      "traffic-sign")]


@pytest.fixture(scope="module")
def drive():
    sim = DriveSimulator(make_preset("source", width=240, height=72, seed=11), frames=2,
                         camera_names=("camera", "stereo_right", "side_left"), voxel_frames=(0,))
    return sim, [sim.frame(0), sim.frame(1)]


def _pixels(depth: np.ndarray, rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    v, u = np.nonzero(np.isfinite(depth))
    pick = rng.choice(len(u), size=min(count, len(u)), replace=False)
    return u[pick], v[pick]


def test_depth_is_the_ray_hit_distance_along_z(drive):
    """Independent check with trimesh's intersects_location on the full (static + moving) mesh."""
    sim, frames = drive
    cf = frames[0].cameras["camera"]
    dynamic, _ = sim.world.dynamic_at(0.0, 30.0)
    mesh = SceneMesh.concatenate([sim.world.static, dynamic]).trimesh()
    u, v = _pixels(cf.depth, np.random.default_rng(0), 400)
    rays = np.stack([(u - cf.camera.cx) / cf.camera.fx, (v - cf.camera.cy) / cf.camera.fy, np.ones(len(u))], 1)
    R, c = cf.T_world_cam[:3, :3], cf.T_world_cam[:3, 3]
    dirs = rays @ R.T
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    locations, ray_index, _ = RayMeshIntersector(mesh).intersects_location(
        np.tile(c, (len(u), 1)), dirs, multiple_hits=False)
    z = (locations - c) @ R[:, 2]
    np.testing.assert_allclose(cf.depth[v[ray_index], u[ray_index]], z, rtol=1e-4, atol=1e-3)
    assert len(ray_index) == len(u), "every pixel with depth has a hit"
    sky = ~np.isfinite(cf.depth)
    assert np.all(cf.semantic[sky] == 0) and np.all(cf.semantic[~sky] > 0)


def _reproject(src, dst) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Source pixels' surface points projected into ``dst``: (ok mask, dst u, dst v, z in dst)."""
    points = src.camera.backproject(src.depth).reshape(-1, 3)
    world = points @ src.T_world_cam[:3, :3].T + src.T_world_cam[:3, 3]
    T = np.linalg.inv(dst.T_world_cam)
    uv, z = dst.camera.project(world @ T[:3, :3].T + T[:3, 3])
    u, v = (np.rint(np.nan_to_num(uv[:, i], nan=-1.0, posinf=-1.0, neginf=-1.0)).astype(int) for i in (0, 1))
    ok = np.isfinite(z) & (z > 0.5) & (u >= 0) & (u < dst.camera.width) & (v >= 0) & (v < dst.camera.height)
    return ok, np.where(ok, u, 0), np.where(ok, v, 0), z


@pytest.mark.parametrize("pair", [("camera", 0, "stereo_right", 0), ("camera", 0, "camera", 1),
                                  ("side_left", 0, "side_left", 1)])
def test_points_seen_in_two_cameras_match_through_poses_and_depth(drive, pair):
    _, frames = drive
    src = frames[pair[1]].cameras[pair[0]]
    dst = frames[pair[3]].cameras[pair[2]]
    ok, u, v, z = _reproject(src, dst)
    labels = src.semantic.reshape(-1)
    ok &= np.isin(labels, STATIC_CLASSES) & (z < 60)  # moving objects move between frames
    seen = ok & (np.abs(dst.depth[v, u] - z) < 0.03 * z + 0.05)
    assert ok.sum() > 200
    assert seen.sum() / ok.sum() > 0.75, "most surface points are visible (not occluded) in the other view"
    # where the other camera sees the same surface, the class and the depth agree
    assert np.mean(dst.semantic[v[seen], u[seen]] == labels[seen]) > 0.97


def test_voxel_labels_agree_with_the_semantic_image(drive):
    _, frames = drive
    frame = frames[0]
    cf, grid = frame.cameras["camera"], frame.voxels
    # surface points of the image fall into voxels of the pixel's class
    points = cf.camera.backproject(cf.depth).reshape(-1, 3)
    ijk, inside = grid_index(cam_to_grid(points), grid.origin)
    inside &= np.isfinite(points).all(axis=1)
    labels = grid.labels[tuple(ijk[inside].T)]
    pixel_labels = cf.semantic.reshape(-1)[inside]
    assert inside.sum() > 1000
    assert np.mean(labels == pixel_labels) > 0.95
    # and occupied, visible voxels project to pixels of their class
    centres_idx = np.argwhere((grid.labels > 0) & grid.visible)
    from mono3d_ros.sim.voxels import grid_to_cam, voxel_centres_grid

    centres = grid_to_cam(voxel_centres_grid(grid.origin)[tuple(centres_idx.T)])
    uv, z = cf.camera.project(centres)
    u, v = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    near_surface = np.abs(cf.depth[v, u] - z) < 0.2
    agree = cf.semantic[v, u][near_surface] == grid.labels[tuple(centres_idx[near_surface].T)]
    assert near_surface.sum() > 500 and agree.mean() > 0.9
    assert grid.labels.shape == GRID_SHAPE
    assert grid.fov.sum() > grid.visible.sum() > 0
    road_k = np.argwhere(grid.labels == SSC_ID["road"])[:, 2]
    assert grid.origin[2] == pytest.approx(-2.0), "SSCBench origin for the 1.65 m camera"
    assert abs((np.median(road_k) + 0.5) * 0.2 + grid.origin[2] - (-1.65)) < 0.15, "road 1.65 m below the camera"


def test_lidar_depth_is_sparse_and_consistent(drive):
    _, frames = drive
    cf = frames[0].cameras["camera"]
    valid = np.isfinite(cf.lidar_depth)
    assert 0.02 < valid.mean() < 0.8
    assert np.nanmax(cf.lidar_depth) <= 80.5
    err = np.abs(cf.lidar_depth[valid] - cf.depth[valid])
    assert np.median(err) < 0.05


def test_deterministic_from_seed(drive):
    sim, frames = drive
    again = DriveSimulator(sim.preset, 2, ("camera",), voxel_frames=()).frame(1).cameras["camera"]
    np.testing.assert_array_equal(again.rgb, frames[1].cameras["camera"].rgb)
    np.testing.assert_array_equal(again.depth, frames[1].cameras["camera"].depth)
    other = DriveSimulator(make_preset("source", width=240, height=72, seed=12), 2, ("camera",)).frame(1)
    assert not np.array_equal(other.cameras["camera"].semantic, frames[1].cameras["camera"].semantic)


def test_images_have_texture_gradients(drive):
    """Solid textures: the road and walls are not flat colours, so photometric losses have gradients."""
    _, frames = drive
    cf = frames[0].cameras["camera"]
    grey = cf.rgb.astype(float).mean(axis=2)
    grad = np.abs(np.diff(grey, axis=1))
    for name in ("road", "building"):
        region = (cf.semantic[:, 1:] == SSC_ID[name]) & (cf.semantic[:, :-1] == SSC_ID[name])
        assert region.sum() > 100 and np.median(grad[region]) > 0.5, name
