"""The adapter benchmark runs end to end on tiny sizes and writes the numbers it printed as JSON."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest

from mono3d_ros.bench import adapters


def test_bench_prints_a_table_and_writes_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser()
    adapters.add_arguments(parser)
    out = tmp_path / "adapters.json"
    args = parser.parse_args(["--width", "32", "--height", "16", "--points", "50", "--faces", "20",
                              "--repeats", "2", "--json", str(out)])
    assert adapters.run(args) == 0
    table = capsys.readouterr().out
    numbers = json.loads(out.read_text())
    for case in adapters.cases(args, "rclpy"):
        for flavor in adapters.FLAVORS:
            assert f"{case}_{flavor}_latency_ms_median" in numbers
            assert numbers[f"{case}_{flavor}_latency_ms_median"] > 0
        assert case in table
    assert numbers["image_width_px"] == 32 and numbers["repeats"] == 2
