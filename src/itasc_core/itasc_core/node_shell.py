"""What every node shell of the project shares: the contract's QoS profiles, splitting ``--ros-args``,
throttled warnings and the ``main()`` around a node."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from typing import Any


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """``(own, ros)``: the program's own options, and the ROS arguments (``--ros-args`` up to ``--`` or the
    end, each part with its ``--ros-args``), as rcl reads them."""
    own: list[str] = []
    ros: list[str] = []
    in_ros = False
    for a in argv:
        if a == "--ros-args":
            in_ros = True
            ros.append(a)
        elif in_ros and a == "--":
            in_ros = False
        elif in_ros:
            ros.append(a)
        else:
            own.append(a)
    return own, ros


def qos(kind: str, depth: int | None = None):
    """The contract's QoS profile ``kind``: ``sensor`` (best effort, depth 5), ``sensor_queue`` (best effort,
    depth 100: a node that drains every reading at its step), ``reliable`` (depth 10), ``latched``
    (reliable, transient local, depth 1)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    best, rel = ReliabilityPolicy.BEST_EFFORT, ReliabilityPolicy.RELIABLE
    kinds = {"sensor": (5, best, DurabilityPolicy.VOLATILE), "sensor_queue": (100, best, DurabilityPolicy.VOLATILE),
             "reliable": (10, rel, DurabilityPolicy.VOLATILE), "latched": (1, rel, DurabilityPolicy.TRANSIENT_LOCAL)}
    if kind not in kinds:
        raise ValueError(f"QoS kind must be one of {sorted(kinds)}, got {kind!r}")
    d, reliability, durability = kinds[kind]
    return QoSProfile(depth=d if depth is None else depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=reliability, durability=durability)


def overridable():
    """ROS 2's ``qos_overrides.<topic>.*`` parameters for a stream whose QoS a cell may need to change."""
    from rclpy.qos import QoSPolicyKind
    from rclpy.qos_overriding_options import QoSOverridingOptions

    return QoSOverridingOptions([QoSPolicyKind.RELIABILITY, QoSPolicyKind.DURABILITY, QoSPolicyKind.HISTORY,
                                 QoSPolicyKind.DEPTH])


class Throttle:
    """Warnings at most once per ``period`` [s of wall clock] per key, every occurrence counted."""

    def __init__(self, logger: Any, period: float = 1.0) -> None:
        self.logger = logger
        self.period = period
        self.counts: dict[str, int] = {}
        self._last: dict[str, float] = {}

    def warn(self, key: str, text: str) -> None:
        self.counts[key] = self.counts.get(key, 0) + 1
        now = time.monotonic()
        if now - self._last.get(key, -math.inf) >= self.period:
            self._last[key] = now
            self.logger.warning(text)


def run(make_node: Callable[[], Any], argv: list[str] | None = None,
        parser: argparse.ArgumentParser | None = None) -> int:
    """``main()`` of a node: parse its own options with ``parser``, init rclpy with the ROS arguments, spin
    the node ``make_node()`` returns until Ctrl-C or shutdown, and leave cleanly. A ``SystemExit`` with a
    message while the node is made (a configuration error) prints it and returns 2, without a traceback."""
    argv = list(sys.argv[1:] if argv is None else argv)
    own, ros = split_ros_args(argv)
    if parser is not None:
        parser.parse_args(own)
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=[sys.argv[0], *ros])
    node = None
    try:
        try:
            node = make_node()
        except SystemExit as e:
            if isinstance(e.code, str):
                print(e.code, file=sys.stderr)
                return 2
            raise
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # Ctrl-C while a message is being taken tears rclpy's wait set down under it: an error only while
        # the context is still up
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            shutdown = getattr(node, "shutdown", None)
            if shutdown is not None:
                shutdown()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
