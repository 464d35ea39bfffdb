"""The head node's parameters: :class:`HeadNodeConfig`, a frozen dataclass whose fields are the
node's read-only ROS parameters, checked with or without ROS."""

from __future__ import annotations

import dataclasses
import re

from aec_wire import topics
from aec_wire.checkpoint_files import CheckpointParams
from aec_wire.params import check_config, param
from sim_head.head import RENDERERS
from sim_head.kinematics import JOINT_NAMES
from sim_head.lockstep import GAZE_JOINTS
from sim_head.textures import SPLITS

__all__ = ["MODES", "HeadNodeConfig"]

MODES = ("lockstep", "realtime")


@dataclasses.dataclass(frozen=True)
class HeadNodeConfig(CheckpointParams):
    """Validated node settings; each field is a read-only ROS parameter with a descriptor.

    Checkpoints (``checkpoint_dir``, ``checkpoint_every_frames``, ``initial_state``): the
    simulator's state (``HeadSimulator.get_state``: scene generator, scene, pose, frame index)
    as ``<node>_<frames:08d>.json``, so a resumed graph renders the frames it would have."""

    renderer: str = param(
        "fast",
        "'fast': exact per-plane homographies with bilinear sampling; "
        "'bullet': PyBullet TinyRenderer (the reference; slower, docs/performance.md)",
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
    realtime_max_command_age: int = param(
        4,
        "real time: a command stamped more than this many frames before the frame now out is "
        "stale and dropped (it answers a view long gone), as is one older than a command "
        "already taken for its joints; unstamped commands are always taken",
        low=0,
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
        "lock-step: frame 0 also waits until the node of this name (in the head's namespace, or "
        "a fully qualified /ns/name) subscribes to every topic of start_after_topics "
        "('recorder': the bag then holds every frame from 0; '' = no wait)",
    )
    start_after_topics: tuple[str, ...] = param(
        (topics.image_raw("left"), topics.HEAD_COMMAND),
        "lock-step, with start_after_node: the topics it must subscribe to before frame 0, "
        "relative ones in the head's namespace (a recorder subscribes to head/command only "
        "once a commander publishes it, so waiting for that keeps the first frames' commands "
        "in the bag)",
    )
    publish_depth: bool = param(
        False, "also publish /head/{left,right}/depth (32FC1, metres; ground truth)"
    )
    scene_split: str = param(
        "train", "texture set of the start scene and of /head/randomize_scene", choices=SPLITS
    )
    publish_tf: bool = param(
        True,
        "publish the URDF on robot_description and its transforms on /tf_static and /tf (the "
        "transforms only where tf2_msgs is installed); false when robot_state_publisher does",
    )

    def __post_init__(self) -> None:
        check_config(self)  # the rules rclpy applies to the parameters, for configs built without ROS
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
        try:
            for name in names:
                topics.resolve(name)
        except ValueError:
            msg = ("The 'start_after_topics' parameter must list ROS topic names "
                   f"(e.g. head/command). Got {list(names)}.")
            raise ValueError(msg) from None
        node = self.start_after_node
        if node and not re.fullmatch(r"(/[A-Za-z_]\w*)*/?[A-Za-z_]\w*", node):
            msg = ("The 'start_after_node' parameter must be a node name or a fully qualified "
                   f"/namespace/name. Got {node!r}.")
            raise ValueError(msg)
        object.__setattr__(self, "start_after_topics", names)
