"""The ``vergence_policy`` node: features + reward + joint states -> vergence command; learns.

Pairs ``/aec/vergence_features``, ``/aec/reward`` and ``/head/joint_states`` by exact stamp and
runs :meth:`aec_nodes.agent.VergencePolicy.step` (natural actor-critic, updates only within a
fixation: the first frame of each fixation, from the frame index in the stamp, starts a new one).
Publishes, stamped with the frame answered:

- ``/head/command``: ``eyes_vergence`` = current vergence + the chosen action (absolute, rad).
- ``/aec/vergence_policy``: ``32FC1`` 1 x (1 + n_actions), [action index, action probabilities].
"""

from __future__ import annotations

import dataclasses
from typing import Any
import math

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState

from aec_nodes.agent import VergencePolicy
from aec_nodes.nodes.common import Checkpointer, LearnerConfig, load_initial
from aec_wire.params import declare_config, param
from aec_wire.spin import spin_node
from aec_wire.stamp_joiner import StampJoiner
from sim_head.kinematics import HEAD_VERGENCE_LIMITS_DEG, VERGENCE_ACTIONS_DEG
from aec_wire.messages import (
    MessageFormatError,
    image_cdr,
    image_to_array,
    joint_state_msg,
    parse_image,
    parse_joint_state,
    stamp_to_frame,
)
from aec_wire.qos import COMMAND_QOS, FRAME_QOS
from aec_wire import topics

__all__ = ["VergencePolicyConfig", "VergencePolicyNode", "main"]

VERGENCE = "eyes_vergence"


@dataclasses.dataclass(frozen=True)
class VergencePolicyConfig(LearnerConfig):
    """Parameters of the ``vergence_policy`` node."""

    frames_per_fixation: int = param(
        10, "frames per fixation; learning never crosses a fixation boundary", low=1, high=10000
    )
    vergence_actions_deg: tuple[float, ...] = param(
        list(VERGENCE_ACTIONS_DEG),
        "vergence changes the 11 actions stand for, degrees (the head rig's actions)",
    )
    greedy: bool = param(False, "take the most probable action instead of sampling")
    vergence_range_deg: tuple[float, ...] = param(
        list(HEAD_VERGENCE_LIMITS_DEG),
        "[min, max] degrees the vergence commands are kept in: the learning range, narrower "
        "than the joint's (the in-process driver's rig uses the same, aec_nodes.rigs)",
    )


class VergencePolicyNode(Node):
    """Thin ROS shell around :class:`VergencePolicy` (see the module docstring for the topics)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("vergence_policy", **kwargs)
        self.cfg = declare_config(self, VergencePolicyConfig)
        self._deltas = np.radians(np.asarray(self.cfg.vergence_actions_deg, dtype=np.float64))
        agent_cfg = self.cfg.agent_config()
        self._n_features = agent_cfg.nac.n_features
        self._n_reward = 1 + len(agent_cfg.scale_names)  # reward, then E per scale
        if len(self._deltas) != agent_cfg.nac.n_actions:
            msg = (
                f"parameter 'vergence_actions_deg' must list {agent_cfg.nac.n_actions} actions, "
                f"got {len(self._deltas)}"
            )
            raise ValueError(msg)
        bounds = self.cfg.vergence_range_deg
        if len(bounds) != 2 or not bounds[0] < bounds[1]:
            msg = f"parameter 'vergence_range_deg' must be [min, max] with min < max, got {list(bounds)}"
            raise ValueError(msg)
        self._range = (math.radians(bounds[0]), math.radians(bounds[1]))
        # The generator AecAgent(seed) gives its policy, so graph and in-process runs agree.
        _, policy_rng = np.random.default_rng(self.cfg.seed).spawn(2)
        self.policy = VergencePolicy(agent_cfg, policy_rng)
        self.checkpoints = Checkpointer(self, self.cfg, self._state_parts)
        initial = load_initial(self, self.cfg)
        if initial is not None:
            self.policy.load_state_dict(initial["policy"])
            self.checkpoints.frames = int(initial["node"]["frames"])
        self.checkpoints.start()

        self._command_pub = self.create_publisher(JointState, topics.HEAD_COMMAND, COMMAND_QOS)
        self._policy_pub = self.create_publisher(Image, topics.VERGENCE_POLICY, FRAME_QOS)
        self._command, self._policy_msg = JointState(), b""
        self._joiner = StampJoiner(
            ("features", "reward", "joints"), self._on_frame, self._on_repeat
        )
        self.create_subscription(
            Image, topics.VERGENCE_FEATURES, self._on_features, FRAME_QOS, raw=True
        )
        self.create_subscription(Image, topics.REWARD, self._on_reward, FRAME_QOS, raw=True)
        self.create_subscription(
            JointState, topics.JOINT_STATES, self._on_joints, FRAME_QOS, raw=True
        )

    def _state_parts(self) -> dict:
        return {"policy": self.policy.state_dict(), "node": {"frames": self.checkpoints.frames}}

    def _row(self, topic: str, data: bytes, width: int) -> tuple[int, np.ndarray] | None:
        try:
            msg = parse_image(data)
            row = image_to_array(msg, encoding="32FC1", shape=(1, width))
            frame = stamp_to_frame(msg.header.stamp)
        except MessageFormatError as exc:
            self.get_logger().warning(f"dropping {topic}: {exc}")
            return None
        if not np.all(np.isfinite(row)):
            self.get_logger().warning(f"dropping {topic} frame {frame}: non-finite values")
            return None
        return frame, row[0]

    def _on_features(self, data: bytes) -> None:
        got = self._row(topics.VERGENCE_FEATURES, data, self._n_features)
        if got is not None:
            self._joiner.put(got[0], "features", got[1])

    def _on_reward(self, data: bytes) -> None:
        got = self._row(topics.REWARD, data, self._n_reward)
        if got is not None:
            self._joiner.put(got[0], "reward", float(got[1][0]))

    def _on_joints(self, data: bytes) -> None:
        try:
            msg = parse_joint_state(data)
            frame = stamp_to_frame(msg.header.stamp)
            vergence = msg.position[list(msg.name).index(VERGENCE)]
        except (MessageFormatError, ValueError, IndexError) as exc:
            self.get_logger().warning(f"dropping /head/joint_states: expected {VERGENCE}: {exc}")
            return
        if not math.isfinite(vergence):
            self.get_logger().warning(f"dropping /head/joint_states frame {frame}: {vergence}")
            return
        self._joiner.put(frame, "joints", (float(vergence), msg.header.stamp))

    def _on_frame(self, frame: int, got: dict) -> None:
        vergence, stamp = got["joints"]
        new_fixation = frame % self.cfg.frames_per_fixation == 0
        action, probs = self.policy.step(
            got["features"], got["reward"], new_fixation, self.cfg.greedy
        )
        target = min(max(vergence + float(self._deltas[action]), self._range[0]), self._range[1])
        self._command = joint_state_msg({VERGENCE: target}, stamp=stamp, out=self._command)
        self._command_pub.publish(self._command)
        row = np.concatenate([[float(action)], probs]).astype(np.float32)[None, :]
        self._policy_msg = image_cdr(row, stamp=stamp)
        self._policy_pub.publish(self._policy_msg)
        self.checkpoints.frame_done(frame)

    def _on_repeat(self, _frame: int) -> None:
        """The head re-sent the last frame: answer again, without learning from it twice."""
        if self._policy_msg:  # something was answered before
            self._command_pub.publish(self._command)
            self._policy_pub.publish(self._policy_msg)


def main(args: list[str] | None = None) -> None:
    """Entry point ``aec-vergence-policy``."""
    spin_node(VergencePolicyNode, args)


if __name__ == "__main__":
    main()
