"""A test node that plays malformed messages into a real node process over DDS and reads its /diagnostics.

The fault tests of the tracker, the vision node and the sim bridge use it: each row (the key the node
counts the fault under, a topic, a function making the message) is published three times; the node
must count all three under ``warnings.<key>`` on ``/diagnostics`` and log the fault once.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

#: each malformed message is published this often, within a fraction of a second: counted this often,
#: logged once
REPEATS = 3


@dataclass
class Row:
    """One fault: the node's key for it, the topic it comes on and a function making the message."""

    key: str
    topic: str
    make: Callable[[], Any]


class FaultPlayer:
    """Publishes a node's inputs and keeps the last /diagnostics values of its status, in its own context."""

    def __init__(self, status_name: str, publishers: dict[str, tuple[type, str]]):
        """``status_name``: the node's DiagnosticStatus name whose values :attr:`diagnostics` keeps;
        ``publishers``: ``topic -> (message type, QoS kind)`` of the node's inputs (:meth:`publisher`)."""
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor

        self.status_name = status_name
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("fault_player", context=self.context)
        self.pub: dict[str, Any] = {}
        self.diagnostics: dict[str, str] = {}
        self.n_diagnostics = 0
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spin = threading.Thread(target=self.executor.spin, daemon=True)
        self._spin.start()
        self.lock = threading.Lock()
        for topic, (msg_type, kind) in publishers.items():
            self.publisher(topic, msg_type, kind)
        self._streaming = threading.Event()
        self._stop = threading.Event()
        self._stream: threading.Thread | None = None

    def stream(self, send_good: Callable[[], None], period: float) -> None:
        """Call ``send_good()`` every ``period`` s in a thread of its own (a sensor's good messages), except
        while :meth:`play` sends a row: a good message in between would make a refused stamp look good."""
        def loop() -> None:
            while not self._stop.is_set():
                if self._streaming.is_set():
                    send_good()
                time.sleep(period)

        self._streaming.set()
        self._stream = threading.Thread(target=loop, daemon=True)
        self._stream.start()

    def _on_diag(self, msg: Any) -> None:
        for st in msg.status:
            if st.name == self.status_name:
                self.diagnostics = {kv.key: kv.value for kv in st.values}
                self.n_diagnostics += 1

    def publisher(self, topic: str, msg_type: type, kind: str = "reliable") -> Any:
        """A publisher on ``topic`` with the contract's QoS ``kind`` (``sensor``, ``reliable``, ``latched``)."""
        from itasc_core.nodes.shell import qos

        self.pub[topic] = self.node.create_publisher(msg_type, topic, qos(kind))
        return self.pub[topic]

    def send(self, topic: str, msg: Any) -> None:
        with self.lock:
            self.pub[topic].publish(msg)

    def play(self, rows: list[Row], before: Callable[[Row], None] | None = None) -> None:
        """Publish each row's message :data:`REPEATS` times, 20 ms apart, the :meth:`stream` paused;
        ``before(row)`` runs first (e.g. to send the good message a duplicate repeats)."""
        for row in rows:
            self._streaming.clear()
            time.sleep(0.15)
            if before is not None:
                before(row)
            for _ in range(REPEATS):
                self.send(row.topic, row.make())
                time.sleep(0.02)
            if self._stream is not None:
                self._streaming.set()

    def missing_counts(self, rows: list[Row]) -> dict[str, tuple[int, int]]:
        """``key -> (expected, counted)`` for each key counted less often than its rows were sent."""
        out = {}
        for key in {r.key for r in rows}:
            expected = REPEATS * sum(1 for r in rows if r.key == key)
            counted = int(self.diagnostics.get(f"warnings.{key}", 0))
            if counted < expected:
                out[key] = (expected, counted)
        return out

    def wait_counted(self, rows: list[Row], needs: tuple = ()) -> None:
        """Wait (10 s at most) for two more /diagnostics and every row counted :data:`REPEATS` times."""
        from conftest import wait_for

        n0 = self.n_diagnostics
        wait_for(lambda: self.n_diagnostics >= n0 + 2 and not self.missing_counts(rows), 10,
                 what=f"every fault counted: {self.missing_counts(rows)}", needs=needs)

    def close(self) -> None:
        self._stop.set()
        if self._stream is not None:
            self._stream.join(timeout=2)
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def stamp_msg(t: float) -> Any:
    """A builtin_interfaces/Time of ``t`` seconds."""
    from builtin_interfaces.msg import Time

    sec = int(t // 1)
    return Time(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def point(x: float, y: float, frame: str, stamp: float = 0.0) -> Any:
    """A geometry_msgs/PointStamped (x, y, 0) in ``frame``, stamped ``stamp`` s."""
    from geometry_msgs.msg import PointStamped

    m = PointStamped()
    m.header.stamp = stamp_msg(stamp)
    m.header.frame_id = frame
    m.point.x, m.point.y = x, y
    return m
