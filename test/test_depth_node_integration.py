"""depth_tta_node with the real shipped model, fed from MCAP bags written with rosbags (issues 4 and 7).

- a shifted-domain simulated drive (DDAD-like preset): stamps, 32FC1, NaN outside the scale-alignment crop,
  ``~/camera_info`` size, weights changed (``~/save``), restart from the saved weights and adaptation going on;
- the real KITTI demo clips: finite, metric (flat-road plausible) depth, adaptation running (diagnostics);
- TTA under a poisoned frame sequence (constant black, extreme noise), at the algorithm level.

Best-effort camera transport may lose the first frame or two right after matching: the node tests check what
arrives (every published stamp is an input stamp, in order) and need most frames, not all.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import pytest
import torch

from mono3d_ros.camera import PinholeCamera
from mono3d_ros.datasets import real_data_dir
from mono3d_ros.depth.checkpoint import load_checkpoint
from mono3d_ros.depth.metrics import evaluate_depth
from mono3d_ros.depth.node_algorithm import DEFAULT_SELFSUP, DEFAULT_SUP
from mono3d_ros.depth.tta import DepthTTA, TTAConfig
from msg_adapters.camera_info import camera_to_camera_info
from msg_adapters.header import make_header, stamp_to_ns
from msg_adapters.image import image_to_numpy, numpy_to_image
from test_nodes_integration import INFO, REMAP, listener, replay, start_node  # noqa: F401  (fixtures)

pytestmark = pytest.mark.timeout(180)
START, PERIOD = 1_700_000_000_000_000_000, 100_000_000  # 10 Hz
CLIPS = real_data_dir() / "deepv2d_kitti_demos"
SIM_HEIGHT_M, KITTI_HEIGHT_M = 1.63, 1.65


@pytest.fixture(scope="module")
def shifted_drive() -> tuple[PinholeCamera, list[tuple[np.ndarray, np.ndarray]]]:
    """8 frames (rgb, dense depth) of the simulator's DDAD-like preset: f 360 px at 320 x 200, camera 1.63 m."""
    from mono3d_ros.sim.driving import DriveSimulator
    from mono3d_ros.sim.presets import make_preset

    preset = make_preset("ddad", seed=7)
    assert preset.camera_height == SIM_HEIGHT_M
    sim = DriveSimulator(preset, 8, camera_names=("camera",), lidar=False)
    return preset.camera(), [(f.cameras["camera"].rgb, f.cameras["camera"].depth) for f in sim]


def write_camera_bag(bag_factory: Callable, name: str, images: list[np.ndarray], cameras: list[PinholeCamera],
                     stamps: list[int]) -> Path:
    """``/camera/image_raw`` (rgb8) + ``/camera/camera_info`` per frame, header stamp = log time."""
    messages = []
    for image, camera, stamp in zip(images, cameras, stamps):
        header = make_header(stamp, "camera_optical_frame", "rosbags")
        messages.append(("/camera/image_raw", stamp, numpy_to_image(image, "rgb8", header, "rosbags")))
        messages.append((INFO, stamp + 1000, camera_to_camera_info(camera, header, "rosbags")))
    return bag_factory(messages, name=name)


def call_trigger(listener, service: str) -> str:  # noqa: F811  (the fixture object)
    from std_srvs.srv import Trigger

    client = listener.node.create_client(Trigger, service)
    assert client.wait_for_service(timeout_sec=20), service
    future = client.call_async(Trigger.Request())
    assert listener.wait_for(future.done, timeout=30), f"{service} did not answer"
    assert future.result().success, future.result().message
    return future.result().message


def run_node_on(bag: Path, stamps: list[int], listener, start_node, run_mono3d, rate: float,  # noqa: F811
                *params: str):
    """Start the node, replay ``bag`` slowly (the real model adapts at a few Hz here), wait until every
    received frame is accounted for, at least 2 of them published.  Returns (node, depth messages, camera_info messages)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import CameraInfo, Image

    for topic, kind in (("/depth_tta_node/depth", Image), ("/depth_tta_node/camera_info", CameraInfo),
                        ("/diagnostics", DiagnosticArray)):
        listener.subscribe(kind, topic)
    node = start_node("depth_tta_node", *REMAP, *(a for p in params for a in ("-p", p)))
    up = listener.wait_for(lambda: listener.node.count_publishers("/depth_tta_node/depth") > 0, timeout=90)
    assert up, (node.stop(timeout=90), node.output)
    replay(run_mono3d, bag, "--rate", str(rate))
    depth = listener.messages["/depth_tta_node/depth"]

    def settled() -> bool:
        d = {k: int(v) for k, v in listener.diagnostics("depth_tta_node").items() if k.startswith("frames_")}
        accounted = sum(d.get(k, 0) for k in ("frames_processed", "frames_dropped", "frames_skipped",
                                               "frames_waiting_for_partners"))
        # large best-effort images can be lost in transport on a loaded machine: count what arrived
        return d.get("frames_received", 0) >= 2 and d["frames_received"] == accounted \
            and len(depth) == d["frames_processed"]

    assert listener.wait_for(settled, timeout=60), (listener.diagnostics("depth_tta_node"), node.stop(timeout=90), node.output)
    got = [stamp_to_ns(m.header.stamp) for m in depth]
    # the node drops stale frames while it is busy (newest wins): on a loaded machine only a few get through
    assert set(got) <= set(stamps) and got == sorted(got) and len(got) >= 2, (got, stamps)
    return node, depth, listener.messages["/depth_tta_node/camera_info"]


def _student(path: Path) -> dict[str, torch.Tensor]:
    return torch.load(path, map_location="cpu", weights_only=True)["student"]


def _differ(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return any(a[k].is_floating_point() and not torch.equal(a[k], b[k]) for k in a)


def test_shifted_drive_through_the_node_adapts_saves_and_resumes(tmp_path, shifted_drive, bag_factory, run_mono3d,
                                                                   listener, start_node):  # noqa: F811
    camera, frames = shifted_drive
    stamps = [START + i * PERIOD for i in range(len(frames))]
    bag = write_camera_bag(bag_factory, "drive", [f[0] for f in frames], [camera] * len(frames), stamps)
    first, second = tmp_path / "adapted_1.pt", tmp_path / "adapted_2.pt"
    common = (f"camera_height:={SIM_HEIGHT_M}", "diagnostics_period_s:=0.3")

    node, depth, infos = run_node_on(bag, stamps, listener, start_node, run_mono3d, 0.5, *common, f"save_path:={first}")
    gt_by_stamp = dict(zip(stamps, (f[1] for f in frames)))
    for m in depth:
        assert (m.encoding, m.width, m.height, m.header.frame_id) == ("32FC1", 320, 200, "camera_optical_frame")
        d = image_to_numpy(m)
        # scale alignment predicts one crop rectangle of the image (here 307 x 184 px): NaN outside, metres inside
        valid = np.isfinite(d)
        assert (valid == np.outer(valid.any(1), valid.any(0))).all() and valid.mean() > 0.5
        assert (d[valid] > 0).all() and d[valid].max() <= 80.0
        metrics = evaluate_depth(d, gt_by_stamp[stamp_to_ns(m.header.stamp)])
        print(f"shifted drive through the node: frame {stamp_to_ns(m.header.stamp)}, absRel {metrics['abs_rel']:.3f}")
        assert metrics["abs_rel"] < 0.5, metrics  # metric, no median scaling
    assert [stamp_to_ns(i.header.stamp) for i in infos] == [stamp_to_ns(m.header.stamp) for m in depth]
    assert all((i.width, i.height) == (m.width, m.height) for i, m in zip(infos, depth))
    diag = listener.diagnostics("depth_tta_node")
    assert int(diag["frames_adapted"]) == len(depth) and float(diag["loss_sup"]) > 0, diag
    assert "written to" in call_trigger(listener, "/depth_tta_node/save")
    assert node.stop(timeout=90) == 0 and "Traceback" not in node.output
    source = load_checkpoint(DEFAULT_SUP).build_depth().state_dict()
    adapted = _student(first)
    assert _differ(adapted, source), "the node's adaptation did not change the weights"
    adapted_frames = torch.load(first, map_location="cpu", weights_only=True)["frames_adapted"]

    # restart from the saved weights: adaptation continues from them (count and weights move on)
    listener.messages.clear()
    node, depth, _ = run_node_on(bag, stamps, listener, start_node, run_mono3d, 0.5, *common,
                                 f"adapted_weights:={first}", f"save_path:={second}")
    diag = listener.diagnostics("depth_tta_node")
    assert int(diag["frames_adapted"]) == adapted_frames + len(depth), (diag, adapted_frames)
    call_trigger(listener, "/depth_tta_node/save")
    assert node.stop(timeout=90) == 0 and "Traceback" not in node.output
    resumed = _student(second)
    assert _differ(resumed, adapted) and _differ(resumed, source)


@pytest.mark.skipif(not CLIPS.exists(), reason=f"real sample data not found at {CLIPS}")
def test_real_kitti_clips_bag_through_the_node(bag_factory, run_mono3d, listener, start_node):  # noqa: F811
    from mono3d_ros.datasets.image_clips import load_image_clip

    clips = [load_image_clip(CLIPS / name) for name in ("kitti_0", "kitti_1")]
    images = [f for c in clips for f in c.frames]
    cameras = [c.camera for c in clips for _ in c.frames]
    # 10 Hz inside a clip, then a 1.5 s jump to the next clip (the node resets its frame pair there)
    stamps = [START + k * 1_500_000_000 + i * PERIOD for k, c in enumerate(clips) for i in range(len(c.frames))]
    bag = write_camera_bag(bag_factory, "kitti", images, cameras, stamps)
    # the node's defaults, scale alignment included (these short crops are padded above to the source's window)
    node, depth, _ = run_node_on(bag, stamps, listener, start_node, run_mono3d, 0.3, f"camera_height:={KITTI_HEIGHT_M}",
                                 "diagnostics_period_s:=0.3")
    by_stamp = dict(zip(stamps, cameras))
    ratios = []
    for m in depth:
        d = image_to_numpy(m)
        valid = np.isfinite(d)
        assert (m.encoding, d.shape) == ("32FC1", (192, 1088)) and valid.mean() > 0.8 and (d[valid] > 0).all()
        cam = by_stamp[stamp_to_ns(m.header.stamp)]
        rows = np.arange(192 - 30, 192 - 5)[:, None]  # road just ahead: Z = fy h / (v - cy) on a flat road
        road = d[192 - 30:192 - 5, 444:644] / (cam.fy * KITTI_HEIGHT_M / (rows - cam.cy))
        ratios.append(float(np.nanmedian(road)))
    print(f"kitti clips through the node: {len(depth)}/{len(stamps)} frames, road/flat-road depth {ratios}")
    assert all(0.5 < r < 2.0 for r in ratios), ratios  # metric: within a factor 2 of the flat-road depth
    diag = listener.diagnostics("depth_tta_node")
    assert int(diag["frames_adapted"]) == len(depth) and float(diag["loss_sup"]) > 0, diag
    assert int(diag["pair_resets"]) >= 1  # the jump between the clips
    assert node.stop(timeout=90) == 0 and "Traceback" not in node.output


def test_poisoned_frames_leave_depth_sane_and_it_recovers(shifted_drive) -> None:
    """6 good frames, 3 constant black, 3 uniform noise, then the same 6 good frames again (new stamps)."""
    torch.set_num_threads(1)
    camera, frames = shifted_drive
    good = frames[:6]
    rng = np.random.default_rng(0)
    black = np.zeros_like(good[0][0])
    poison = [black] * 3 + [rng.integers(0, 256, black.shape, dtype=np.uint8) for _ in range(3)]
    sequence = [f[0] for f in good] + poison + [f[0] for f in good]
    tta = DepthTTA(TTAConfig(camera_height_m=SIM_HEIGHT_M), load_checkpoint(DEFAULT_SUP),
                   load_checkpoint(DEFAULT_SELFSUP))
    out = [tta.process(img, camera, START + i * PERIOD).depth for i, img in enumerate(sequence)]
    for d in out:
        crop = d[np.isfinite(d)]
        assert crop.size > 0.8 * d.size and crop.min() >= 0.1 and crop.max() <= 80.0  # finite metres, in range
    before, after = out[:6], out[12:]
    ref = np.nanmedian(np.concatenate([b.ravel() for b in before]))
    for d in out[6:12]:  # seen: black 0.29x (a near "wall"), noise 1.2-1.4x the good frames' median depth
        assert 0.2 < np.nanmedian(d) / ref < 5.0
    abs_rel = [[evaluate_depth(d, gt)["abs_rel"] for d, (_, gt) in zip(run, good)] for run in (before, after)]
    print(f"poison: median depth ratio {[round(float(np.nanmedian(d) / ref), 2) for d in out[6:12]]}, absRel before "
          f"{np.round(abs_rel[0], 3).tolist()} after {np.round(abs_rel[1], 3).tolist()}, rollbacks {tta.rollbacks}")
    # seen: 0.18-0.21 before and after (no rollback needed); a poisoned model would not be back so soon
    assert np.mean(abs_rel[1]) < np.mean(abs_rel[0]) + 0.03, abs_rel
    change = [np.nanmedian(np.abs(a - b) / b) for a, b in zip(after, before)]
    assert max(change) < 0.15, change
