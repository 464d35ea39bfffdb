"""The ``visualizer`` node: pictures of the graph for Foxglove/RViz or a recording; learns nothing.

Publishes, stamped like their inputs (frame id ``left_eye``):

- ``/aec/viz/anaglyph``: ``rgb8`` red-cyan anaglyph of ``/head/left/image_raw`` (red) and
  ``/head/right/image_raw`` (green + blue), paired by exact stamp, every ``anaglyph_every``-th
  frame. Verged surfaces look grey, a vergence error shows as red/cyan double edges.
- ``/aec/viz/saliency``: ``rgb8`` jet-coloured ``/aec/saliency_map`` with the current fixation
  (the image centre, where the map was computed) as a white cross and the next target
  (``/aec/fixation`` of the same stamp) as a green circle. With ``wait_for_fixation`` false the
  map is published as soon as it arrives, without the next target.

Switched off for speed by ``enabled:=false`` (no subscriptions at all) or per picture by
``anaglyph:=false`` / ``saliency:=false``. Drawing is :mod:`aec_nodes.visual`.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import Image

from aec_nodes.visual import anaglyph, saliency_image
from aec_wire.params import declare_config, param
from aec_wire.spin import spin_node
from aec_wire.stamp_joiner import StampJoiner
from aec_wire.messages import MessageFormatError, image_to_array, stamp_to_frame
from aec_wire.qos import FRAME_QOS, make_publisher, make_subscription
from aec_wire import topics

__all__ = ["VisualizerConfig", "VisualizerNode", "main", "rgb_image"]

FRAME_ID = "left_eye"


@dataclasses.dataclass(frozen=True)
class VisualizerConfig:
    """Parameters of the ``visualizer`` node."""

    enabled: bool = param(True, "false: subscribe to nothing and publish nothing (no cost)")
    anaglyph: bool = param(True, "publish /aec/viz/anaglyph")
    saliency: bool = param(True, "publish /aec/viz/saliency")
    anaglyph_every: int = param(1, "anaglyph of every N-th frame only (frame % N == 0)", low=1)
    wait_for_fixation: bool = param(
        True, "publish each saliency picture once its next target (/aec/fixation) arrived"
    )
    marker_radius: int = param(8, "fixation marker size, px", low=1, high=100)


def rgb_image(rgb: np.ndarray, stamp: Any, frame_id: str = FRAME_ID) -> Image:
    """An ``rgb8`` Image of an (H, W, 3) uint8 array."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected a uint8 (H, W, 3) array, got {rgb.dtype} {rgb.shape}")
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = int(rgb.shape[0]), int(rgb.shape[1])
    msg.encoding = "rgb8"
    msg.is_bigendian = 0
    msg.step = 3 * msg.width
    msg.data = np.ascontiguousarray(rgb).tobytes()
    return msg


class VisualizerNode(Node):
    """Thin ROS shell around the drawing functions (see the module docstring for the topics)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("visualizer", **kwargs)
        self.cfg = declare_config(self, VisualizerConfig)
        self.published = {"anaglyph": 0, "saliency": 0}
        if not self.cfg.enabled:
            self.get_logger().info("disabled (enabled:=false): publishing nothing")
            return
        if self.cfg.anaglyph:
            self._anaglyph_pub = make_publisher(self, Image, topics.ANAGLYPH, FRAME_QOS)
            self._eyes = StampJoiner(("left", "right"), self._on_eyes)
            for side in ("left", "right"):
                make_subscription(
                    self, Image, topics.image_raw(side),
                    lambda msg, side=side: self._on_eye(side, msg), FRAME_QOS
                )  # fmt: skip
        if self.cfg.saliency:
            self._saliency_pub = make_publisher(self, Image, topics.SALIENCY_IMAGE, FRAME_QOS)
            self._saccade = StampJoiner(("saliency", "fixation"), self._on_saccade)
            make_subscription(self, Image, topics.SALIENCY_MAP, self._on_saliency, FRAME_QOS)
            if self.cfg.wait_for_fixation:
                make_subscription(
                    self, PointStamped, topics.FIXATION, self._on_fixation, FRAME_QOS
                )

    def _frame(self, topic: str, msg: Any) -> int | None:
        try:
            return stamp_to_frame(msg.header.stamp)
        except MessageFormatError as exc:
            self.get_logger().warning(f"dropping {topic}: {exc}")
            return None

    def _on_eye(self, side: str, msg: Image) -> None:
        frame = self._frame(topics.image_raw(side), msg)
        if frame is None or frame % self.cfg.anaglyph_every:
            return
        try:
            pixels = image_to_array(msg, encoding="mono8")
        except MessageFormatError as exc:
            self.get_logger().warning(f"dropping {topics.image_raw(side)}: {exc}")
            return
        self._eyes.put(frame, side, (pixels, msg.header.stamp))

    def _on_eyes(self, frame: int, pair: dict) -> None:
        (left, stamp), (right, _) = pair["left"], pair["right"]
        try:
            rgb = anaglyph(left, right)
        except ValueError as exc:
            self.get_logger().warning(f"no anaglyph for frame {frame}: {exc}")
            return
        self._anaglyph_pub.publish(rgb_image(rgb, stamp))
        self.published["anaglyph"] += 1

    def _on_saliency(self, msg: Image) -> None:
        frame = self._frame(topics.SALIENCY_MAP, msg)
        if frame is None:
            return
        try:
            sal = image_to_array(msg, encoding="32FC1")
        except MessageFormatError as exc:
            self.get_logger().warning(f"dropping {topics.SALIENCY_MAP}: {exc}")
            return
        if not np.all(np.isfinite(sal)):
            self.get_logger().warning(f"dropping {topics.SALIENCY_MAP} frame {frame}: non-finite values")
            return
        if self.cfg.wait_for_fixation:
            self._saccade.put(frame, "saliency", (sal.copy(), msg.header.stamp))
        else:
            self._publish_saliency(sal, msg.header.stamp, None)

    def _on_fixation(self, msg: PointStamped) -> None:
        frame = self._frame(topics.FIXATION, msg)
        if frame is not None:
            self._saccade.put(frame, "fixation", (float(msg.point.y), float(msg.point.x)))

    def _on_saccade(self, frame: int, got: dict) -> None:
        sal, stamp = got["saliency"]
        self._publish_saliency(sal, stamp, got["fixation"])

    def _publish_saliency(self, sal: np.ndarray, stamp: Any, target: tuple[float, float] | None) -> None:
        centre = (sal.shape[0] / 2.0, sal.shape[1] / 2.0)
        rgb = saliency_image(sal, current=centre, next_target=target, radius=self.cfg.marker_radius)
        self._saliency_pub.publish(rgb_image(rgb, stamp))
        self.published["saliency"] += 1


def main(args: list[str] | None = None) -> None:
    """Entry point ``aec-visualizer``."""
    spin_node(VisualizerNode, args)
