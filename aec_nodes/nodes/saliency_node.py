"""The ``saliency`` node: response maps (BAIM kinds) or the left image -> a saliency map.

``kind`` selects the model of :func:`aec_nodes.saliency.make_saliency`:

- ``gbaim`` / ``lbaim`` (binocular, the paper's): input ``/aec/saliency_responses``, the K coarse
  response maps stacked vertically ((K x rows) x cols ``32FC1``, K = ``n_features``); LBAIM's
  local histograms are taken around the current fixation, which is the image centre.
- ``itti`` / ``aim`` (monocular baselines): input ``/head/left/image_raw`` on the last frame of
  each fixation.
- ``random``: uniform saliency, clocked by the left image like the monocular kinds.

Output ``/aec/saliency_map``: ``32FC1`` image_height x image_width, stamped like its input.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.node import Node
from sensor_msgs.msg import Image

from aec_nodes.nodes.common import last_of_fixation, receive_image
from aec_nodes.saliency import BAIM_KINDS, KINDS, VARIANTS, SaliencyConfig, make_saliency
from aec_wire import topics
from aec_wire.drops import DropCounter
from aec_wire.messages import image_cdr
from aec_wire.params import declare_config, param
from aec_wire.qos import FRAME_QOS, make_publisher, make_subscription
from aec_wire.spin import spin_node

__all__ = ["SaliencyNode", "SaliencyNodeConfig", "main"]


@dataclasses.dataclass(frozen=True)
class SaliencyNodeConfig:
    """Parameters of the ``saliency`` node."""

    kind: str = param("lbaim", "saliency model", choices=KINDS)
    variant: str = param(
        "paper", "BAIM variant; must match the encoder's saliency_variant", choices=VARIANTS
    )
    n_features: int = param(25, "K: response maps stacked in /aec/saliency_responses", low=1)
    frames_per_fixation: int = param(
        10, "monocular kinds compute on the last frame of each fixation", low=1, high=10000
    )
    image_width: int = param(320, "width of the eye images and of the map, px", low=1)
    image_height: int = param(240, "height of the eye images and of the map, px", low=1)


class SaliencyNode(Node):
    """Thin ROS shell around :func:`make_saliency` (see the module docstring for the topics)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("saliency", **kwargs)
        self.cfg = declare_config(self, SaliencyNodeConfig)
        self._model = make_saliency(
            self.cfg.kind, SaliencyConfig(variant=self.cfg.variant, n_features=self.cfg.n_features)
        )
        self._shape = (self.cfg.image_height, self.cfg.image_width)
        self._centre = (self.cfg.image_height // 2, self.cfg.image_width // 2)
        self._pub = make_publisher(self, Image, topics.SALIENCY_MAP, FRAME_QOS)
        self._out: bytes | None = None  # the last map sent, serialized
        self._last_frame = -1
        self.drops = DropCounter(self)
        if self.cfg.kind in BAIM_KINDS:
            make_subscription(
                self, Image, topics.SALIENCY_RESPONSES, self._on_responses, FRAME_QOS, raw=True
            )
        else:
            make_subscription(
                self, Image, topics.image_raw("left"), self._on_left, FRAME_QOS, raw=True
            )

    def _on_responses(self, data: bytes) -> None:
        got = receive_image(self.drops, topics.SALIENCY_RESPONSES, data, encoding="32FC1",
                            check=self._stacked_by_k)  # fmt: skip
        if got is None or self._is_repeat(topics.SALIENCY_RESPONSES, got[0]):
            return
        _, stacked, stamp = got
        k = self.cfg.n_features
        maps = stacked.reshape(k, stacked.shape[0] // k, stacked.shape[1])
        self._publish(self._model(maps=maps, fixation=self._centre), stamp)

    def _stacked_by_k(self, stacked: np.ndarray) -> str | None:
        k = self.cfg.n_features
        if not np.all(np.isfinite(stacked)):  # NaN reached the histograms and killed the node
            return "non-finite values"
        if stacked.shape[0] % k:
            return f"expected a height that is a multiple of K={k}, got {stacked.shape[0]}"
        return None

    def _on_left(self, data: bytes) -> None:
        got = receive_image(self.drops, topics.image_raw("left"), data, encoding="mono8",
                            shape=self._shape)  # fmt: skip
        if got is None:
            return
        frame, left, stamp = got
        if frame < self._last_frame:  # any frame before the last fixation's end: out of order
            self._is_repeat(topics.image_raw("left"), frame)
        elif last_of_fixation(frame, self.cfg.frames_per_fixation) and not self._is_repeat(
                topics.image_raw("left"), frame):  # fmt: skip
            self._publish(self._model(left=left, fixation=self._centre), stamp)

    def _is_repeat(self, topic: str, frame: int) -> bool:
        """True for a frame already answered (the head re-sent it: the answer is sent again)
        or older than that one (out of order: dropped and counted)."""
        if frame > self._last_frame:
            self._last_frame = frame
            return False
        if frame < self._last_frame:
            self.drops.drop(topic, f"frame {frame}: stale (frame {self._last_frame} is done)")
        elif self._out is not None:
            self._pub.publish(self._out)
        return True

    def _publish(self, saliency: np.ndarray, stamp: Time) -> None:
        if saliency.shape != self._shape:
            self.get_logger().error(
                f"{self.cfg.kind} saliency: expected shape {self._shape}, got {saliency.shape};"
                " check image_width/image_height"
            )
            return
        self._out = image_cdr(saliency.astype(np.float32, copy=False), stamp=stamp)
        self._pub.publish(self._out)


def main(args: list[str] | None = None) -> None:
    """Entry point ``aec-saliency``."""
    spin_node(SaliencyNode, args)


if __name__ == "__main__":
    main()
