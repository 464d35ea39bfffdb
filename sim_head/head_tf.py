"""The head node's robot model on ROS: ``robot_description`` and, where ``tf2_msgs`` is
installed, ``/tf_static`` and ``/tf``, as ``robot_state_publisher`` would publish them.

* ``robot_description`` (std_msgs/String, relative name): the URDF text, once at start-up,
  reliable transient-local depth 1 (robot_state_publisher's QoS), so late joiners get it;
* ``/tf_static`` (tf2_msgs/TFMessage): the fixed joints (the optical frames), once, stamped 0,
  transient local (tf2's static broadcaster QoS);
* ``/tf``: the moving joints (tilt, both pans) of every new frame, stamped with the frame
  (reliable keep-last 100, tf2's broadcaster QoS); a frame re-sent after a stall is not.

A pip-only ROS has no ``tf2_msgs``: then only ``robot_description`` goes out, and the
recorder writes ``/tf`` and ``/tf_static`` into its bags from the joint states and that
description (:mod:`aec_nodes.tools.tf_recording`). Transforms come from
:class:`sim_head.urdf_model.UrdfModel`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from std_msgs.msg import String

from aec_wire import topics
from aec_wire.qos import LATCHED_QOS, TF_QOS, make_publisher
from sim_head.urdf_model import Transform, UrdfModel

try:  # a ROS install's message package; no wheel of it exists
    from tf2_msgs.msg import TFMessage
except ImportError:
    TFMessage = None

__all__ = ["TF_AVAILABLE", "RobotModelOutput", "transform_msgs"]

TF_AVAILABLE = TFMessage is not None


def transform_msgs(transforms: Iterable[Transform], stamp: Time) -> list[TransformStamped]:
    """geometry_msgs/TransformStamped of each parent-from-child transform, stamped ``stamp``."""
    out = []
    for tf in transforms:
        msg = TransformStamped()
        msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp, tf.parent, tf.child
        t, q = msg.transform.translation, msg.transform.rotation
        t.x, t.y, t.z = tf.translation
        q.x, q.y, q.z, q.w = tf.rotation
        out.append(msg)
    return out


class RobotModelOutput:
    """Publishes the URDF and, if ``tf2_msgs`` is importable, its transforms.

    Raises
    ------
    sim_head.urdf_model.UrdfError
        If ``urdf`` is not a URDF the model can use.
    """

    def __init__(self, node: Node, urdf: str) -> None:
        self.model = UrdfModel(urdf)
        self._description_pub = make_publisher(node, String, topics.ROBOT_DESCRIPTION, LATCHED_QOS)
        self._description_pub.publish(String(data=urdf))
        self._tf_pub = None
        if TF_AVAILABLE:
            self._static_pub = make_publisher(node, TFMessage, topics.TF_STATIC, LATCHED_QOS)
            self._static_pub.publish(TFMessage(transforms=transform_msgs(self.model.static_transforms(), Time())))
            self._tf_pub = make_publisher(node, TFMessage, topics.TF, TF_QOS)

    def publish(self, stamp: Time, positions: Mapping[str, float]) -> None:
        """``/tf`` of the moving joints at ``positions`` (URDF joint names, rad), while
        subscribed."""
        if self._tf_pub is not None and self._tf_pub.get_subscription_count():
            self._tf_pub.publish(TFMessage(transforms=transform_msgs(self.model.transforms(positions), stamp)))
