"""Shortened issue-7 recorder load: 640x192 rgb8 + 32FC1 depth at 100 Hz into `mono3d record`; nothing lost.

The full 60 s version is ``mono3d bench replay --large``; the replay benchmark runs here on a small bag.
"""
from __future__ import annotations

import argparse
import json

import pytest

from mono3d_ros.bag.reader import BagReader
from mono3d_ros.bag.writer import typestore
from mono3d_ros.bench import replay as bench

pytestmark = pytest.mark.timeout(180)


def test_recorder_keeps_every_large_message_at_100hz(tmp_path):
    out = tmp_path / "recorded"
    result = bench.measure_recording(out, hz=100.0, seconds=2.0, width=640, height=192, depth=True)
    assert result.published == {bench.IMAGE_TOPIC: 200, bench.DEPTH_TOPIC: 200}
    assert result.received == result.published, result.recorder_output
    assert result.written == result.published, result.recorder_output
    with BagReader(out) as reader:
        for topic, encoding, size in [(bench.IMAGE_TOPIC, "rgb8", 640 * 192 * 3),
                                      (bench.DEPTH_TOPIC, "32FC1", 640 * 192 * 4)]:
            msgs = [typestore().deserialize_cdr(m.data, m.msgtype) for m in reader.messages([topic])]
            assert [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs] == result.stamps_ns
            assert {(m.encoding, len(m.data)) for m in msgs} == {(encoding, size)}


def test_bench_replay_runs_and_writes_flat_json(tmp_path, capsys):
    args = argparse.Namespace(frames=30, width=64, height=32, record_hz=50.0, record_seconds=0.5, large=False,
                              json=tmp_path / "bench.json")
    assert bench.run(args) == 0
    numbers = json.loads((tmp_path / "bench.json").read_text())
    assert numbers["replay_received"] == 30 and numbers["replay_msgs_per_s"] > 0
    assert numbers["realtime_factor"] > 1  # --rate 0 beats the 2.9 s the bag spans
    assert numbers["record_published"] == numbers["record_received"] == numbers["record_written"] == 25
    assert all(not isinstance(v, (dict, list)) for v in numbers.values())
    assert "replay_MB_per_s" in capsys.readouterr().out
