"""rclpy glue shared by ``record`` and ``play`` (and the sim bridge's exit): QoS conversion, message type
lookup, waiting for reliable subscribers' acknowledgements."""

from __future__ import annotations

import importlib

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from .qos import INFINITE_NS, QosProfile
from .schema import split_type_name


def wait_for_acks(publishers, timeout: float) -> bool:
    """Wait up to ``timeout`` wall seconds in all until every reliable subscriber of ``publishers`` has
    acknowledged what they published, before a process lets them go. A reader that a publisher matched a
    moment before the reader matched it gets the first samples only when they are sent again, which a
    process that exits at once never does (a 0.2 s sim run lost all its /joint_states that way), and a
    replay's tail would be lost the same way. Best effort at shutdown: False if the time ran out or a
    publisher could not wait (its context already gone)."""
    import time

    deadline = time.monotonic() + timeout
    for pub in publishers:
        left = deadline - time.monotonic()
        try:
            if left <= 0.0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                return False
        except Exception:  # noqa: BLE001 - shutting down: nothing more to do for it
            return False
    return True


def _name(policy) -> str:
    return policy.name.lower()


def _ns(d) -> int:
    ns = int(getattr(d, "nanoseconds", 0))
    return INFINITE_NS if ns <= 0 or ns >= INFINITE_NS else ns


def qos_from_rclpy(q: QoSProfile) -> QosProfile:
    """An endpoint's QoS (e.g. from ``get_publishers_info_by_topic``) as stored in bags."""
    return QosProfile(
        history=_name(q.history),
        depth=int(q.depth),
        reliability=_name(q.reliability),
        durability=_name(q.durability),
        deadline_ns=_ns(q.deadline),
        lifespan_ns=_ns(q.lifespan),
        liveliness=_name(q.liveliness),
        liveliness_lease_duration_ns=_ns(q.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions),
    )


def _duration(ns: int) -> Duration:
    # rclpy treats a zero duration as "unspecified" (= infinite for these policies)
    return Duration(nanoseconds=0) if ns >= INFINITE_NS else Duration(nanoseconds=int(ns))


def qos_to_rclpy(p: QosProfile) -> QoSProfile:
    """A stored profile as an rclpy ``QoSProfile`` for a publisher or subscription."""
    history = HistoryPolicy.KEEP_ALL if p.history == "keep_all" else HistoryPolicy.KEEP_LAST
    return QoSProfile(
        history=history,
        depth=max(1, int(p.depth)),
        reliability=ReliabilityPolicy[p.reliability.upper()],
        durability=DurabilityPolicy[p.durability.upper()],
        deadline=_duration(p.deadline_ns),
        lifespan=_duration(p.lifespan_ns),
        liveliness=LivelinessPolicy[p.liveliness.upper()]
        if p.liveliness.upper() in LivelinessPolicy.__members__
        else LivelinessPolicy.SYSTEM_DEFAULT,
        liveliness_lease_duration=_duration(p.liveliness_lease_duration_ns),
        avoid_ros_namespace_conventions=p.avoid_ros_namespace_conventions,
    )


def message_class(type_name: str):
    """The generated Python class of ``pkg/msg/Type``; LookupError says what is missing.

    (What ``rosidl_runtime_py.utilities.get_message`` does, which has no wheel.)
    """
    try:
        pkg, ns, name = split_type_name(type_name)
    except ValueError as e:
        raise LookupError(str(e)) from e
    try:
        module = importlib.import_module(f"{pkg}.{ns}")
    except ImportError as e:
        raise LookupError(f"type {type_name} is not installed (no Python module {pkg}.{ns})") from e
    try:
        return getattr(module, name)
    except AttributeError as e:
        raise LookupError(f"type {type_name} is not installed ({pkg}.{ns} has no {name})") from e
