"""aec-topic against a live publisher of the test: list, info, echo, hz, type, find, bw, pub, and bad
input."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from aec_nodes.tools.topic import format_message, pick_field

ROOT = Path(__file__).resolve().parents[1]


def _topic_cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "aec_nodes.tools.topic", *args], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=timeout)


def test_format_summarises_arrays_and_images() -> None:
    from sensor_msgs.msg import Image, JointState

    data = np.arange(12, dtype=np.float32).reshape(3, 4)
    img = Image(height=3, width=4, encoding="32FC1", step=16, data=data.tobytes())
    text = format_message(img)
    assert "data: <3x4 32FC1: min 0, max 11, mean 5.5>" in text
    joints = JointState(name=["eyes_tilt"], position=[0.5] + [0.0] * 99)
    text = format_message(joints, max_array=16)
    assert "position: <100 x float64: min 0, max 0.5, mean 0.005>" in text
    assert "name: ['eyes_tilt']" in text
    assert pick_field(img, "header.frame_id") == ""
    with pytest.raises(Exception, match="no field 'nope'"):
        pick_field(img, "header.nope")


def _until(args: tuple[str, ...], ok, attempts: int = 4) -> subprocess.CompletedProcess:
    """Run the CLI until ``ok(stdout)`` (a fresh process rediscovers the graph each time:
    under load the test's publisher may not be known within one spin time); the last run."""
    for _ in range(attempts):
        out = _topic_cli(*args)
        if out.returncode == 0 and ok(out.stdout):
            break
    return out


@pytest.mark.ros
def test_list_info_echo_hz_on_the_live_graph(publisher: dict) -> None:
    wanted = {"/test/chatter [std_msgs/msg/String]", "/test/cam/image_raw [sensor_msgs/msg/Image]"}
    out = _until(("list", "-t"), lambda text: wanted <= set(text.splitlines()))
    assert out.returncode == 0, out.stderr
    assert wanted <= set(out.stdout.splitlines()), out.stdout

    out = _until(("info", "/test/chatter", "-v"),
                 lambda text: "Publisher count: 1" in text and "Node name: test_publisher" in text)
    assert out.returncode == 0, out.stderr
    assert "Type: std_msgs/msg/String" in out.stdout
    assert "Publisher count: 1" in out.stdout and "Node name: test_publisher" in out.stdout
    assert "Reliability: RELIABLE" in out.stdout

    out = _topic_cli("echo", "/test/chatter", "--once")
    assert out.returncode == 0, out.stderr
    assert re.fullmatch(r"data: message \d+\n---\n", out.stdout)

    out = _topic_cli("echo", "/test/cam/image_raw", "--count", "2", "--field", "encoding")
    assert out.returncode == 0 and out.stdout == "mono8\n---\nmono8\n---\n"

    # The first report may come right after the subscription matched, from a few bunched
    # messages; the last of three averages over >= 1 s of them.
    out = _topic_cli("hz", "/test/chatter", "--count", "3")
    assert out.returncode == 0, out.stderr
    reports = re.findall(r"average rate: ([\d.]+)\n.*window: (\d+)", out.stdout)
    assert len(reports) == 3, out.stdout
    rate, window = float(reports[-1][0]), int(reports[-1][1])
    assert window >= 20, out.stdout
    assert 30 < rate < 70, out.stdout  # published every 20 ms


@pytest.mark.ros
@pytest.mark.parametrize("args", [
    ["echo", "/does/not/exist", "--spin-time", "0.5"],
    ["echo", "/x", "foo_msgs/msg/Nope"],
    ["echo", "/x", "not-a-type"],
    ["info", "/does/not/exist", "--spin-time", "0.5"],
    ["echo", "/quiet", "std_msgs/msg/String", "--timeout", "0.5"],
])
def test_bad_input_is_one_line_and_nonzero(ros_domain_id: int, args: list[str]) -> None:
    out = _topic_cli(*args)
    assert out.returncode != 0
    assert "Traceback" not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aec-topic: error: "), out.stderr


@pytest.mark.ros
def test_type_find_and_bw_on_the_live_graph(publisher: dict) -> None:
    out = _until(("type", "/test/chatter"), lambda text: text == "std_msgs/msg/String\n")
    assert out.returncode == 0 and out.stdout == "std_msgs/msg/String\n", out.stderr
    out = _until(("find", "sensor_msgs/msg/Image"), lambda text: "/test/cam/image_raw" in text)
    assert "/test/cam/image_raw" in out.stdout.splitlines(), out.stdout
    assert "/test/chatter" not in out.stdout
    out = _topic_cli("bw", "/test/cam/image_raw", "--count", "2")
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("Subscribed to [/test/cam/image_raw]\n")
    # a 2x2 mono8 image with an empty stamp is 48 bytes of CDR (frame_id = the tick, 1-3 digits)
    sizes = re.findall(r"Message size mean: (\d+) B min: (\d+) B max: (\d+) B", out.stdout)
    assert len(sizes) == 2 and all(40 <= int(s) <= 60 for s in sizes[-1]), out.stdout
    rate = re.findall(r"([\d.]+) (K?B)/s from (\d+) messages", out.stdout)[-1]
    assert rate[1] == "KB" and 1.0 < float(rate[0]) < 4.0, out.stdout  # ~50 B x 50 Hz


@pytest.mark.ros
def test_pub_once_is_received_by_echo_once(ros_domain_id: int) -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    echo = subprocess.Popen(
        [sys.executable, "-m", "aec_nodes.tools.topic", "echo", "/test/said",
         "std_msgs/msg/String", "--once", "--timeout", "60"],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        # pub --once waits for a subscriber, the echo, then for its acknowledgement
        out = _topic_cli("pub", "/test/said", "std_msgs/msg/String", "{data: hello there}",
                         "--once", "--timeout", "60")
        assert out.returncode == 0, out.stderr
        assert "publishing #1: std_msgs.msg.String(data='hello there')" in out.stdout
        said, err = echo.communicate(timeout=30)
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
    assert echo.returncode == 0, err
    assert said == "data: hello there\n---\n"


@pytest.mark.ros
def test_echo_before_any_publisher_subscribes_reliably(ros) -> None:
    """With no publisher discovered the echo is reliable (ros2's default): a best-effort one
    drops a message its writer sends before the reader has matched it (pub --once's race)."""
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    from aec_nodes.tools.topic import _sub_qos

    node = rclpy.create_node("qos_probe", context=ros.context)
    ros.add_node(node)
    qos = _sub_qos(node, "/test/nobody/publishes/here")
    assert qos.reliability == ReliabilityPolicy.RELIABLE
    assert qos.durability == DurabilityPolicy.VOLATILE
    node.create_publisher(String, "/test/lossy_probe",
                          QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    deadline = time.monotonic() + 10  # the graph cache learns of the writer by discovery
    while node.count_publishers("/test/lossy_probe") < 1:
        assert time.monotonic() < deadline, "the probe's own publisher was never discovered"
        time.sleep(0.05)
    assert _sub_qos(node, "/test/lossy_probe").reliability == ReliabilityPolicy.BEST_EFFORT


@pytest.mark.ros
def test_pub_times_and_rate_into_a_subscriber(ros) -> None:
    import rclpy
    from sensor_msgs.msg import JointState

    node = rclpy.create_node("pub_listener", context=ros.context)
    ros.add_node(node)
    got: list = []
    node.create_subscription(JointState, "/test/joints",
                             lambda m: got.append((m, time.monotonic())), 10)
    proc = subprocess.Popen(
        [sys.executable, "-m", "aec_nodes.tools.topic", "pub", "/test/joints",
         "sensor_msgs/JointState", "{name: [eyes_tilt], position: [0.25], header: {frame_id: x}}",
         "--times", "3", "--rate", "10", "--timeout", "60"],
        cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < deadline:
            ros.spin_once(timeout_sec=0.02)
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            ros.spin_once(timeout_sec=0.02)
        _out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert len(got) == 3
    assert all(m.name == ["eyes_tilt"] and list(m.position) == [0.25] and m.header.frame_id == "x"
               for m, _ in got)
    gaps = np.diff([t for _, t in got])
    assert np.all((gaps > 0.05) & (gaps < 0.3)), gaps  # 10 Hz, loosely (shared machine)


@pytest.mark.ros
def test_echo_qos_reliability_is_the_one_asked_for(ros) -> None:
    """A reliable subscription never matches a best-effort publisher; the adapted default
    and --qos-reliability best_effort do."""
    import threading

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String

    node = rclpy.create_node("best_effort_talker", context=ros.context)
    ros.add_node(node)
    pub = node.create_publisher(String, "/test/lossy", QoSProfile(
        depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_timer(0.02, lambda: pub.publish(String(data="lossy")))
    thread = threading.Thread(target=ros.spin, daemon=True)
    thread.start()
    try:
        out = _topic_cli("echo", "/test/lossy", "--once", "--qos-reliability", "best_effort")
        assert out.returncode == 0 and out.stdout == "data: lossy\n---\n", out.stderr
        out = _topic_cli("echo", "/test/lossy", "--once", "--qos-reliability", "reliable",
                         "--timeout", "2")
        assert out.returncode == 2 and "no message received" in out.stderr, out.stdout
    finally:
        ros.shutdown(timeout_sec=2.0)
        thread.join(timeout=5.0)


@pytest.mark.ros
@pytest.mark.parametrize("args", [
    ["pub", "/x", "std_msgs/msg/String", "{dat: 1}", "--once"],
    ["pub", "/x", "std_msgs/msg/String", "{data: [1, 2]}", "--once"],
    ["pub", "/x", "sensor_msgs/msg/Image", "{height: -1}", "--once"],
    ["pub", "/x", "std_msgs/msg/String", "a: b: c", "--once"],
    ["pub", "/x", "std_msgs/msg/String", "{data: hi}", "--once", "--timeout", "0.5"],
    ["type", "/does/not/exist", "--spin-time", "0.5"],
])
def test_bad_pub_and_type_input_is_one_line(ros_domain_id: int, args: list[str]) -> None:
    out = _topic_cli(*args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aec-topic: error: "), out.stderr


@pytest.mark.parametrize("verb", ["echo", "pub"])
@pytest.mark.parametrize("depth", ["-1", "0", "two"])
def test_qos_depth_below_one_is_refused(ros_domain_id: int, verb: str, depth: str) -> None:
    # the = form: pub has a -1 option (--once), so a separate "-1" would be read as that
    out = _topic_cli(verb, "/x", "std_msgs/msg/String", f"--qos-depth={depth}")
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr
    errors = [line for line in out.stderr.splitlines() if "error:" in line]
    assert errors == [out.stderr.strip().splitlines()[-1]], out.stderr
    assert errors[0].startswith(f"aec-topic {verb}: error: argument --qos-depth: expected an "
                                "integer >= 1"), out.stderr  # fmt: skip


def test_yaml_fills_nested_messages_and_names_the_bad_field() -> None:
    from rcl_interfaces.srv import SetParameters
    from sensor_msgs.msg import JointState

    from aec_nodes.tools.ros_cli import CliError, fill_message, parse_yaml

    msg = fill_message(JointState(), parse_yaml(
        "{header: {stamp: {sec: 3}, frame_id: x}, name: [eyes_tilt], position: [1]}"))
    assert (msg.header.stamp.sec, msg.header.frame_id) == (3, "x")
    assert msg.name == ["eyes_tilt"] and list(msg.position) == [1.0]  # an int for a double
    req = fill_message(SetParameters.Request(), parse_yaml(
        "{parameters: [{name: seed, value: {type: 2, integer_value: 7}}]}"))
    assert req.parameters[0].name == "seed" and req.parameters[0].value.integer_value == 7
    for text, says in [("{header: {stamp: {nanosec: -1}}}", "stamp.nanosec: expected a uint32"),
                       ("{position: [a]}", "position.0: expected a number"),
                       ("{name: eyes_tilt}", "name: expected a list"),
                       ("{header: {nope: 1}}", "no field 'header.nope'"),
                       ("[1, 2]", "expected a mapping")]:
        with pytest.raises(CliError, match=re.escape(says)):
            fill_message(JointState(), parse_yaml(text))
