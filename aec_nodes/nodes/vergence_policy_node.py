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
import math
from typing import Any

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState

from aec_nodes.agent import VergencePolicy
from aec_nodes.nodes.common import (
    Checkpointer,
    LearnerConfig,
    finite,
    load_initial,
    receive_image,
    receive_joints,
)
from aec_wire import topics
from aec_wire.drops import DropCounter
from aec_wire.messages import image_cdr, joint_state_msg
from aec_wire.params import declare_config, param
from aec_wire.qos import COMMAND_QOS, FRAME_QOS, make_publisher, make_subscription
from aec_wire.spin import spin_node
from aec_wire.stamp_joiner import StampJoiner
from sim_head.kinematics import HEAD_VERGENCE_LIMITS_DEG, VERGENCE_ACTIONS_DEG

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

    def __post_init__(self) -> None:
        super().__post_init__()
        n_actions = self.agent_config().nac.n_actions
        if len(self.vergence_actions_deg) != n_actions:
            msg = (f"parameter 'vergence_actions_deg' must list {n_actions} actions, "
                   f"got {len(self.vergence_actions_deg)}")  # fmt: skip
            raise ValueError(msg)
        bounds = self.vergence_range_deg
        if len(bounds) != 2 or not bounds[0] < bounds[1]:
            msg = f"parameter 'vergence_range_deg' must be [min, max] with min < max, got {list(bounds)}"
            raise ValueError(msg)


class VergencePolicyNode(Node):
    """Thin ROS shell around :class:`VergencePolicy` (see the module docstring for the topics)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("vergence_policy", **kwargs)
        self.cfg = declare_config(self, VergencePolicyConfig)
        self._deltas = np.radians(np.asarray(self.cfg.vergence_actions_deg, dtype=np.float64))
        agent_cfg = self.cfg.agent_config()
        self._n_features = agent_cfg.n_pooled
        self._n_reward = 1 + len(agent_cfg.scale_names)  # reward, then E per scale
        self._range = tuple(math.radians(b) for b in self.cfg.vergence_range_deg)
        # The generator AecAgent(seed) gives its policy, so graph and in-process runs agree.
        _, policy_rng = np.random.default_rng(self.cfg.seed).spawn(2)
        self.policy = VergencePolicy(agent_cfg, policy_rng)
        self.checkpoints = Checkpointer(self, self.cfg, self._state_parts)
        initial = load_initial(self, self.cfg, ("policy", "node"))
        if initial is not None:
            self.policy.load_state_dict(initial["policy"])
            self.checkpoints.frames = int(initial["node"]["frames"])
        self.checkpoints.start()

        self._command_pub = make_publisher(self, JointState, topics.HEAD_COMMAND, COMMAND_QOS)
        self._policy_pub = make_publisher(self, Image, topics.VERGENCE_POLICY, FRAME_QOS)
        self._command, self._policy_msg = JointState(), b""
        self.drops = DropCounter(self)
        self._joiner = StampJoiner(("features", "reward", "joints"), self._on_frame, self._on_repeat,
                                   self._on_stale)  # fmt: skip
        make_subscription(self, Image, topics.VERGENCE_FEATURES, self._on_features, FRAME_QOS,
                          raw=True)  # fmt: skip
        make_subscription(self, Image, topics.REWARD, self._on_reward, FRAME_QOS, raw=True)
        make_subscription(self, JointState, topics.JOINT_STATES, self._on_joints, FRAME_QOS,
                          raw=True)  # fmt: skip

    def _state_parts(self) -> dict:
        return {"policy": self.policy.state_dict(), "node": {"frames": self.checkpoints.frames}}

    def _on_features(self, data: bytes) -> None:
        got = receive_image(self.drops, topics.VERGENCE_FEATURES, data, encoding="32FC1",
                            shape=(1, self._n_features), check=finite)  # fmt: skip
        if got is not None:
            self._joiner.put(got[0], "features", got[1][0])

    def _on_reward(self, data: bytes) -> None:
        got = receive_image(self.drops, topics.REWARD, data, encoding="32FC1",
                            shape=(1, self._n_reward), check=finite)  # fmt: skip
        if got is not None:
            self._joiner.put(got[0], "reward", float(got[1][0, 0]))

    def _on_joints(self, data: bytes) -> None:
        got = receive_joints(self.drops, topics.JOINT_STATES, data, (VERGENCE,))
        if got is not None:
            frame, (vergence,), stamp = got
            self._joiner.put(frame, "joints", (vergence, stamp))

    def _on_stale(self, frame: int, slot: str) -> None:
        topic = {"features": topics.VERGENCE_FEATURES, "reward": topics.REWARD,
                 "joints": topics.JOINT_STATES}[slot]  # fmt: skip
        self.drops.drop(topic, f"frame {frame}: stale (frame {self._joiner.last} is done)")

    def _on_frame(self, frame: int, got: dict) -> None:
        vergence, stamp = got["joints"]
        new_fixation = frame % self.cfg.frames_per_fixation == 0
        action, probs = self.policy.step(got["features"], got["reward"], new_fixation, self.cfg.greedy,
                                         vergence=math.degrees(vergence))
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
