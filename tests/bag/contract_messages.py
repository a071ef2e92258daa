"""One message of every contract type (docs/design.md), varied by a counter.

Used by the bag tests and benchmarks/bags.py; run as a script it publishes them
(``python contract_messages.py RATE_HZ DURATION_S``) from its own process.
"""

from __future__ import annotations

import functools
import importlib
import math
import sys

# topic, type, QoS kind ("sensor", "reliable", "latched")
CONTRACT_TOPICS = [
    ("/joint_states", "sensor_msgs/msg/JointState", "reliable"),
    ("/joint_velocity_controller/commands", "std_msgs/msg/Float64MultiArray", "reliable"),
    ("/ft_sensor/wrench", "geometry_msgs/msg/WrenchStamped", "sensor"),
    ("/laser_distance/range", "sensor_msgs/msg/Range", "sensor"),
    ("/scan", "sensor_msgs/msg/LaserScan", "sensor"),
    ("/camera2/image_raw", "sensor_msgs/msg/Image", "sensor"),
    ("/camera2/camera_info", "sensor_msgs/msg/CameraInfo", "sensor"),
    ("/clock", "rosgraph_msgs/msg/Clock", "sensor"),
    ("/robot_description", "std_msgs/msg/String", "latched"),
    ("/tf", "tf2_msgs/msg/TFMessage", "reliable"),
    ("/people/closest", "nav_msgs/msg/Odometry", "reliable"),
    ("/people/reference_point", "geometry_msgs/msg/PointStamped", "reliable"),
    ("/people/poses", "geometry_msgs/msg/PoseArray", "reliable"),
    ("/people/markers", "visualization_msgs/msg/MarkerArray", "reliable"),
    ("/contour/tangent", "geometry_msgs/msg/Vector3Stamped", "reliable"),
    ("/contour/path", "nav_msgs/msg/Path", "reliable"),
    ("/itasc/contact", "std_msgs/msg/Bool", "latched"),
    ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "reliable"),
]


def message_class(type_name: str):
    pkg, ns, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{ns}"), name)


def available_topics() -> list[tuple[str, str, str]]:
    """The contract topics whose types import here (tf2_msgs is generated at set-up)."""
    out = []
    for topic, type_name, kind in CONTRACT_TOPICS:
        try:
            message_class(type_name)
        except (ImportError, AttributeError):
            continue
        out.append((topic, type_name, kind))
    return out


def _stamp(msg, i: int) -> None:
    if hasattr(msg, "header"):
        msg.header.stamp.sec = 1000 + i // 100
        msg.header.stamp.nanosec = (i % 100) * 10_000_000
        msg.header.frame_id = "world"


def make_message(type_name: str, i: int, image_size: tuple[int, int] = (32, 24)):
    """A filled message of ``type_name``; ``i`` makes each one different."""
    cls = message_class(type_name)
    m = cls()
    _stamp(m, i)
    short = type_name.split("/")[-1]
    if short == "JointState":
        m.name = [f"robot{r}_joint_{j}" for r in (1, 2) for j in range(1, 7)]
        m.position = [0.01 * i + k for k in range(12)]
        m.velocity = [math.sin(0.1 * i + k) for k in range(12)]
    elif short == "Float64MultiArray":
        m.data = [0.001 * i * k for k in range(12)]
    elif short == "WrenchStamped":
        m.header.frame_id = "ft_sensor"
        m.wrench.force.x, m.wrench.force.z, m.wrench.torque.y = 0.1 * i, -9.81, 0.01
    elif short == "Range":
        m.radiation_type, m.min_range, m.max_range = 1, 0.05, 1.0
        m.range = math.inf if i % 7 == 0 else 0.3 + 0.001 * i
    elif short == "LaserScan":
        m.angle_min, m.angle_max, m.angle_increment = -math.pi / 2, math.pi / 2, math.pi / 180
        m.range_min, m.range_max = 0.1, 10.0
        m.ranges = [math.inf if (k + i) % 13 == 0 else 2.0 + 0.01 * k for k in range(181)]
    elif short == "Image":
        w, h = image_size
        m.width, m.height, m.encoding, m.step = w, h, "rgb8", 3 * w
        m.data = bytes((i + k) % 256 for k in range(3 * w * h))
    elif short == "CameraInfo":
        m.width, m.height, m.distortion_model = 320, 240, "plumb_bob"
        m.k = [300.0, 0.0, 160.0, 0.0, 300.0, 120.0, 0.0, 0.0, 1.0]
        m.d = [0.0] * 5
    elif short == "Clock":
        m.clock.sec, m.clock.nanosec = 1000 + i // 100, (i % 100) * 10_000_000
    elif short == "String":
        m.data = f"<robot name='cell_{i}'/>"
    elif short == "TFMessage":
        from geometry_msgs.msg import TransformStamped

        t = TransformStamped()
        _stamp(t, i)
        t.child_frame_id = "robot1_base_link"
        t.transform.translation.x = 0.001 * i
        t.transform.rotation.w = 1.0
        m.transforms = [t]
    elif short == "Odometry":
        m.child_frame_id = f"person_{i % 3}"
        m.pose.pose.position.x = 0.01 * i
        m.pose.covariance = [0.1 * (k % 7 == 0) for k in range(36)]
        m.twist.twist.linear.y = 0.5
    elif short == "PointStamped":
        m.point.x, m.point.y = 0.01 * i, 1.0
    elif short == "PoseArray":
        from geometry_msgs.msg import Pose

        poses = []
        for k in range(1 + i % 3):
            p = Pose()
            p.position.x, p.orientation.w = float(k), 1.0
            poses.append(p)
        m.poses = poses
    elif short == "MarkerArray":
        from visualization_msgs.msg import Marker

        mk = Marker()
        _stamp(mk, i)
        mk.ns, mk.id, mk.type, mk.action = "tracks", i % 5, Marker.CYLINDER, Marker.ADD
        mk.scale.x = mk.scale.y = mk.scale.z = 0.3
        mk.color.a = 1.0
        m.markers = [mk]
    elif short == "Vector3Stamped":
        m.header.frame_id = "camera2_optical_frame"
        m.vector.x, m.vector.y, m.vector.z = 0.01 * i, 2.0, 0.9
    elif short == "Path":
        from geometry_msgs.msg import PoseStamped

        ps = []
        for k in range(4):
            p = PoseStamped()
            _stamp(p, i)
            p.pose.position.x, p.pose.position.y = float(k), float(i % 10)
            ps.append(p)
        m.poses = ps
    elif short == "Bool":
        m.data = bool(i % 2)
    elif short == "DiagnosticArray":
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        s = DiagnosticStatus()
        s.name, s.message, s.hardware_id = "bag_test", f"tick {i}", "sim"
        s.values = [KeyValue(key="rate", value=str(i))]
        m.status = [s]
    return m


def qos_for(kind: str):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    if kind == "sensor":
        return QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    if kind == "latched":
        return QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(depth=10)


def main() -> None:
    import time

    import rclpy
    from rclpy.node import Node

    rate, duration = float(sys.argv[1]), float(sys.argv[2])
    # optional: wait (at most 30 s) until every topic has this many subscribers, so that no
    # receiver misses the first messages only because its discovery was slower
    subscribers = int(sys.argv[3]) if len(sys.argv) > 3 else 0
    rclpy.init()
    node = Node("bag_test_contract_publisher")
    pubs = [(t, ty, node.create_publisher(message_class(ty), t, qos_for(kind))) for t, ty, kind in available_topics()]
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline and any(p.get_subscription_count() < subscribers for _, _, p in pubs):
        time.sleep(0.05)
    print("publishing " + " ".join(t for t, _, _ in pubs), flush=True)
    t0 = time.monotonic()
    i = 0
    # absolute deadlines so the rate holds on a loaded machine
    while time.monotonic() - t0 < duration:
        for _, ty, pub in pubs:
            pub.publish(make_message(ty, i))
        i += 1
        delay = t0 + i / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    print(f"published {i} rounds", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()


_NP_DTYPES = {
    "float64": "f8", "float32": "f4", "uint8": "u1", "byte": "u1", "char": "u1", "int8": "i1",
    "int16": "i2", "uint16": "u2", "int32": "i4", "uint32": "u4", "int64": "i8", "uint64": "u8", "bool": "?",
}


def to_rosbags(store, msg, type_name: str):
    """The same message as a ``rosbags`` object, so rosbags (not rclpy) can serialise test input.

    rclpy's ``serialize_message`` may append bytes that rosbags rejects; the
    bag tests only need well-formed CDR to write, and rosbags' serialiser is
    independent of the code under test.
    """
    import numpy as np
    from rosbags.interfaces import Nodetype

    fields = store.fielddefs[type_name][1]
    values = {}
    for name, (kind, detail) in fields:
        v = getattr(msg, name)
        if kind == Nodetype.BASE:
            # rclpy gives a ``byte`` field as a 1-byte bytes object, rosbags wants the int
            values[name] = v[0] if isinstance(v, bytes) and detail[0] == "byte" else v
        elif kind == Nodetype.NAME:
            values[name] = to_rosbags(store, v, detail)
        else:
            (sub_kind, sub_detail), _n = detail
            if sub_kind == Nodetype.BASE and sub_detail[0] in _NP_DTYPES:
                values[name] = np.asarray(v, dtype=_NP_DTYPES[sub_detail[0]])
            elif sub_kind == Nodetype.BASE:
                values[name] = list(v)
            else:
                values[name] = [to_rosbags(store, x, sub_detail) for x in v]
    return store.types[type_name](**values)


@functools.cache
def _store():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def cdr_bytes(type_name: str, i: int, image_size: tuple[int, int] = (32, 24)) -> bytes:
    """Well-formed CDR of ``make_message(type_name, i)``, serialised by rosbags."""
    store = _store()
    msg = to_rosbags(store, make_message(type_name, i, image_size), type_name)
    return bytes(store.serialize_cdr(msg, type_name))
