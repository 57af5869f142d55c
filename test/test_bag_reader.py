"""BagReader on MCAP, sqlite3 and bare files; filters and offsets; every bad input is one UserError line."""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

from mono3d_ros.bag.qos import from_rclpy, record_profile, replay_profile, to_rclpy
from mono3d_ros.bag.reader import BagReader
from mono3d_ros.bag.writer import BagWriter, serialize
from mono3d_ros.errors import UserError


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_topics_counts_and_time_order(bag_factory, sample_messages, storage):
    bag = bag_factory(sample_messages, storage=storage)
    with BagReader(bag) as reader:
        assert {t: (i.msgtype, i.count) for t, i in reader.topics.items()} == {
            "/camera/image_raw": ("sensor_msgs/msg/Image", 10),
            "/camera/camera_info": ("sensor_msgs/msg/CameraInfo", 10),
            "/status": ("std_msgs/msg/String", 5)}
        assert reader.message_count == 25
        assert reader.duration_s == pytest.approx(0.9, abs=1e-3)
        got = list(reader.messages())
    expected = sorted(sample_messages, key=lambda m: m[1])
    assert [(m.topic, m.stamp_ns) for m in got] == [(t, s) for t, s, _ in expected]
    assert [m.data for m in got] == [serialize(msg) for _, _, msg in expected]


def test_bare_mcap_file_and_directory_without_metadata(bag_factory, sample_messages, tmp_path):
    bag = bag_factory(sample_messages)
    mcap_file = next(bag.glob("*.mcap"))
    with BagReader(mcap_file) as reader:
        assert reader.message_count == 25
    crashed = tmp_path / "crashed"  # a recorder that died after closing the file but before metadata.yaml
    crashed.mkdir()
    shutil.copy(mcap_file, crashed / "crashed_0.mcap")
    with BagReader(crashed) as reader:
        assert sum(1 for _ in reader.messages(["/status"])) == 5


def test_topic_filter_offset_and_duration(bag_factory, sample_messages):
    with BagReader(bag_factory(sample_messages)) as reader:
        got = list(reader.messages(["/camera/image_raw"], start_offset_s=0.25, duration_s=0.5))
        start = reader.start_ns
    stamps = [s for t, s, _ in sample_messages if t == "/camera/image_raw"]
    assert [m.stamp_ns for m in got] == [s for s in stamps if start + 0.25e9 <= s < start + 0.75e9]
    assert len(got) == 5


def test_recorded_qos_is_read_back(tmp_path):
    qos = Qos(QosHistory.KEEP_LAST, 7, QosReliability.BEST_EFFORT, QosDurability.TRANSIENT_LOCAL,
              QosTime(0, 0), QosTime(0, 0), QosLiveliness.AUTOMATIC, QosTime(0, 0), False)
    from mono3d_ros.bag.writer import typestore
    String = typestore().types["std_msgs/msg/String"]
    with BagWriter(tmp_path / "q") as writer:
        writer.add_topic("/s", "std_msgs/msg/String", [qos])
        writer.write("/s", 5, String(data="x"))
    with BagReader(tmp_path / "q") as reader:
        assert reader.topics["/s"].qos == (qos,)
        profile = replay_profile(reader.topics["/s"].qos)
    assert profile.reliability.name == "BEST_EFFORT" and profile.durability.name == "TRANSIENT_LOCAL"
    assert profile.history.name == "KEEP_ALL"  # never overwrite unsent samples on replay
    assert from_rclpy(to_rclpy(qos)) == qos


def test_record_profile_matches_every_publisher():
    from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data

    reliable = QoSProfile(depth=10)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    assert record_profile([reliable]).reliability.name == "RELIABLE"
    assert record_profile([reliable, qos_profile_sensor_data]).reliability.name == "BEST_EFFORT"
    assert record_profile([latched]).durability.name == "TRANSIENT_LOCAL"
    assert record_profile([latched, reliable]).durability.name == "VOLATILE"
    assert record_profile([reliable]).history.name == "KEEP_ALL"


def _user_error(path) -> str:
    with pytest.raises(UserError) as info:
        BagReader(path)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_bad_inputs_are_one_line_user_errors(bag_factory, sample_messages, tmp_path):
    bag = bag_factory(sample_messages)
    data = next(bag.glob("*.mcap")).read_bytes()
    (tmp_path / "half.mcap").write_bytes(data[: len(data) // 2])
    (tmp_path / "empty.mcap").write_bytes(b"")
    (tmp_path / "junk.db3").write_bytes(b"not a database" * 100)
    (tmp_path / "notes.txt").write_text("hello")
    badmeta = tmp_path / "badmeta"
    badmeta.mkdir()
    (badmeta / "metadata.yaml").write_text("{{{: not yaml")
    truncated_dir = tmp_path / "truncated_dir"
    shutil.copytree(bag, truncated_dir)
    next(truncated_dir.glob("*.mcap")).write_bytes(data[: len(data) // 3])

    assert "does not exist" in _user_error(tmp_path / "missing")
    assert "truncated" in _user_error(tmp_path / "half.mcap")
    assert "truncated" in _user_error(truncated_dir)
    assert "empty" in _user_error(tmp_path / "empty.mcap")
    assert "not a database" in _user_error(tmp_path / "junk.db3")
    assert "not a bag" in _user_error(tmp_path / "notes.txt")
    assert "YAML" in _user_error(badmeta)
    assert "not a rosbag2 directory" in _user_error(tmp_path)

    with BagReader(bag) as reader:
        with pytest.raises(UserError, match="/nope not in bag"):
            reader.messages(["/nope"])
        with pytest.raises(UserError, match="negative"):
            reader.messages(start_offset_s=-1)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> dict[str, bytes]:
    """Bytes of small plain MCAP, zstd-chunked MCAP and sqlite3 files."""
    from conftest import make_sample_messages

    root = tmp_path_factory.mktemp("pristine")
    files = {}
    for kind, storage, compress in [("mcap", "mcap", False), ("mcap+zstd", "mcap", True), ("db3", "sqlite3", False)]:
        with BagWriter(root / kind, storage=storage, compress=compress) as writer:
            for topic, stamp, msg in make_sample_messages(frames=4):
                writer.write(topic, stamp, msg)
        files[kind] = next(p for p in (root / kind).iterdir() if p.suffix in (".mcap", ".db3"))
    with BagReader(files["mcap+zstd"]) as reader:  # the compressed one really reads
        assert reader.message_count == 10
    return {kind: path.read_bytes() for kind, path in files.items()}


@settings(max_examples=150, deadline=None)
@given(kind=st.sampled_from(["mcap", "mcap+zstd", "db3"]), where=st.floats(0, 1), flip=st.booleans(),
       width=st.integers(1, 16))
def test_damaged_files_read_or_raise_one_user_error(pristine, kind, where, flip, width):
    data = bytearray(pristine[kind])
    suffix = ".db3" if kind == "db3" else ".mcap"
    pos = int(where * (len(data) - 1))
    if flip:
        data[pos:pos + width] = bytes(b ^ 0xA5 for b in data[pos:pos + width])
    else:
        del data[pos:]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"damaged{suffix}"
        path.write_bytes(bytes(data))
        try:
            with BagReader(path) as reader:
                for _ in reader.messages():
                    pass
        except UserError as exc:
            assert "\n" not in str(exc)


def test_replay_info_lists_topics_types_counts_and_qos(bag_factory, sample_messages, capsys):
    from mono3d_ros.cli import main

    assert main(["replay", str(bag_factory(sample_messages)), "--info"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith("25 messages, 0.900 s")
    assert "  /status  std_msgs/msg/String  5 msgs  qos: not recorded" in out
