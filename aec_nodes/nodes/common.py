"""What the learning nodes share: seed and checkpoint parameters, and the checkpointer.

The generic node plumbing (declared parameters, stamp pairing, spinning) is in :mod:`aec_wire`,
which the head node uses too.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rclpy.node import Node
from std_srvs.srv import Trigger

from aec_nodes.agent import AgentConfig
from aec_nodes.checkpoints import checkpoint_name
from aec_nodes.nac import NacConfig
from aec_nodes.state import load_state, save_state
from aec_wire.params import param

__all__ = ["Checkpointer", "LearnerConfig", "load_initial"]


@dataclasses.dataclass(frozen=True)
class LearnerConfig:
    """Parameters every learning node has: seed and checkpointing."""

    seed: int = param(0, "seed of this node's random generator (same seed, same run)", low=0)
    checkpoint_dir: str = param("", "folder for <node>_<frame:08d>.npz checkpoints ('' = none)")
    checkpoint_every_frames: int = param(
        0, "write a checkpoint after every N frames processed (0 = only on ~/save_state)", low=0
    )
    initial_state: str = param("", "checkpoint .npz to start from ('' = learn from nothing)")
    wide_scale: int = param(
        AgentConfig.__dataclass_fields__["wide_scale"].default,
        "down-sampling factor of the fourth, wide vergence scale (even; 0 = the paper's three "
        "scales); encoder and vergence_policy must agree", low=0, high=24,
    )

    def agent_config(self) -> AgentConfig:
        """The learners' AgentConfig: the defaults with this node's wide scale."""
        return AgentConfig.with_policy(NacConfig(), wide_scale=self.wide_scale)


class Checkpointer:
    """The ``~/save_state`` service and periodic ``<dir>/<node>_<frames:08d>.npz`` checkpoints.

    ``frames`` in the file name is the number of frames the node has processed (the index of the
    last one + 1), so checkpoints of different learners taken at the same frame share a name
    suffix and can be evaluated together.
    """

    def __init__(self, node: Node, cfg: LearnerConfig, parts: Callable[[], dict[str, Any]]):
        self._node = node
        self._parts = parts
        self._every = cfg.checkpoint_every_frames
        self._dir = Path(cfg.checkpoint_dir) if cfg.checkpoint_dir else None
        self.frames = 0
        if self._every and self._dir is None:
            msg = "checkpoint_every_frames > 0 needs a checkpoint_dir, got ''"
            raise ValueError(msg)
        node.create_service(Trigger, "~/save_state", self._on_save)

    def path(self, frames: int) -> Path:
        assert self._dir is not None
        return self._dir / checkpoint_name(self._node.get_name(), frames)

    def save(self) -> Path:
        """Write the current state now; returns the file written."""
        if self._dir is None:
            msg = f"{self._node.get_name()}: expected a checkpoint_dir to save into, got ''"
            raise RuntimeError(msg)
        os.makedirs(self._dir, exist_ok=True)
        path = self.path(self.frames)
        save_state(path, self._parts())
        return path

    def start(self) -> None:
        """Save the starting state (frames 0, or the loaded one's) when saving periodically,
        so a learning curve starts from the untrained point."""
        if self._every and self.frames % self._every == 0:
            self.save()

    def frame_done(self, frame: int) -> None:
        """Call after frame ``frame`` was processed; saves when the schedule says so."""
        self.frames = frame + 1
        if self._every and self.frames % self._every == 0:
            self.save()

    def _on_save(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            response.message = str(self.save())
            response.success = True
        except (OSError, RuntimeError) as exc:
            response.success, response.message = False, str(exc)
        return response


def load_initial(node: Node, cfg: LearnerConfig) -> dict[str, Any] | None:
    """The parts of ``cfg.initial_state`` (None when empty), logged so runs are traceable."""
    if not cfg.initial_state:
        return None
    parts = load_state(cfg.initial_state)
    node.get_logger().info(f"starting from {cfg.initial_state}")
    return parts
