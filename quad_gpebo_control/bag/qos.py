"""QoS profiles as stored in bags (rosbags ``Qos``) and their rclpy counterparts.

The rosbags enums use the same integer values as rmw / rclpy, so the
conversion from rclpy is duck-typed (``.value`` of each policy) and this module
imports rclpy only inside :func:`qos_to_rclpy`.

Durations: rmw's "infinite" is ``INT64_MAX`` ns, which rosbag2 writes as
``{sec: 9223372036, nsec: 854775807}``; older rosbag2 versions wrote
``{sec: 2147483647, nsec: 4294967295}``. Both read back as infinite.
A duration of 0 means "unspecified / default".
"""

from __future__ import annotations

from collections.abc import Sequence

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

INFINITE_NS = 2**63 - 1
_LEGACY_INFINITE = QosTime(2147483647, 4294967295)

#: Depth used when a recorded profile has no usable history/depth (DDS discovery
#: does not propagate them: profiles seen through the graph API read history
#: ``unknown``, depth 0).
DEFAULT_DEPTH = 1000

__all__ = [
    "DEFAULT_DEPTH",
    "choose_playback_qos",
    "default_offered_qos",
    "qos_from_rclpy",
    "qos_to_rclpy",
]


def _ns_to_time(ns: int) -> QosTime:
    if ns >= INFINITE_NS:
        return QosTime(9223372036, 854775807)
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return QosTime(sec, nsec)


def _time_to_ns(t: QosTime) -> int:
    if t == _LEGACY_INFINITE:
        return INFINITE_NS
    ns = int(t.sec) * 1_000_000_000 + int(t.nsec)
    return min(ns, INFINITE_NS)


def default_offered_qos(depth: int = 10, reliable: bool = True, transient_local: bool = False) -> Qos:
    """The profile recorded when the publishers' real profile is not known."""
    zero = QosTime(0, 0)
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )


def _enum(cls, value, unknown):
    try:
        return cls(int(getattr(value, "value", value)))
    except (ValueError, TypeError):
        return unknown


def qos_from_rclpy(profile) -> Qos:
    """Convert an ``rclpy.qos.QoSProfile`` (duck-typed) into a rosbags ``Qos``."""
    return Qos(
        history=_enum(QosHistory, profile.history, QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability=_enum(QosReliability, profile.reliability, QosReliability.UNKNOWN),
        durability=_enum(QosDurability, profile.durability, QosDurability.UNKNOWN),
        deadline=_ns_to_time(profile.deadline.nanoseconds),
        lifespan=_ns_to_time(profile.lifespan.nanoseconds),
        liveliness=_enum(QosLiveliness, profile.liveliness, QosLiveliness.UNKNOWN),
        liveliness_lease_duration=_ns_to_time(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def choose_playback_qos(profiles: Sequence[Qos], min_depth: int = DEFAULT_DEPTH) -> Qos:
    """One publisher profile for replaying a topic recorded with ``profiles``.

    Reliable only if every recorded publisher was reliable, transient-local only
    if every one was (so that the replayed publisher is compatible with every
    subscriber the originals were compatible with). History is keep-last with
    depth ``max(recorded depth, min_depth)``: the player bursts messages after
    seeking and must not drop them from its own history queue.
    """
    if not profiles:
        base = default_offered_qos()
    else:
        base = profiles[0]
    reliable = bool(profiles) and all(p.reliability == QosReliability.RELIABLE for p in profiles)
    transient = bool(profiles) and all(p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles)
    if not profiles:
        reliable = True
    depth = max([p.depth for p in profiles if p.history == QosHistory.KEEP_LAST] + [min_depth])
    liveliness = base.liveliness
    if liveliness not in (QosLiveliness.AUTOMATIC, QosLiveliness.MANUAL_BY_TOPIC):
        liveliness = QosLiveliness.AUTOMATIC
    return base._replace(
        history=QosHistory.KEEP_LAST,
        depth=depth,
        reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
        durability=QosDurability.TRANSIENT_LOCAL if transient else QosDurability.VOLATILE,
        liveliness=liveliness,
    )


def qos_to_rclpy(qos: Qos):
    """Convert a rosbags ``Qos`` into an ``rclpy.qos.QoSProfile`` (imports rclpy)."""
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    def policy(cls, value, fallback):
        try:
            result = cls(value.value)
        except ValueError:
            return fallback
        return fallback if result.name == "UNKNOWN" else result

    history = policy(HistoryPolicy, qos.history, HistoryPolicy.KEEP_LAST)
    depth = qos.depth if qos.depth > 0 else DEFAULT_DEPTH
    return QoSProfile(
        history=history,
        depth=depth,
        reliability=policy(ReliabilityPolicy, qos.reliability, ReliabilityPolicy.RELIABLE),
        durability=policy(DurabilityPolicy, qos.durability, DurabilityPolicy.VOLATILE),
        liveliness=policy(LivelinessPolicy, qos.liveliness, LivelinessPolicy.AUTOMATIC),
        deadline=Duration(nanoseconds=_time_to_ns(qos.deadline)),
        lifespan=Duration(nanoseconds=_time_to_ns(qos.lifespan)),
        liveliness_lease_duration=Duration(nanoseconds=_time_to_ns(qos.liveliness_lease_duration)),
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions,
    )
