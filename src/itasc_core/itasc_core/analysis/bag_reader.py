"""Decoded messages of a recorded run, for evaluation (no rclpy: the schemas travel in the bag)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap_ros2.reader import read_ros2_messages


@dataclass(frozen=True)
class BagMessage:
    topic: str
    stamp: float  # header stamp (a TFMessage's first transform's) if any, else the log time (s)
    log_time: float
    msg: Any


def mcap_files(bag: Path) -> list[Path]:
    """The ``.mcap`` files of a bag directory (split bags in order) or the file itself."""
    bag = Path(bag)
    if bag.is_file():
        return [bag]
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise FileNotFoundError(f"{bag}: no .mcap file in the bag directory")
    return files


def read_messages(bag: Path, topics: Iterable[str]) -> Iterator[BagMessage]:
    """Messages of ``topics`` in log-time order across the bag's files."""
    wanted = list(topics)
    for path in mcap_files(bag):
        for m in read_ros2_messages(str(path), topics=wanted):
            log_time = m.log_time_ns * 1e-9
            header = getattr(m.ros_msg, "header", None)
            if header is None and getattr(m.ros_msg, "transforms", None):
                header = m.ros_msg.transforms[0].header  # tf2_msgs/TFMessage: stamps are per transform
            stamp = log_time if header is None else header.stamp.sec + 1e-9 * header.stamp.nanosec
            yield BagMessage(m.channel.topic, stamp, log_time, m.ros_msg)
