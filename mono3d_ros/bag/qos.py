"""QoS between bags (rosbags ``Qos``) and live topics (rclpy ``QoSProfile``), and the choices replay/record make.

Replay keeps the recorded reliability and durability but publishes with KEEP_ALL history, so a reliable
subscriber that is slower than the bag makes ``publish`` wait instead of overwriting unsent samples.
Record subscribes reliable only if every publisher offers reliable (a reliable reader cannot match a
best-effort writer), transient-local only if every publisher offers it, and always with KEEP_ALL history.
"""
from __future__ import annotations

from typing import Sequence

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy)
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

_INFINITE_NS = 2**63 - 1
# rmw needs a depth even for KEEP_ALL; it is ignored there.
_KEEP_ALL_DEPTH = 1000


def _policy(enum_type, name: str):
    """Same-named member of ``enum_type``; SYSTEM_DEFAULT for UNKNOWN or a name it lacks."""
    return enum_type.__members__.get(name, enum_type.SYSTEM_DEFAULT)


def _duration(t: QosTime) -> Duration:
    return Duration(nanoseconds=min(_INFINITE_NS, t.sec * 10**9 + t.nsec))


def _qos_time(d: Duration) -> QosTime:
    sec, nsec = divmod(d.nanoseconds, 10**9)
    return QosTime(sec, nsec)


def to_rclpy(qos: Qos) -> QoSProfile:
    """The rclpy profile equal to a bag's offered QoS profile."""
    return QoSProfile(
        history=_policy(HistoryPolicy, qos.history.name),
        depth=max(1, qos.depth),
        reliability=_policy(ReliabilityPolicy, qos.reliability.name),
        durability=_policy(DurabilityPolicy, qos.durability.name),
        deadline=_duration(qos.deadline),
        lifespan=_duration(qos.lifespan),
        liveliness=_policy(LivelinessPolicy, qos.liveliness.name),
        liveliness_lease_duration=_duration(qos.liveliness_lease_duration),
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions)


def from_rclpy(profile: QoSProfile) -> Qos:
    """The bag metadata form of an rclpy profile (as rosbag2 stores offered_qos_profiles)."""
    return Qos(
        history=_policy(QosHistory, profile.history.name),
        depth=int(profile.depth),
        reliability=_policy(QosReliability, profile.reliability.name),
        durability=_policy(QosDurability, profile.durability.name),
        deadline=_qos_time(profile.deadline),
        lifespan=_qos_time(profile.lifespan),
        liveliness=_policy(QosLiveliness, profile.liveliness.name),
        liveliness_lease_duration=_qos_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


def replay_profile(offered: Sequence[Qos]) -> QoSProfile:
    """Publisher QoS for replaying a topic recorded with ``offered`` profiles (reliable if none recorded)."""
    if offered:
        profile = to_rclpy(offered[0])
    else:
        profile = QoSProfile(depth=_KEEP_ALL_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    profile.history = HistoryPolicy.KEEP_ALL
    profile.depth = _KEEP_ALL_DEPTH
    return profile


def record_profile(offered: Sequence[QoSProfile]) -> QoSProfile:
    """Subscriber QoS that matches every publisher in ``offered`` and keeps every sample it receives."""
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL, depth=_KEEP_ALL_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
