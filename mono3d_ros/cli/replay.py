"""``mono3d replay BAG``: publish a rosbag2 (MCAP or sqlite3) onto live topics (see docs/bag_tools.md)."""
from __future__ import annotations

import argparse

from mono3d_ros.bag.reader import BagReader
from mono3d_ros.bag.replay import ReplayOptions, parse_remaps, replay


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="rosbag2 directory, or a .mcap / .db3 file")
    parser.add_argument("--info", action="store_true", help="only list the bag's topics, types, counts and QoS")
    parser.add_argument("--rate", type=float, default=1.0,
                        help="playback speed: 1 = real time, 0 = as fast as possible")
    parser.add_argument("--loop", action="store_true", help="start again at the end until interrupted")
    parser.add_argument("--clock", action="store_true", help="publish /clock at bag time (for use_sim_time)")
    parser.add_argument("--topics", nargs="+", default=[], metavar="TOPIC", help="replay only these topics")
    parser.add_argument("--remap", nargs="+", default=[], metavar="FROM:=TO", help="publish FROM under the name TO")
    parser.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                        help="skip the first S seconds of the bag")
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="replay only S seconds")
    parser.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                        help="before sending, wait until every topic (and /clock with --clock) has N subscribers")
    parser.add_argument("--wait-timeout", type=float, default=30.0, metavar="S",
                        help="give up waiting for subscribers after S seconds (error)")
    progress = parser.add_mutually_exclusive_group()
    progress.add_argument("--progress", dest="progress", action="store_true", default=None,
                          help="show the progress bar even when stderr is not a terminal")
    progress.add_argument("--no-progress", dest="progress", action="store_false", help="never show it")


def run(args: argparse.Namespace) -> int:
    if args.info:
        with BagReader(args.bag) as reader:
            print("\n".join(reader.describe()))
        return 0
    summary = replay(args.bag, ReplayOptions(
        rate=args.rate, loop=args.loop, clock=args.clock, topics=args.topics, remap=parse_remaps(args.remap),
        start_offset_s=args.start_offset, duration_s=args.duration,
        wait_for_subscribers=args.wait_for_subscribers, wait_timeout_s=args.wait_timeout,
        progress=args.progress))
    print("\n".join(summary.lines()))
    return 0
