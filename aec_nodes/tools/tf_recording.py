"""``/tf`` and ``/tf_static`` for a bag, derived from recorded joint states and the
``robot_description`` URDF: what ``robot_state_publisher`` would have published, for graphs where
nobody can publish TF (a pip-only ROS has no ``tf2_msgs``). No rclpy: the recorder feeds it.

Per joint state (``sensor_msgs/JointState`` CDR) one ``/tf`` message: the URDF's moving joints
it names, stamped with its header stamp, written at the joint state's bag time. ``/tf_static``
(the fixed joints) is written when a description arrives, stamped with that bag time. Joint
states that come before the first description wait (at most ``max_pending``, oldest dropped),
so a bag's first frames get their transforms too.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence

from rosbags.interfaces import Connection, Qos

from aec_nodes.bagio import TF_TYPE, BagWriter, tf_message_cdr
from aec_wire import topics
from aec_wire.messages import MessageFormatError, parse_joint_state, stamp_to_ns
from sim_head.urdf_model import UrdfError, UrdfModel

__all__ = ["TfRecording"]


class TfRecording:
    """Writes derived ``/tf`` (if ``tf``) and ``/tf_static`` (if ``tf_static``) into ``writer``.

    Parameters
    ----------
    writer : the open bag.
    tf, tf_static : which of the two topics to write.
    tf_qos, static_qos : the offered QoS recorded for each (the profiles a live publisher has).
    warn : called with a one-line reason when something cannot be derived.
    max_pending : joint states kept while no description has arrived.
    """

    def __init__(
        self, writer: BagWriter, *, tf: bool, tf_static: bool, tf_qos: Sequence[Qos] = (),
        static_qos: Sequence[Qos] = (), warn: Callable[[str], None] = print, max_pending: int = 1000,
    ) -> None:  # fmt: skip
        self._writer = writer
        self._qos = {topics.TF: list(tf_qos), topics.TF_STATIC: list(static_qos)}
        self._wanted = {topics.TF: tf, topics.TF_STATIC: tf_static}
        self._conns: dict[str, Connection] = {}
        self._warn = warn
        self._warned: set[str] = set()
        self.model: UrdfModel | None = None
        self._pending: deque[tuple[int, bytes]] = deque(maxlen=max_pending)
        self.counts = {topics.TF: 0, topics.TF_STATIC: 0}

    def description(self, urdf: str, timestamp: int) -> None:
        """A ``robot_description`` (URDF text) received at bag time ``timestamp`` (ns)."""
        try:
            model = UrdfModel(urdf)
        except UrdfError as err:
            self._warn_once("urdf", f"robot_description unusable, no /tf derived from it: {err}")
            return
        self.model = model
        self._write(topics.TF_STATIC, timestamp, timestamp, model.static_transforms())
        pending, self._pending = list(self._pending), deque(maxlen=self._pending.maxlen)
        for at, data in pending:
            self.joint_state(data, at)

    def joint_state(self, data: bytes, timestamp: int) -> None:
        """A serialized JointState recorded at bag time ``timestamp`` (ns)."""
        if self.model is None:
            if len(self._pending) == self._pending.maxlen:
                self._warn_once("pending", "no robot_description yet: the oldest joint states "
                                "get no /tf")  # fmt: skip
            self._pending.append((timestamp, bytes(data)))
            return
        try:
            msg = parse_joint_state(data)
        except MessageFormatError as err:
            self._warn_once("parse", f"joint state without /tf: {err}")
            return
        if len(msg.name) != len(msg.position):
            self._warn_once("length", f"joint state without /tf: {len(msg.name)} names, "
                            f"{len(msg.position)} positions")  # fmt: skip
            return
        positions = {n: p for n, p in zip(msg.name, msg.position) if math.isfinite(p)}
        transforms = self.model.transforms(positions)
        if transforms:
            self._write(topics.TF, timestamp, stamp_to_ns(msg.header.stamp), transforms)

    def _write(self, topic: str, timestamp: int, stamp_ns: int, transforms: list) -> None:
        if not self._wanted[topic]:
            return
        if topic not in self._conns:
            self._conns[topic] = self._writer.add_topic(topic, TF_TYPE, qos=self._qos[topic])
        data = tf_message_cdr(transforms, stamp_ns=max(0, stamp_ns), typestore=self._writer.typestore)
        self._writer.write(self._conns[topic], timestamp, data)
        self.counts[topic] += 1

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self._warn(text)
