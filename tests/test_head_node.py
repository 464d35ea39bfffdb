"""The head node over real DDS: an rclpy client commands the head and checks what comes back.

The node runs in-process on its own context and executor thread (domain from the
``ros_domain_id`` fixture); its log goes to the process's stderr, read with ``capfd``.
"""

from __future__ import annotations

import math
import queue
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.context import Context  # noqa: E402
from rclpy.exceptions import InvalidParameterValueException  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from std_msgs.msg import Header, String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from aec_wire import messages, qos  # noqa: E402
from sim_head.head_node import HeadNode, HeadNodeConfig, main  # noqa: E402
from sim_head.head_tf import TF_AVAILABLE  # noqa: E402
from sim_head.kinematics import (  # noqa: E402
    DEFAULT_LIMITS,
    URDF_JOINT_NAMES,
    dofs_from_joint_state,
    eye_yaws,
)
from sim_head.urdf_model import UrdfModel, urdf_path  # noqa: E402

pytestmark = pytest.mark.ros
TIMEOUT = 10.0


class Client(Node):
    """Collects the head's per-frame topics by frame index and sends commands."""

    def __init__(self, context: Context, *, command: bool = True) -> None:
        super().__init__("head_test_client", context=context)
        self.frames: dict[str, queue.Queue] = {}
        for topic, kind in (
            ("/head/left/image_raw", Image),
            ("/head/right/image_raw", Image),
            ("/head/joint_states", JointState),
            ("/head/ground_truth/joint_states", JointState),
            ("/clock", Clock),
            ("/head/left/depth", Image),
        ):
            self.frames[topic] = queue.Queue()
            self.create_subscription(kind, topic, self.frames[topic].put, qos.FRAME_QOS)
        self.scenes: queue.Queue = queue.Queue()
        self.create_subscription(Header, "/head/scene", self.scenes.put, qos.LATCHED_QOS)
        self.commands = (
            self.create_publisher(JointState, "/head/command", qos.COMMAND_QOS)
            if command
            else None
        )
        self.randomize = self.create_client(Trigger, "/head/randomize_scene")
        self.last_frame = -1

    def next(self, topic: str, timeout: float = TIMEOUT):
        return self.frames[topic].get(timeout=timeout)

    def next_frame(self, timeout: float = TIMEOUT) -> tuple:
        """The next new (frame index, left, right, joint state), skipping stall repeats."""
        while True:
            left = self.next("/head/left/image_raw", timeout)
            right = self.next("/head/right/image_raw", timeout)
            joints = self.next("/head/joint_states", timeout)
            frame = messages.stamp_to_frame(left.header.stamp)
            if frame > self.last_frame:
                break
        self.last_frame = frame
        assert messages.stamp_to_frame(right.header.stamp) == frame
        assert messages.stamp_to_frame(joints.header.stamp) == frame
        shape = (240, 320)
        return (
            frame,
            messages.image_to_array(left, encoding="mono8", shape=shape).copy(),
            messages.image_to_array(right, encoding="mono8", shape=shape).copy(),
            joints,
        )

    def nothing_new(self, wait: float, *, after: int) -> bool:
        """True if no image of a frame later than ``after`` came within ``wait`` seconds.

        Repeats of frame ``after`` (stall re-publication) are consumed and allowed.
        """
        time.sleep(wait)
        images = self.frames["/head/left/image_raw"]
        while not images.empty():
            msg = images.queue[0]
            if messages.stamp_to_frame(msg.header.stamp) > after:
                return False
            for topic in ("/head/left/image_raw", "/head/right/image_raw", "/head/joint_states"):
                self.frames[topic].get(timeout=TIMEOUT)
        return True

    def command(self, frame: int, **targets: float) -> None:
        self.send(frame, list(targets), list(targets.values()))

    def send(self, frame: int, names, positions, stamp=None) -> None:
        msg = JointState(name=list(names), position=[float(p) for p in positions])
        msg.header.stamp = stamp if stamp is not None else messages.frame_stamp(frame)
        self.commands.publish(msg)


def iter_queue(client: Client, topic: str, wait: float = 0.3) -> list:
    """Everything received on ``topic`` so far (after ``wait`` seconds for stragglers)."""
    time.sleep(wait)
    q, out = client.frames[topic], []
    while not q.empty():
        out.append(q.get())
    return out


@pytest.fixture
def ros_graph(ros_domain_id):
    """Factory ``(params, command=True) -> (head, client)`` on one executor thread; cleans up."""
    made: list = []

    def make(params: dict | None = None, *, command: bool = True):
        context = Context()
        rclpy.init(context=context)
        executor = SingleThreadedExecutor(context=context)
        overrides = [Parameter(k, value=v) for k, v in (params or {}).items()]
        head = HeadNode(context=context, parameter_overrides=overrides)
        client = Client(context, command=command)
        executor.add_node(head)
        executor.add_node(client)
        thread = threading.Thread(target=executor.spin, daemon=True)
        thread.start()
        made.append((context, executor, thread, head, client))
        return head, client

    yield make
    for context, executor, thread, head, client in made:
        executor.shutdown(timeout_sec=2.0)
        thread.join(timeout=5.0)  # before destroying what the spin thread may still wait on
        head.destroy_node()
        client.destroy_node()
        rclpy.shutdown(context=context)


VERGENCE_ONLY = {"lockstep_joints": ["eyes_vergence"], "stall_timeout": 0.5}


def _vergence(joints: JointState) -> float:
    return dofs_from_joint_state(joints.name, joints.position)["eyes_vergence"]


def test_vergence_command_changes_the_stamped_images(ros_graph):
    _, client = ros_graph(VERGENCE_ONLY)
    frame, left0, right0, joints0 = client.next_frame()
    assert frame == 0
    clock = client.next("/clock")
    assert messages.stamp_to_frame(clock.clock) == 0
    target = _vergence(joints0) + math.radians(3.0)
    client.command(0, eyes_vergence=target)
    frame, left1, right1, joints1 = client.next_frame()
    assert frame == 1
    assert _vergence(joints1) == pytest.approx(target)
    # Vergence turns both eyes (left = Vs + Vg/2, right = Vs - Vg/2): both views change.
    assert np.abs(left1.astype(int) - left0).mean() > 1.0
    assert np.abs(right1.astype(int) - right0).mean() > 1.0
    truth = client.next("/head/ground_truth/joint_states")
    assert list(truth.name) == ["eyes_vergence"] and math.isfinite(truth.position[0])


def test_lockstep_renders_the_next_frame_only_after_every_awaited_joint(ros_graph):
    _, client = ros_graph({"stall_timeout": 5.0})  # all three joints awaited
    assert client.next_frame()[0] == 0
    client.command(0, eyes_vergence=0.05)
    assert client.nothing_new(0.3, after=0), "frame 1 came before tilt and version answered frame 0"
    client.command(0, eyes_tilt=0.0, eyes_version=0.02)
    frame, _, _, joints = client.next_frame()
    assert frame == 1
    # joint states name the URDF's joints: tilt, left pan = Vs + Vg/2, right pan = Vs - Vg/2
    assert tuple(joints.name) == URDF_JOINT_NAMES
    np.testing.assert_allclose(joints.position, [0.0, 0.02 + 0.025, 0.02 - 0.025])
    for k in range(1, 4):
        assert client.nothing_new(0.05, after=k)
        client.command(k, eyes_tilt=0.0, eyes_version=0.02, eyes_vergence=0.05)
        assert client.next_frame()[0] == k + 1


def _latched(head: HeadNode, topic: str, kind=String) -> queue.Queue:
    """A subscriber of a latched topic that joins after its message went out (on the head's
    running executor)."""
    node = rclpy.create_node("late_joiner", context=head.context)
    got: queue.Queue = queue.Queue()
    node.create_subscription(kind, topic, got.put, qos.LATCHED_QOS)
    head.executor.add_node(node)
    return got


def test_robot_description_reaches_late_joiners_and_names_the_joint_states(ros_graph):
    head, client = ros_graph(VERGENCE_ONLY)
    _, _, _, joints = client.next_frame()
    description = _latched(head, "/robot_description").get(timeout=TIMEOUT)
    assert description.data == urdf_path().read_text()
    # robot_state_publisher places a joint only if the state names it: every moving joint is there
    assert UrdfModel(description.data).moving_joints == tuple(joints.name) == URDF_JOINT_NAMES
    tf_publishers = head.count_publishers("/tf") + head.count_publishers("/tf_static")
    assert tf_publishers == (2 if TF_AVAILABLE else 0)  # no tf2_msgs: the recorder derives them


def test_publish_tf_false_leaves_the_robot_model_to_robot_state_publisher(ros_graph):
    head, client = ros_graph({**VERGENCE_ONLY, "publish_tf": False})
    client.next_frame()
    assert head.count_publishers("/robot_description") == 0
    assert head.count_publishers("/tf") == 0


def _count_ground_truth(head) -> list[int]:
    """The frames the head computes ground truth for, from now on (one entry per computation)."""
    computed: list[int] = []
    real = head.sim.ground_truth
    head.sim.ground_truth = lambda: computed.append(head.frame) or real()
    return computed


def test_ground_truth_is_computed_once_per_frame_even_when_the_frame_is_resent(ros_graph):
    head, client = ros_graph({**VERGENCE_ONLY, "stall_timeout": 0.1})
    computed = _count_ground_truth(head)
    assert client.next_frame()[0] == 0
    time.sleep(0.5)  # stalled: frame 0 is re-published a few times
    client.command(0, eyes_vergence=0.05)
    assert client.next_frame()[0] == 1
    truth = [messages.stamp_to_frame(m.header.stamp) for m in iter_queue(client, "/head/ground_truth/joint_states")]
    assert 1 in truth and truth.count(0) >= 2, truth  # re-sent with the frame
    assert computed and computed == sorted(set(computed)) and computed[-1] == 1


def test_ground_truth_is_not_computed_without_subscribers(ros_graph):
    head, client = ros_graph(VERGENCE_ONLY)
    for sub in list(client.subscriptions):
        if sub.topic_name == "/head/ground_truth/joint_states":
            client.destroy_subscription(sub)
    deadline = time.monotonic() + TIMEOUT
    while head.count_subscribers("/head/ground_truth/joint_states") and time.monotonic() < deadline:
        time.sleep(0.05)
    computed = _count_ground_truth(head)
    frame = client.next_frame()[0]
    for k in range(frame, frame + 3):
        client.command(k, eyes_vergence=0.05)
        assert client.next_frame()[0] == k + 1
    assert computed == []


def test_gaze_is_awaited_only_on_the_last_frame_of_each_fixation(ros_graph):
    """frames_per_fixation 3: frames 0, 1 need the vergence only, frame 2 the gaze too."""
    _, client = ros_graph({"stall_timeout": 5.0, "frames_per_fixation": 3})
    assert client.next_frame()[0] == 0
    for k in (0, 1):
        client.command(k, eyes_vergence=0.05)
        assert client.next_frame()[0] == k + 1
    client.command(2, eyes_vergence=0.05)
    assert client.nothing_new(0.3, after=2), "frame 3 came before the saccade frame's gaze"
    client.command(2, eyes_tilt=0.01, eyes_version=0.02)
    frame, _, _, joints = client.next_frame()
    assert frame == 3
    assert dofs_from_joint_state(joints.name, joints.position) == pytest.approx(
        {"eyes_tilt": 0.01, "eyes_version": 0.02, "eyes_vergence": 0.05})
    client.command(3, eyes_vergence=0.04)
    assert client.next_frame()[0] == 4


def test_frame_0_waits_until_the_awaited_node_subscribes_to_every_start_topic(ros_graph):
    """A recorder subscribes to /head/command only once a commander publishes it; frame 0 waits
    for that too, so the bag holds the first frames' commands (not only their images)."""
    head, client = ros_graph({**VERGENCE_ONLY, "start_after_node": "late_recorder"})
    recorder = Node("late_recorder", context=head.context)
    try:
        recorder.create_subscription(Image, "/head/left/image_raw", lambda _m: None, 10)
        with pytest.raises(queue.Empty):
            client.next("/head/left/image_raw", timeout=1.5)
        recorder.create_subscription(JointState, "/head/command", lambda _m: None, 10)
        assert client.next_frame()[0] == 0
    finally:
        recorder.destroy_node()


BAD_COMMANDS = [
    (["eyes_vergence"], [math.nan], None, "expected finite positions, got {'eyes_vergence': nan}"),
    (["eyes_vergence"], [math.inf], None, "expected finite positions, got {'eyes_vergence': inf}"),
    (["neck_pan"], [0.1], None, "unknown ['neck_pan']"),
    (["eyes_vergence", "eyes_tilt"], [0.1], None, "2 names and 1 positions"),
    (["eyes_vergence"], [0.1], messages.Time(sec=0, nanosec=1), "frame grid"),
    (["eyes_vergence"], [0.1], messages.frame_stamp(5), "for frame 5"),
]


def test_bad_commands_are_dropped_with_a_warning(ros_graph, capfd):
    _, client = ros_graph(VERGENCE_ONLY)
    assert client.next_frame()[0] == 0
    for names, positions, stamp, reason in BAD_COMMANDS:
        client.send(0, names, positions, stamp=stamp)
        assert client.nothing_new(0.15, after=0), f"a bad command advanced the lock-step: {reason}"
        assert reason in capfd.readouterr().err
    client.command(0, eyes_vergence=0.02)  # the node is alive and still waits for frame 0
    frame, _, _, joints = client.next_frame()
    assert frame == 1 and _vergence(joints) == pytest.approx(0.02)


def test_stale_frame_commands_are_dropped(ros_graph, capfd):
    _, client = ros_graph(VERGENCE_ONLY)
    client.next_frame()
    client.command(0, eyes_vergence=0.02)
    assert client.next_frame()[0] == 1
    client.command(0, eyes_vergence=0.3)  # answers frame 0 again: stale
    assert client.nothing_new(0.3, after=1)
    client.command(1, eyes_vergence=0.04)
    frame, _, _, joints = client.next_frame()
    assert frame == 2 and _vergence(joints) == pytest.approx(0.04)
    assert "stale frame 0 (current frame 1)" in capfd.readouterr().err


def test_targets_beyond_the_limits_are_clamped_with_a_warning(ros_graph, capfd):
    _, client = ros_graph({"stall_timeout": 0.5})
    client.next_frame()
    client.command(0, eyes_tilt=-5.0, eyes_version=5.0, eyes_vergence=-1.0)
    frame, _, _, joints = client.next_frame()
    assert frame == 1
    pans = eye_yaws(DEFAULT_LIMITS.version[1], DEFAULT_LIMITS.vergence[0])
    np.testing.assert_allclose(joints.position, [DEFAULT_LIMITS.tilt[0], *pans])
    err = capfd.readouterr().err
    assert "beyond the joint limits" in err and "eyes_version" in err


def test_missing_commander_is_reported_and_the_frame_repeated(ros_graph, capfd):
    _, client = ros_graph({"stall_timeout": 0.2, "lockstep_joints": ["eyes_vergence"]})
    first = client.next("/head/left/image_raw")
    # Nobody answers: the same frame comes again (same stamp, same pixels), never frame 1.
    again = client.next("/head/left/image_raw", timeout=3.0)
    assert again.header.stamp == first.header.stamp
    assert bytes(again.data) == bytes(first.data)
    # ... and the node keeps serving its service meanwhile.
    assert client.randomize.wait_for_service(timeout_sec=TIMEOUT)
    response = client.randomize.call(Trigger.Request(), timeout_sec=TIMEOUT)
    assert response is not None and response.success
    err = capfd.readouterr().err
    assert "lock-step stalled" in err and "['eyes_vergence']" in err


def test_no_commander_at_all_is_reported_before_frame_zero(ros_graph, capfd):
    _, client = ros_graph({"stall_timeout": 0.2}, command=False)
    with pytest.raises(queue.Empty):
        client.next("/head/left/image_raw", timeout=0.8)
    assert "waiting for a /head/command publisher (0 connected)" in capfd.readouterr().err


def test_randomize_scene_changes_the_view_and_announces_the_scene(ros_graph):
    _, client = ros_graph(VERGENCE_ONLY)
    _, left0, _, joints0 = client.next_frame()
    first_scene = client.scenes.get(timeout=TIMEOUT)
    assert first_scene.frame_id == "train/0" and messages.stamp_to_frame(first_scene.stamp) == 0
    assert client.randomize.wait_for_service(timeout_sec=TIMEOUT)
    response = client.randomize.call(Trigger.Request(), timeout_sec=TIMEOUT)
    assert response.success and "train/1" in response.message
    # Asking again before the next frame (a client whose reply was lost) changes nothing.
    repeat = client.randomize.call(Trigger.Request(), timeout_sec=TIMEOUT)
    assert repeat.success and "train/1" in repeat.message and "already changed" in repeat.message
    client.command(0, eyes_vergence=_vergence(joints0))  # same pose: only the scene changes
    frame, left1, _, _ = client.next_frame()
    assert frame == 1
    assert np.abs(left1.astype(int) - left0).mean() > 5.0
    scene = client.scenes.get(timeout=TIMEOUT)
    assert scene.frame_id == "train/1" and messages.stamp_to_frame(scene.stamp) == 1
    # Once a frame shows it, the next call changes the scene again.
    response = client.randomize.call(Trigger.Request(), timeout_sec=TIMEOUT)
    assert response.success and "train/2" in response.message


def test_realtime_mode_free_runs_at_25_hz_with_the_latest_command(ros_graph):
    _, client = ros_graph({"mode": "realtime", "publish_depth": True})
    start_frame = client.next_frame()[0]
    t0 = time.monotonic()
    client.send(start_frame, ["eyes_vergence"], [0.07])  # answers the frame now out: taken
    for _ in range(10):
        frame, _, _, joints = client.next_frame()
    elapsed = time.monotonic() - t0
    assert frame == start_frame + 10
    assert 0.2 < elapsed < 1.5  # 10 frames at 25 Hz = 0.4 s, loosely (shared machine)
    assert _vergence(joints) == pytest.approx(0.07)
    # stamped 9 frames back (realtime_max_command_age is 4): stale, dropped (a stamp of 0,
    # frame 0's, would count as unstamped)
    client.send(start_frame + 1, ["eyes_vergence"], [0.02])
    for _ in range(3):
        frame, _, _, joints = client.next_frame()
    assert _vergence(joints) == pytest.approx(0.07)
    depth = messages.image_to_array(client.next("/head/left/depth"), encoding="32FC1")
    assert depth.shape == (240, 320) and not np.isnan(depth).any() and depth.min() > 0.1


@pytest.mark.parametrize(
    ("params", "reason"),
    [
        ({"renderer": "vulkan"}, "'renderer' of sim_head must be one of ('fast', 'bullet')"),
        ({"mode": "sometimes"}, "'mode' of sim_head must be one of"),
        ({"scene_split": "val"}, "'scene_split' of sim_head must be one of"),
        ({"lockstep_joints": ["eyes_vergence", "neck"]}, "'lockstep_joints' parameter must list"),
        ({"lockstep_joints": ["eyes_tilt", "eyes_tilt"]}, "distinct names"),
    ],
)
def test_invalid_parameters_are_refused_with_the_reason(ros_domain_id, params, reason):
    context = Context()
    rclpy.init(context=context)
    try:
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        with pytest.raises(ValueError) as err:
            HeadNode(context=context, parameter_overrides=overrides)
        assert reason in str(err.value)
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize(
    ("params", "reason"),
    [({"seed": -1}, "out of range"), ({"stall_timeout": 0.0}, "out of range")],
)
def test_out_of_range_parameters_are_refused_by_their_descriptors(ros_domain_id, params, reason):
    context = Context()
    rclpy.init(context=context)
    try:
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        with pytest.raises(InvalidParameterValueException, match=reason):
            HeadNode(context=context, parameter_overrides=overrides)
    finally:
        rclpy.shutdown(context=context)


def test_config_built_without_ros_applies_the_same_rules():
    HeadNodeConfig(mode="realtime", lockstep_joints=())  # nothing awaited in real time: fine
    # relative names resolve in the head's namespace; a node may be named fully qualified
    HeadNodeConfig(start_after_topics=("head/command", "/clock"), start_after_node="/a/recorder")
    for bad, reason in [
        ({"renderer": "vulkan"}, "'renderer' parameter must be one of"),
        ({"seed": -3}, "'seed' parameter must be in [0, inf]"),
        ({"stall_timeout": 1e4}, "'stall_timeout' parameter must be in [0.05, 3600.0]"),
        ({"lockstep_joints": ()}, "at least one joint in lockstep mode"),
        ({"start_after_topics": ("head//command",)}, "must list ROS topic names"),
        ({"start_after_node": "rec order"}, "'start_after_node' parameter must be a node name"),
        ({"lockstep_joints": ("eyes_tilt", "eyes_version"), "frames_per_fixation": 10},
         "a joint besides the gaze joints"),
    ]:
        with pytest.raises(ValueError) as err:
            HeadNodeConfig(**bad)
        assert reason in str(err.value)


def test_main_refuses_to_start_with_invalid_parameters(ros_domain_id, capsys):
    with pytest.raises(SystemExit) as err:
        main(["sim_head_node", "--ros-args", "-p", "mode:=sometimes"])
    assert err.value.code == 2
    assert "invalid parameters, not starting" in capsys.readouterr().err
    main(["sim_head_node", "--help"])
    out = capsys.readouterr().out
    assert all(name in out for name in ("renderer", "lockstep_joints", "stall_timeout"))
