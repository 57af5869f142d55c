"""``mono3d bench sim`` prints its table and writes flat JSON with the measured rates."""
from __future__ import annotations

import json

from mono3d_ros.cli import main as mono3d


def test_bench_sim_writes_json(tmp_path, capsys):
    out = tmp_path / "sim.json"
    assert mono3d(["bench", "sim", "--frames", "2", "--voxel-grids", "1", "--json", str(out)]) == 0
    numbers = json.loads(out.read_text())
    for key in ("front_320x96_frames_per_s", "front_640x192_frames_per_s", "rig4_lidar_320x96_frames_per_s",
                "front_320x96_frames_per_cpu_s", "voxel_grid_s"):
        assert numbers[key] > 0, key
    assert numbers["front_320x96_frames_per_cpu_s"] > numbers["front_640x192_frames_per_cpu_s"]
    table = capsys.readouterr().out
    assert "front 320x96" in table and "voxel grid" in table
