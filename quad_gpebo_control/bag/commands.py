"""``quad-gpebo bag info|repair`` and ``quad-gpebo play``: thin CLI wrappers of the bag tools."""

from __future__ import annotations

import argparse
from pathlib import Path

from .reader import bag_info
from .repair import repair_bag

__all__ = ["add_bag_arguments", "run_bag", "add_play_arguments", "run_play"]


def add_bag_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_command", required=True, metavar="ACTION")
    info = sub.add_parser("info", help="topics, types, counts and duration (like ros2 bag info)")
    info.add_argument("bag", type=Path)
    repair = sub.add_parser("repair", help="rebuild a readable bag from what reached the disk (after SIGKILL)")
    repair.add_argument("bag", type=Path)
    repair.add_argument("--force", action="store_true", help="rebuild even if the bag opens")


def run_bag(args) -> int:
    if args.bag_command == "info":
        print(bag_info(args.bag))
    else:
        print(repair_bag(args.bag, force=args.force))
    return 0


def add_play_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", type=Path)
    parser.add_argument("--rate", type=float, default=1.0, help="playback rate factor (2 = twice as fast)")
    parser.add_argument("--start-offset", type=float, default=0.0, help="seconds into the bag to start at")
    parser.add_argument("--topics", nargs="+", default=None, help="only these topics")
    parser.add_argument("--loop", action="store_true")
    parser.add_argument("--clock", action="store_true", help="publish /clock from the bag's timeline")
    parser.add_argument("--wait-for-subscribers", action="store_true",
                        help="start once every topic has a subscriber")


def run_play(args) -> int:
    from .player_node import main as player_main

    ros_args = ["--ros-args", "-p", f"bag_path:={args.bag}", "-p", f"rate:={args.rate}",
                "-p", f"start_offset:={args.start_offset}", "-p", f"loop:={str(args.loop).lower()}",
                "-p", f"publish_clock:={str(args.clock).lower()}",
                "-p", f"wait_for_subscribers:={str(args.wait_for_subscribers).lower()}"]
    if args.topics:
        ros_args += ["-p", "topics:=[" + ",".join(f"'{t}'" for t in args.topics) + "]"]
    return player_main(["player"] + ros_args)
