"""A consumer of the mono3d nodes written as another ROS stack would write it: plain rclpy and numpy,
no mono3d_ros or msg_adapters imports.  It receives every output topic of the three nodes and checks the
conventions documented in the README from the messages alone, then writes a JSON verdict.

    python plain_subscriber.py --out verdict.json --input /a/image_raw --input /b/image_raw [--timeout 120]

``--input``: the camera image topics the nodes are fed from (header passthrough: every output stamp and
frame_id must be those of an input image); ``--input-stamps FILE``: optionally, a JSON list of ``[stamp_ns,
frame_id]`` of every image sent (read from the bags by the caller), so that an input this subscriber lost to
DDS matching still counts as sent.  The latched ``/mocap_node/scene_mesh`` (the deformed scene) is
published only when the scene deforms, so it is required once mocap_node reports ``deformed_vertices`` > 0
on /diagnostics, and checked whenever it arrives.  Prints ``ready`` once every output topic has a publisher and
subscribes before that, so lazy nodes work; exits when every topic has delivered or after ``--timeout``.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import defaultdict

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseArray
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from std_msgs.msg import UInt8MultiArray
from visualization_msgs.msg import Marker, MarkerArray

NODES = ("depth_tta_node", "occupancy_node", "mocap_node")
OUTPUTS = {  # topic -> (type, latched)
    "/depth_tta_node/depth": (Image, False),
    "/depth_tta_node/camera_info": (CameraInfo, False),
    "/depth_tta_node/points": (PointCloud2, False),
    "/occupancy_node/voxels": (PointCloud2, False),
    "/occupancy_node/grid": (UInt8MultiArray, False),
    "/occupancy_node/markers": (MarkerArray, False),
    "/mocap_node/markers": (MarkerArray, False),
    "/mocap_node/joints": (PoseArray, False),
    "/mocap_node/scene_mesh": (Marker, True),
    "/diagnostics": (DiagnosticArray, False),
}
SETTLE_S = 2.0
NUMPY_OF_FIELD = {PointField.INT8: "i1", PointField.UINT8: "u1", PointField.INT16: "i2", PointField.UINT16: "u2",
                  PointField.INT32: "i4", PointField.UINT32: "u4", PointField.FLOAT32: "f4", PointField.FLOAT64: "f8"}


def stamp_ns(header) -> int:
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


class Checker:
    """Keeps the input stamps and checks each output message as it arrives; ``errors`` per topic."""

    def __init__(self) -> None:
        self.inputs: dict[int, str] = {}  # image stamp -> frame_id
        self.inputs_seen = 0  # input images this subscriber received itself
        self.received: dict[str, int] = defaultdict(int)
        self.errors: dict[str, list[str]] = defaultdict(list)
        self.depth_sizes: dict[int, tuple[int, int]] = {}
        self.info_sizes: dict[int, tuple[int, int]] = {}
        self.diagnosed: set[str] = set()
        self.deformed_vertices = 0  # largest mocap_node `deformed_vertices` seen on /diagnostics
        self.deferred: list[tuple[str, object]] = []  # outputs that came before the subscriber saw their input

    def error(self, topic: str, text: str) -> None:
        if len(self.errors[topic]) < 10:
            self.errors[topic].append(text)

    def passthrough(self, topic: str, header) -> None:
        """The header is an input image's: same stamp, same (non-empty) frame_id."""
        stamp = stamp_ns(header)
        if not header.frame_id:
            self.error(topic, "empty frame_id")
        if stamp not in self.inputs:
            self.error(topic, f"stamp {stamp} is no input image's stamp")
        elif self.inputs[stamp] != header.frame_id:
            self.error(topic, f"frame_id {header.frame_id!r} != input's {self.inputs[stamp]!r}")

    def on_output(self, topic: str, msg) -> None:
        self.received[topic] += 1
        check = getattr(self, "check_" + topic.strip("/").replace("/", "_"))
        try:
            check(topic, msg)
        except Exception as exc:  # a message the checks cannot even read is an error, not a crash
            self.error(topic, f"unreadable: {type(exc).__name__}: {exc}")

    # ---- depth_tta_node
    def check_depth_tta_node_depth(self, topic: str, msg: Image) -> None:
        self.passthrough(topic, msg.header)
        if msg.encoding != "32FC1" or msg.is_bigendian or msg.step != msg.width * 4 \
                or len(msg.data) != msg.step * msg.height:
            self.error(topic, f"not a packed little-endian 32FC1 image: {msg.encoding} step {msg.step} "
                              f"{msg.width}x{msg.height} {len(msg.data)} bytes")
            return
        z = np.frombuffer(bytes(msg.data), "<f4")
        finite = z[np.isfinite(z)]
        if np.isinf(z).any():
            self.error(topic, "infinite depth (invalid pixels must be NaN)")
        if finite.size == 0 or (finite <= 0).any() or finite.max() > 1000:
            self.error(topic, f"depth not in metres: {finite.size} finite, range "
                              f"{finite.min() if finite.size else None}..{finite.max() if finite.size else None}")
        self.depth_sizes[stamp_ns(msg.header)] = (msg.width, msg.height)

    def check_depth_tta_node_camera_info(self, topic: str, msg: CameraInfo) -> None:
        self.passthrough(topic, msg.header)
        k = np.asarray(msg.k, float)
        if not (k[0] > 0 and k[4] > 0 and k[8] == 1 and 0 <= k[2] <= msg.width and 0 <= k[5] <= msg.height):
            self.error(topic, f"bad K {k.tolist()} for {msg.width}x{msg.height}")
        if msg.p[0] != k[0] or msg.p[5] != k[4]:
            self.error(topic, "P does not agree with K")
        self.info_sizes[stamp_ns(msg.header)] = (msg.width, msg.height)

    def check_depth_tta_node_points(self, topic: str, msg: PointCloud2) -> None:
        self.cloud(topic, msg, ("x", "y", "z"))

    # ---- occupancy_node
    def check_occupancy_node_voxels(self, topic: str, msg: PointCloud2) -> None:
        cloud = self.cloud(topic, msg, ("x", "y", "z", "label"))
        if cloud is not None and cloud.dtype["label"] != np.uint8:
            self.error(topic, "label is not uint8")

    def check_occupancy_node_grid(self, topic: str, msg: UInt8MultiArray) -> None:
        dims = msg.layout.dim
        if [d.label[:1] for d in dims] != ["x", "y", "z"]:
            self.error(topic, f"dims {[d.label for d in dims]} are not x, y, z")
        sizes = [d.size for d in dims]
        strides = [int(np.prod(sizes[i:])) for i in range(len(sizes))]
        if [d.stride for d in dims] != strides or len(msg.data) != msg.layout.data_offset + (strides or [0])[0]:
            self.error(topic, f"layout {sizes} strides {[d.stride for d in dims]} vs {len(msg.data)} bytes")

    def check_occupancy_node_markers(self, topic: str, msg: MarkerArray) -> None:
        self.marker_array(topic, msg, {Marker.CUBE_LIST})

    # ---- mocap_node
    def check_mocap_node_markers(self, topic: str, msg: MarkerArray) -> None:
        self.marker_array(topic, msg, {Marker.TRIANGLE_LIST, Marker.SPHERE_LIST})

    def check_mocap_node_joints(self, topic: str, msg: PoseArray) -> None:
        self.passthrough(topic, msg.header)
        for pose in msg.poses:
            p, q = pose.position, pose.orientation
            if not all(math.isfinite(v) for v in (p.x, p.y, p.z)) or abs(math.hypot(q.x, q.y, q.z, q.w) - 1) > 1e-3:
                self.error(topic, f"bad pose {p} {q}")
                break

    def check_mocap_node_scene_mesh(self, topic: str, msg: Marker) -> None:
        self.marker(topic, msg, {Marker.TRIANGLE_LIST})

    # ---- /diagnostics
    def check_diagnostics(self, topic: str, msg: DiagnosticArray) -> None:
        levels = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR, DiagnosticStatus.STALE)
        for status in msg.status:
            node = status.hardware_id.lstrip("/")
            if node not in NODES:
                continue
            values = {kv.key: kv.value for kv in status.values}
            if status.level not in levels or not status.name or not status.message:
                self.error(topic, f"{node}: bad status level {status.level!r} / name / message")
            for key in ("frames_received", "frames_processed", "frames_dropped", "frames_skipped"):
                if not values.get(key, "").isdigit():
                    self.error(topic, f"{node}: {key} missing or not a count: {values.get(key)!r}")
            self.diagnosed.add(node)
            if node == "mocap_node" and values.get("deformed_vertices", "").isdigit():
                self.deformed_vertices = max(self.deformed_vertices, int(values["deformed_vertices"]))

    # ---- shared checks
    def cloud(self, topic: str, msg: PointCloud2, names: tuple[str, ...]) -> np.ndarray | None:
        self.passthrough(topic, msg.header)
        fields = {f.name: f for f in msg.fields}
        missing = [n for n in names if n not in fields]
        if missing or msg.is_bigendian or msg.row_step != msg.point_step * msg.width \
                or len(msg.data) != msg.row_step * msg.height:
            self.error(topic, f"bad cloud: missing {missing}, point_step {msg.point_step}, row_step {msg.row_step}, "
                              f"{msg.width}x{msg.height}, {len(msg.data)} bytes")
            return None
        if any(fields[n].datatype != PointField.FLOAT32 or fields[n].count != 1 for n in "xyz"):
            self.error(topic, "x y z must be single float32 fields")
            return None
        dtype = np.dtype({"names": list(fields), "formats": ["<" + NUMPY_OF_FIELD[f.datatype] for f in fields.values()],
                          "offsets": [f.offset for f in fields.values()], "itemsize": msg.point_step})
        cloud = np.frombuffer(bytes(msg.data), dtype)
        xyz = np.stack([cloud[n] for n in "xyz"], axis=-1)
        if msg.is_dense and not np.isfinite(xyz).all():
            self.error(topic, "is_dense but non-finite points")
        return cloud

    def marker_array(self, topic: str, msg: MarkerArray, types: set[int]) -> None:
        for i, marker in enumerate(msg.markers):
            if marker.action == Marker.DELETEALL:
                if i != 0:
                    self.error(topic, "DELETEALL not first: it would delete the markers before it")
                continue
            self.marker(topic, marker, types)

    def marker(self, topic: str, m: Marker, types: set[int]) -> None:
        self.passthrough(topic, m.header)
        q = m.pose.orientation
        where = f"{m.ns}/{m.id}"
        if m.type not in types or m.action != Marker.ADD:
            self.error(topic, f"{where}: type {m.type} action {m.action}, expected ADD of {sorted(types)}")
        if abs(math.hypot(q.x, q.y, q.z, q.w) - 1) > 1e-3:
            self.error(topic, f"{where}: pose orientation not a unit quaternion")
        if m.type == Marker.TRIANGLE_LIST and len(m.points) % 3:
            self.error(topic, f"{where}: TRIANGLE_LIST with {len(m.points)} points (not a multiple of 3)")
        if m.type == Marker.TRIANGLE_LIST and len(m.colors) != len(m.points):
            self.error(topic, f"{where}: {len(m.colors)} colours for {len(m.points)} vertices (one per vertex)")
        if len(m.colors) not in (0, len(m.points)):
            self.error(topic, f"{where}: {len(m.colors)} colours for {len(m.points)} points")
        if not m.colors and m.color.a <= 0:
            self.error(topic, f"{where}: invisible (alpha {m.color.a}, no per-point colours)")
        if m.type in (Marker.CUBE_LIST, Marker.SPHERE_LIST) and min(m.scale.x, m.scale.y, m.scale.z) <= 0:
            self.error(topic, f"{where}: scale {m.scale}")

    def finish(self) -> dict:
        """Cross-message checks and the verdict."""
        for stamp, size in self.info_sizes.items():
            if stamp in self.depth_sizes and self.depth_sizes[stamp] != size:
                self.error("/depth_tta_node/camera_info", f"size {size} != depth image {self.depth_sizes[stamp]}")
        if not set(self.info_sizes) & set(self.depth_sizes):
            self.error("/depth_tta_node/camera_info", "no camera_info with the stamp of a depth image")
        for node in set(NODES) - self.diagnosed:
            self.error("/diagnostics", f"no status from {node}")
        missing = [t for t in self.expected() if not self.received[t]]
        return {"inputs": len(self.inputs), "inputs_seen": self.inputs_seen, "received": dict(self.received), "errors": dict(self.errors),
                "missing": missing, "deformed_vertices": self.deformed_vertices,
                "ok": not missing and not any(self.errors.values())}

    def expected(self) -> list[str]:
        """Every output; the latched deformed scene only once mocap_node reports a deformation."""
        return [t for t in OUTPUTS if t != "/mocap_node/scene_mesh" or self.deformed_vertices > 0]

    def complete(self) -> bool:
        return all(self.received[t] for t in self.expected()) and self.diagnosed == set(NODES) \
            and bool(set(self.info_sizes) & set(self.depth_sizes))


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--out", required=True)
    parser.add_argument("--input", action="append", required=True, help="camera image topic the nodes get")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds to wait for the publishers, "
                        "then again for the messages")
    parser.add_argument("--input-stamps", help="JSON list of [stamp_ns, frame_id] of every image sent")
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node("plain_interop_subscriber")
    checker = Checker()
    if args.input_stamps:
        with open(args.input_stamps) as f:
            checker.inputs.update((int(stamp), frame_id) for stamp, frame_id in json.load(f))
    keep_all = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)

    def on_input(msg: Image) -> None:
        checker.inputs[stamp_ns(msg.header)] = msg.header.frame_id
        checker.inputs_seen += 1
        waiting, checker.deferred = checker.deferred, []
        for topic, queued in waiting:  # outputs that beat their input through DDS
            on_output(topic, queued)

    def on_output(topic: str, msg) -> None:
        header = getattr(msg, "header", None) or next((m.header for m in getattr(msg, "markers", [])), None)
        if header is not None and stamp_ns(header) not in checker.inputs and topic != "/diagnostics":
            checker.deferred.append((topic, msg))
            return
        checker.on_output(topic, msg)

    for topic in args.input:
        node.create_subscription(Image, topic, on_input, keep_all)
    for topic, (msg_type, latched) in OUTPUTS.items():
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        node.create_subscription(msg_type, topic, lambda msg, t=topic: on_output(t, msg), qos)
    deadline = time.monotonic() + args.timeout
    ready, settle = False, None
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
        if not ready and all(node.count_publishers(t) for t in OUTPUTS):
            ready = True
            deadline = time.monotonic() + args.timeout  # from now on, for the messages
            print("ready", flush=True)
        if checker.complete():
            if settle is None:  # a few more diagnostics periods: a deformation reported late adds a topic
                settle = time.monotonic() + SETTLE_S
            elif time.monotonic() > settle:
                break
        else:
            settle = None
    for topic, msg in checker.deferred:  # never matched an input: checked (and reported) now
        checker.on_output(topic, msg)
    verdict = checker.finish()
    verdict["ready"] = ready
    with open(args.out, "w") as f:
        json.dump(verdict, f, indent=2)
    node.destroy_node()
    rclpy.shutdown()
    return 0 if verdict["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
