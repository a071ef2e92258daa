"""The set-up's generated interface: tf2_msgs/TFMessage (scripts/build_interfaces.sh).

tf2_msgs has no wheel, so the set-up generates it into the venv. These tests
check what the cell's /tf and /tf_static need from it: it is the standard
type (same definition, same RIHS01 type hash as the stored Jazzy definition
that the independent ``rosbags`` library ships), it loads in a process started
from the venv with nothing sourced, and TFMessages cross between two real
processes over DDS with the contract's QoS (reliable depth 100 for /tf,
latched for /tf_static).
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import pytest
from conftest import ROOT, wait_for

PREFIX = Path(sys.prefix)

# The child echoes /tf to /tf_echo after a decode/encode through its own type
# support, and latches one /tf_static transform at start-up.
ECHO_NODE = r"""
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage

rclpy.init()
node = rclpy.create_node("tf_echo_child")
reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
echo = node.create_publisher(TFMessage, "/tf_echo", reliable)
static = node.create_publisher(TFMessage, "/tf_static", latched)
t = TransformStamped()
t.header.frame_id = "robot2_tool0"
t.child_frame_id = "probe"
t.header.stamp.sec = 12
t.header.stamp.nanosec = 345
t.transform.translation.z = 0.25
t.transform.rotation.x = 0.5
t.transform.rotation.y = -0.5
t.transform.rotation.z = 0.5
t.transform.rotation.w = 0.5
static.publish(TFMessage(transforms=[t]))

def on_tf(msg):
    out = TFMessage()
    for tr in msg.transforms:
        tr.header.frame_id = "echo/" + tr.header.frame_id
        out.transforms.append(tr)
    echo.publish(out)

node.create_subscription(TFMessage, "/tf", on_tf, reliable)
print("ready", flush=True)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
"""


def _bare_env(ros_env: dict[str, str]) -> dict[str, str]:
    """The test domain, but none of the paths a user would otherwise have to source."""
    env = dict(ros_env)
    for var in (
        "LD_LIBRARY_PATH",
        "PYTHONPATH",
        "AMENT_PREFIX_PATH",
        "CMAKE_PREFIX_PATH",
        "_ROS_WHEELS_BOOTSTRAP_COMPLETE",
    ):
        env.pop(var, None)
    return env


def test_setup_is_up_to_date_and_second_run_does_nothing() -> None:
    """`make test` ran the set-up just before: every step's stamp must now match its inputs."""
    env = dict(os.environ, ITASC_VENV=sys.prefix)
    out = subprocess.run(
        ["bash", str(ROOT / "scripts" / "setup_env.sh"), "--check"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert (Path(sysconfig.get_paths()["purelib"]) / "itasc_venv.pth").read_text() == (
        ROOT / "scripts" / "itasc_venv.pth"
    ).read_text()


def test_tf2_msgs_installed_into_the_venv_prefix() -> None:
    site = Path(sysconfig.get_paths()["purelib"])
    assert (site / "tf2_msgs" / "msg" / "_tf_message.py").is_file()
    for suffix in (
        "rosidl_generator_c",
        "rosidl_typesupport_c",
        "rosidl_typesupport_fastrtps_c",
        "rosidl_typesupport_introspection_c",
        "rosidl_generator_py",
    ):
        assert (PREFIX / "lib" / f"libtf2_msgs__{suffix}.so").is_file(), suffix
    assert (PREFIX / "share" / "ament_index" / "resource_index" / "packages" / "tf2_msgs").is_file()
    # The bag recorder builds its ros2msg schema from this file.
    definition = (PREFIX / "share" / "tf2_msgs" / "msg" / "TFMessage.msg").read_text()
    assert definition.split() == ["geometry_msgs/TransformStamped[]", "transforms"]
    assert (ROOT / "interfaces" / "tf2_msgs" / "msg" / "TFMessage.msg").read_text() == definition


def test_tf2_msgs_has_the_standard_type_hash() -> None:
    import json

    from rosbags.typesys import Stores, get_typestore

    generated = json.loads((PREFIX / "share" / "tf2_msgs" / "msg" / "TFMessage.json").read_text())
    hashes = {h["type_name"]: h["hash_string"] for h in generated["type_hashes"]}
    standard = get_typestore(Stores.ROS2_JAZZY).hash_rihs01("tf2_msgs/msg/TFMessage")
    assert hashes["tf2_msgs/msg/TFMessage"] == standard


def test_bare_venv_python_loads_tf2_msgs_and_ament_index(ros_env: dict[str, str]) -> None:
    """Nothing sourced: the venv's own start-up finds the libraries and the ament prefix."""
    probe = (
        "from rclpy.serialization import serialize_message, deserialize_message\n"
        "from tf2_msgs.msg import TFMessage\n"
        "from geometry_msgs.msg import TransformStamped\n"
        "from ament_index_python.packages import get_package_share_directory\n"
        "m = TFMessage(transforms=[TransformStamped(child_frame_id='camera2_optical_frame')])\n"
        "assert deserialize_message(serialize_message(m), TFMessage) == m\n"
        "print(get_package_share_directory('tf2_msgs'))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], env=_bare_env(ros_env), capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.strip()) == PREFIX / "share" / "tf2_msgs"


@pytest.mark.ros
def test_tfmessage_round_trips_between_processes(launch, ros_env: dict[str, str]) -> None:
    import rclpy
    from geometry_msgs.msg import TransformStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from rosbags.typesys import Stores, get_typestore
    from tf2_msgs.msg import TFMessage

    child = launch([sys.executable, "-c", ECHO_NODE], name="tf_echo_child", env=_bare_env(ros_env))
    wait_for(lambda: "ready" in child.log(), 60, what="the echo child to start", needs=(child,))
    assert child.alive(), child.log()

    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("tf_round_trip_test", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        echoed: list[TFMessage] = []
        static: list[TFMessage] = []
        raw_echo: list[bytes] = []
        node.create_subscription(TFMessage, "/tf_echo", echoed.append, reliable)
        node.create_subscription(TFMessage, "/tf_echo", raw_echo.append, reliable, raw=True)
        # Subscribed after the child published: only a latched topic delivers this.
        node.create_subscription(TFMessage, "/tf_static", static.append, latched)
        pub = node.create_publisher(TFMessage, "/tf", reliable)

        sent = TFMessage()
        for i, (parent, child_frame) in enumerate(
            [("world", "robot1_base_link"), ("robot1_tool0", "workpiece"), ("robot2_tool0", "ft_sensor")]
        ):
            t = TransformStamped()
            t.header.frame_id = parent
            t.child_frame_id = child_frame
            t.header.stamp.sec = 100 + i
            t.header.stamp.nanosec = 999_999_999 - i
            t.transform.translation.x = 1.5 + i
            t.transform.translation.y = -0.25 * i
            t.transform.translation.z = 1e-9 * (i + 1)
            t.transform.rotation.z = 0.6
            t.transform.rotation.w = 0.8
            sent.transforms.append(t)

        def spin_until(pred, timeout: float, what: str) -> None:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and not pred():
                executor.spin_once(timeout_sec=0.05)
            assert pred(), f"timed out waiting for {what}; child log:\n{child.log()}"

        spin_until(lambda: pub.get_subscription_count() > 0, 30, "the child's /tf subscription")
        # Reliable and matched, but the first message can still race discovery of
        # the echo publisher: resend until echoed.
        last = 0.0
        deadline = time.monotonic() + 30
        while not echoed and time.monotonic() < deadline:
            if time.monotonic() - last > 0.5:
                pub.publish(sent)
                last = time.monotonic()
            executor.spin_once(timeout_sec=0.05)
        spin_until(lambda: bool(echoed) and bool(raw_echo) and bool(static), 30, "/tf_echo and /tf_static")

        got = echoed[0]
        assert len(got.transforms) == len(sent.transforms)
        for a, b in zip(got.transforms, sent.transforms, strict=True):
            assert a.header.frame_id == "echo/" + b.header.frame_id
            assert a.child_frame_id == b.child_frame_id
            assert a.header.stamp == b.header.stamp
            assert a.transform == b.transform
        assert deserialize_message(raw_echo[0], TFMessage) == got

        (probe,) = static[0].transforms
        assert (probe.header.frame_id, probe.child_frame_id) == ("robot2_tool0", "probe")
        assert probe.transform.translation.z == 0.25
        assert (probe.header.stamp.sec, probe.header.stamp.nanosec) == (12, 345)

        # What the graph advertises: the standard type name and hash, from the child.
        standard = get_typestore(Stores.ROS2_JAZZY).hash_rihs01("tf2_msgs/msg/TFMessage")
        infos = node.get_publishers_info_by_topic("/tf_echo")
        assert [i.topic_type for i in infos] == ["tf2_msgs/msg/TFMessage"]
        assert str(infos[0].topic_type_hash) == standard
    finally:
        rclpy.shutdown(context=context)
    assert child.alive(), child.log()
