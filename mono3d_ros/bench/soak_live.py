"""The live half of ``mono3d bench soak``: a looping camera feed with fresh stamps, and a probe that times
every output and keeps the nodes' /diagnostics.

The feed republishes the frames of a bag in a loop at a fixed rate with each frame's header stamps set to
the wall clock at sending time (``time.time_ns``), so every frame of a 30-minute soak has its own stamp and
an output's latency is exactly ``arrival wall time - header stamp`` (same host, same clock).  Replaying the
bag with ``mono3d replay --loop`` would repeat the stamps every pass (about once a second at 30 Hz), and an
output of a node slower than one pass could not be matched to the input it came from.  Stamps jumping
back at a bag loop are tested on their own (``test/test_nodes_integration.py``).
"""
from __future__ import annotations

import struct
import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import Any, Mapping

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message

from mono3d_ros.bag.reader import BagReader
from mono3d_ros.bag.ros import message_class
from msg_adapters.header import ns_to_stamp, stamp_to_ns


def load_frames(bag: Path, topics: Mapping[str, str]) -> list[dict[str, Any]]:
    """The bag's frames in bag order: ``{published topic: message}`` of the ``topics`` (bag topic ->
    published topic) sharing one header stamp; frames lacking one of the topics are left out."""
    frames: dict[int, dict[str, Any]] = {}
    with BagReader(bag) as reader:
        reader.check_topics(list(topics))
        for raw in reader.messages(list(topics)):
            msg = deserialize_message(raw.data, message_class(raw.msgtype))
            frames.setdefault(stamp_to_ns(msg.header.stamp), {})[topics[raw.topic]] = msg
    return [parts for parts in frames.values() if len(parts) == len(topics)]


class LoopFeed:
    """Publishes ``frames`` round and round at ``rate_hz`` on a thread (camera QoS: best effort), image
    last so a frame is complete when its image arrives.  Never bursts to catch up: a late tick is counted."""

    def __init__(self, node: Node, frames: list[dict[str, Any]], image_topic: str, rate_hz: float) -> None:
        if not frames:
            raise ValueError("no complete frame to feed")
        self.frames, self.period_s = frames, 1.0 / rate_hz
        order = sorted(frames[0], key=lambda topic: topic == image_topic)
        self._publishers = {t: node.create_publisher(type(frames[0][t]), t, qos_profile_sensor_data) for t in order}
        self.sent = 0
        self.late = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="soak-feed", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def _run(self) -> None:
        due = time.monotonic()
        while not self._stop.is_set():
            frame = self.frames[self.sent % len(self.frames)]
            stamp = ns_to_stamp(time.time_ns())
            for topic, publisher in self._publishers.items():
                frame[topic].header.stamp = stamp
                publisher.publish(frame[topic])
            self.sent += 1
            due += self.period_s
            delay = due - time.monotonic()
            if delay < -self.period_s:  # more than a frame behind (busy machine): restart the schedule
                self.late += 1
                due = time.monotonic()
            self._stop.wait(max(delay, 0.0))


def header_stamp_ns(data: bytes) -> int:
    """Header stamp of a serialised message whose first field is a std_msgs/Header (CDR: a 4-byte
    encapsulation header, byte 1 = 1 for little endian, then int32 sec and uint32 nanosec)."""
    sec, nanosec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nanosec


class Probe:
    """Subscribes one stamped output per node (serialised, nothing decoded but the stamp) and /diagnostics.

    ``latency[node]``: ``(arrival monotonic s, latency s)`` of each output; ``diagnostics[node]``: the newest
    key/values; ``peak[node][key]``: the largest value seen of each key in ``peak_keys``.
    """

    def __init__(self, node: Node, outputs: Mapping[str, tuple[str, type]], peak_keys: tuple[str, ...]) -> None:
        self.latency: dict[str, list[tuple[float, float]]] = {name: [] for name in outputs}
        self.diagnostics: dict[str, dict[str, str]] = {}
        self.peak: dict[str, dict[str, float]] = defaultdict(dict)
        self._peak_keys = peak_keys
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        for name, (topic, msg_type) in outputs.items():
            node.create_subscription(msg_type, topic, lambda data, n=name: self._on_output(n, data), qos, raw=True)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 50)

    def _on_output(self, name: str, data: bytes) -> None:
        self.latency[name].append((time.monotonic(), (time.time_ns() - header_stamp_ns(data)) / 1e9))

    def _on_diagnostics(self, array: DiagnosticArray) -> None:
        for status in array.status:
            name = status.hardware_id.lstrip("/")
            if name not in self.latency:
                continue
            values = {kv.key: kv.value for kv in status.values}
            self.diagnostics[name] = values
            for key in self._peak_keys:
                if key in values:
                    self.peak[name][key] = max(self.peak[name].get(key, 0.0), float(values[key]))

    def counters(self, name: str) -> dict[str, int]:
        """The newest integer counters (``frames_*``, ``skipped_*``) of node ``name``."""
        return {k: int(v) for k, v in self.diagnostics.get(name, {}).items()
                if k.startswith(("frames_", "skipped_")) and v.lstrip("-").isdigit()}


def rss_mb(pid: int) -> float:
    """Resident memory of process ``pid`` in MB (``VmRSS`` of ``/proc/<pid>/status``; Linux)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise ValueError(f"no VmRSS for process {pid}")
