"""Publish a bag's raw CDR messages onto live topics, paced by their log times.

Messages go out as the stored bytes (``Publisher.publish(bytes)``), so nothing is deserialised and header
stamps survive unchanged.  Pacing: a message with log time ``t`` is sent at wall time
``t0 + (t - bag_start) / rate``; ``rate == 0`` sends as fast as publishing allows.  With ``clock`` a
``rosgraph_msgs/Clock`` equal to each message's log time is published on ``/clock`` just before it, so nodes
with ``use_sim_time`` follow bag time.  Before exiting, replay waits until reliable subscribers have
acknowledged everything, so the last messages are not lost when the process ends (with Fast DDS a 50 ms
heartbeat makes that wait short; see :func:`mono3d_ros.bag.ros.fast_heartbeat`).
"""
from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from tqdm import tqdm

from mono3d_ros.bag.qos import replay_profile
from mono3d_ros.bag.reader import BagReader
from mono3d_ros.bag.ros import fast_heartbeat, message_class, ros_node, stop_on_signals
from mono3d_ros.errors import UserError

_ACK_TIMEOUT_S = 30.0
# After the publishers see their subscribers, the subscribers may not yet have matched the publishers, and a
# best-effort subscriber drops samples from a publisher it has not matched; give that side this long too.
_SETTLE_S = 0.5


@dataclass
class ReplayOptions:
    """What to replay and how (see ``mono3d replay --help``)."""

    rate: float = 1.0
    loop: bool = False
    clock: bool = False
    topics: Sequence[str] = ()
    remap: Mapping[str, str] = field(default_factory=dict)
    start_offset_s: float = 0.0
    duration_s: float | None = None
    wait_for_subscribers: int = 0
    wait_timeout_s: float = 30.0
    progress: bool | None = None  # None: only when stderr is a terminal


@dataclass
class ReplaySummary:
    """What was sent: counts per (output) topic, bytes, bag time covered, wall time from the first to the last
    publish, and the time then spent waiting for reliable subscribers to acknowledge (not in the rates)."""

    messages: int = 0
    bytes: int = 0
    wall_s: float = 0.0
    bag_s: float = 0.0
    ack_wait_s: float = 0.0
    per_topic: dict[str, int] = field(default_factory=dict)

    @property
    def msgs_per_s(self) -> float:
        return self.messages / self.wall_s if self.wall_s > 0 else 0.0

    @property
    def mb_per_s(self) -> float:
        return self.bytes / 1e6 / self.wall_s if self.wall_s > 0 else 0.0

    @property
    def realtime_factor(self) -> float:
        """Bag seconds replayed per wall second."""
        return self.bag_s / self.wall_s if self.wall_s > 0 else 0.0

    def lines(self) -> list[str]:
        """Human-readable summary."""
        out = [f"replayed {self.messages} messages, {self.bytes / 1e6:.2f} MB in {self.wall_s:.2f} s: "
               f"{self.msgs_per_s:.1f} msg/s, {self.mb_per_s:.2f} MB/s, "
               f"real-time factor {self.realtime_factor:.2f} (then {self.ack_wait_s:.2f} s waiting for acks)"]
        out += [f"  {topic}: {count}" for topic, count in sorted(self.per_topic.items())]
        return out


def parse_remaps(items: Sequence[str]) -> dict[str, str]:
    """``["a:=b", ...]`` -> ``{"a": "b"}``."""
    remap = {}
    for item in items:
        old, sep, new = item.partition(":=")
        if not sep or not old or not new:
            raise UserError(f"bad remap {item!r} (expected FROM:=TO)")
        remap[old] = new
    return remap


def _create_publishers(node: Node, reader: BagReader, topics: Sequence[str],
                       remap: Mapping[str, str]) -> dict[str, Publisher]:
    """One publisher per bag topic (named as remapped), with the recorded type and QoS."""
    reader.check_topics(list(remap))
    return {topic: node.create_publisher(message_class(reader.topics[topic].msgtype), remap.get(topic, topic),
                                         replay_profile(reader.topics[topic].qos))
            for topic in topics}


def _wait_for_subscribers(publishers: Sequence[Publisher], count: int, timeout_s: float,
                          stop: threading.Event) -> None:
    deadline = time.monotonic() + timeout_s
    for pub in publishers:
        while pub.get_subscription_count() < count:
            if stop.is_set():
                return
            if time.monotonic() > deadline:
                raise UserError(f"{pub.topic_name} has {pub.get_subscription_count()} of {count} "
                                f"subscribers after {timeout_s:g} s")
            time.sleep(0.02)
    stop.wait(_SETTLE_S)


def replay(path: str | Path, options: ReplayOptions) -> ReplaySummary:
    """Publish the bag at ``path`` as ``options`` say; returns what was sent (stops early on SIGINT/SIGTERM)."""
    if options.rate < 0:
        raise UserError("--rate must be >= 0 (0 = as fast as possible)")
    with BagReader(path) as reader, fast_heartbeat(), ros_node("mono3d_replay") as node, stop_on_signals() as stop:
        topics = list(options.topics) or list(reader.topics)
        reader.check_topics(topics)
        publishers = _create_publishers(node, reader, topics, options.remap)
        clock = _Clock(node) if options.clock else None
        if options.wait_for_subscribers > 0:
            waited = [*publishers.values(), *([clock.publisher] if clock else [])]
            _wait_for_subscribers(waited, options.wait_for_subscribers, options.wait_timeout_s, stop)
        progress = sys.stderr.isatty() if options.progress is None else options.progress
        bar = tqdm(total=None if options.loop else sum(reader.topics[t].count for t in topics), unit="msg",
                   file=sys.stderr, dynamic_ncols=True, disable=not progress)
        with bar:
            return _Player(reader, topics, publishers, clock, options, bar, stop).run()


class _Player:
    """Sends the chosen messages, paced against the wall clock, once or in a loop."""

    def __init__(self, reader: BagReader, topics: Sequence[str], publishers: Mapping[str, Publisher],
                 clock: _Clock | None, options: ReplayOptions, bar: tqdm, stop: threading.Event) -> None:
        self.reader, self.topics, self.publishers, self.clock = reader, topics, publishers, clock
        self.options, self.bar, self.stop = options, bar, stop
        self.summary = ReplaySummary()

    def run(self) -> ReplaySummary:
        start = time.monotonic()
        try:
            while not self.stop.is_set():
                self._one_pass()
                if not self.options.loop or self.summary.messages == 0:
                    break
        finally:
            self.summary.wall_s = time.monotonic() - start
            for pub in self.publishers.values():
                pub.wait_for_all_acked(Duration(seconds=_ACK_TIMEOUT_S))
            self.summary.ack_wait_s = time.monotonic() - start - self.summary.wall_s
        return self.summary

    def _one_pass(self) -> None:
        options, summary = self.options, self.summary
        first_ns: int | None = None
        last_ns = 0
        pass_start = time.monotonic()
        for msg in self.reader.messages(self.topics, options.start_offset_s, options.duration_s):
            if first_ns is None:
                first_ns = msg.stamp_ns
            if options.rate > 0:
                due = pass_start + (msg.stamp_ns - first_ns) / 1e9 / options.rate
                while not self.stop.is_set() and (delay := due - time.monotonic()) > 0:
                    time.sleep(min(delay, 0.1))
            if self.stop.is_set():
                break
            if self.clock is not None:
                self.clock.publish(msg.stamp_ns)
            publisher = self.publishers[msg.topic]
            publisher.publish(msg.data)
            summary.per_topic[publisher.topic_name] = summary.per_topic.get(publisher.topic_name, 0) + 1
            summary.messages += 1
            summary.bytes += len(msg.data)
            last_ns = msg.stamp_ns
            self.bar.update(1)
        if first_ns is not None:
            summary.bag_s += (last_ns - first_ns) / 1e9


class _Clock:
    """Publishes ``/clock`` whenever bag time changes (it jumps back when a loop restarts)."""

    def __init__(self, node: Node) -> None:
        self._msg = Clock()
        self.publisher = node.create_publisher(Clock, "/clock",
                                               QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self._last_ns = -1

    def publish(self, stamp_ns: int) -> None:
        if stamp_ns != self._last_ns:
            self._msg.clock.sec, self._msg.clock.nanosec = divmod(stamp_ns, 10**9)
            self.publisher.publish(self._msg)
            self._last_ns = stamp_ns
