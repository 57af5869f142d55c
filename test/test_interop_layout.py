"""The Foxglove layout in config/ is well formed and shows only topics that exist."""
from __future__ import annotations

import json
from pathlib import Path

from mono3d_ros.nodes.depth_tta_node import DepthTTANode
from mono3d_ros.nodes.mocap_node import MocapNode
from mono3d_ros.nodes.occupancy_node import OccupancyNode

LAYOUT = Path(__file__).resolve().parents[1] / "config" / "mono3d.foxglove.json"


def _panels(tree) -> list[str]:
    if isinstance(tree, str):
        return [tree]
    assert tree["direction"] in ("row", "column") and 0 < tree["splitPercentage"] < 100
    return _panels(tree["first"]) + _panels(tree["second"])


def test_foxglove_layout_shows_camera_depth_voxels_and_bodies():
    layout = json.loads(LAYOUT.read_text())
    panels = _panels(layout["layout"])
    assert sorted(panels) == sorted(layout["configById"])  # every panel placed once, each configured
    outputs = {f"/{n.NAME}/{o.name}" for n in (DepthTTANode, OccupancyNode, MocapNode) for o in n.OUTPUTS}
    images = [c["imageMode"]["imageTopic"] for p, c in layout["configById"].items() if p.startswith("Image!")]
    assert images == ["/camera/image_raw", "/depth_tta_node/depth"]
    scene = next(c for p, c in layout["configById"].items() if p.startswith("3D!"))
    shown = {t for t, settings in scene["topics"].items() if settings["visible"]}
    assert set(scene["topics"]) <= outputs
    assert {"/occupancy_node/markers", "/mocap_node/markers", "/depth_tta_node/points"} <= shown
    assert scene["followTf"] == "camera_optical_frame"
