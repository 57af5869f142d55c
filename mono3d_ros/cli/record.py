"""``mono3d record -o OUT TOPIC...``: record live topics into an MCAP rosbag2 (see docs/bag_tools.md)."""
from __future__ import annotations

import argparse
from pathlib import Path

from mono3d_ros.bag.record import RecordOptions, record


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record (waited for on the graph)")
    parser.add_argument("-o", "--output", type=Path, required=True, help="new bag directory to create")
    parser.add_argument("--all", dest="all_topics", action="store_true", help="record every topic, also later ones")
    parser.add_argument("--regex", default=None, help="record every topic whose name matches this regex")
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    parser.add_argument("--max-messages", type=int, default=None, metavar="N",
                        help="stop after N messages (all topics together)")
    parser.add_argument("--discovery-timeout", type=float, default=10.0, metavar="S",
                        help="error if a named topic is not on the graph after S seconds")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap", help="bag storage format")


def run(args: argparse.Namespace) -> int:
    summary = record(args.output, RecordOptions(
        topics=args.topics, all_topics=args.all_topics, regex=args.regex, duration_s=args.duration,
        max_messages=args.max_messages, discovery_timeout_s=args.discovery_timeout, storage=args.storage))
    print("\n".join(summary.lines()))
    if not summary.complete:
        print("mono3d record: some received messages were not written", flush=True)
        return 1
    return 0
