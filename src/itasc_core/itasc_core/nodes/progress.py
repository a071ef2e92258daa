"""The experiment launcher's view of the running graph: readiness and a progress line."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

import rclpy
from geometry_msgs.msg import PoseArray, WrenchStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

# the latest message of each stream is all a line a second needs (see ProgressMonitor.poll)
SENSOR_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
LATEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


class ProgressMonitor:
    """Watches /clock, the contact force, the tracked people and the arc length done."""

    def __init__(self, ready_topics: Sequence[str]):
        self._own_context = not rclpy.ok()
        if self._own_context:
            rclpy.init(args=[])
        self.node = rclpy.create_node("itasc_experiment_monitor")
        self.ready_topics = list(ready_topics)
        self.sim_time: float | None = None
        self.force: float | None = None
        self.people: int | None = None
        self.arc_length: float | None = None
        self._s_index: int | None = None
        self.node.create_subscription(Clock, "/clock", self._on_clock, SENSOR_QOS)
        self.node.create_subscription(WrenchStamped, "/ft_sensor/wrench", self._on_wrench, SENSOR_QOS)
        self.node.create_subscription(PoseArray, "/people/poses", self._on_people, LATEST)
        self.node.create_subscription(Float64MultiArray, "/itasc/outputs", self._on_outputs, LATEST)

    def _on_clock(self, msg: Clock) -> None:
        self.sim_time = msg.clock.sec + 1e-9 * msg.clock.nanosec

    def _on_wrench(self, msg: WrenchStamped) -> None:
        self.force = math.hypot(msg.wrench.force.x, msg.wrench.force.y)

    def _on_people(self, msg: PoseArray) -> None:
        self.people = len(msg.poses)

    def _on_outputs(self, msg: Float64MultiArray) -> None:
        if self._s_index is None and msg.layout.dim:
            labels = msg.layout.dim[0].label.split(",")
            self._s_index = labels.index("y2") if "y2" in labels else -1  # y2 = s, the arc length done
        if self._s_index is not None and 0 <= self._s_index < len(msg.data):
            self.arc_length = msg.data[self._s_index]

    def missing(self) -> list[str]:
        present = {name for name, _ in self.node.get_topic_names_and_types()}
        return [t for t in self.ready_topics if t not in present]

    def ready(self) -> bool:
        return not self.missing()

    def spin_once(self, timeout: float) -> None:
        rclpy.spin_once(self.node, timeout_sec=timeout)

    def poll(self, period: float) -> None:
        """Sleep ``period`` s, then take what is there: the latest message of each stream.

        Taking every message of its three 250 Hz streams as it came cost the launcher a sixth of a core
        (measured with top in a real-time run on 2 cores), taken from the nodes whose timing is tested.
        """
        time.sleep(period)
        for _ in range(8):  # four streams, one message each at most; the rest is spare
            rclpy.spin_once(self.node, timeout_sec=0.0)

    def status_line(self) -> str:
        def fmt(v: float | int | None, f: str) -> str:
            return "-" if v is None else format(v, f)

        return (f"sim t {fmt(self.sim_time, '.1f')} s | arc {fmt(self.arc_length, '.3f')} m | "
                f"contact force {fmt(self.force, '.1f')} N | people tracked {fmt(self.people, 'd')}")

    def close(self) -> None:
        self.node.destroy_node()
        if self._own_context and rclpy.ok():
            rclpy.shutdown()
