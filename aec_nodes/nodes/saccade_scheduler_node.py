"""The ``saccade_scheduler`` node: fixation clock, inhibition of return, saccades, scene changes.

Frame k (from the stamp of ``/head/joint_states``) belongs to fixation ``k // frames_per_fixation``.
With ``hold_every_frame`` the node answers every frame with a ``/head/command`` holding
``eyes_tilt`` and ``eyes_version`` (for a head whose lock-step awaits the gaze on every frame);
without, only the last frame of each fixation (the head's ``frames_per_fixation`` set to the
same N: the training graph, one message and one wake-up less per frame). On the last frame it
waits for ``/aec/saliency_map`` of that frame and takes the saccade step of the in-process driver
(:func:`aec_nodes.saccades.head_saccade`): the next target is sampled from saliency x IOR among
the pixels reachable from the current pose within ``tilt_limits_deg`` / ``version_limits_deg``
(the head's joint limits), then converted with the left ``camera_info`` K into the exact tilt
and version that look through it at that pose, and commanded; the head applies them with the
frame's vergence action and renders the next frame there. A target that still needs clamping (only when nothing is
reachable) is clamped here, counted in ``clamps_`` and logged at debug level (before the first
camera_info the answer waits for one: the lock-step head re-sends a frame it waits for, its
camera_info included, so a subscription that matched late still gets one). It publishes the
target on ``/aec/fixation`` (x = column, y = row of the left image, z = index of the fixation
that starts). Every ``fixations_per_scene`` fixations the next fixation starts in a new scene
instead of after a saccade (as in the in-process driver): the node calls
``/head/randomize_scene`` (waiting for the service if it is not up yet), clears the IOR memory
and commands the held gaze once the head answered; a request unanswered for
``scene_service_timeout`` seconds is sent again at the head's next re-send of the frame
(:mod:`aec_nodes.nodes.scene_client`).

With ``checkpoint_dir`` and ``checkpoint_every_frames`` it saves, once frame k is answered
(k + 1 a multiple of N), ``saccade_scheduler_<k + 1:08d>.npz``: the target generator, the IOR
memory, the held gaze and the counters, everything its next commands depend on besides the
frame index; ``initial_state`` starts it from such a file (a resumed graph, ``aec-launch
--resume``).
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial
from typing import Any

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_srvs.srv import Trigger

from aec_nodes.nodes.common import (
    Checkpointer,
    PeerWait,
    camera_matrix,
    last_of_fixation,
    load_initial,
    receive_image,
    receive_joints,
)
from aec_nodes.nodes.scene_client import SceneClient
from aec_nodes.saccade_policy import TARGET_STREAM
from aec_nodes.saccades import GazeLimits, InhibitionOfReturn, head_saccade
from aec_nodes.state import rng_state, set_rng_state
from aec_wire import topics
from aec_wire.checkpoint_files import CheckpointParams
from aec_wire.drops import DropCounter
from aec_wire.messages import joint_state_msg, stamp_to_frame
from aec_wire.params import declare_config, param
from aec_wire.qos import COMMAND_QOS, FRAME_QOS, make_publisher, make_subscription
from aec_wire.spin import spin_node
from aec_wire.stamp_joiner import StampJoiner

__all__ = ["SaccadeSchedulerConfig", "SaccadeSchedulerNode", "main"]

TILT, VERSION, VERGENCE = "eyes_tilt", "eyes_version", "eyes_vergence"


@dataclasses.dataclass(frozen=True)
class SaccadeSchedulerConfig(CheckpointParams):
    """Parameters of the ``saccade_scheduler`` node (its checkpoints: the target generator,
    the IOR memory, the held gaze and the counters, for a resumed run)."""

    seed: int = param(0, "seed of the target sampling generator", low=0)
    frames_per_fixation: int = param(10, "frames per fixation (paper: 10)", low=1, high=10000)
    fixations_per_scene: int = param(
        30, "fixations between scene changes (paper: 30; 0 = never change)", low=0
    )
    ior_sigma1: float = param(20.0, "IOR width around the last fixation, px (Eq. 20)", low=0.1)
    ior_sigma2: float = param(10.0, "IOR width around the one before, px (Eq. 21)", low=0.1)
    randomize_service: str = param(topics.RANDOMIZE_SCENE, "std_srvs/Trigger scene change")
    scene_service_timeout: float = param(
        4.0,
        "seconds without an answer to a scene change before it is requested again, at the "
        "head's next re-send of the frame (a lost reply would stall the lock-step for good; "
        "below the head's stall_timeout, 5 s, so its first re-send retries)",
        low=0.01,
    )
    tilt_limits_deg: tuple[float, float] = param(
        (-30.0, 30.0), "eyes_tilt range (low, high) in degrees that targets must stay within: "
        "the head's joint limits (sim_head's default +-30)"
    )
    version_limits_deg: tuple[float, float] = param(
        (-30.0, 30.0), "eyes_version range (low, high) in degrees, as tilt_limits_deg"
    )
    hold_every_frame: bool = param(
        True,
        "answer every frame with the held gaze (true), or only the last frame of each fixation "
        "(false: for a head whose lock-step awaits the gaze there only, its frames_per_fixation)",
    )

    def __post_init__(self) -> None:
        for name in ("tilt_limits_deg", "version_limits_deg"):
            value = getattr(self, name)
            if len(value) != 2 or not all(map(math.isfinite, value)) or value[0] > value[1]:
                msg = f"parameter {name!r} must be finite (low, high) with low <= high, got {value}"
                raise ValueError(msg)

    def gaze_limits(self) -> GazeLimits:
        """The limits in radians."""
        lo_t, hi_t = (math.radians(a) for a in self.tilt_limits_deg)
        lo_v, hi_v = (math.radians(a) for a in self.version_limits_deg)
        return GazeLimits(tilt=(lo_t, hi_t), version=(lo_v, hi_v))


class SaccadeSchedulerNode(Node):
    """Thin ROS shell around IOR + target sampling (see the module docstring for the topics)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("saccade_scheduler", **kwargs)
        self.cfg = declare_config(self, SaccadeSchedulerConfig)
        self._rng = np.random.default_rng([self.cfg.seed, TARGET_STREAM])
        self._ior = InhibitionOfReturn(sigma1=self.cfg.ior_sigma1, sigma2=self.cfg.ior_sigma2)
        self._limits = self.cfg.gaze_limits()
        self.saccades_ = 0  # saccades commanded
        self.clamps_ = 0  # of which clamped into the limits (nothing reachable)
        self._hold: tuple[float, float] | None = None  # (tilt, version) commanded
        self._K: np.ndarray | None = None  # of the latest valid left camera_info
        self._info_tail = b""  # its bytes after the stamp (it comes every frame, unchanged)
        self.drops = DropCounter(self)
        # an answer waiting for a peer (camera_info, the scene service), retried when the head
        # re-sends the frame it waits for (lock-step) or camera_info arrives
        self._waiting = PeerWait(self)
        self._command = JointState()
        self._command_pub = make_publisher(self, JointState, topics.HEAD_COMMAND, COMMAND_QOS)
        self._fixation_pub = make_publisher(self, PointStamped, topics.FIXATION, FRAME_QOS)
        self._scene_client = self.create_client(Trigger, self.cfg.randomize_service)
        self._scene = SceneClient(self, self._scene_client, self.cfg.scene_service_timeout)
        self._last_frame = -1  # last frame answered (or being answered)
        self._joiner = StampJoiner(("joints", "saliency"), self._on_saccade_frame, self._resend,
                                   self._on_stale)  # fmt: skip
        self.checkpoints = Checkpointer(self, self.cfg, self._state_parts)
        initial = load_initial(self, self.cfg, ("scheduler", "node"))
        if initial is not None:
            self._load_state(initial)
        self.checkpoints.start()
        make_subscription(self, JointState, topics.JOINT_STATES, self._on_joints, FRAME_QOS,
                          raw=True)
        make_subscription(self, CameraInfo, topics.camera_info("left"), self._on_info, FRAME_QOS,
                          raw=True)  # fmt: skip
        make_subscription(self, Image, topics.SALIENCY_MAP, self._on_saliency, FRAME_QOS, raw=True)

    def _state_parts(self) -> dict:
        """What the next commands depend on besides the frame (saved at checkpoint frames)."""
        hold = np.asarray(self._hold if self._hold is not None else (), dtype=np.float64)
        return {
            "scheduler": {"rng": rng_state(self._rng), "ior": self._ior.state_dict(), "hold": hold,
                          "saccades": np.int64(self.saccades_), "clamps": np.int64(self.clamps_)},
            "node": {"frames": self.checkpoints.frames},
        }  # fmt: skip

    def _load_state(self, parts: dict) -> None:
        state = parts["scheduler"]
        set_rng_state(self._rng, state["rng"])
        self._ior.load_state_dict(state["ior"])
        hold = np.asarray(state["hold"], dtype=np.float64)
        self._hold = (float(hold[0]), float(hold[1])) if hold.size else None
        self.saccades_, self.clamps_ = int(state["saccades"]), int(state["clamps"])
        self.checkpoints.frames = int(parts["node"]["frames"])
        self._last_frame = self.checkpoints.frames - 1

    def _on_info(self, data: bytes) -> None:
        # The head sends the same camera_info every frame but for the stamp (encapsulation 4 +
        # stamp 8 bytes): only a message that differs from the last valid one is parsed, so
        # each bad one is refused (and counted) when it arrives, at no cost per frame.
        tail = bytes(data[12:])
        if tail != self._info_tail or self._K is None:
            K = camera_matrix(self.drops, topics.camera_info("left"), data)
            if K is None:
                return
            self._K, self._info_tail = K, tail
        self._waiting.retry()

    def _intrinsics(self) -> np.ndarray | None:
        """K of the latest valid left camera_info (None before the first)."""
        return self._K

    def _on_stale(self, frame: int, slot: str) -> None:
        topic = topics.JOINT_STATES if slot == "joints" else topics.SALIENCY_MAP
        self.drops.drop(topic, f"frame {frame}: stale (frame {self._joiner.last} is done)")

    def _on_joints(self, data: bytes) -> None:
        got = receive_joints(self.drops, topics.JOINT_STATES, data, (TILT, VERSION, VERGENCE))
        if got is None:
            return
        frame, pose, stamp = got
        if frame < self._last_frame:
            self.drops.drop(topics.JOINT_STATES,
                            f"frame {frame}: stale (frame {self._last_frame} is answered)")
            return
        if self._hold is None:
            self._hold = (pose[0], pose[1])
        if last_of_fixation(frame, self.cfg.frames_per_fixation):
            self._last_frame = max(self._last_frame, frame)
            self._joiner.put(frame, "joints", (pose, stamp))
            return
        if self.cfg.hold_every_frame:
            if frame == self._last_frame:
                self._resend(frame)
            elif frame > self._last_frame:
                self._last_frame = frame
                self._publish_command(self._hold, stamp)
        self.checkpoints.frame_done(frame)  # nothing else to do for it

    def _on_saliency(self, data: bytes) -> None:
        got = receive_image(self.drops, topics.SALIENCY_MAP, data, encoding="32FC1",
                            check=_saliency_ok)  # fmt: skip
        if got is not None:
            self._joiner.put(got[0], "saliency", got[1])

    def _on_saccade_frame(self, frame: int, got: dict) -> None:
        # a newer saccade frame (real-time head) supersedes a waiting answer or scene change
        self._waiting.clear()
        self._scene.cancel()
        pose, stamp = got["joints"]
        fixation = frame // self.cfg.frames_per_fixation + 1  # the one that starts next
        per_scene = self.cfg.fixations_per_scene
        if per_scene and fixation % per_scene == 0:
            # A new scene instead of a saccade (as the in-process driver does): nothing seen so
            # far is in it, so the IOR memory is cleared too.
            self._ior.reset()
            self._change_scene(fixation, stamp)
            return
        K = self._intrinsics()
        if K is None:
            # Holding the gaze instead would make the run depend on discovery timing.
            self._waiting.wait(frame, "a valid /head/left/camera_info",
                               partial(self._on_saccade_frame, frame, got))  # fmt: skip
            return
        s = head_saccade(got["saliency"], self._ior, self._rng, K, pose, self._limits)
        row, col, new_tilt, new_version = s.row, s.col, s.tilt, s.version
        self.saccades_ += 1
        if s.clamped:
            self.clamps_ += 1
            self.get_logger().debug(
                f"frame {frame}: target ({col}, {row}) is beyond the gaze limits from this pose; "
                f"clamped ({self.clamps_} of {self.saccades_} saccades)"
            )
        self._hold = (new_tilt, new_version)
        point = PointStamped()
        point.header.stamp, point.header.frame_id = stamp, "left_eye"
        point.point.x, point.point.y, point.point.z = float(col), float(row), float(fixation)
        self._fixation_pub.publish(point)
        self._publish_command(self._hold, stamp)
        self.checkpoints.frame_done(frame)

    def _change_scene(self, fixation: int, stamp) -> None:
        """Ask the head for a new scene; the held gaze is commanded once it answered."""
        again = partial(self._change_scene, fixation, stamp)
        if not self._scene.ready:
            # Keeping the scene instead would make the run depend on discovery timing.
            self._waiting.wait(stamp_to_frame(stamp), f"the scene service {self._scene.service}",
                               again)  # fmt: skip
            return
        hold = self._hold

        def answered(result: Trigger.Response | None) -> None:
            if result is None or not result.success:
                reason = "no answer" if result is None else result.message
                self.get_logger().error(f"scene change at fixation {fixation} failed: {reason}")
            self._publish_command(hold, stamp)
            self.checkpoints.frame_done(stamp_to_frame(stamp))

        self._scene.request(again, answered)

    def _resend(self, frame: int) -> None:
        """The head re-sent the last frame: answer again, retry what waits for a peer, or ask
        again for a scene change unanswered for ``scene_service_timeout``."""
        if self._waiting:
            self._waiting.retry()
        elif self._scene.pending:
            self._scene.retry_if_late(frame)
        elif self._command.name:
            self._command_pub.publish(self._command)

    def _publish_command(self, hold: tuple[float, float] | None, stamp) -> None:
        if hold is not None:
            self._command = joint_state_msg({TILT: hold[0], VERSION: hold[1]}, stamp=stamp,
                                            out=self._command)  # fmt: skip
            self._command_pub.publish(self._command)


def _saliency_ok(saliency: np.ndarray) -> str | None:
    if np.all(np.isfinite(saliency)) and saliency.min() >= 0.0:
        return None
    return "expected finite values >= 0"


def main(args: list[str] | None = None) -> None:
    """Entry point ``aec-saccade-scheduler``."""
    spin_node(SaccadeSchedulerNode, args)


if __name__ == "__main__":
    main()
