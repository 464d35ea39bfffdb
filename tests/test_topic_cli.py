"""aec-topic against a live publisher of the test: list, info, echo, hz, and bad input."""

from __future__ import annotations

import os
import re
import subprocess
import sys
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
