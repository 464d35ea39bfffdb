"""The head node's output: every message of a frame, built once and sent again unchanged when the
lock-step stalls (same stamp, same pixels), so a subscriber that connected late still gets it.

Per frame, in this order: ``/clock``, both eyes' ``image_raw``, ``/head/joint_states`` (the pose
the frame was rendered at, as the URDF's joints: ``eyes_tilt``, ``left_eye_pan``,
``right_eye_pan``), then ``camera_info``, the scene (when it changed), ground truth and
optional depth, each only while it has a subscriber (ground truth and depth are computed only
then). What the lock-step answer waits for (the eyes, the pose) goes out first, so the learners
start on the frame while the head finishes it.
"""

from __future__ import annotations

import functools
import time
from typing import Any

from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Header

from aec_wire import topics
from aec_wire.messages import camera_info_msg, frame_stamp, image_cdr, joint_state_msg
from aec_wire.qos import CLOCK_QOS, FRAME_QOS, LATCHED_QOS, make_publisher
from sim_head.head import HeadSimulator
from sim_head.kinematics import JOINT_NAMES, urdf_joint_positions

__all__ = ["EYE_FRAMES", "HEAD_FRAME", "POSE_FIELDS", "FrameOutput"]

HEAD_FRAME = "head"
# The URDF's optical frames (sim_head/urdf/icub_head.urdf).
EYE_FRAMES = {"left": "left_camera_optical_frame", "right": "right_camera_optical_frame"}
POSE_FIELDS = dict(zip(JOINT_NAMES, ("tilt", "version", "vergence")))
TRUTH_TOPIC = topics.GROUND_TRUTH_JOINT_STATES
FIXATION_TOPIC = topics.GROUND_TRUTH_FIXATION_POINT


class FrameOutput:
    """The publishers of the head's frames and the messages of the current one.

    Messages are allocated once and refilled each frame; images go out serialized.
    ``sent_at`` is the ``time.monotonic()`` of the last send of the frame's lock-step inputs.
    """

    def __init__(self, node: Node, sim: HeadSimulator, *, publish_depth: bool) -> None:
        self._sim = sim
        self._publish_depth = publish_depth
        pub = functools.partial(make_publisher, node)
        self._clock_pub = pub(ClockMsg, topics.CLOCK, CLOCK_QOS)
        self._image_pubs = {eye: pub(Image, topics.image_raw(eye), FRAME_QOS) for eye in EYE_FRAMES}
        self._info_pubs = {eye: pub(CameraInfo, topics.camera_info(eye), FRAME_QOS)
                           for eye in EYE_FRAMES}  # fmt: skip
        self._joint_pub = pub(JointState, topics.JOINT_STATES, FRAME_QOS)
        # Ground truth and depth: sent (and computed) only while subscribed, see _send_rest.
        extras = [(JointState, TRUTH_TOPIC), (PointStamped, FIXATION_TOPIC)]
        if publish_depth:
            extras += [(Image, topics.depth(eye)) for eye in EYE_FRAMES]
        self._extra_pubs = [(pub(kind, t, FRAME_QOS), t) for kind, t in extras]
        self._extras: dict[str, Any] = {}  # topic -> the message of frame _extras_frame
        self._scene_pub = pub(Header, topics.SCENE, LATCHED_QOS)

        cam = sim.camera
        self._images: dict[str, bytes] = {}
        self._infos = {
            eye: camera_info_msg(cam.K, width=cam.width, height=cam.height, frame_id=frame)
            for eye, frame in EYE_FRAMES.items()
        }
        self._clock_msg = ClockMsg()
        self._joint_msg = JointState()
        self._frame = -1
        self._extras_frame = -1  # the frame the ground truth / depth messages hold
        self.sent_at = time.monotonic()

    def has_subscriber(self) -> bool:
        """Someone subscribes to an eye or to the joint states."""
        return any(p.get_subscription_count() > 0 for p in (*self._image_pubs.values(), self._joint_pub))

    def publish(self, frame: int, *, scene: str | None) -> None:
        """Render the current pose as frame ``frame`` and publish it (clock first); ``scene``:
        the label to announce on ``/head/scene`` (None: unchanged)."""
        left, right = self._sim.render()
        stamp = frame_stamp(frame)
        self._frame = frame
        self._clock_msg.clock = stamp
        for eye, pixels in (("left", left), ("right", right)):
            self._images[eye] = image_cdr(pixels, stamp=stamp, frame_id=EYE_FRAMES[eye])
        joint_state_msg(urdf_joint_positions(self._sim.pose), stamp=stamp, frame_id=HEAD_FRAME,
                        out=self._joint_msg)  # fmt: skip
        self._send_lockstep_inputs()
        for eye in EYE_FRAMES:
            self._infos[eye].header.stamp = stamp
        if scene is not None:
            self._scene_pub.publish(Header(stamp=stamp, frame_id=scene))
        self._send_rest()

    def send_again(self) -> None:
        """Publish the current frame's messages again (after a stall)."""
        self._send_lockstep_inputs()
        self._send_rest()

    def _send_lockstep_inputs(self) -> None:
        self._clock_pub.publish(self._clock_msg)
        for eye in EYE_FRAMES:
            self._image_pubs[eye].publish(self._images[eye])
        self._joint_pub.publish(self._joint_msg)
        self.sent_at = time.monotonic()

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
        truth = self._sim.ground_truth()
        fixation = PointStamped()
        fixation.header.stamp, fixation.header.frame_id = stamp, HEAD_FRAME
        fixation.point.x, fixation.point.y, fixation.point.z = (float(c) for c in truth["fixation_point"])
        self._extras = {
            TRUTH_TOPIC: joint_state_msg(
                {"eyes_vergence": truth["ideal_vergence"]}, stamp=stamp, frame_id=HEAD_FRAME
            ),
            FIXATION_TOPIC: fixation,
        }
        if self._publish_depth:
            for eye, depth in zip(EYE_FRAMES, self._sim.depth_images()):
                self._extras[topics.depth(eye)] = image_cdr(depth, stamp=stamp, frame_id=EYE_FRAMES[eye])
