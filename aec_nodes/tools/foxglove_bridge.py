"""``aec-foxglove``: watch the live graph in the Foxglove app (foxglove_bridge is no wheel here).

A Foxglove WebSocket server (``foxglove-sdk``, subprotocol ``foxglove.sdk.v1``) on
``127.0.0.1:8765`` by default; in the Foxglove app: *Open connection* -> *Foxglove WebSocket* ->
``ws://127.0.0.1:8765``. It serves:

- every topic of ``image_topics`` (default: both eyes, ``/aec/viz/anaglyph``, ``/aec/viz/saliency``)
  as ``foxglove.RawImage`` on the same topic name (mono8, rgb8 and 32FC1 pass through unchanged),
- ``/aec/scalars/reward``: JSON ``{reward, e_avg, e_coarse, e_medium, e_fine}`` per frame,
- ``/aec/scalars/vergence_error``: JSON ``{vergence_error_deg}`` per frame (joint states minus
  ground truth, paired by stamp),
- ``/aec/scalars/fps``: JSON ``{frames_per_s, frame}`` once per ``fps_period`` seconds of wall
  time, from the left eye's frame stamps,
- ``/tf`` (``transforms``): ``foxglove.FrameTransforms`` per ``/head/joint_states`` message, the
  URDF's moving and fixed joints computed from the ``robot_description`` it subscribes to
  (:class:`sim_head.urdf_model.UrdfModel`, as robot_state_publisher would), so the 3D panel
  places the camera frames (the eye images name them) without ``tf2_msgs``.

Message times are the frames' sim-time stamps, so Foxglove's plots share the graph's time axis.
:class:`FoxgloveBridge` is the server side (its methods take plain values, no messages);
:class:`FoxgloveBridgeNode` feeds it from ROS subscriptions.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import foxglove
from foxglove.channels import FrameTransformsChannel, RawImageChannel
from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, RawImage, Timestamp, Vector3
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String

from aec_wire.params import declare_config, param
from aec_wire.spin import spin_node
from aec_wire.stamp_joiner import StampJoiner
from aec_wire.messages import (
    FRAME_PERIOD_NS,
    MessageFormatError,
    image_to_array,
    stamp_to_frame,
    stamp_to_ns,
)
from aec_wire.qos import FRAME_QOS, LATCHED_QOS, make_subscription
from aec_wire import topics
from sim_head.kinematics import JOINT_NAMES, dofs_from_joint_state
from sim_head.urdf_model import Transform, UrdfError, UrdfModel

__all__ = [
    "DEFAULT_IMAGE_TOPICS",
    "SCALAR_TOPICS",
    "FoxgloveBridge",
    "FoxgloveBridgeConfig",
    "FoxgloveBridgeNode",
    "main",
]

VERGENCE = JOINT_NAMES[2]
DEFAULT_IMAGE_TOPICS = (topics.image_raw("left"), topics.image_raw("right"), topics.ANAGLYPH,
                        topics.SALIENCY_IMAGE)  # fmt: skip
SCALAR_TOPICS: dict[str, tuple[str, ...]] = {
    topics.SCALAR_REWARD: ("reward", "e_avg", "e_coarse", "e_medium", "e_fine"),
    topics.SCALAR_VERGENCE_ERROR: ("vergence_error_deg",),
    topics.SCALAR_FPS: ("frames_per_s", "frame"),
}
"""Scalar channels and their fields (JSON numbers)."""
_IMAGE_ENCODINGS = ("mono8", "rgb8", "bgr8", "32FC1", "16UC1")


def _schema(fields: Sequence[str]) -> dict[str, Any]:
    return {"type": "object", "properties": {f: {"type": "number"} for f in fields}}


class FoxgloveBridge:
    """A Foxglove WebSocket server with the graph's image and scalar channels (no rclpy).

    Parameters
    ----------
    host, port : where to listen; port 0 picks a free one (see :attr:`port`).
    image_topics : RawImage channels to create up front (clients see them advertised at once).
    name : server name shown in the app.
    namespace : the graph's namespace; channels carry the names a node there resolves
        (``/a/aec/scalars/reward``), and the ``log_*`` methods take either form.
    """

    def __init__(
        self,
        *,
        host: str = "127.0.0.1",
        port: int = 8765,
        image_topics: Sequence[str] = DEFAULT_IMAGE_TOPICS,
        name: str = "aec-head",
        namespace: str = "/",
    ) -> None:
        self.namespace = topics.check_namespace(namespace)
        self._context = foxglove.Context()
        self._images = {self._channel(t): RawImageChannel(self._channel(t), context=self._context)
                        for t in image_topics}  # fmt: skip
        self._scalar_fields = {self._channel(t): fields for t, fields in SCALAR_TOPICS.items()}
        self._scalars = {
            topic: foxglove.Channel(topic, schema=_schema(fields), context=self._context)
            for topic, fields in self._scalar_fields.items()
        }
        self._tf = FrameTransformsChannel(topics.TF, context=self._context)
        try:
            self._server = foxglove.start_server(name=name, host=host, port=port,
                                                 context=self._context)  # fmt: skip
        except Exception as err:  # the SDK raises RuntimeError-like errors from Rust
            msg = f"cannot start the Foxglove server on {host}:{port}: {err}"
            raise RuntimeError(msg) from err

    def _channel(self, topic: str) -> str:
        """The channel name of ``topic`` (resolved in the namespace; unresolvable: as given)."""
        try:
            return topics.resolve(topic, self.namespace)
        except ValueError:
            return topic

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return self._server.port

    @property
    def image_topics(self) -> tuple[str, ...]:
        return tuple(self._images)

    def log_image(
        self, topic: str, *, width: int, height: int, encoding: str, step: int, data: bytes,
        stamp_ns: int, frame_id: str = "",
    ) -> None:  # fmt: skip
        """Send one image on ``topic`` (one of ``image_topics``) stamped ``stamp_ns``."""
        topic = self._channel(topic)
        if topic not in self._images:
            raise ValueError(f"expected one of the image topics {self.image_topics}, got {topic!r}")
        if encoding not in _IMAGE_ENCODINGS:
            raise ValueError(f"expected an image encoding in {_IMAGE_ENCODINGS}, got {encoding!r}")
        if len(data) != step * height:
            raise ValueError(f"expected {step * height} image bytes ({height} x {step}), got {len(data)}")
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        msg = RawImage(timestamp=Timestamp(sec, nsec), frame_id=frame_id, width=width,
                       height=height, encoding=encoding, step=step, data=bytes(data))  # fmt: skip
        self._images[topic].log(msg, log_time=int(stamp_ns))

    def log_transforms(self, transforms: Sequence[Transform], stamp_ns: int) -> None:
        """Send parent-from-child transforms on ``/tf``, each stamped ``stamp_ns``."""
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        msg = FrameTransforms(transforms=[
            FrameTransform(timestamp=Timestamp(sec, nsec), parent_frame_id=t.parent,
                           child_frame_id=t.child,
                           translation=Vector3(**dict(zip("xyz", t.translation))),
                           rotation=Quaternion(**dict(zip("xyzw", t.rotation))))
            for t in transforms])  # fmt: skip
        self._tf.log(msg, log_time=int(stamp_ns))

    def log_scalars(self, topic: str, values: Mapping[str, float], stamp_ns: int) -> None:
        """Send one JSON record of numbers on a :data:`SCALAR_TOPICS` channel."""
        topic = self._channel(topic)
        fields = self._scalar_fields.get(topic)
        if fields is None:
            raise ValueError(f"expected a scalar topic in {tuple(self._scalars)}, got {topic!r}")
        unknown = set(values) - set(fields)
        if unknown:
            raise ValueError(f"expected fields of {topic} in {fields}, got {sorted(unknown)}")
        record = {k: (float(v) if math.isfinite(float(v)) else None) for k, v in values.items()}
        self._scalars[topic].log(record, log_time=int(stamp_ns))

    def close(self) -> None:
        """Stop the server (clients are disconnected)."""
        self._server.stop()


# ----------------------------------------------------------------------------- the ROS side


@dataclasses.dataclass(frozen=True)
class FoxgloveBridgeConfig:
    """Parameters of the ``foxglove_bridge`` node."""

    host: str = param("127.0.0.1", "address to listen on (localhost only unless you opt in)")
    port: int = param(8765, "WebSocket port (0: any free port, logged)", low=0, high=65535)
    image_topics: tuple[str, ...] = param(list(DEFAULT_IMAGE_TOPICS), "sensor_msgs/Image topics to serve")
    scalars: bool = param(True, "serve reward, vergence error and frames/s")
    fps_period: float = param(1.0, "seconds between frames/s updates", low=0.05, high=60.0)
    transforms: bool = param(True, "serve /tf from robot_description and /head/joint_states")


def _vergence(msg: JointState) -> float | None:
    """The vergence a JointState gives (both eye pans, or ``eyes_vergence`` as the ground
    truth names it), else None."""
    try:
        return dofs_from_joint_state(list(msg.name), list(msg.position)).get(VERGENCE)
    except ValueError:
        return None


class FoxgloveBridgeNode(Node):
    """Subscribes to the graph and forwards to a :class:`FoxgloveBridge` (see module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("foxglove_bridge", **kwargs)
        self.cfg = declare_config(self, FoxgloveBridgeConfig)
        # channels are named by the resolved topics (namespace and remaps applied)
        image_topics = [topics.resolve_for(self, t) for t in self.cfg.image_topics]
        self._left = topics.resolve_for(self, topics.image_raw("left"))
        self.bridge = FoxgloveBridge(host=self.cfg.host, port=self.cfg.port,
                                     image_topics=image_topics,
                                     namespace=self.get_namespace())  # fmt: skip
        self.get_logger().info(f"Foxglove WebSocket server on ws://{self.cfg.host}:{self.bridge.port}")
        for topic in image_topics:
            make_subscription(self, Image, topic, lambda m, t=topic: self._on_image(t, m),
                              FRAME_QOS)  # fmt: skip
        self._frame_count = 0  # left-eye frames received, and the last one's index
        self._last_frame: int | None = None
        self._fps_from: tuple[float, int | None] = (time.monotonic(), None)
        if self.cfg.scalars:
            make_subscription(self, Image, topics.REWARD, self._on_reward, FRAME_QOS)
            self._verg = StampJoiner(("current", "ideal"), self._on_vergence)
            make_subscription(self, JointState, topics.JOINT_STATES,
                              lambda m: self._on_joints("current", m), FRAME_QOS)  # fmt: skip
            make_subscription(self, JointState, topics.GROUND_TRUTH_JOINT_STATES,
                              lambda m: self._on_joints("ideal", m), FRAME_QOS)  # fmt: skip
            if self._left not in image_topics:
                make_subscription(self, Image, self._left, self._count_frame, FRAME_QOS)
            self._fps_timer = self.create_timer(self.cfg.fps_period, self._on_fps_timer)
        self._model: UrdfModel | None = None
        if self.cfg.transforms:
            make_subscription(self, String, topics.ROBOT_DESCRIPTION, self._on_description,
                              LATCHED_QOS)  # fmt: skip
            make_subscription(self, JointState, topics.JOINT_STATES, self._on_transforms, FRAME_QOS)

    def _on_image(self, topic: str, msg: Image) -> None:
        try:
            self.bridge.log_image(topic, width=msg.width, height=msg.height, encoding=msg.encoding,
                                  step=msg.step, data=bytes(msg.data),
                                  stamp_ns=stamp_to_ns(msg.header.stamp),
                                  frame_id=msg.header.frame_id)  # fmt: skip
        except ValueError as exc:
            self.get_logger().warning(f"not serving {topic}: {exc}", throttle_duration_sec=5.0)
        if topic == self._left:
            self._count_frame(msg)

    def _count_frame(self, msg: Image) -> None:
        try:
            self._last_frame = stamp_to_frame(msg.header.stamp)
        except MessageFormatError:
            return
        self._frame_count += 1

    def _on_fps_timer(self) -> None:
        now, count = time.monotonic(), self._frame_count
        since, before = self._fps_from
        self._fps_from = (now, count)
        if before is None or self._last_frame is None:
            return
        fps = (count - before) / max(now - since, 1e-9)
        stamp = self._last_frame * FRAME_PERIOD_NS
        self.bridge.log_scalars(topics.SCALAR_FPS, {"frames_per_s": fps, "frame": self._last_frame},
                                stamp)  # fmt: skip

    def _on_reward(self, msg: Image) -> None:
        try:
            row = image_to_array(msg, encoding="32FC1").ravel()
        except MessageFormatError as exc:
            self.get_logger().warning(f"dropping /aec/reward: {exc}", throttle_duration_sec=5.0)
            return
        if row.size < 4:
            self.get_logger().warning(f"dropping /aec/reward: expected 1 x 4, got {row.size} values",
                                      throttle_duration_sec=5.0)  # fmt: skip
            return
        values = {"reward": row[0], "e_avg": -row[0], "e_coarse": row[1], "e_medium": row[2],
                  "e_fine": row[3]}  # fmt: skip
        self.bridge.log_scalars(topics.SCALAR_REWARD, values, stamp_to_ns(msg.header.stamp))

    def _on_joints(self, slot: str, msg: JointState) -> None:
        verg = _vergence(msg)
        try:
            frame = stamp_to_frame(msg.header.stamp)
        except MessageFormatError:
            return
        if verg is not None:
            self._verg.put(frame, slot, (verg, stamp_to_ns(msg.header.stamp)))

    def _on_description(self, msg: String) -> None:
        try:
            self._model = UrdfModel(msg.data)
        except UrdfError as exc:
            self.get_logger().warning(f"not serving /tf: robot_description unusable: {exc}")

    def _on_transforms(self, msg: JointState) -> None:
        """The joint state's transforms (and the fixed ones) on /tf, once a model is known."""
        if self._model is None or len(msg.name) != len(msg.position):
            return
        positions = {n: p for n, p in zip(msg.name, msg.position) if math.isfinite(p)}
        transforms = self._model.transforms(positions) + self._model.static_transforms()
        self.bridge.log_transforms(transforms, stamp_to_ns(msg.header.stamp))

    def _on_vergence(self, frame: int, got: dict) -> None:
        (current, stamp), (ideal, _) = got["current"], got["ideal"]
        self.bridge.log_scalars(topics.SCALAR_VERGENCE_ERROR,
                                {"vergence_error_deg": math.degrees(current - ideal)}, stamp)  # fmt: skip

    def destroy_node(self) -> None:
        self.bridge.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Entry point ``aec-foxglove``: the bridge node until Ctrl-C; a start failure is one line."""
    try:
        spin_node(FoxgloveBridgeNode, args)
    except RuntimeError as exc:
        print(f"aec-foxglove: error: {exc}", file=sys.stderr)
        sys.exit(1)
