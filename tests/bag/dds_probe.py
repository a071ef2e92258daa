"""A probe node and bag helpers shared by the record/play tests over DDS (tests/bag/test_bag_dds*.py)."""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from itasc_core.bag.qos import QosProfile
from itasc_core.bag.storage import BagWriter

sys.path.insert(0, str(Path(__file__).parent))
from contract_messages import cdr_bytes  # noqa: E402

VENV_BIN = Path(sys.executable).parent


class Probe:
    """An rclpy node in the test process, spun in a thread; collects raw messages with arrival times and
    the publishers' source timestamps."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.rclpy = rclpy
        rclpy.init()
        self.node = Node(f"bag_test_probe_{os.getpid()}")
        self.received: dict[str, list[tuple[int, bytes]]] = {}
        self.sources: dict[str, list[int]] = {}
        self.lock = threading.Lock()
        self.subscribed: set[str] = set()
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def subscribe(self, topic: str, cls, qos) -> None:
        if topic in self.subscribed:
            return  # one subscription per topic across the module's tests
        self.subscribed.add(topic)

        def cb(data: bytes, info) -> None:
            t = time.monotonic_ns()
            with self.lock:
                self.received.setdefault(topic, []).append((t, bytes(data)))
                self.sources.setdefault(topic, []).append(int(info["source_timestamp"]))

        self.node.create_subscription(cls, topic, cb, qos, raw=True)

    def get(self, topic: str) -> list[tuple[int, bytes]]:
        with self.lock:
            return list(self.received.get(topic, []))

    def source_stamps(self, topic: str) -> np.ndarray:
        """When the publisher wrote each message [ns, its system clock], in arrival order."""
        with self.lock:
            return np.array(self.sources.get(topic, []), dtype=np.int64)

    def count(self, topic: str) -> int:
        with self.lock:
            return len(self.received.get(topic, []))

    def clear(self) -> None:
        with self.lock:
            self.received.clear()
            self.sources.clear()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def open_probe() -> Iterator[Probe]:
    """A :class:`Probe`, closed when the generator is: the body of a test module's ``probe`` fixture."""
    p = Probe()
    yield p
    p.close()


def same_payloads(wire: list[bytes], stored: list[bytes]) -> bool:
    """Replayed bytes equal the stored ones, up to the middleware's padding to 4-byte alignment.

    The stored test input is rosbags' CDR (no trailing padding); Fast DDS pads
    a published payload to a multiple of 4 bytes with zeros.
    """
    if len(wire) != len(stored):
        return False
    for w, s in zip(wire, stored, strict=True):
        if len(w) < len(s):
            w, s = s, w
        if not (w.startswith(s) and len(w) - len(s) < 4 and not any(w[len(s):])):
            return False
    return True


def record_cmd(out: Path, *args: str) -> list[str]:
    return [str(VENV_BIN / "itasc-record"), "-o", str(out), *args]


def timing_bag(path: Path, intervals_ms: list[float], topic: str = "/bag_test/timing") -> list[int]:
    """A bag with one String per interval; returns the log times (ns)."""
    w = BagWriter(path)
    w.add_topic(topic, "std_msgs/msg/String", [QosProfile(depth=10)])
    t = 1_700_000_000_000_000_000
    times = []
    for i, dt in enumerate([0.0, *intervals_ms]):
        t += int(dt * 1e6)
        w.write(topic, cdr_bytes("std_msgs/msg/String", i), t, t)
        times.append(t)
    w.close()
    return times


