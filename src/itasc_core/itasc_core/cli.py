"""Command-line helpers shared by the project's executables."""

from __future__ import annotations

import argparse
import sys

from itasc_core.nodes.shell import split_ros_args

__all__ = ["parse_with_ros_args", "split_ros_args"]


def parse_with_ros_args(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> argparse.Namespace:
    """Parse the program's own options (``argv`` default: ``sys.argv[1:]``); ``args.ros_args`` holds the rest."""
    own, ros = split_ros_args(list(sys.argv[1:] if argv is None else argv))
    args = parser.parse_args(own)
    args.ros_args = ros
    return args
