"""What the aec nodes share: receiving a frame's message (parse, check, or log why it is dropped),
and for the learners their seed and checkpoint parameters and the checkpointer.

The generic node plumbing (declared parameters, stamp pairing, spinning) is in :mod:`aec_wire`,
which the head node uses too.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CameraInfo
from std_srvs.srv import Trigger

from aec_nodes.agent import AgentConfig
from aec_nodes.nac import NacConfig
from aec_nodes.state import StateFormatError, load_state, save_state
from aec_wire.checkpoint_files import CheckpointParams, CheckpointSchedule
from aec_wire.drops import DropCounter
from aec_wire.messages import (
    MessageFormatError,
    image_to_array,
    parse_image,
    parse_joint_state,
    stamp_to_frame,
)
from aec_wire.params import param
from sim_head.kinematics import dofs_from_joint_state

__all__ = [
    "Checkpointer",
    "LearnerConfig",
    "PeerWait",
    "camera_matrix",
    "finite",
    "last_of_fixation",
    "load_initial",
    "receive_image",
    "receive_joints",
]


def last_of_fixation(frame: int, frames_per_fixation: int) -> bool:
    """Whether ``frame`` is the last frame of its fixation (the one the saccade follows)."""
    return frame % frames_per_fixation == frames_per_fixation - 1


def finite(values: np.ndarray) -> str | None:
    """A ``check`` for :func:`receive_image`: the reason to drop non-finite values, else None."""
    return None if np.all(np.isfinite(values)) else "non-finite values"


def receive_image(
    drops: DropCounter, topic: str, data: bytes, *, encoding: str | None = None,
    shape: tuple[int, int] | None = None, check: Callable[[np.ndarray], str | None] | None = None,
) -> tuple[int, np.ndarray, Time] | None:  # fmt: skip
    """A serialized ``sensor_msgs/Image`` of ``topic`` -> (frame, pixels view, stamp).

    None for a message that does not match ``encoding`` / ``shape``, has an off-grid stamp, or
    for which ``check(pixels)`` gives a reason; the node's ``drops`` counts it and logs why, so
    a bad message never crashes a node.
    """
    try:
        msg = parse_image(data)
        pixels = image_to_array(msg, encoding=encoding, shape=shape)
        frame = stamp_to_frame(msg.header.stamp)
    except MessageFormatError as exc:
        drops.drop(topic, str(exc))
        return None
    reason = check(pixels) if check is not None else None
    if reason is not None:
        drops.drop(topic, f"frame {frame}: {reason}")
        return None
    return frame, pixels, msg.header.stamp


def receive_joints(
    drops: DropCounter, topic: str, data: bytes, names: Sequence[str]
) -> tuple[int, tuple[float, ...], Time] | None:
    """A serialized ``sensor_msgs/JointState`` of ``topic`` -> (frame, values of the degrees of
    freedom ``names`` (``sim_head.kinematics.JOINT_NAMES``), stamp); None, counted by ``drops``
    with the reason, for a message that does not determine them
    (:func:`~sim_head.kinematics.dofs_from_joint_state`: the URDF's joints, or the old names)
    or gives non-finite ones."""
    try:
        msg = parse_joint_state(data)
        frame = stamp_to_frame(msg.header.stamp)
        dofs = dofs_from_joint_state(msg.name, msg.position)
    except (MessageFormatError, ValueError) as exc:
        drops.drop(topic, f"expected {', '.join(names)}: {exc}")
        return None
    if not all(map(math.isfinite, msg.position)):  # a joint the node does not read included
        drops.drop(topic, f"frame {frame}: expected finite positions, got {msg.position}")
        return None
    missing = [n for n in names if n not in dofs]
    if missing:
        drops.drop(topic, f"frame {frame}: its joints {msg.name} do not give {missing}")
        return None
    values = tuple(dofs[n] for n in names)
    if not all(map(math.isfinite, values)):
        drops.drop(topic, f"frame {frame}: expected finite values, got {values}")
        return None
    return frame, values, msg.header.stamp


class PeerWait:
    """An answer that waits for a peer (a first message, a service), retried on request."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._answer: Callable[[], None] | None = None
        self._warned: tuple[int, str] | None = None  # (frame, peer) last warned about

    def __bool__(self) -> bool:
        return self._answer is not None

    def wait(self, frame: int, peer: str, answer: Callable[[], None]) -> None:
        """Keep ``answer`` until ``peer`` is there (warned once per frame and peer)."""
        if self._warned != (frame, peer):
            self._warned = (frame, peer)
            self._node.get_logger().warning(
                f"frame {frame}: {peer} is not there yet; the answer waits for it"
            )
        self._answer = answer

    def retry(self) -> None:
        """Run the waiting answer (it waits again if its peer is still missing)."""
        if self._answer is not None:
            answer, self._answer = self._answer, None
            answer()

    def clear(self) -> None:
        self._answer = None


def camera_matrix(drops: DropCounter, topic: str, data: bytes) -> np.ndarray | None:
    """K (3, 3) of a serialized ``sensor_msgs/CameraInfo``; None, counted by ``drops`` with the
    reason, for a message that is not one or whose K is not a pinhole's."""
    try:
        k = deserialize_message(data, CameraInfo).k
    except RuntimeError as exc:  # rclpy's RMWError: not a CameraInfo
        drops.drop(topic, " ".join(str(exc).split()))
        return None
    K = np.asarray(k, dtype=np.float64).reshape(3, 3)
    if not (np.all(np.isfinite(K)) and K[0, 0] > 0 and K[1, 1] > 0):
        drops.drop(topic, f"expected a pinhole K, got {list(k)}")
        return None
    return K


@dataclasses.dataclass(frozen=True)
class LearnerConfig(CheckpointParams):
    """Parameters every learning node has: seed and checkpointing."""

    seed: int = param(0, "seed of this node's random generator (same seed, same run)", low=0)
    wide_scale: int = param(
        AgentConfig.__dataclass_fields__["wide_scale"].default,
        "down-sampling factor of the fourth, wide vergence scale: 0 (the paper's three scales) "
        "or even, its window 20 x factor px within the images (12: 240 px); encoder and "
        "vergence_policy must agree", low=0, high=12,
    )

    vergence_code: int = param(
        AgentConfig.__dataclass_fields__["vergence_code"].default,
        "tuning curves of the population code of the current vergence (from the joint states) "
        "in the vergence policy's input: 0 (the paper's input) or >= 2; read by "
        "vergence_policy (the encoder's checkpoints load with any value)", low=0, high=64,
    )

    greedy_average: float = param(
        NacConfig.__dataclass_fields__["greedy_average"].default,
        "rate per update of the moving average of the vergence policy's weights that greedy "
        "(test) actions use; training acts with the current weights either way; 0 = greedy "
        "actions from the current weights (the paper); read by vergence_policy",
        low=0.0, high=1.0,
    )
    greedy_average_share: float = param(
        NacConfig.__dataclass_fields__["greedy_average_share"].default,
        "greedy (test) actions from a growing average of the vergence policy's weights, an EMA "
        "whose time constant is this share of the updates so far (the larger of its rate and "
        "greedy_average's applies); 0 and greedy_average 0 = the current weights (the paper); "
        "read by vergence_policy", low=0.0, high=1.0,
    )

    def __post_init__(self) -> None:
        if self.wide_scale % 2:
            msg = f"parameter 'wide_scale' must be 0 or an even factor, got {self.wide_scale}"
            raise ValueError(msg)
        if self.vergence_code == 1:
            msg = "parameter 'vergence_code' must be 0 or >= 2 tuning curves, got 1"
            raise ValueError(msg)

    def agent_config(self) -> AgentConfig:
        """The learners' AgentConfig: the defaults with this node's wide scale, vergence code
        and greedy average."""
        return AgentConfig.with_policy(NacConfig(greedy_average=self.greedy_average,
                                                 greedy_average_share=self.greedy_average_share),
                                       wide_scale=self.wide_scale,
                                       vergence_code=self.vergence_code)


class Checkpointer(CheckpointSchedule):
    """Periodic ``<dir>/<node>_<frames:08d>.npz`` checkpoints of ``parts()`` and the
    ``~/save_state`` service that writes one on request.

    ``frames`` in the file name is the number of frames the node has processed (the index of the
    last one + 1), so checkpoints of different nodes taken at the same frame share a name
    suffix and form one set (:mod:`aec_nodes.checkpoints`).
    """

    def __init__(self, node: Node, cfg: CheckpointParams, parts: Callable[[], dict[str, Any]]):
        super().__init__(node.get_name(), cfg, lambda path: save_state(path, parts()))
        node.create_service(Trigger, "~/save_state", self._on_save)

    def _on_save(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            response.message = str(self.save())
            response.success = True
        except (OSError, RuntimeError) as exc:
            response.success, response.message = False, str(exc)
        return response


def load_initial(node: Node, cfg: CheckpointParams, required: Sequence[str]) -> dict[str, Any] | None:
    """The parts of ``cfg.initial_state`` (None when empty), logged so runs are traceable.

    Raises ``StateFormatError`` (a start error: one line, exit 2) for a file without the
    ``required`` parts, such as another node's checkpoint."""
    if not cfg.initial_state:
        return None
    parts = load_state(cfg.initial_state)
    missing = [p for p in required if p not in parts]
    if missing:
        msg = (f"parameter 'initial_state': {cfg.initial_state} lacks the part(s) "
               f"{', '.join(missing)} of a {node.get_name()} checkpoint (it holds "
               f"{', '.join(sorted(parts)) or 'none'})")
        raise StateFormatError(msg)
    node.get_logger().info(f"starting from {cfg.initial_state}")
    return parts
