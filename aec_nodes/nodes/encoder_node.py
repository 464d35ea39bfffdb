"""The ``encoder`` node: both eyes -> GASSOM features, reconstruction errors, reward; learns bases.

Subscribes ``/head/left/image_raw`` and ``/head/right/image_raw`` (``mono8``), pairs them by
exact stamp and runs :meth:`aec_nodes.agent.AecEncoder.encode_frame` on each pair, publishes,
then learns from it (:meth:`~aec_nodes.agent.AecEncoder.learn_frame`), so the rest of the graph
works on the frame during the basis update, and a lock-step run learns exactly as the sequential
``observe`` would. (A worker thread for the update gains nothing with one process per node and
costs CPU when all nodes share one process, where the two threads contend for the GIL.)
Publishes, stamped with the pair's stamp (README topic table):

- ``/aec/vergence_features``: ``32FC1`` 1 x 1296 (972 with ``wide_scale`` 0), scaled pooled
  responses [coarse, medium, fine, wide].
- ``/aec/reward``: ``32FC1`` 1 x 5, [reward = -E_avg, E_coarse, E_medium, E_fine, E_wide]
  (1 x 4 with ``wide_scale`` 0).
- ``/aec/saliency_responses``: on the last frame of each fixation only, ``32FC1``
  (K x rows) x cols, the coarse response maps of K features drawn afresh each fixation (paper:
  "25 randomly selected feature extractors"), stacked vertically, from the bases before the
  frame's update.

``~/pair_counts`` (std_srvs/Trigger, JSON): ``pairs`` encoded, ``stereo_mismatches`` (pairs
whose two images carried different stamps: dropped, never learned from) and
``frames_skipped`` (frames missing between consecutive pairs: a head in real time ran ahead).
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from sensor_msgs.msg import Image
from std_srvs.srv import Trigger

from aec_nodes.agent import AecEncoder
from aec_nodes.nodes.common import (
    Checkpointer,
    LearnerConfig,
    last_of_fixation,
    load_initial,
    receive_image,
)
from aec_nodes.saccade_policy import SUBSET_STREAM
from aec_nodes.saliency import VARIANTS, feature_subset, response_maps
from aec_nodes.state import rng_state, set_rng_state
from aec_wire import topics
from aec_wire.drops import DropCounter
from aec_wire.messages import image_cdr
from aec_wire.params import declare_config, param
from aec_wire.qos import FRAME_QOS, make_publisher, make_subscription
from aec_wire.spin import spin_node
from aec_wire.stamp_joiner import StampJoiner

__all__ = ["PAIR_COUNTS_SERVICE", "EncoderConfig", "EncoderNode", "main"]

PAIR_COUNTS_SERVICE = "~/pair_counts"
"""std_srvs/Trigger of the encoder; ``message`` is its pair counts as JSON."""



@dataclasses.dataclass(frozen=True)
class EncoderConfig(LearnerConfig):
    """Parameters of the ``encoder`` node."""

    frames_per_fixation: int = param(
        10, "frames per fixation; saliency maps are computed on the last one", low=1, high=10000
    )
    n_saliency_features: int = param(
        25, "K: random coarse features whose response maps feed saliency", low=1, high=324
    )
    saliency_variant: str = param(
        "paper", "response-map variant of aec_nodes.saliency.response_maps",
        choices=VARIANTS,
    )  # fmt: skip
    learn: bool = param(True, "update the GASSOM bases and feature scaler (false: frozen)")


class EncoderNode(Node):
    """Thin ROS shell around :class:`AecEncoder` (see the module docstring for the topics)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("encoder", **kwargs)
        self.cfg = declare_config(self, EncoderConfig)
        agent_cfg = self.cfg.agent_config()
        n_features = agent_cfg.n_pooled
        declared = self.declare_parameter("n_features", n_features, ParameterDescriptor(
            description="width of the vergence features message (324 per scale); read-only, "
                        "follows wide_scale", read_only=True)).value
        if declared != n_features:
            msg = (f"parameter 'n_features' follows wide_scale ({n_features} with wide_scale "
                   f"{self.cfg.wide_scale}); set wide_scale instead, got {declared}")
            raise ValueError(msg)
        # The generator AecAgent(seed) gives its encoder, so graph and in-process runs agree;
        # the feature subsets draw from a stream of their own and never perturb learning.
        encoder_rng, _ = np.random.default_rng(self.cfg.seed).spawn(2)
        self.encoder = AecEncoder(agent_cfg, encoder_rng)
        self._subset_rng = np.random.default_rng([self.cfg.seed, SUBSET_STREAM])
        self.checkpoints = Checkpointer(self, self.cfg, self._state_parts)
        initial = load_initial(self, self.cfg, ("encoder", "node"))
        if initial is not None:
            self.encoder.load_state_dict(initial["encoder"])
            set_rng_state(self._subset_rng, initial["node"]["subset_rng"])
            self.checkpoints.frames = int(initial["node"]["frames"])
        self.checkpoints.start()
        self._last_frame = self.checkpoints.frames - 1  # the frame before the first one expected

        self._features_pub = make_publisher(self, Image, topics.VERGENCE_FEATURES, FRAME_QOS)
        self._reward_pub = make_publisher(self, Image, topics.REWARD, FRAME_QOS)
        self._responses_pub = make_publisher(self, Image, topics.SALIENCY_RESPONSES, FRAME_QOS)
        self._sent: dict[str, bytes] = {}  # the last serialized message of each output
        self.drops = DropCounter(self)
        self.pair_counts = {"pairs": 0, "stereo_mismatches": 0, "frames_skipped": 0}
        self.create_service(Trigger, PAIR_COUNTS_SERVICE, self._on_pair_counts)
        self._joiner = StampJoiner(("left", "right"), self._on_pair, self._on_repeat,
                                   self._on_stale)  # fmt: skip
        for side in ("left", "right"):
            make_subscription(self, Image, topics.image_raw(side),
                              lambda data, side=side: self._on_image(side, data),
                              FRAME_QOS, raw=True)  # fmt: skip

    def _state_parts(self) -> dict:
        node = {"subset_rng": rng_state(self._subset_rng), "frames": self.checkpoints.frames}
        return {"encoder": self.encoder.state_dict(), "node": node}

    def _on_image(self, side: str, data: bytes) -> None:
        got = receive_image(self.drops, topics.image_raw(side), data, encoding="mono8")
        if got is not None:
            frame, pixels, stamp = got
            self._joiner.put(frame, side, (pixels, stamp))

    def _on_stale(self, frame: int, side: str) -> None:
        self.drops.drop(topics.image_raw(side), f"frame {frame}: stale (frame {self._joiner.last} "
                        "is done)")  # fmt: skip

    def _drop_pair(self, reason: str) -> None:
        for side in ("left", "right"):
            self.drops.drop(topics.image_raw(side), reason)

    def _on_pair_counts(self, _request: Trigger.Request, response: Trigger.Response
                        ) -> Trigger.Response:
        response.success, response.message = True, json.dumps(self.pair_counts)
        return response

    def _on_pair(self, frame: int, pair: dict) -> None:
        (left, stamp), (right, right_stamp) = pair["left"], pair["right"]
        # the joiner pairs by the frame a stamp names; checked again on the stamps themselves
        if (stamp.sec, stamp.nanosec) != (right_stamp.sec, right_stamp.nanosec):
            self.pair_counts["stereo_mismatches"] += 1
            self._drop_pair(f"frame {frame}: left stamped {stamp.sec}.{stamp.nanosec:09d}, "
                            f"right {right_stamp.sec}.{right_stamp.nanosec:09d}")  # fmt: skip
            return
        if left.shape != right.shape:
            self._drop_pair(f"frame {frame}: expected equal eye sizes, got {left.shape} and "
                            f"{right.shape}")  # fmt: skip
            return
        need = self.encoder.config.min_image_side
        if min(left.shape) < need:
            self._drop_pair(f"frame {frame}: expected eye images of at least {need} x {need} px "
                            f"(the vergence scales' windows), got {left.shape}")  # fmt: skip
            return
        # A fixation starts on the fixation clock, and the slowness filter also restarts after
        # a gap (frames the head skipped): the previous frame seen is then not this one's past.
        new_fixation = frame % self.cfg.frames_per_fixation == 0 or frame != self._last_frame + 1
        self.pair_counts["pairs"] += 1
        self.pair_counts["frames_skipped"] += max(0, frame - self._last_frame - 1)
        self._last_frame = frame
        result, pending = self.encoder.encode_frame(left, right, learn=self.cfg.learn)
        row = np.array([[result.reward, *result.errors.values()]], np.float32)
        # Publish first, learn after: in a graph of processes the policy, saliency and head work
        # on this frame while the bases update; every output depends only on the bases before
        # this frame's update, so lock-step runs stay deterministic.
        self._publish("features", self._features_pub, result.pooled[None, :], stamp)
        self._publish("reward", self._reward_pub, row, stamp)
        if last_of_fixation(frame, self.cfg.frames_per_fixation):
            # before the update: the maps use the bases this frame was encoded with, and the
            # saccade the head waits for does not wait for the update too
            bases = self.encoder.coarse_bases
            subset = feature_subset(len(bases), self.cfg.n_saliency_features, self._subset_rng)
            self._publish_responses(left, right, bases[subset], stamp)
        if self.cfg.learn:
            self.encoder.learn_frame(pending, new_fixation=new_fixation)
        self.checkpoints.frame_done(frame)

    def _on_repeat(self, frame: int) -> None:
        """The head re-sent frame ``frame``: answer again, without learning from it twice."""
        outputs = [("features", self._features_pub), ("reward", self._reward_pub)]
        if last_of_fixation(frame, self.cfg.frames_per_fixation):
            outputs.append(("responses", self._responses_pub))
        for key, pub in outputs:
            if key in self._sent:  # nothing was sent for a frame dropped as malformed
                pub.publish(self._sent[key])

    def _publish_responses(self, left: np.ndarray, right: np.ndarray, bases: np.ndarray, stamp) -> None:
        """Coarse response maps of ``bases`` (K of the coarse scale's, before the update)."""
        maps = response_maps(left, right, bases, variant=self.cfg.saliency_variant)
        k, rows, cols = maps.shape
        self._publish("responses", self._responses_pub, maps.reshape(k * rows, cols), stamp)

    def _publish(self, key: str, pub, pixels: np.ndarray, stamp) -> None:
        self._sent[key] = image_cdr(pixels.astype(np.float32, copy=False), stamp=stamp)
        pub.publish(self._sent[key])


def main(args: list[str] | None = None) -> None:
    """Entry point ``aec-encoder``."""
    spin_node(EncoderNode, args)


if __name__ == "__main__":
    main()
