"""Command-line helpers shared by the project's executables."""

from __future__ import annotations

import argparse
import sys


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """``(own, ros)``: the program's own options, and what follows ``--ros-args`` (for rclpy).

    ``ros2 run PKG EXE --ros-args -p x:=1`` hands both to one program; only the
    part before ``--ros-args`` is the program's to parse, so an unknown option
    there is a mistake to report rather than a ROS argument.
    """
    if "--ros-args" not in argv:
        return list(argv), []
    i = argv.index("--ros-args")
    return list(argv[:i]), list(argv[i + 1:])


def parse_with_ros_args(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> argparse.Namespace:
    """Parse the program's own options (``argv`` default: ``sys.argv[1:]``); ``args.ros_args`` holds the rest."""
    own, ros = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    args = parser.parse_args(own)
    args.ros_args = ros
    return args
