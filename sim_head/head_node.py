"""``sim_head`` node: the simulated stereo head on ROS 2 (the only sim_head module using rclpy).

Parameters (all read-only: they are frozen into :class:`HeadNodeConfig` at start-up; run
``sim_head_node --help`` for the table) choose the renderer, seed, scene split and the mode:

* ``lockstep`` (training, deterministic for a seed): publish frame k, then render frame k+1 only
  once, for every joint in ``lockstep_joints``, a ``/head/command`` stamped with frame k's stamp
  arrived; with ``frames_per_fixation`` N > 1 the gaze joints (tilt, version) are awaited only
  on the last frame of each fixation (k % N == N - 1), where the saccade scheduler answers.
  Commands for older frames are dropped with a warning. Frame 0 waits until a commander
  is connected (and ``start_after_node``, e.g. the recorder, subscribes to the
  ``start_after_topics``: the left eye and the commands by default); a missing
  answer is reported every ``stall_timeout`` seconds and frame k is published again unchanged
  (same stamp, same pixels), so a subscriber that connected late still gets it. Consumers must treat a repeated stamp as a duplicate.
* ``realtime``: a 25 Hz steady timer renders with the latest commands, like a real camera.

Per frame, in this order: ``/clock``, both eyes' ``image_raw``, ``/head/joint_states`` (the
pose the frame was rendered at), then ``camera_info``, ground truth and optional depth, each
only while it has a subscriber (ground truth and depth are computed only then).
Invalid parameters make the node refuse to start, naming the parameter and the reason; bad
commands (non-finite, unknown joints, mismatched lengths, off-grid or stale stamps) are dropped
with a warning and targets beyond the limits are clamped with a warning. Nothing crashes the node.

``/head/randomize_scene`` (std_srvs/Trigger) changes the scene from the next rendered frame on,
at most once per rendered frame: a repeated call before that frame (a client whose reply was
lost asks again) answers with the scene already chosen. In lock-step, where the next frame
waits for the requester's answer, repeating a request is therefore safe.

QoS (see :mod:`aec_nodes.ros_io`): frame topics reliable keep-last 5 (a lost frame would stall
lock-step; one frame is in flight), commands reliable keep-last 10, ``/head/scene`` transient
local, so late joiners learn the current scene.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Sequence
from typing import Any

import rclpy
from geometry_msgs.msg import PointStamped
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Header
from std_srvs.srv import Trigger

from aec_wire.params import declare_config, param
from aec_wire.spin import init_stoppable, spin_events
from aec_wire.messages import (
    JointCommandError,
    MessageFormatError,
    camera_info_msg,
    frame_stamp,
    image_cdr,
    joint_state_msg,
    parse_joint_command,
    parse_joint_state,
    stamp_to_frame,
)
from aec_wire.qos import CLOCK_QOS, COMMAND_QOS, FRAME_QOS, LATCHED_QOS
from sim_head.head import RENDERERS, HeadConfig, HeadSimulator
from sim_head.kinematics import JOINT_NAMES, HeadPose
from sim_head.textures import SPLITS
from aec_wire import topics

__all__ = ["HeadNode", "HeadNodeConfig", "main"]

NODE_NAME = "sim_head"
HEAD_FRAME = "head"
# The URDF's optical frames (sim_head/urdf/icub_head.urdf).
EYE_FRAMES = {"left": "left_camera_optical_frame", "right": "right_camera_optical_frame"}
_POSE_FIELDS = dict(zip(JOINT_NAMES, ("tilt", "version", "vergence")))
GAZE_JOINTS = ("eyes_tilt", "eyes_version")  # moved by saccades only
TRUTH_TOPIC = topics.GROUND_TRUTH_JOINT_STATES
FIXATION_TOPIC = topics.GROUND_TRUTH_FIXATION_POINT
_START_POLL_S = 0.02
_CLAMP_WARNING_PERIOD_S = 1.0
MODES = ("lockstep", "realtime")


@dataclasses.dataclass(frozen=True)
class HeadNodeConfig:
    """Validated node settings; each field is a read-only ROS parameter with a descriptor."""

    renderer: str = param(
        "fast",
        "'fast': exact per-plane homographies with bilinear sampling; "
        "'bullet': PyBullet TinyRenderer (reference, 40-60 ms a pair)",
        choices=RENDERERS,
    )
    seed: int = param(0, "seed of the scene generator (same seed + lock-step = same run)", low=0)
    mode: str = param(
        "lockstep",
        "'lockstep': frame k+1 waits for the commands answering frame k; "
        "'realtime': 25 Hz free run with the latest commands",
        choices=MODES,
    )
    lockstep_joints: tuple[str, ...] = param(
        JOINT_NAMES, "joints that must be commanded for frame k before frame k+1 is rendered"
    )
    frames_per_fixation: int = param(
        1,
        "lock-step: eyes_tilt and eyes_version are awaited only on the last frame of each "
        "fixation of this many frames (the saccade scheduler's frames_per_fixation, with its "
        "hold_every_frame false); 1 = on every frame",
        low=1,
        high=10000,
    )
    stall_timeout: float = param(
        5.0,
        "lock-step: seconds without the awaited commands before a stall warning (repeated) "
        "and a re-publication of the current frame",
        low=0.05,
        high=3600.0,
    )
    start_after_node: str = param(
        "",
        "lock-step: frame 0 also waits until the node of this name subscribes to every topic of "
        "start_after_topics ('recorder': the bag then holds every frame from 0; '' = no wait)",
    )
    start_after_topics: tuple[str, ...] = param(
        (topics.image_raw("left"), topics.HEAD_COMMAND),
        "lock-step, with start_after_node: the topics it must subscribe to before frame 0 (a "
        "recorder subscribes to /head/command only once a commander publishes it, so waiting "
        "for that keeps the first frames' commands in the bag)",
    )
    publish_depth: bool = param(
        False, "also publish /head/{left,right}/depth (32FC1, metres; ground truth)"
    )
    scene_split: str = param(
        "train", "texture set of the start scene and of /head/randomize_scene", choices=SPLITS
    )

    def __post_init__(self) -> None:
        # The same rules rclpy applies to the parameters, for configs built without ROS.
        for f in dataclasses.fields(self):
            value, meta = getattr(self, f.name), f.metadata
            if meta["choices"] and value not in meta["choices"]:
                msg = f"The {f.name!r} parameter must be one of {meta['choices']}. Got {value!r}."
                raise ValueError(msg)
            low, high = meta["low"], meta["high"]
            if (low is not None and value < low) or (high is not None and value > high):
                lo, hi = ("-inf" if low is None else low), ("inf" if high is None else high)
                msg = f"The {f.name!r} parameter must be in [{lo}, {hi}]. Got {value!r}."
                raise ValueError(msg)
        joints = tuple(self.lockstep_joints)
        unknown = [j for j in joints if j not in JOINT_NAMES]
        if unknown or len(set(joints)) != len(joints):
            msg = (
                "The 'lockstep_joints' parameter must list distinct names from "
                f"{list(JOINT_NAMES)}. Got {list(joints)}."
            )
            raise ValueError(msg)
        if self.mode == "lockstep" and not joints:
            msg = (
                "The 'lockstep_joints' parameter must name at least one joint in lockstep mode."
                " Got []."
            )
            raise ValueError(msg)
        if self.mode == "lockstep" and self.frames_per_fixation > 1 and set(joints) <= set(GAZE_JOINTS):
            msg = (
                "The 'lockstep_joints' parameter must name a joint besides the gaze joints "
                f"{list(GAZE_JOINTS)} when frames_per_fixation > 1 (frames within a fixation "
                f"await only the others). Got {list(joints)}."
            )
            raise ValueError(msg)
        object.__setattr__(self, "lockstep_joints", joints)
        names = tuple(self.start_after_topics)
        if not all(isinstance(t, str) and t.startswith("/") for t in names):
            msg = ("The 'start_after_topics' parameter must list absolute topic names. "
                   f"Got {list(names)}.")
            raise ValueError(msg)
        object.__setattr__(self, "start_after_topics", names)


def parameters_help() -> str:
    """The parameter table printed by ``sim_head_node --help``."""
    lines = [
        "usage: sim_head_node [--help] [--ros-args -p NAME:=VALUE ...]",
        "",
        __doc__.split("\n\n")[0],
        "",
        "parameters (read-only; invalid values make the node refuse to start, exit status 2):",
    ]
    for f in dataclasses.fields(HeadNodeConfig):
        default = f.default if f.default is not dataclasses.MISSING else list(f.default_factory())
        meta = f.metadata
        rule = (
            f"one of {', '.join(meta['choices'])}" if meta.get("choices")
            else f"range [{meta['low']}, {meta['high'] if meta['high'] is not None else 'inf'}]"
            if meta.get("low") is not None else ""
        )
        lines.append(f"  {f.name} (default {default!r}{'; ' + rule if rule else ''})")
        lines.append(f"      {meta['description']}")
    return "\n".join(lines)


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
        self._scene_pending = True  # announce the start scene with frame 0

        self._clock_pub = self.create_publisher(ClockMsg, topics.CLOCK, CLOCK_QOS)
        self._image_pubs = {
            eye: self.create_publisher(Image, topics.image_raw(eye), FRAME_QOS)
            for eye in EYE_FRAMES
        }
        self._info_pubs = {
            eye: self.create_publisher(CameraInfo, topics.camera_info(eye), FRAME_QOS)
            for eye in EYE_FRAMES
        }
        self._joint_pub = self.create_publisher(JointState, topics.JOINT_STATES, FRAME_QOS)
        # Ground truth and depth: sent (and computed) only while subscribed, see _send_rest.
        extras = [(JointState, TRUTH_TOPIC), (PointStamped, FIXATION_TOPIC)]
        if cfg.publish_depth:
            extras += [(Image, topics.depth(eye)) for eye in EYE_FRAMES]
        self._extra_pubs = [(self.create_publisher(kind, t, FRAME_QOS), t) for kind, t in extras]
        self._extras: dict[str, Any] = {}  # topic -> the message of frame _extras_frame
        self._scene_pub = self.create_publisher(Header, topics.SCENE, LATCHED_QOS)
        self._command_sub = self.create_subscription(
            JointState, topics.HEAD_COMMAND, self._on_command, COMMAND_QOS, raw=True
        )
        self.create_service(Trigger, topics.RANDOMIZE_SCENE, self._on_randomize_scene)

        # Messages are allocated once and refilled each frame; images go out serialized.
        cam = self.sim.camera
        self._images: dict[str, bytes] = {}
        self._infos = {
            eye: camera_info_msg(cam.K, width=cam.width, height=cam.height, frame_id=frame)
            for eye, frame in EYE_FRAMES.items()
        }
        self._clock_msg = ClockMsg()
        self._joint_msg = JointState()

        self._frame = -1  # index of the last published frame; -1 before frame 0
        # self._frame at the last randomize_scene call that changed the scene (not the same as
        # _scene_pending, which also announces the start scene with frame 0)
        self._scene_changed_at: int | None = None
        self._extras_frame = -1  # the frame the ground truth / depth messages hold
        self._targets: dict[str, float] = {}
        self._answered: set[str] = set()
        self._last_progress = time.monotonic()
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

    def destroy_node(self) -> None:
        self.sim.close()
        super().destroy_node()

    @property
    def frame(self) -> int:
        """Index of the last published frame (-1 before the first)."""
        return self._frame

    # -- frame production ----------------------------------------------------------------------

    def _publish_frame(self, frame: int) -> None:
        """Render the current pose as frame ``frame`` and publish it (clock first).

        What the lock-step answer waits for (the eyes, the pose) goes out before the rest, so
        the learners start on the frame while the head finishes it.
        """
        left, right = self.sim.render()
        stamp = frame_stamp(frame)
        self._frame = frame
        self._clock_msg.clock = stamp
        for eye, pixels in (("left", left), ("right", right)):
            self._images[eye] = image_cdr(pixels, stamp=stamp, frame_id=EYE_FRAMES[eye])
        pose = self.sim.pose
        joint_state_msg(
            {n: getattr(pose, f) for n, f in _POSE_FIELDS.items()},
            stamp=stamp, frame_id=HEAD_FRAME, out=self._joint_msg,
        )
        self._send_lockstep_inputs()
        for eye in EYE_FRAMES:
            self._infos[eye].header.stamp = stamp
        if self._scene_pending:
            self._scene_pending = False
            self._scene_pub.publish(Header(stamp=stamp, frame_id=self.sim.scene.label))
        self._send_rest()

    def _send_current(self) -> None:
        """Publish the current frame's messages again (after a stall)."""
        self._send_lockstep_inputs()
        self._send_rest()

    def _send_lockstep_inputs(self) -> None:
        self._clock_pub.publish(self._clock_msg)
        for eye in EYE_FRAMES:
            self._image_pubs[eye].publish(self._images[eye])
        self._joint_pub.publish(self._joint_msg)
        self._last_progress = time.monotonic()

    def _send_rest(self) -> None:
        """camera_info, ground truth and depth, each only to a topic with subscribers (the
        ground truth and depth are computed only then, once per frame)."""
        for eye in EYE_FRAMES:
            if self._info_pubs[eye].get_subscription_count():
                self._info_pubs[eye].publish(self._infos[eye])
        wanted = [(pub, topic) for pub, topic in self._extra_pubs if pub.get_subscription_count()]
        if wanted and self._extras_frame != self._frame:
            self._extras_frame = self._frame
            self._fill_extras()
        for pub, topic in wanted:
            pub.publish(self._extras[topic])

    def _fill_extras(self) -> None:
        """The ground truth (and depth, if enabled) messages of the current frame."""
        stamp = self._clock_msg.clock
        truth = self.sim.ground_truth()
        fixation = PointStamped()
        fixation.header.stamp, fixation.header.frame_id = stamp, HEAD_FRAME
        fixation.point.x, fixation.point.y, fixation.point.z = (float(c) for c in truth["fixation_point"])
        self._extras = {
            TRUTH_TOPIC: joint_state_msg(
                {"eyes_vergence": truth["ideal_vergence"]}, stamp=stamp, frame_id=HEAD_FRAME
            ),
            FIXATION_TOPIC: fixation,
        }
        if self.config.publish_depth:
            for eye, depth in zip(EYE_FRAMES, self.sim.depth_images()):
                self._extras[topics.depth(eye)] = image_cdr(
                    depth, stamp=stamp, frame_id=EYE_FRAMES[eye]
                )

    def _apply_targets(self) -> None:
        """Move to the pending targets (clamped to the limits, with a warning)."""
        if not self._targets:
            return
        pose = self.sim.pose
        new = dataclasses.replace(pose, **{_POSE_FIELDS[n]: v for n, v in self._targets.items()})
        self._targets.clear()
        clamped = self.sim.set_pose(new)
        # Throttled here: rclpy's own throttle inspects the caller's source on every call,
        # ~0.5 ms a frame while an untrained policy sits at a joint limit.
        now = time.monotonic()
        if clamped and now - self._last_clamp_warning >= _CLAMP_WARNING_PERIOD_S:
            self._last_clamp_warning = now
            self.get_logger().warning(
                f"command beyond the joint limits for {list(clamped)}: clamped "
                f"(requested {_pose_str(new)}, now {_pose_str(self.sim.pose)})"
            )

    def _realtime_tick(self) -> None:
        self._apply_targets()
        self._publish_frame(self._frame + 1)

    def _try_start(self) -> None:
        """Lock-step: publish frame 0 once a commander and a frame subscriber are connected
        (and the ``start_after_node``, if any)."""
        has_subscriber = any(
            pub.get_subscription_count() > 0
            for pub in (*self._image_pubs.values(), self._joint_pub)
        )
        commander = self._command_sub.get_publisher_count() > 0
        if commander and has_subscriber and not self._awaited_missing():
            self._start_timer.cancel()
            self.destroy_timer(self._start_timer)
            self._publish_frame(0)

    def _awaited_missing(self) -> list[str]:
        """Topics of ``start_after_topics`` that ``start_after_node`` (if set) does not
        subscribe to yet."""
        name = self.config.start_after_node
        if not name:
            return []
        return [
            topic for topic in self.config.start_after_topics
            if not any(i.node_name == name for i in self.get_subscriptions_info_by_topic(topic))
        ]  # fmt: skip

    def _check_stall(self) -> None:
        waited = time.monotonic() - self._last_progress
        if waited < self.config.stall_timeout:
            return
        missing = [j for j in self._awaited_joints() if j not in self._answered]
        commanders = self._command_sub.get_publisher_count()
        if self._frame < 0:
            awaited = self.config.start_after_node
            node = ""
            if awaited:
                missing_topics = self._awaited_missing()
                state = f"not yet on {missing_topics}" if missing_topics else "subscribed"
                node = f" and node {awaited!r} on {list(self.config.start_after_topics)} ({state})"
            self.get_logger().warning(
                f"lock-step not started after {waited:.1f} s: waiting for a /head/command "
                f"publisher ({commanders} connected) and a subscriber of the eyes or "
                f"/head/joint_states{node} before publishing frame 0"
            )
            self._last_progress = time.monotonic()
            return
        stamp = frame_stamp(self._frame)
        self.get_logger().warning(
            f"lock-step stalled {waited:.1f} s at frame {self._frame} "
            f"(t={stamp.sec}.{stamp.nanosec:09d}): no /head/command stamped with it for "
            f"{missing} yet ({commanders} command publisher(s) connected); "
            f"re-publishing frame {self._frame} unchanged"
            + (" (a saccade scheduler with hold_every_frame false answers the gaze only on each "
               "fixation's last frame: set this node's frames_per_fixation to its value)"
               if missing and set(missing) <= set(GAZE_JOINTS) and self.config.frames_per_fixation == 1
               else "")
        )
        self._send_current()

    # -- inputs -----------------------------------------------------------------------------------

    def _on_command(self, data: bytes) -> None:
        lockstep = self.config.mode == "lockstep"
        try:
            msg = parse_joint_state(data)
            targets = parse_joint_command(msg, JOINT_NAMES)
            # Only lock-step reads the stamp; in real time the latest command wins.
            frame = stamp_to_frame(msg.header.stamp) if lockstep else self._frame
        except (JointCommandError, MessageFormatError) as err:
            self.get_logger().warning(f"dropped /head/command: {err}")
            return
        if lockstep:
            if frame < self._frame:
                self.get_logger().warning(
                    f"dropped /head/command for stale frame {frame} (current frame {self._frame})"
                )
                return
            if frame > self._frame:
                self.get_logger().warning(
                    f"dropped /head/command for frame {frame}: expected the current frame "
                    f"{self._frame}, which has not been answered yet"
                    if self._frame >= 0 else
                    f"dropped /head/command for frame {frame}: no frame published yet"
                )
                return
        self._targets.update(targets)
        if not lockstep:
            return
        self._answered.update(targets)
        if all(j in self._answered for j in self._awaited_joints()):
            self._answered.clear()
            self._apply_targets()
            self._publish_frame(self._frame + 1)

    def _awaited_joints(self) -> tuple[str, ...]:
        """The joints lock-step waits for before rendering the frame after the current one."""
        n = self.config.frames_per_fixation
        if n == 1 or self._frame % n == n - 1:
            return self.config.lockstep_joints
        return tuple(j for j in self.config.lockstep_joints if j not in GAZE_JOINTS)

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
    return ", ".join(f"{n}={getattr(pose, f):+.4f}" for n, f in _POSE_FIELDS.items())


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
        except (ValueError, ParameterException) as err:
            print(f"{NODE_NAME}: invalid parameters, not starting: {err}", file=sys.stderr)
            raise SystemExit(2) from None
        spin_events(node, stop=stop)
    except ExternalShutdownException:
        pass
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
