"""QoS profiles of the graph's topics (the only ``aec_wire`` module besides :mod:`aec_wire.spin`
that imports rclpy)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ["CLOCK_QOS", "COMMAND_QOS", "FRAME_QOS", "LATCHED_QOS", "TF_QOS"]


def _reliable(depth: int, durability: DurabilityPolicy = DurabilityPolicy.VOLATILE) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=durability,
    )


# Per-frame data (images, joint states, ground truth, derived arrays): reliable, because a lost
# frame stalls lock-step training; keep-last 5 so that in real-time mode a briefly slow
# subscriber lags a few frames instead of blocking the publisher (lock-step has one in flight).
FRAME_QOS = _reliable(5)
# Commands: reliable with room for every commander's answer to a few frames, so none is lost.
COMMAND_QOS = _reliable(10)
# /clock: reliable publisher (compatible with rclpy's best-effort time-source subscription and
# with reliable recorders).
CLOCK_QOS = _reliable(10)
# State that changes rarely (/head/scene, robot_description, /tf_static): late joiners get the
# current value (robot_state_publisher and tf2's static broadcaster offer the same).
LATCHED_QOS = _reliable(1, DurabilityPolicy.TRANSIENT_LOCAL)
# /tf: tf2's TransformBroadcaster profile (reliable, keep-last 100), which tf2 listeners expect.
TF_QOS = _reliable(100)
