"""``sim_head`` node: the simulated stereo head on ROS 2 (rclpy only here and in its output).

Parameters (all read-only: they are frozen into :class:`~sim_head.head_params.HeadNodeConfig`
at start-up; run ``sim_head_node --help`` for the table) choose the renderer, seed, scene split and the mode:

* ``lockstep`` (training, deterministic for a seed): publish frame k, then render frame k+1 only
  once, for every joint in ``lockstep_joints``, a ``/head/command`` stamped with frame k's stamp
  arrived; with ``frames_per_fixation`` N > 1 the gaze joints (tilt, version) are awaited only
  on the last frame of each fixation (k % N == N - 1), where the saccade scheduler answers.
  Commands for older frames are dropped with a warning. Frame 0 waits until a commander
  is connected (and ``start_after_node``, e.g. the recorder, subscribes to the
  ``start_after_topics``: the left eye and the commands by default); a missing
  answer is reported every ``stall_timeout`` seconds and frame k is published again unchanged
  (same stamp, same pixels), so a subscriber that connected late still gets it. Consumers must
  treat a repeated stamp as a duplicate. The rule is :class:`sim_head.lockstep.LockStep`.
* ``realtime``: a 25 Hz steady timer renders with the latest commands, like a real camera.
  A command stamped before the newest one already taken for one of its joints, or more than
  ``realtime_max_command_age`` frames before the frame now out, is stale and dropped (it would
  move the joint back to an older decision, or answer a view long gone;
  :mod:`sim_head.command_stats`).

``~/command_stats`` (std_srvs/Trigger, JSON): frames published, commands taken, late (the next
frame was out when they arrived) and stale ones, and the latency of each command from the
publication of the frame its stamp names to its arrival here (:mod:`sim_head.command_stats`).

What a frame publishes, in which order: :mod:`sim_head.head_frames`. Invalid parameters make the node refuse to start, naming the parameter and the reason; bad
commands (non-finite, unknown joints, mismatched lengths, off-grid or stale stamps) are dropped
with a warning and targets beyond the limits are clamped with a warning. Nothing crashes the node.

Joint states name the URDF's joints (``eyes_tilt``, ``left_eye_pan``, ``right_eye_pan``), so
``robot_state_publisher`` can place the eyes; commands name iCub's degrees of freedom
(``eyes_tilt``, ``eyes_version``, ``eyes_vergence``; :mod:`sim_head.kinematics` converts).
With ``publish_tf`` (default) the node also publishes ``robot_description`` and, where
``tf2_msgs`` is installed, ``/tf_static`` and ``/tf`` (:mod:`sim_head.head_tf`).

Checkpoints (``checkpoint_dir``, ``checkpoint_every_frames``): once the commands answering
frame k are applied (k + 1 a multiple of N), the simulator's state (scene generator, how the
scene was made, pose, frame index: ``HeadSimulator.get_state``) goes to
``<checkpoint_dir>/sim_head_<k + 1:08d>.json``; ``initial_state`` starts from such a file, and
the first frame published is then k + 1 (with its scene announced on ``/head/scene``).

``/head/randomize_scene`` (std_srvs/Trigger) changes the scene from the next rendered frame on,
at most once per rendered frame: a repeated call before that frame (a client whose reply was
lost asks again) answers with the scene already chosen. In lock-step, where the next frame
waits for the requester's answer, repeating a request is therefore safe.

QoS (see :mod:`aec_wire.qos`): frame topics reliable keep-last 5 (a lost frame would stall
lock-step; one frame is in flight), commands reliable keep-last 10, ``/head/scene`` transient
local, so late joiners learn the current scene; ``robot_description`` and ``/tf_static`` too.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from aec_wire import topics
from aec_wire.checkpoint_files import CheckpointSchedule, write_json_atomically
from aec_wire.drops import DropCounter
from aec_wire.messages import (
    FRAME_PERIOD_NS,
    JointCommandError,
    MessageFormatError,
    frame_stamp,
    parse_joint_command,
    parse_joint_state,
    stamp_to_frame,
)
from aec_wire.params import check_overrides, declare_config
from aec_wire.params import parameters_help as params_help
from aec_wire.qos import COMMAND_QOS, make_subscription
from aec_wire.spin import init_stoppable, node_name_of, refuse_start, spin_events
from sim_head.command_stats import COMMAND_STATS_SERVICE, CommandStats
from sim_head.head import HeadConfig, HeadSimulator
from sim_head.head_frames import POSE_FIELDS, FrameOutput
from sim_head.head_params import HeadNodeConfig
from sim_head.head_tf import TF_AVAILABLE, RobotModelOutput
from sim_head.kinematics import JOINT_NAMES, HeadPose, urdf_joint_positions
from sim_head.lockstep import GAZE_JOINTS, LockStep
from sim_head.urdf_model import urdf_path

__all__ = ["HeadNode", "HeadNodeConfig", "main"]

NODE_NAME = "sim_head"
_START_POLL_S = 0.02
_CLAMP_WARNING_PERIOD_S = 1.0
STATE_FORMAT = "sim_head-state"  # the checkpoint file's "format" (version 1)


def parameters_help() -> str:
    """The parameter table printed by ``sim_head_node --help``."""
    return params_help(HeadNodeConfig, summary=__doc__.split("\n\n")[0],
                       usage="usage: sim_head_node [--help] [--ros-args -p NAME:=VALUE ...]")  # fmt: skip


class HeadNode(Node):
    """Publishes the head's frames and applies ``/head/command`` (see the module docstring).

    Raises
    ------
    ValueError, rclpy.exceptions.ParameterException
        At construction, if a parameter is invalid (the message names it and says why).
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.config = declare_config(self, HeadNodeConfig)
        cfg = self.config

        self.sim = HeadSimulator(HeadConfig(renderer=cfg.renderer), seed=cfg.seed)
        if cfg.scene_split != "train":
            self.sim.randomize_scene(split=cfg.scene_split)
        self._scene_pending = True  # announce the start scene with the first frame
        # the simulator's state every checkpoint_every_frames, taken once frame k's commands
        # are applied: what frame k + 1 is rendered from
        self._checkpoints = CheckpointSchedule(
            self.get_name(), cfg, lambda path: write_json_atomically(path, self._state_doc()),
            suffix=".json")  # fmt: skip
        if cfg.initial_state:
            self._load_state(cfg.initial_state)
        self._checkpoints.start()

        self._out = FrameOutput(self, self.sim, publish_depth=cfg.publish_depth)
        urdf = urdf_path()
        # robot_state_publisher's job; left to it when it runs (publish_tf false)
        self._robot = RobotModelOutput(self, urdf.read_text()) if cfg.publish_tf else None
        self._command_sub = make_subscription(
            self, JointState, topics.HEAD_COMMAND, self._on_command, COMMAND_QOS, raw=True
        )
        self._command_topic = self._command_sub.topic_name  # resolved: for the log lines
        self.drops = DropCounter(self)
        self.create_service(Trigger, topics.RANDOMIZE_SCENE, self._on_randomize_scene)
        self.command_stats = CommandStats()
        self.create_service(Trigger, COMMAND_STATS_SERVICE, self._on_command_stats)

        self._frame = -1  # index of the last published frame; -1 before frame 0
        # self._frame at the last randomize_scene call that changed the scene (not the same as
        # _scene_pending, which also announces the start scene with frame 0)
        self._scene_changed_at: int | None = None
        self._targets: dict[str, float] = {}
        self._lockstep = LockStep(cfg.lockstep_joints, cfg.frames_per_fixation)
        self._last_clamp_warning = -math.inf
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # never sim time: we are its source
        if cfg.mode == "lockstep":
            self._start_timer = self.create_timer(_START_POLL_S, self._try_start, clock=steady)
            self.create_timer(min(cfg.stall_timeout, 1.0) / 2, self._check_stall, clock=steady)
        else:
            self.create_timer(self.sim.frame_period, self._realtime_tick, clock=steady)
        self.get_logger().info(
            f"mode={cfg.mode} renderer={cfg.renderer} seed={cfg.seed} split={cfg.scene_split}"
            + (f" lockstep_joints={list(cfg.lockstep_joints)}" if cfg.mode == "lockstep" else "")
        )
        if cfg.publish_tf:
            self.get_logger().info(
                f"robot_description from {urdf}; "
                + ("/tf_static and /tf from it" if TF_AVAILABLE else
                   "no tf2_msgs installed: /tf and /tf_static not published (aec-recorder "
                   "writes them into its bags)")
            )

    def _state_doc(self) -> dict[str, Any]:
        """The checkpoint: the frames done and the simulator's state for the next one."""
        return {"format": STATE_FORMAT, "version": 1, "frames": self._checkpoints.frames,
                "sim": self.sim.get_state()}  # fmt: skip

    def _load_state(self, path: str) -> None:
        """Start from a checkpoint: its frame is the first one published."""
        try:
            doc = json.loads(Path(path).read_text())
            if doc.get("format") != STATE_FORMAT or doc.get("version") != 1:
                msg = f"expected a {STATE_FORMAT!r} version 1 file, got {doc.get('format')!r}"
                raise ValueError(msg)
            self.sim.set_state(doc["sim"])
            self._checkpoints.frames = int(doc["frames"])
        except (OSError, ValueError, KeyError, TypeError) as err:
            msg = f"parameter 'initial_state': {path}: {err}"
            raise ValueError(msg) from None
        self.get_logger().info(f"starting from {path}: frame {self._checkpoints.frames}")

    def destroy_node(self) -> None:
        self.sim.close()
        super().destroy_node()

    @property
    def frame(self) -> int:
        """Index of the last published frame (-1 before the first)."""
        return self._frame

    def _publish_frame(self, frame: int) -> None:
        """Render the current pose as frame ``frame`` and publish it (see :class:`FrameOutput`)."""
        self._frame = frame
        scene, self._scene_pending = (self.sim.scene.label if self._scene_pending else None), False
        self._out.publish(frame, scene=scene)
        self.command_stats.published(frame * FRAME_PERIOD_NS, self._out.sent_at)
        if self._robot is not None:
            self._robot.publish(frame_stamp(frame), urdf_joint_positions(self.sim.pose))

    def _apply_targets(self) -> None:
        """Move to the pending targets (clamped to the limits, with a warning)."""
        if not self._targets:
            return
        pose = self.sim.pose
        new = dataclasses.replace(pose, **{POSE_FIELDS[n]: v for n, v in self._targets.items()})
        self._targets.clear()
        clamped = self.sim.set_pose(new)
        # Throttled here: rclpy's own throttle inspects the caller's source on every call,
        # a cost paid on every frame while an untrained policy sits at a joint limit.
        now = time.monotonic()
        if clamped and now - self._last_clamp_warning >= _CLAMP_WARNING_PERIOD_S:
            self._last_clamp_warning = now
            self.get_logger().warning(
                f"command beyond the joint limits for {list(clamped)}: clamped "
                f"(requested {_pose_str(new)}, now {_pose_str(self.sim.pose)})"
            )

    def _advance(self) -> None:
        """Apply the commands answering the current frame and publish the next one."""
        self._apply_targets()
        self._checkpoints.frame_done(self._frame)
        # the frame after the current one; in real time the first tick's (0 or a loaded state's)
        self._publish_frame(self._checkpoints.frames)

    def _realtime_tick(self) -> None:
        self._advance()

    def _try_start(self) -> None:
        """Lock-step: publish frame 0 once a commander and a frame subscriber are connected
        (and the ``start_after_node``, if any)."""
        commander = self._command_sub.get_publisher_count() > 0
        if commander and self._out.has_subscriber() and not self._awaited_missing():
            self._start_timer.cancel()
            self.destroy_timer(self._start_timer)
            self._publish_frame(self._checkpoints.frames)  # 0, or a resumed run's next frame

    def _awaited_missing(self) -> list[str]:
        """Topics of ``start_after_topics`` that ``start_after_node`` (if set) does not
        subscribe to yet."""
        awaited = self.config.start_after_node
        if not awaited:
            return []
        namespace, _, name = awaited.rpartition("/") if awaited.startswith("/") else (
            self.get_namespace(), "", awaited)  # fmt: skip
        namespace = namespace or "/"
        return [
            topic for topic in self.config.start_after_topics
            if not any(i.node_name == name and i.node_namespace == namespace
                       for i in self.get_subscriptions_info_by_topic(topic))
        ]  # fmt: skip

    def _check_stall(self) -> None:
        waited = time.monotonic() - self._out.sent_at
        if waited < self.config.stall_timeout:
            return
        missing = self._lockstep.missing(self._frame)
        commanders = self._command_sub.get_publisher_count()
        if self._frame < 0:
            awaited = self.config.start_after_node
            node = ""
            if awaited:
                missing_topics = self._awaited_missing()
                state = f"not yet on {missing_topics}" if missing_topics else "subscribed"
                node = f" and node {awaited!r} on {list(self.config.start_after_topics)} ({state})"
            self.get_logger().warning(
                f"lock-step not started after {waited:.1f} s: waiting for a {self._command_topic} "
                f"publisher ({commanders} connected) and a subscriber of the eyes or "
                f"{topics.resolve_for(self, topics.JOINT_STATES)}{node} before publishing frame 0"
            )
            self._out.sent_at = time.monotonic()
            return
        stamp = frame_stamp(self._frame)
        self.get_logger().warning(
            f"lock-step stalled {waited:.1f} s at frame {self._frame} "
            f"(t={stamp.sec}.{stamp.nanosec:09d}): no {self._command_topic} stamped with it for "
            f"{missing} yet ({commanders} command publisher(s) connected); "
            f"re-publishing frame {self._frame} unchanged"
            + (" (a saccade scheduler with hold_every_frame false answers the gaze only on each "
               "fixation's last frame: set this node's frames_per_fixation to its value)"
               if missing and set(missing) <= set(GAZE_JOINTS) and self.config.frames_per_fixation == 1
               else "")
        )
        self._out.send_again()

    def _on_command(self, data: bytes) -> None:
        arrived = time.monotonic()
        lockstep = self.config.mode == "lockstep"
        try:
            msg = parse_joint_state(data)
            targets = parse_joint_command(msg, JOINT_NAMES)
            # Lock-step needs the stamp on the frame grid; real time takes any stamp and
            # only refuses a stale one (older than a command taken, or too old).
            frame = stamp_to_frame(msg.header.stamp) if lockstep else self._frame
        except (JointCommandError, MessageFormatError) as err:
            self.drops.drop(self._command_topic, str(err))
            return
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        current_ns = self._frame * FRAME_PERIOD_NS if self._frame >= 0 else None
        self.command_stats.arrived(stamp_ns, arrived, current_ns)
        if lockstep:
            reason = LockStep.drop_reason(frame, self._frame)
        else:
            reason = self.command_stats.realtime_stale_reason(
                stamp_ns, targets, current_ns,
                self.config.realtime_max_command_age * FRAME_PERIOD_NS)
        if reason is not None:
            self.drops.drop(self._command_topic, reason)
            return
        self.command_stats.taken(stamp_ns, targets)
        self._targets.update(targets)
        if lockstep and self._lockstep.answer(self._frame, targets):
            self._advance()

    def _on_command_stats(self, _request: Trigger.Request, response: Trigger.Response
                          ) -> Trigger.Response:
        response.success = True
        response.message = json.dumps(self.command_stats.as_dict())
        return response

    def _on_randomize_scene(
        self, request: Trigger.Request, response: Trigger.Response
    ) -> Trigger.Response:
        """New textures, depths and offsets; visible from the next rendered frame on."""
        repeat = self._scene_changed_at == self._frame
        if not repeat:
            try:
                self.sim.randomize_scene(split=self.config.scene_split)
            except Exception as err:  # a failed scene must be reported, not kill the node
                response.success = False
                response.message = f"scene randomisation failed: {type(err).__name__}: {err}"
                self.get_logger().error(response.message)
                return response
            self._scene_pending = True
            self._scene_changed_at = self._frame
        response.success = True
        response.message = f"scene {self.sim.scene.label} from frame {self._frame + 1} on" + (
            " (already changed for that frame: one change per rendered frame)" if repeat else "")
        return response


def _pose_str(pose: HeadPose) -> str:
    return ", ".join(f"{n}={getattr(pose, f):+.4f}" for n, f in POSE_FIELDS.items())


def main(args: Sequence[str] | None = None) -> None:
    """Entry point ``sim_head_node`` / ``sim-head-node``; ``--help`` lists the parameters."""
    argv = list(sys.argv if args is None else args)
    if any(a in ("-h", "--help") for a in remove_ros_args(argv)[1:]):
        print(parameters_help())
        return
    stop = init_stoppable(argv)  # Jazzy's init is no context manager yet
    try:
        try:
            node = HeadNode()
            check_overrides(node)
        except (ValueError, ParameterException) as err:
            raise refuse_start(node_name_of(argv, NODE_NAME), err) from None
        spin_events(node, stop=stop)
    except ExternalShutdownException:
        pass
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
