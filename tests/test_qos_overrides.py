"""ROS 2's standard qos_overrides parameters reach the nodes' endpoints, seen from the DDS graph.

The replay tests rely on them (a reliable, transient-local /scan into the tracker, ...), and a real
cell uses them where its drivers offer other QoS than the contract's defaults.
"""

from __future__ import annotations

import pytest
from conftest import CONFIG, VENV_BIN, wait_for

pytestmark = pytest.mark.ros

# node command, an endpoint it lets override (topic, publisher|subscription)
NODES = [
    ([str(VENV_BIN / "itasc-people-tracker")], "/scan", "subscription"),
    ([str(VENV_BIN / "itasc-people-tracker")], "/people/poses", "publisher"),
    ([str(VENV_BIN / "itasc-contour-estimator"), "--ros-args", "--params-file", str(CONFIG / "vision.yaml")],
     "/camera2/image_raw", "subscription"),
    ([str(VENV_BIN / "itasc-solver"), "--ros-args", "--params-file", str(CONFIG / "solver.yaml")],
     "/ft_sensor/wrench", "subscription"),
    ([str(VENV_BIN / "itasc-solver"), "--ros-args", "--params-file", str(CONFIG / "solver.yaml")],
     "/joint_velocity_controller/commands", "publisher"),
]


def test_qos_override_parameters_change_the_endpoints(launch):
    import rclpy
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    # one process per node, each overriding all its listed endpoints
    commands: dict[tuple[str, ...], list[tuple[str, str]]] = {}
    for cmd, topic, end in NODES:
        commands.setdefault(tuple(cmd), []).append((topic, end))
    for i, (cmd, endpoints) in enumerate(commands.items()):
        args = list(cmd) + ([] if "--ros-args" in cmd else ["--ros-args"])
        for topic, end in endpoints:
            args += ["-p", f"qos_overrides.{topic}.{end}.reliability:=reliable",
                     "-p", f"qos_overrides.{topic}.{end}.durability:=transient_local"]
        launch(args, name=f"node_{i}")

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    probe = rclpy.create_node("qos_probe", context=ctx)
    try:
        def endpoints(topic: str, end: str):
            get = probe.get_subscriptions_info_by_topic if end == "subscription" else probe.get_publishers_info_by_topic
            return [e for e in get(topic) if e.node_name != "qos_probe"]

        for _cmd, topic, end in NODES:
            wait_for(lambda t=topic, e=end: endpoints(t, e), timeout=90, what=f"the {end} of {topic}")
            (info,) = endpoints(topic, end)
            assert info.qos_profile.reliability == ReliabilityPolicy.RELIABLE, (topic, end, info.qos_profile)
            assert info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL, (topic, end, info.qos_profile)
    finally:
        probe.destroy_node()
        rclpy.shutdown(context=ctx)
