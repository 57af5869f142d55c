"""Model, grid inference, predictor, training step and checkpoint of the occupancy field (tiny sizes)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.errors import UserError
from mono3d_ros.occupancy.checkpoint import build_model, export_checkpoint, read_checkpoint, save_checkpoint
from mono3d_ros.occupancy.config import PRESETS, OccupancyConfig
from mono3d_ros.occupancy.data import MultiViewSample
from mono3d_ros.occupancy.grid import GridQuery, GridSpec, frustum_mask
from mono3d_ros.occupancy.model import OccupancyNet
from mono3d_ros.occupancy.predictor import OccupancyPredictor
from mono3d_ros.occupancy.sampling import normalise_intrinsics, point_code, project_normalised, sample_features
from mono3d_ros.occupancy.segmenter import Segmenter
from mono3d_ros.occupancy.train import prepare, training_step

W, H = 128, 64
CAM = PinholeCamera(np.array([[80.0, 0, 63.5], [0, 80.0, 31.5], [0, 0, 1]]), W, H)
K_NORM = normalise_intrinsics(torch.tensor(CAM.K, dtype=torch.float32)[None], W, H)
SPEC = GridSpec(origin=(0.0, -3.2, -1.6), voxel_size=0.2, shape=(32, 32, 16))


def _model(name: str = "mtocc", **overrides) -> OccupancyNet:
    torch.manual_seed(0)
    return OccupancyNet(replace(PRESETS[name], **overrides)).eval()


def _encode(model: OccupancyNet):
    onehot = torch.zeros(1, 16, H, W) if model.cfg.semantic_fusion else None
    return model.encode(torch.rand(1, 3, H, W), K_NORM, onehot)


def test_query_equals_first_layer_on_concatenated_feature_and_encoding():
    model = _model("s4c")
    with torch.no_grad():
        feats = model.features(torch.rand(1, 3, H, W))
        state = model.encode(torch.rand(1, 3, H, W), K_NORM)
        state.lifted = model.lift(feats)
        pts = torch.tensor([[[[0.5, 0.2, 6.0], [-1.0, 0.3, 12.0]]]])
        out = model.query(state, pts)
        uv, z, invalid = project_normalised(pts.reshape(1, 2, 3), K_NORM)
        x = torch.cat([sample_features(feats, uv), point_code(uv, z, 3.0, 80.0)], -1)
        weight = torch.cat([model.lift.weight[:, :, 0, 0], model.code.weight], 1)  # Linear(103-equivalent)
        hidden = torch.relu(x @ weight.T + model.code.bias)
        sigma = torch.nn.functional.softplus(model.density_out(hidden[..., :32]))
    assert torch.allclose(out.sigma.reshape(-1), sigma.reshape(-1), atol=1e-5)
    assert not invalid.any() and out.logits.shape == (1, 1, 2, 16)


def test_attention_window_must_divide_samples():
    model = _model("attn")
    with pytest.raises(ValueError):
        model.query(_encode(model), torch.rand(1, 2, 12, 3) + torch.tensor([0, 0, 4.0]))


def _force_density(model: OccupancyNet, value: float, cls: int = 7) -> None:
    with torch.no_grad():
        model.density_out.weight.zero_()
        model.density_out.bias.fill_(float(np.log(np.expm1(value))))  # softplus^-1
        model.semantic_out.weight.zero_()
        model.semantic_out.bias.zero_()
        model.semantic_out.bias[cls] = 5.0


@pytest.mark.parametrize("levels", [1, 2, 3])
def test_grid_query_labels_only_the_frustum(levels):
    model = _model("mtocc")
    _force_density(model, 2.0)
    query = GridQuery(SPEC, CAM, 8, chunk=4096, levels=levels)
    res = query(model, _encode(model), threshold=1.0)
    fov = frustum_mask(SPEC, CAM)
    assert res.labels.shape == SPEC.shape and 0 < fov.mean() < 1
    assert np.array_equal(res.labels > 0, fov) and (res.labels[fov] == 7).all()
    assert np.allclose(res.density[fov], 2.0, atol=1e-4) and (res.density[~fov] == 0).all()
    assert len(res.occupied_centres) == fov.sum() and (res.occupied_centres[:, 2] > 0).all()
    assert (res.labels_at(3.0) == 0).all()
    _force_density(model, 0.1)
    assert (query(model, _encode(model), threshold=1.0).labels == 0).all()


def test_coarse_to_fine_queries_fewer_points_on_sparse_scene():
    model = _model("s4c")
    _force_density(model, 0.01)  # empty space everywhere: only the coarse level is queried
    direct, c2f = GridQuery(SPEC, CAM, 8), GridQuery(SPEC, CAM, 8, levels=2)
    state = _encode(model)
    a, b = direct(model, state, 1.0), c2f(model, state, 1.0)
    assert np.array_equal(a.labels, b.labels)
    assert c2f.last_points < direct.last_points / 4


def test_predictor_resizes_and_accepts_external_semantics():
    model = _model("mtocc")
    _force_density(model, 2.0)
    pred = OccupancyPredictor(model, Segmenter(), (W, H), threshold=1.0, spec=SPEC, levels=1)
    big = CAM.scaled(2 * W, 2 * H)
    res = pred.predict(np.zeros((2 * H, 2 * W, 3), np.uint8), big, semantic=np.full((2 * H, 2 * W), 7, np.uint8))
    assert np.array_equal(res.labels > 0, frustum_mask(SPEC, CAM.scaled(W, H)))
    with pytest.raises(ValueError):
        pred.predict(np.zeros((H, W, 3), np.uint8), big)
    with pytest.raises(ValueError):
        OccupancyPredictor(model, None, (W, H), 1.0)


def _sample(views: int = 4) -> MultiViewSample:
    rng = np.random.default_rng(0)
    poses = np.stack([np.eye(4)] * views)
    for v in range(views):
        poses[v, 0, 3] = 0.5 * (v % 2)
        poses[v, 2, 3] = 1.0 * (v // 2)
    return MultiViewSample(rgb=rng.integers(0, 255, (views, H, W, 3), dtype=np.uint8), K=np.stack([CAM.K] * views),
                           cam_to_ref=poses, semantic=rng.integers(0, 16, (views, H, W), dtype=np.uint8),
                           depth=np.full((views, H, W), 8.0, np.float32))


def test_training_step_all_components_backpropagates():
    torch.manual_seed(0)
    cfg = replace(PRESETS["mtocc"])
    model = OccupancyNet(cfg)
    segmenter = Segmenter().eval()
    p = prepare(_sample(), cfg, segmenter, lambda images, s: torch.from_numpy(s.depth))
    assert p.labels.shape == (4, H, W) and p.onehot.shape == (1, 16, H, W)
    gen = torch.Generator().manual_seed(0)
    weights = {"photo": 1.0, "smooth": 1e-3, "semantic": 0.02, "depth": 0.01}
    losses = training_step(model, p, num_patches=4, num_samples=16, weights=weights, generator=gen)
    assert set(losses) == {"photo", "smooth", "semantic", "depth", "total"}
    assert all(torch.isfinite(v) for v in losses.values())
    losses["total"].backward()
    grads = [q.grad for q in model.parameters() if q.grad is not None]
    assert model.attention.q["density"].weight.grad is not None and model.features.fusion.weight.grad is not None
    assert len(grads) > 10 and all(torch.isfinite(g).all() for g in grads)


def test_checkpoint_roundtrip(tmp_path):
    model = _model("fusion")
    seg = Segmenter().eval()
    path = tmp_path / "occ.pt"
    save_checkpoint(path, model, seg, (W, H), 0.3, epoch=1, step=5, metrics={}, training_command="x")
    ckpt = read_checkpoint(path)
    loaded, loaded_seg = build_model(ckpt)
    assert loaded.cfg == model.cfg and ckpt["threshold"] == 0.3 and loaded_seg is not None
    for a, b in zip(model.state_dict().values(), loaded.state_dict().values()):
        assert torch.equal(a, b)
    assert OccupancyConfig.from_dict(model.cfg.to_dict()) == model.cfg
    export_checkpoint(path, tmp_path / "release.pt")
    released, _ = build_model(read_checkpoint(tmp_path / "release.pt"))
    for a, b in zip(model.state_dict().values(), released.state_dict().values()):
        assert torch.allclose(a.float(), b.float(), rtol=1e-3, atol=1e-3)
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(UserError):
        read_checkpoint(tmp_path / "bad.pt")


def test_encoder_initialised_from_depth_checkpoint_and_slower_lr(tmp_path):
    from mono3d_ros.depth.checkpoint import DepthCheckpoint, save_checkpoint as save_depth
    from mono3d_ros.depth.model import DepthNet, architecture
    from mono3d_ros.occupancy.encoder import load_depth_weights

    torch.manual_seed(3)
    depth = DepthNet(architecture("lite", "metric"))
    path = tmp_path / "depth.pt"
    save_depth(DepthCheckpoint.from_models(depth, input_size=(W, H), source_focal_px=80.0,
                                           source_camera_height_m=1.65), path)
    model = OccupancyNet(PRESETS["mtocc"])
    assert load_depth_weights(model.features, path) > 50
    for k, v in depth.encoder.state_dict().items():
        assert torch.equal(model.features.encoder.state_dict()[k], v)
    assert torch.equal(model.features.depth.decoder[9].conv.conv.weight, depth.depth.decoder[9].conv.conv.weight)
    groups = model.param_groups(1e-4, 0.1)
    assert groups[0]["lr"] == pytest.approx(1e-5) and groups[1]["lr"] == pytest.approx(1e-4)
    assert sum(p.numel() for g in groups for p in g["params"]) == sum(p.numel() for p in model.parameters())
    wide = DepthNet(architecture("resnet18", "metric"))
    save_depth(DepthCheckpoint.from_models(wide, input_size=(W, H), source_focal_px=80.0,
                                           source_camera_height_m=1.65), tmp_path / "wide.pt")
    with pytest.raises(UserError):
        load_depth_weights(model.features, tmp_path / "wide.pt")


def test_grid_in_camera_axes_windows_along_optical_z():
    model = _model("mtocc")
    _force_density(model, 2.0)
    cam_axes = GridSpec(origin=(-3.2, -1.6, 0.0), voxel_size=0.2, shape=(32, 16, 32), grid_to_camera=np.eye(4))
    res = GridQuery(cam_axes, CAM, 8, levels=2)(model, _encode(model), threshold=1.0)
    assert np.array_equal(res.labels > 0, frustum_mask(cam_axes, CAM))
    with pytest.raises(ValueError):
        GridQuery(GridSpec(origin=(0, 0, 0), shape=(32, 16, 12), grid_to_camera=np.eye(4)), CAM, 8)


def test_node_plugin_returns_occupancy_result(tmp_path):
    from mono3d_ros.nodes.contract import Frame
    from mono3d_ros.occupancy.plugin import make

    model = _model("fusion")
    _force_density(model, 2.0)
    path = tmp_path / "occ.pt"
    save_checkpoint(path, model, Segmenter().eval(), (W, H), 1.0, epoch=1, step=1, metrics={}, training_command="x")
    algo = make({"checkpoint": str(path), "grid_min": [-3.2, -1.6, 0.0], "grid_shape": [32, 16, 32],
                 "voxel_size": 0.2, "density_threshold": -1.0, "use_semantic_input": True, "warm_up": False})
    frame = Frame(np.zeros((H, W, 3), np.uint8), CAM, 0, "camera_optical_frame",
                  {"semantic": np.full((H, W), 7, np.uint8)})
    res = algo.process(frame)
    assert res.grid.shape == (32, 16, 32) and res.origin == pytest.approx((-3.1, -1.5, 0.1))
    assert len(res.centres) == int((res.grid > 0).sum()) and (res.labels == 7).all()
    assert algo.diagnostics()["density_threshold"] == 1.0


def test_shipped_weights_load_and_predict():
    from mono3d_ros.occupancy.predictor import DEFAULT_WEIGHTS

    pred = OccupancyPredictor.from_checkpoint(DEFAULT_WEIGHTS, spec=SPEC, levels=1)
    assert pred.model.cfg.semantic_fusion and pred.segmenter is not None and pred.input_size == (320, 96)
    cam = PinholeCamera.from_fov(320, 96, 185.5)
    res = pred.predict(np.full((96, 320, 3), 128, np.uint8), cam)
    assert res.labels.shape == SPEC.shape and np.isfinite(res.density).all()
    assert (res.density[~frustum_mask(SPEC, cam)] == 0).all()


def test_sample_from_frames_rebases_poses_to_the_front_camera_at_t():
    from types import SimpleNamespace

    from mono3d_ros.occupancy.data import sample_from_frames

    def cam(x: float) -> SimpleNamespace:
        T = np.eye(4)
        T[:3, 3] = (x, 2.0, 1.5)
        return SimpleNamespace(rgb=np.zeros((H, W, 3), np.uint8), camera=CAM, T_world_cam=T,
                               semantic=np.zeros((H, W), np.uint8), depth=np.ones((H, W), np.float32))

    frames = [SimpleNamespace(cameras={"camera": cam(10.0), "stereo_right": cam(10.5)}, voxels=None),
              SimpleNamespace(cameras={"camera": cam(11.0), "stereo_right": cam(11.5)}, voxels=None)]
    s = sample_from_frames(frames, views=("camera", "stereo_right"))
    assert s.num_views == 4 and s.images().shape == (4, 3, H, W)
    assert np.allclose(s.cam_to_ref[0], np.eye(4))
    assert np.allclose(s.cam_to_ref[:, 0, 3], [0.0, 0.5, 1.0, 1.5]) and np.allclose(s.cam_to_ref[:, 1:3, 3], 0)
    with pytest.raises(UserError):
        sample_from_frames(frames, views=("camera",), with_voxels=True)


def test_face_boundary_marks_both_sides_of_a_label_change():
    from mono3d_ros.occupancy.grid import face_boundary

    labels = torch.zeros(5, 5, 5, dtype=torch.int16)
    labels[2, 2, 2] = 3
    b = face_boundary(labels)
    assert b[2, 2, 2] and b.sum() == 7  # the voxel and its six face neighbours
    assert not b[1, 1, 2] and not face_boundary(torch.ones(4, 4, 4, dtype=torch.int16)).any()


@pytest.mark.parametrize("height", [1.2, 1.63, 1.65, 2.12, 3.0])
def test_grid_origin_follows_the_camera_height_as_the_ground_truth(height):
    from mono3d_ros.sim.voxels import grid_origin

    assert GridSpec.for_camera_height(height).origin == pytest.approx(tuple(grid_origin(height)))
    assert GridSpec.for_camera_height(2.12).origin[2] == pytest.approx(-2.4)  # the waymo preset


def test_validation_places_the_grid_at_the_samples_origin():
    from mono3d_ros.occupancy.validation import sample_grid

    sample = _sample()
    assert sample_grid(sample, SPEC) is SPEC  # no ground truth origin: the given grid
    sample.origin = np.array([0.0, -3.2, -2.0])
    assert sample_grid(sample, SPEC).origin == (0.0, -3.2, -2.0) and sample_grid(sample, SPEC).shape == SPEC.shape


def test_plugin_lowers_the_grid_for_a_higher_camera_and_warms_up_on_the_training_camera(tmp_path):
    from mono3d_ros.nodes.contract import Frame
    from mono3d_ros.occupancy.plugin import make

    model = _model("s4c")
    _force_density(model, 2.0)
    path = tmp_path / "occ.pt"
    save_checkpoint(path, model, None, (W, H), 1.0, epoch=1, step=1, metrics={}, training_command="x",
                    camera_K=CAM.K.tolist())
    params = {"checkpoint": str(path), "grid_min": [-3.2, -1.6, 0.0], "grid_shape": [32, 16, 32], "voxel_size": 0.2}
    algo = make({**params, "camera_height": 2.12})
    assert algo.predictor.spec.origin == pytest.approx((-3.2, -1.2, 0.0))  # 0.4 m (2 voxels) further down
    assert len(algo.warm_up_ms) == 2 and algo.diagnostics()["warm_up_ms"].count(" ") == 1
    layout = next(iter(algo.predictor._queries.values()))
    algo.process(Frame(np.zeros((H, W, 3), np.uint8), CAM, 0, "camera_optical_frame", {}))
    assert next(iter(algo.predictor._queries.values())) is layout  # the warm-up built the real camera's layout
    assert make({**params, "warm_up": False}).warm_up_ms == []
