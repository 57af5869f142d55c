"""`mono3d replay` -> DDS -> `mono3d record`, both as subprocesses, compared message by message."""
from __future__ import annotations

import re
import signal
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader

from mono3d_ros.bag.reader import BagReader, RawMessage
from mono3d_ros.bag.record import parse_counts
from mono3d_ros.bag.writer import typestore

pytestmark = pytest.mark.timeout(120)

CAMERA_TOPICS = ["/camera/image_raw", "/camera/camera_info", "/status"]
WAIT = ["--wait-for-subscribers", "1", "--wait-timeout", "30", "--no-progress"]


def read_all(bag: Path, topics=None) -> list[RawMessage]:
    with BagReader(bag) as reader:
        return list(reader.messages(topics))


def assert_same_cdr(original: bytes, received: bytes) -> None:
    """DDS may append up to 3 zero bytes so the payload is a multiple of 4; everything else is identical."""
    assert received[: len(original)] == original
    padding = received[len(original):]
    if padding:
        assert len(padding) < 4 and not any(padding) and len(received) % 4 == 0


def header_stamp(msg: RawMessage) -> tuple[int, int]:
    stamp = typestore().deserialize_cdr(msg.data, msg.msgtype).header.stamp
    return stamp.sec, stamp.nanosec


def assert_same_per_topic(sent: list[RawMessage], recorded: list[RawMessage], rename=None) -> None:
    """Same messages on each topic, same order, same bytes, same header stamps; nothing lost or added."""
    rename = rename or {}
    topics = {rename.get(m.topic, m.topic) for m in sent}
    assert {m.topic for m in recorded} == topics
    for topic in topics:
        want = [m for m in sent if rename.get(m.topic, m.topic) == topic]
        got = [m for m in recorded if m.topic == topic]
        assert len(got) == len(want), topic
        for w, g in zip(want, got):
            assert g.msgtype == w.msgtype
            assert_same_cdr(w.data, g.data)
            if any(name == "header" for name, _ in typestore().fielddefs[w.msgtype][1]):
                assert header_stamp(g) == header_stamp(w)
        log_times = [m.stamp_ns for m in got]
        assert log_times == sorted(log_times)  # receive times, in arrival order


def test_mcap_roundtrip_and_recorded_bag_is_standard(bag_factory, sample_messages, tmp_path, start_mono3d,
                                                     run_mono3d):
    bag = bag_factory(sample_messages)
    out = tmp_path / "recorded"
    recorder = start_mono3d("record", "-o", out, *CAMERA_TOPICS, "--max-messages", len(sample_messages),
                            "--discovery-timeout", "30")
    replay = run_mono3d("replay", bag, "--rate", "0", *WAIT)
    assert replay.returncode == 0, replay.stderr
    assert recorder.wait(60) == 0, recorder.stderr
    assert parse_counts(recorder.stdout) == {"/camera/image_raw": (10, 10), "/camera/camera_info": (10, 10),
                                                "/status": (5, 5)}
    assert "replayed 25 messages" in replay.stdout
    sent, recorded = read_all(bag), read_all(out)
    assert_same_per_topic(sent, recorded)

    with open(next(out.glob("*.mcap")), "rb") as f:  # the mcap library reads it too
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: reader.get_summary().schemas[c.schema_id].name for c in summary.channels.values()}
        assert channels == {"/camera/image_raw": "sensor_msgs/msg/Image",
                            "/camera/camera_info": "sensor_msgs/msg/CameraInfo", "/status": "std_msgs/msg/String"}
        via_mcap = [(channel.topic, message.data) for _, channel, message in reader.iter_messages()]
    assert via_mcap == [(m.topic, m.data) for m in recorded]

    info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    for key in ("version", "storage_identifier", "duration", "starting_time", "message_count",
                "topics_with_message_count", "relative_file_paths", "files"):
        assert key in info
    assert info["storage_identifier"] == "mcap" and info["message_count"] == 25
    assert info["relative_file_paths"] == [info["files"][0]["path"]]
    for topic in info["topics_with_message_count"]:
        meta = topic["topic_metadata"]
        assert set(meta) >= {"name", "type", "serialization_format", "offered_qos_profiles"}
        assert meta["offered_qos_profiles"][0]["reliability"] == "reliable"  # what replay offered


def test_sqlite_input_and_recorder_stopped_by_sigint(bag_factory, sample_messages, tmp_path, start_mono3d,
                                                      run_mono3d):
    bag = bag_factory(sample_messages, storage="sqlite3")
    out = tmp_path / "recorded"
    recorder = start_mono3d("record", "-o", out, *CAMERA_TOPICS, "--discovery-timeout", "30")
    replay = run_mono3d("replay", bag, "--rate", "0", *WAIT)
    assert replay.returncode == 0, replay.stderr
    assert recorder.stop(signal.SIGINT) == 0, recorder.stderr
    assert "stopped by signal" in recorder.stdout
    assert_same_per_topic(read_all(bag), read_all(out))


def test_sigterm_also_closes_the_bag(bag_factory, sample_messages, tmp_path, start_mono3d, run_mono3d):
    bag = bag_factory(sample_messages)
    out = tmp_path / "recorded"
    recorder = start_mono3d("record", "-o", out, "/status", "--discovery-timeout", "30")
    assert run_mono3d("replay", bag, "--rate", "0", "--topics", "/status", *WAIT).returncode == 0
    assert recorder.stop(signal.SIGTERM) == 0, recorder.stderr
    assert (out / "metadata.yaml").exists()
    assert_same_per_topic(read_all(bag, ["/status"]), read_all(out))


def test_topics_remap_start_offset_and_duration(bag_factory, sample_messages, tmp_path, start_mono3d,
                                                run_mono3d):
    bag = bag_factory(sample_messages)
    out = tmp_path / "recorded"
    recorder = start_mono3d("record", "-o", out, "/camera/image_raw", "/renamed", "--discovery-timeout", "30")
    replay = run_mono3d("replay", bag, "--rate", "0", "--topics", "/camera/image_raw", "/status",
                        "--remap", "/status:=/renamed", "--start-offset", "0.25", "--duration", "0.5", *WAIT)
    assert replay.returncode == 0, replay.stderr
    assert recorder.stop() == 0, recorder.stderr
    with BagReader(bag) as reader:
        sent = list(reader.messages(["/camera/image_raw", "/status"], start_offset_s=0.25, duration_s=0.5))
    assert len(sent) == 5 + 2  # images at 0.3 .. 0.7 s, strings at 0.4 and 0.6 s
    assert_same_per_topic(sent, read_all(out), rename={"/status": "/renamed"})


def test_clock_follows_bag_time(bag_factory, sample_messages, tmp_path, start_mono3d, run_mono3d):
    bag = bag_factory(sample_messages)
    out = tmp_path / "recorded"
    recorder = start_mono3d("record", "-o", out, "/clock", "/status", "--discovery-timeout", "30")
    replay = run_mono3d("replay", bag, "--rate", "0", "--clock", "--topics", "/status", *WAIT)
    assert replay.returncode == 0, replay.stderr
    assert recorder.stop() == 0, recorder.stderr
    clocks = [typestore().deserialize_cdr(m.data, m.msgtype).clock for m in read_all(out, ["/clock"])]
    status_stamps = [s for t, s, _ in sample_messages if t == "/status"]
    assert [c.sec * 10**9 + c.nanosec for c in clocks] == status_stamps


def test_loop_starts_again_at_the_end(bag_factory, sample_messages, tmp_path, start_mono3d):
    bag = bag_factory(sample_messages)
    out = tmp_path / "recorded"
    recorder = start_mono3d("record", "-o", out, "/status", "--max-messages", "12", "--discovery-timeout", "30")
    replay = start_mono3d("replay", bag, "--rate", "0", "--loop", "--topics", "/status", *WAIT)
    assert recorder.wait(60) == 0, recorder.stderr
    assert replay.stop(signal.SIGINT) == 0, replay.stderr
    once = [m.data for m in read_all(bag, ["/status"])]
    got = [m.data for m in read_all(out)]
    assert len(got) >= 12
    for i, data in enumerate(got):
        assert_same_cdr(once[i % len(once)], data)
    assert "replayed" in replay.stdout


def test_rate_paces_by_log_time(bag_factory, sample_messages, run_mono3d):
    """Loose sanity check, not a timing benchmark: the bag spans 0.9 s."""
    bag = bag_factory(sample_messages)

    def wall_s(rate: str) -> float:
        result = run_mono3d("replay", bag, "--rate", rate, "--no-progress")
        assert result.returncode == 0, result.stderr
        return float(re.search(r"MB in ([\d.]+) s", result.stdout)[1])

    assert wall_s("0") < 0.5
    assert 0.8 < wall_s("1") < 3.0
    assert 0.4 < wall_s("2") < 1.5


def test_regex_records_topics_that_appear_later(bag_factory, sample_messages, tmp_path, start_mono3d, run_mono3d):
    bag = bag_factory(sample_messages)
    out = tmp_path / "recorded"
    recorder = start_mono3d("record", "-o", out, "--regex", "^/camera/", "--max-messages", "20")
    # the camera topics appear after the recorder started; /rosout and /parameter_events do not match
    replay = run_mono3d("replay", bag, "--rate", "0", "--topics", "/camera/image_raw", "/camera/camera_info", *WAIT)
    assert replay.returncode == 0, replay.stderr
    assert recorder.wait(60) == 0, recorder.stderr
    assert_same_per_topic(read_all(bag, ["/camera/image_raw", "/camera/camera_info"]), read_all(out))


def test_use_sim_time_node_follows_replayed_clock(bag_factory, sample_messages, start_mono3d):
    """A plain rclpy node with use_sim_time=true ends at the bag time of the last replayed message."""
    import time

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from std_msgs.msg import String

    from mono3d_ros.bag.ros import ros_node

    bag = bag_factory(sample_messages)
    last_ns = max(s for t, s, _ in sample_messages if t == "/status")
    with ros_node("sim_time_listener") as node:
        node.set_parameters([Parameter("use_sim_time", value=True)])
        node.create_subscription(String, "/status", lambda _: None, 10)  # so replay can wait for us
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        # rclpy's /clock subscription is best effort: pace the messages instead of sending a burst
        replay = start_mono3d("replay", bag, "--rate", "2", "--clock", "--topics", "/status", *WAIT)
        deadline = time.monotonic() + 60
        while node.get_clock().now().nanoseconds != last_ns and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        reached = node.get_clock().now().nanoseconds
    status = replay.wait(60)
    assert (reached, status) == (last_ns, 0), replay.stderr


def test_recorder_table_parses_back():
    from collections import Counter

    from mono3d_ros.bag.record import RecordSummary

    summary = RecordSummary(received=Counter({"/a": 3, "/b/c": 5}), written={"/a": 3, "/b/c": 4}, stopped_by="signal")
    assert not summary.complete
    assert parse_counts("\n".join(summary.lines())) == {"/a": (3, 3), "/b/c": (5, 4)}
