"""``tf2_msgs/msg/TFMessage`` as CDR bytes for a bag, through the rosbags typestore (no rclpy,
no ``tf2_msgs`` package: the Jazzy typestore has the type)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

from rosbags.typesys.store import Typestore

__all__ = ["DERIVE_TF", "TF_TYPE", "TransformLike", "tf_message_cdr"]

TF_TYPE = "tf2_msgs/msg/TFMessage"
# When a recorder writes /tf derived from joint states (aec_nodes.tools.tf_recording): "auto"
# (when tf2_msgs is not installed, so no live /tf can exist), "on", "off".
DERIVE_TF = ("auto", "on", "off")


class TransformLike(Protocol):
    """A parent-from-child transform (``sim_head.urdf_model.Transform`` is one)."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]  # x, y, z, w


def tf_message_cdr(transforms: Iterable[TransformLike], *, stamp_ns: int, typestore: Typestore) -> bytes:
    """The CDR of a TFMessage holding ``transforms``, each stamped ``stamp_ns`` (ns >= 0)."""
    t = typestore.types
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    stamp = t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
    vector, quaternion = t["geometry_msgs/msg/Vector3"], t["geometry_msgs/msg/Quaternion"]
    stamped = [
        t["geometry_msgs/msg/TransformStamped"](
            header=t["std_msgs/msg/Header"](stamp=stamp, frame_id=tf.parent),
            child_frame_id=tf.child,
            transform=t["geometry_msgs/msg/Transform"](
                translation=vector(*(float(v) for v in tf.translation)),
                rotation=quaternion(*(float(v) for v in tf.rotation)),
            ),
        )
        for tf in transforms
    ]
    return bytes(typestore.serialize_cdr(t[TF_TYPE](transforms=stamped), TF_TYPE))
