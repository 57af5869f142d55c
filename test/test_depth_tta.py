"""Online TTA: pseudo-label masks, EMA math, updates, divergence guard, frame pairing, save/load."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.depth.checkpoint import DepthCheckpoint, load_checkpoint
from mono3d_ros.depth.model import Architecture, DepthNet, PoseNet
from mono3d_ros.depth.tta import DepthTTA, TTAConfig, consistency_masks, ema_update
from mono3d_ros.errors import UserError

TINY = dict(num_layers=18, base_width=4, decoder_channels=(4, 4, 4, 4, 4), pose_channels=8)
CAM = PinholeCamera.from_fov(128, 64, 80.0)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def ckpts():
    torch.manual_seed(0)
    meta = dict(input_size=(128, 64), source_focal_px=80.0, source_camera_height_m=1.5)
    sup = DepthCheckpoint.from_models(DepthNet(Architecture(**TINY, head="metric", max_depth=80.0)), **meta)
    ua = Architecture(**TINY, head="disparity")
    ss = DepthCheckpoint.from_models(DepthNet(ua), PoseNet(ua), **meta)
    return sup, ss


def frames(n, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 255, (64, 128, 3), dtype=np.uint8) for _ in range(n)]


def flat(net):
    return torch.cat([p.detach().flatten() for p in net.parameters()])


def test_consistency_masks_hand_values():
    d_t = torch.tensor([[[[9.0, 9.0], [2.0, 4.0], [4.0, 0.0]]]])      # (1, 1, 3, 2); row 0 in the top 30 %? no: int(0.3*3)=0
    d_ss = torch.tensor([[[[1.0, 1.0], [1.0, 2.0], [3.0, 5.0]]]])
    d_ref = torch.tensor([[[[9.0, 9.0], [2.5, 4.0], [2.0, 1.0]]]])
    label, ss_mask, reg_mask, gamma = consistency_masks(d_t, d_ss, d_ref, 0.4, top_ignore_fraction=0.34)
    # mask0: d_t > 1e-3 and row 0 (int(0.34 * 3) = 1 row) removed -> pixels (1,0) (1,1) (2,0)
    # gamma = median(2, 4, 4) / median(1, 2, 3) = 4 / 2 = 2
    assert gamma == pytest.approx(2.0)
    assert torch.allclose(label, 2 * d_ss)
    # self-sup test (d_t - 2 d_ss)^2 / d_t: (2-2)^2/2=0 ok, (4-4)^2/4=0 ok, (4-6)^2/4=1 > 0.4 fails
    assert ss_mask[0, 0].tolist() == [[False, False], [True, True], [False, False]]
    # reg test (d_ref - d_t)^2 / d_ref: (2.5-2)^2/2.5=0.1 ok, 0 ok, (2-4)^2/2=2 fails
    assert reg_mask[0, 0].tolist() == [[False, False], [True, True], [False, False]]
    _, ss_off, reg_off, _ = consistency_masks(d_t, d_ss, d_ref, 0.4, 0.34, consistency=False)
    assert ss_off[0, 0].tolist() == reg_off[0, 0].tolist() == [[False, False], [True, True], [True, False]]


def test_ema_update_math_parameters_only():
    student, teacher = torch.nn.BatchNorm1d(3), torch.nn.BatchNorm1d(3)
    with torch.no_grad():
        student.weight.fill_(2.0)
        teacher.weight.fill_(1.0)
        student.running_mean.fill_(5.0)
    ema_update(teacher, student, 0.99)
    assert torch.allclose(teacher.weight, torch.full((3,), 0.99 * 1 + 0.01 * 2))
    assert torch.equal(teacher.running_mean, torch.zeros(3))


def test_weights_change_and_outputs_are_metric(ckpts):
    sup, ss = ckpts
    tta = DepthTTA(TTAConfig(camera_height_m=1.5, lr=1e-3), sup, ss)
    before_sup, before_ss, before_ema = flat(tta.student), flat(tta.ss_depth), flat(tta.teacher)
    results = [tta.process(img, CAM, i * 100_000_000) for i, img in enumerate(frames(3))]
    assert results[0].stats["pair_reset"] == "first frame" and results[0].stats["sources"] == []
    assert results[2].stats["sources"] == [-1] and "loss_selfsup" in results[2].stats
    assert not torch.equal(flat(tta.student), before_sup) and tta.rollbacks == 0
    assert not torch.equal(flat(tta.ss_depth), before_ss)
    ema_delta = (flat(tta.teacher) - before_ema).abs().max()
    assert 0 < ema_delta < (flat(tta.student) - before_sup).abs().max()
    r = results[-1]
    assert r.depth.shape == (64, 128) and r.depth.dtype == np.float32 and r.camera == CAM
    assert np.nanmin(r.depth) > 0 and np.nanmax(r.depth) <= 80.0
    frozen = flat(tta.reference)
    tta.reset()
    assert torch.equal(flat(tta.student), frozen)


def test_adaptation_off_is_the_source_model(ckpts):
    sup, _ = ckpts
    tta = DepthTTA(TTAConfig(adapt=False, camera_height_m=1.5), sup, None)
    img = frames(1)[0]
    with torch.no_grad():
        expect = sup.build_depth().eval().predict(tta._plan_for(CAM).image_to_input(img))[0, 0].numpy()
    out = [tta.process(img, CAM, i) for i in range(2)]
    assert np.allclose(out[1].depth, expect, atol=1e-5)
    with pytest.raises(UserError, match="pose"):
        DepthTTA(TTAConfig(camera_height_m=1.5), sup, None)


def test_channels_last_gives_the_same_depth(ckpts):
    sup, _ = ckpts
    img = frames(1)[0]
    a, b = (DepthTTA(TTAConfig(adapt=False, camera_height_m=1.5, channels_last=cl), sup).process(img, CAM, 0)
            for cl in (False, True))
    assert np.allclose(a.depth, b.depth, rtol=1e-4, atol=1e-4)


def test_guard_rolls_back_on_nan(ckpts, monkeypatch):
    sup, ss = ckpts
    tta = DepthTTA(TTAConfig(camera_height_m=1.5, lr=1e-3, adapt_selfsup=False), sup, ss)
    imgs = frames(4)
    for i in range(3):
        tta.process(imgs[i], CAM, i * 100_000_000)
    teacher = flat(tta.teacher)
    import mono3d_ros.depth.tta as tta_mod
    monkeypatch.setattr(tta_mod, "silog_loss", lambda *a, **k: torch.tensor(float("nan"), requires_grad=True))
    r = tta.process(imgs[3], CAM, 3 * 100_000_000)
    assert r.stats["rolled_back"].startswith("ema") and tta.rollbacks == 1
    assert torch.equal(flat(tta.student), teacher) and np.isfinite(r.depth).all()


def test_guard_rolls_back_non_finite_weights_to_source(ckpts):
    sup, ss = ckpts
    tta = DepthTTA(TTAConfig(camera_height_m=1.5, ema=False, selfsup_pseudo=False, adapt_selfsup=False), sup, None)
    with torch.no_grad():
        next(tta.student.parameters()).fill_(float("nan"))
    tta.config.adapt = False
    r = tta.process(frames(1)[0], CAM, 0)
    assert "source" in r.stats["rolled_back"] and torch.equal(flat(tta.student), flat(tta.reference))


def _median_ratios(tta, imgs):
    """Per frame: median of the adapted depth over the frozen source model's (scale-aligned, same frame)."""
    ref = DepthTTA(TTAConfig(adapt=False, camera_height_m=1.5), tta.sup_ckpt)
    out = []
    for i, img in enumerate(imgs):
        r, q = tta.process(img, CAM, i * 100_000_000), ref.process(img, CAM, i * 100_000_000)
        assert np.isfinite(r.depth[np.isfinite(q.depth)]).all()
        out.append(float(np.nanmedian(r.depth) / np.nanmedian(q.depth)))
    return np.array(out)


def test_guard_catches_a_collapse_from_the_first_frame(ckpts):
    """At lr 0.1 the student collapses on the very first frames, before the loss history exists."""
    sup, ss = ckpts
    imgs = frames(3)
    unguarded = DepthTTA(TTAConfig(camera_height_m=1.5, lr=0.1, max_ref_ratio=0, max_saturated_fraction=1.0),
                         sup, ss)
    off = _median_ratios(unguarded, imgs)
    assert unguarded.rollbacks == 0 and ((off < 0.5) | (off > 2)).any()
    guarded = DepthTTA(TTAConfig(camera_height_m=1.5, lr=0.1), sup, ss)
    on = _median_ratios(guarded, imgs)
    assert guarded.rollbacks >= 1 and ((on >= 0.5) & (on <= 2)).all()


def test_pairing_resets_on_time_jump_and_drops(ckpts):
    sup, ss = ckpts
    tta = DepthTTA(TTAConfig(camera_height_m=1.5, steps=1), sup, ss)
    stamps = [0, 100, 200, 300, 1000, 1100, 50, 150]   # ms: drop at 1000, loop back at 50
    imgs = frames(len(stamps))
    out = [tta.process(img, CAM, s * 1_000_000) for img, s in zip(imgs, stamps)]
    reasons = [o.stats.get("pair_reset", "") for o in out]
    assert reasons[0] == "first frame" and reasons[1:4] == ["", "", ""]
    assert reasons[4].startswith("dropped frames") and reasons[5] == ""
    assert reasons[6].startswith("time jump") and reasons[7] == ""


def test_delayed_mode_outputs_one_frame_late(ckpts):
    sup, ss = ckpts
    tta = DepthTTA(TTAConfig(camera_height_m=1.5, delayed=True), sup, ss)
    imgs = frames(4)
    out = [tta.process(img, CAM, i * 100_000_000) for i, img in enumerate(imgs)]
    assert out[0] is None
    assert [o.stamp_ns for o in out[1:]] == [0, 100_000_000, 200_000_000]
    assert out[1].stats["sources"] == [1] and out[2].stats["sources"] == [-1, 1]
    last = tta.flush()
    assert last.stamp_ns == 300_000_000 and last.stats["sources"] == [-1]


def test_save_load_adapted_state(ckpts, tmp_path):
    sup, ss = ckpts
    tta = DepthTTA(TTAConfig(camera_height_m=1.5, lr=1e-3), sup, ss)
    for i, img in enumerate(frames(3)):
        tta.process(img, CAM, i * 100_000_000)
    tta.save(tmp_path / "adapted.pt")
    other = DepthTTA(TTAConfig(camera_height_m=1.5, lr=1e-3), sup, ss)
    other.load(tmp_path / "adapted.pt")
    assert torch.equal(flat(other.student), flat(tta.student)) and other.frames_adapted == 3
    (tmp_path / "bad.pt").write_bytes(b"nope")
    with pytest.raises(UserError):
        other.load(tmp_path / "bad.pt")
    torch.save({"format": "x"}, tmp_path / "wrong.pt")
    with pytest.raises(UserError, match="not an adapted-depth state"):
        other.load(tmp_path / "wrong.pt")


def _bn_stats(net):
    return torch.cat([m.running_mean for m in net.modules() if isinstance(m, torch.nn.BatchNorm2d)])


@pytest.mark.parametrize("bn_stats", ["frozen", "train", "follow"])
def test_bn_statistics_stay_the_source_ones_unless_asked(ckpts, bn_stats):
    """frozen: every branch keeps the source statistics; train: only the student's adapt; follow: the
    teacher and the frozen branch normalise with the student's; reset() brings the source statistics back."""
    sup, ss = ckpts
    tta = DepthTTA(TTAConfig(camera_height_m=1.5, lr=1e-3, bn_stats=bn_stats), sup, ss)
    source_stats = _bn_stats(tta.reference).clone()
    for i, img in enumerate(frames(3, seed=5)):
        tta.process(img, CAM, i * 100_000_000)
    source_weights = flat(DepthTTA(TTAConfig(camera_height_m=1.5), sup, ss).reference)
    assert not torch.equal(flat(tta.student), source_weights)                  # the weights did adapt
    assert torch.equal(flat(tta.reference), source_weights)                    # the frozen branch's did not
    assert torch.equal(_bn_stats(tta.student), source_stats) == (bn_stats == "frozen")
    for other in (tta.teacher, tta.reference):
        assert torch.equal(_bn_stats(other), source_stats) == (bn_stats != "follow")
    tta.reset()
    assert torch.equal(_bn_stats(tta.student), source_stats) and torch.equal(_bn_stats(tta.reference), source_stats)


@pytest.mark.parametrize("reg_label", ["reference", "teacher"])
def test_reg_label_value_is_the_frozen_model_or_the_teacher(ckpts, reg_label):
    """Thesis: the reg label is the frozen model's depth; the authors' code uses the EMA teacher's there."""
    sup, ss = ckpts
    tta = DepthTTA(TTAConfig(camera_height_m=1.5, selfsup_pseudo=False, consistency=False, reg_label=reg_label),
                   sup, ss)
    with torch.no_grad():
        for p in tta.teacher.parameters():
            p.mul_(1.05)  # a teacher that has drifted from the frozen model
    x = tta._plan_for(CAM).image_to_input(frames(1)[0])
    (label, mask), = tta._pseudo_labels(x, {})[0]
    with torch.no_grad():
        expect = (tta.reference if reg_label == "reference" else tta.teacher).predict(x)
        other = (tta.teacher if reg_label == "reference" else tta.reference).predict(x)
    assert mask.any() and torch.allclose(label[mask], expect[mask].clamp(1e-3, 80.0))
    assert not torch.allclose(label[mask], other[mask].clamp(1e-3, 80.0))
    with pytest.raises(UserError, match="reg_label"):
        TTAConfig(reg_label="source")


def test_a_degenerate_output_shared_by_every_branch_rolls_back_to_the_source():
    """With bn_stats='follow' the frozen branch shares the statistics, so a failure they all share passes the
    ratio test; the reference-free check (most depth at the head's limits) still restores the source state."""
    from mono3d_ros.depth.node_algorithm import DEFAULT_SELFSUP, DEFAULT_SUP

    tta = DepthTTA(TTAConfig(camera_height_m=1.5, bn_stats="follow"), load_checkpoint(DEFAULT_SUP),
                   load_checkpoint(DEFAULT_SELFSUP))
    imgs = frames(3, seed=2)
    for i, img in enumerate(imgs[:2]):
        tta.process(img, CAM, i * 100_000_000)
    source = flat(tta.source_model)
    with torch.no_grad():
        for net in (tta.student, tta.teacher, tta.reference):
            for m in net.modules():
                if isinstance(m, torch.nn.Conv2d) and m.out_channels == 1:
                    m.bias.fill_(-100.0)  # depth head at 0 m everywhere
    result = tta.process(imgs[2], CAM, 200_000_000)
    assert result.stats["rolled_back"].startswith("source") and "limits" in result.stats["rolled_back"]
    assert torch.equal(flat(tta.student), source) and torch.equal(flat(tta.reference), source)
    assert np.nanmedian(result.depth) > 1.0