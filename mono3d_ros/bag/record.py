"""Record live topics into an MCAP (or sqlite3) rosbag2, never dropping a received message silently.

Types come from the ROS graph (a named topic that does not appear within the discovery timeout is an error).
Subscriptions take raw CDR bytes (``raw=True``) with QoS from :func:`mono3d_ros.bag.qos.record_profile`
and hand them to an unbounded queue; one writer thread appends them to the bag, so a slow disk delays
writing but never blocks the DDS callbacks or loses data.  Log time = the DDS receive time (as rosbag2);
the CDR bytes are stored untouched, so header stamps survive.  On SIGINT/SIGTERM, ``--duration`` or
``--max-messages`` the recorder stops taking new work, takes what DDS has already delivered, lets the writer
finish, and closes the bag (metadata.yaml included).  ``received`` and ``written`` are counted per topic.
"""
from __future__ import annotations

import queue
import re
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from mono3d_ros.bag.qos import from_rclpy, record_profile
from mono3d_ros.bag.ros import message_class, ros_node, stop_on_signals
from mono3d_ros.bag.writer import BagWriter, typestore
from mono3d_ros.errors import UserError

_REDISCOVER_S = 0.5   # how often --all / --regex look for new topics
# On stop, keep taking messages DDS already holds for us until none came for _DRAIN_QUIET_S; a recorder that
# fell behind (CPU starved) may hold hundreds.  _DRAIN_MAX_S only ends it if publishers keep sending.
_DRAIN_QUIET_S = 0.05
_DRAIN_MAX_S = 30.0


@dataclass
class RecordOptions:
    """What to record and when to stop (see ``mono3d record --help``)."""

    topics: Sequence[str] = ()
    all_topics: bool = False
    regex: str | None = None
    duration_s: float | None = None
    max_messages: int | None = None
    discovery_timeout_s: float = 10.0
    storage: str = "mcap"


@dataclass
class RecordSummary:
    """Per-topic counts, the largest backlog the writer had, and why recording ended."""

    received: Counter = field(default_factory=Counter)
    written: dict[str, int] = field(default_factory=dict)
    peak_backlog: int = 0
    stopped_by: str = ""

    @property
    def complete(self) -> bool:
        """Every received message was written."""
        return all(self.written.get(t, 0) == n for t, n in self.received.items())

    def lines(self) -> list[str]:
        """Per-topic table of received vs written."""
        topics = sorted(set(self.received) | set(self.written))
        width = max([len("topic"), *map(len, topics)])
        out = [f"{'topic'.ljust(width)}  received  written"]
        out += [f"{t.ljust(width)}  {self.received.get(t, 0):8d}  {self.written.get(t, 0):7d}" for t in topics]
        out.append(f"stopped by {self.stopped_by}; largest writer backlog {self.peak_backlog} messages")
        return out


def parse_counts(text: str) -> dict[str, tuple[int, int]]:
    """Topic -> (received, written) from the table :meth:`RecordSummary.lines` printed (for tools and tests)."""
    return {m[1]: (int(m[2]), int(m[3])) for m in re.finditer(r"^(/\S*)\s+(\d+)\s+(\d+)$", text, re.M)}


class _Recording:
    """Subscriptions feeding a queue, and the writer thread emptying it into the bag."""

    def __init__(self, node: Node, writer: BagWriter, summary: RecordSummary) -> None:
        self.node = node
        self.writer = writer
        self.summary = summary
        self.subscribed: set[str] = set()
        self.skipped: set[str] = set()
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._write_loop, name="mono3d-record-writer", daemon=True)
        self._thread.start()

    @property
    def error(self) -> BaseException | None:
        return self._error

    def subscribe(self, topic: str, types: list[str]) -> None:
        """Add ``topic`` (offered with ``types`` on the graph) to the bag and start receiving it."""
        if topic in self.subscribed:
            return
        if len(types) != 1:
            raise UserError(f"cannot record {topic}: it has several types on the graph ({', '.join(types)})")
        msgtype = types[0]
        if msgtype not in typestore().fielddefs:
            raise UserError(f"cannot record {topic}: type {msgtype} has no message definition in rosbags")
        cls = message_class(msgtype)
        offered = [info.qos_profile for info in self.node.get_publishers_info_by_topic(topic)]
        self.writer.add_topic(topic, msgtype, [from_rclpy(p) for p in offered])

        def on_message(data: bytes, info: dict) -> None:
            self.summary.received[topic] += 1
            self._queue.put((topic, info.get("received_timestamp") or time.time_ns(), data, msgtype))
            self.summary.peak_backlog = max(self.summary.peak_backlog, self._queue.qsize())

        self.node.create_subscription(cls, topic, on_message, record_profile(offered), raw=True)
        self.subscribed.add(topic)

    def subscribe_all(self, found: dict[str, list[str]], strict: bool) -> None:
        """Subscribe to every topic in ``found``; unless ``strict``, skip (and say so once) what cannot be recorded."""
        for topic, types in found.items():
            if topic in self.skipped:
                continue
            try:
                self.subscribe(topic, types)
            except UserError as exc:
                if strict:
                    raise
                self.skipped.add(topic)
                print(f"mono3d record: skipping {topic}: {exc}", file=sys.stderr, flush=True)

    def _write_loop(self) -> None:
        while (item := self._queue.get()) is not None:
            if self._error is None:
                try:
                    self.writer.write_raw(item[0], item[1], item[2], item[3])
                except BaseException as exc:  # disk full, ...: reported, and recording stops
                    self._error = exc

    def finish(self) -> None:
        """Write everything queued, then stop the writer thread."""
        self._queue.put(None)
        self._thread.join()


def _graph_types(node: Node) -> dict[str, list[str]]:
    return dict(node.get_topic_names_and_types())


def _wanted(options: RecordOptions, graph: dict[str, list[str]]) -> dict[str, list[str]]:
    """Topic -> types of what to record among the topics now on the graph."""
    if options.all_topics:
        names = list(graph)
    elif options.regex is not None:
        names = [t for t in graph if re.search(options.regex, t)]
    else:
        names = [t for t in options.topics if t in graph]
    return {name: graph[name] for name in names}


def _discover(node: Node, options: RecordOptions, stop: threading.Event) -> dict[str, list[str]]:
    """Wait until every explicitly named topic is on the graph; raise ``UserError`` after the timeout."""
    deadline = time.monotonic() + options.discovery_timeout_s
    while True:
        graph = _graph_types(node)
        chosen = _wanted(options, graph)
        missing = [t for t in options.topics if t not in chosen]
        if not missing or stop.is_set():
            return chosen
        if time.monotonic() > deadline:
            raise UserError(f"topic {', '.join(missing)} not found on the ROS graph after "
                            f"{options.discovery_timeout_s:g} s (is its publisher running, same ROS_DOMAIN_ID?)")
        time.sleep(0.05)


def _dynamic(options: RecordOptions) -> bool:
    """Whether topics are chosen by pattern (and picked up when they appear) rather than by name."""
    return options.all_topics or options.regex is not None


def _check_options(options: RecordOptions) -> None:
    if not options.topics and not options.all_topics and options.regex is None:
        raise UserError("name at least one topic, or use --all or --regex")
    if options.regex is not None:
        try:
            re.compile(options.regex)
        except re.error as exc:
            raise UserError(f"bad --regex {options.regex!r}: {exc}") from None


def record(out: str | Path, options: RecordOptions) -> RecordSummary:
    """Record into the new bag ``out`` until a signal, ``duration_s`` or ``max_messages``."""
    _check_options(options)
    if Path(out).exists():  # before waiting for topics, not after
        raise UserError(f"output bag {out} already exists")
    summary = RecordSummary()
    with ros_node("mono3d_record") as node, stop_on_signals() as stop:
        found = _discover(node, options, stop)
        if stop.is_set():
            summary.stopped_by = "signal before recording started"
            return summary
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        with BagWriter(out, storage=options.storage) as writer:
            recording = _Recording(node, writer, summary)
            try:
                recording.subscribe_all(found, strict=not _dynamic(options))
                summary.stopped_by = _spin(executor, node, recording, options, stop)
                if summary.stopped_by != "max messages":
                    _drain(executor, summary)
            finally:
                recording.finish()
                summary.written = dict(writer.counts)
            if recording.error is not None:
                raise UserError(f"writing {out} failed: {recording.error}")
    return summary


def _spin(executor: SingleThreadedExecutor, node: Node, recording: _Recording, options: RecordOptions,
          stop: threading.Event) -> str:
    """Receive until something says stop; returns what did."""
    start = time.monotonic()
    next_discovery = start + _REDISCOVER_S
    dynamic = _dynamic(options)
    while True:
        if stop.is_set():
            return "signal"
        if recording.error is not None:
            return "write error"
        if options.duration_s is not None and time.monotonic() - start >= options.duration_s:
            return "duration"
        if options.max_messages is not None and sum(recording.summary.received.values()) >= options.max_messages:
            return "max messages"
        executor.spin_once(timeout_sec=0.05)
        if dynamic and time.monotonic() >= next_discovery:
            recording.subscribe_all(_wanted(options, _graph_types(node)), strict=False)
            next_discovery = time.monotonic() + _REDISCOVER_S


def _drain(executor: SingleThreadedExecutor, summary: RecordSummary) -> None:
    """Take the messages DDS already delivered, so a stop right after the publisher finished loses none.

    These are acknowledged to a reliable publisher already, so leaving them would lose them silently."""
    deadline = time.monotonic() + _DRAIN_MAX_S
    quiet_since = time.monotonic()
    seen = sum(summary.received.values())
    while time.monotonic() < deadline and time.monotonic() - quiet_since < _DRAIN_QUIET_S:
        executor.spin_once(timeout_sec=0.01)
        now_seen = sum(summary.received.values())
        if now_seen != seen:
            seen, quiet_since = now_seen, time.monotonic()
