"""QoS profiles as rosbag2 stores them, and its rules for adapting to publishers.

A :class:`QosProfile` mirrors ``rmw_qos_profile_t`` with the policy names
rosbag2 writes since metadata version 9 (``keep_last``, ``reliable``,
``transient_local``, ...); version 8 and older bags store the enum integers,
which :func:`profiles_from_yaml` also reads. Conversion to and from rclpy's
``QoSProfile`` lives in the nodes (``ros_qos.py``), so this module stays free
of rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import yaml

# rmw's "infinite" duration, {sec, nsec} = {INT64_MAX // 1e9, INT64_MAX % 1e9}
INFINITE_NS = 2**63 - 1
# Infinity as Foxy-era RMWs reported it; rosbag2 maps them to INFINITE on read.
_FOXY_INFINITES = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF), (9223372036, 854775807)}

HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown", "best_available")


@dataclass(frozen=True)
class QosProfile:
    """One offered (or requested) QoS profile; durations in nanoseconds."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "system_default"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False


def _duration_to_yaml(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _duration_from_yaml(node: Any) -> int:
    if not isinstance(node, dict):
        return INFINITE_NS
    sec, nsec = int(node.get("sec", 0)), int(node.get("nsec", 0))
    if (sec, nsec) in _FOXY_INFINITES or sec * 1_000_000_000 + nsec >= INFINITE_NS:
        return INFINITE_NS
    return sec * 1_000_000_000 + nsec


def profile_to_yaml(p: QosProfile) -> dict[str, Any]:
    """One profile as the mapping rosbag2 (metadata version 9) writes, in its key order."""
    return {
        "history": p.history,
        "depth": int(p.depth),
        "reliability": p.reliability,
        "durability": p.durability,
        "deadline": _duration_to_yaml(p.deadline_ns),
        "lifespan": _duration_to_yaml(p.lifespan_ns),
        "liveliness": p.liveliness,
        "liveliness_lease_duration": _duration_to_yaml(p.liveliness_lease_duration_ns),
        "avoid_ros_namespace_conventions": bool(p.avoid_ros_namespace_conventions),
    }


def _policy(value: Any, names: tuple[str, ...]) -> str:
    # Version <= 8 bags store the rmw enum value; version 9 the lower-case name.
    if isinstance(value, bool):
        raise ValueError(f"bad QoS policy value {value!r}")
    if isinstance(value, int):
        if 0 <= value < len(names):
            return names[value]
        raise ValueError(f"QoS policy value {value} out of range")
    s = str(value).strip().lower()
    if s not in names:
        raise ValueError(f"unknown QoS policy {value!r} (expected one of {', '.join(names)})")
    return s


def profile_from_yaml(node: dict[str, Any]) -> QosProfile:
    """Inverse of :func:`profile_to_yaml`; accepts version 8 (integer) policies too."""
    return QosProfile(
        history=_policy(node.get("history", "keep_last"), HISTORY),
        depth=int(node.get("depth", 10)),
        reliability=_policy(node.get("reliability", "reliable"), RELIABILITY),
        durability=_policy(node.get("durability", "volatile"), DURABILITY),
        deadline_ns=_duration_from_yaml(node.get("deadline")),
        lifespan_ns=_duration_from_yaml(node.get("lifespan")),
        liveliness=_policy(node.get("liveliness", "system_default"), LIVELINESS),
        liveliness_lease_duration_ns=_duration_from_yaml(node.get("liveliness_lease_duration")),
        avoid_ros_namespace_conventions=bool(node.get("avoid_ros_namespace_conventions", False)),
    )


def profiles_to_yaml_text(profiles: list[QosProfile]) -> str:
    """The ``offered_qos_profiles`` string of an MCAP channel's metadata (a YAML list)."""
    if not profiles:
        return "[]"
    return yaml.safe_dump([profile_to_yaml(p) for p in profiles], sort_keys=False, default_flow_style=False)


def profiles_from_yaml(value: Any) -> list[QosProfile]:
    """Profiles from a channel's ``offered_qos_profiles`` (YAML text) or a metadata.yaml list.

    Unparseable entries are skipped (the caller then falls back to a default
    profile): a bad QoS entry must not stop a bag from playing.
    """
    if isinstance(value, str):
        if not value.strip():
            return []
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError:
            return []
    if not isinstance(value, list):
        return []
    out = []
    for item in value:
        if isinstance(item, dict):
            try:
                out.append(profile_from_yaml(item))
            except (ValueError, TypeError):
                continue
    return out


def adapt_request_to_offers(offers: list[QosProfile], depth: int = 10) -> QosProfile:
    """The subscription profile a recorder uses so it connects to every publisher.

    rosbag2's rule: reliable only if all publishers offer reliable, transient
    local only if all offer it (then latched messages are received); history
    and the other policies do not affect matching. ``depth`` is the reader's
    queue: large enough to absorb bursts while the recorder writes.
    """
    reliable = bool(offers) and all(o.reliability == "reliable" for o in offers)
    transient = bool(offers) and all(o.durability == "transient_local" for o in offers)
    return QosProfile(
        history="keep_last",
        depth=depth,
        reliability="reliable" if reliable else "best_effort",
        durability="transient_local" if transient else "volatile",
        liveliness="system_default",
    )


def adapt_offer_to_recorded_offers(offers: list[QosProfile]) -> QosProfile:
    """The publisher profile a player uses: the recorded offer when all agree, else the default.

    As rosbag2: profiles that agree on everything that affects matching
    (reliability, durability, deadline, liveliness, lease) are replayed as
    recorded with history keep_last; mixed offers fall back to the default
    (reliable, volatile, depth 10). A transient-local topic keeps its depth
    (at least 1) so late subscribers still receive it.
    """
    if not offers:
        return QosProfile()
    ref = offers[0]
    same = all(
        (o.reliability, o.durability, o.deadline_ns, o.liveliness, o.liveliness_lease_duration_ns)
        == (ref.reliability, ref.durability, ref.deadline_ns, ref.liveliness, ref.liveliness_lease_duration_ns)
        for o in offers[1:]
    )
    if not same:
        return QosProfile()
    depth = ref.depth if ref.history == "keep_last" and ref.depth > 0 else 10
    fixed = {}
    for name in ("reliability", "durability", "liveliness"):
        # "unknown"/"best_available" cannot be offered by a publisher
        if getattr(ref, name) in ("unknown", "best_available"):
            fixed[name] = getattr(QosProfile(), name)
    return replace(ref, history="keep_last", depth=depth, **fixed)
