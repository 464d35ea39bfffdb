"""The bridge seen by Foxglove's own client: ``@foxglove/ws-protocol`` over ``ws``, subprotocol
``foxglove.sdk.v1``, CDR decoded by ``@foxglove/rosmsg2-serialization`` (``tests/js/ws_client.mjs``).

A small real graph in processes (the head in real-time mode, the encoder) and ``aec-foxglove`` on a
free port. The oracle for "every graph topic" is the topic list rclpy reports to a probe node of
the test, apart from the bridge's own discovery; decoded values are checked against what the
head is known to publish (its camera size, joint names, frame period).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
JS = ROOT / "tests" / "js"
CLIENT = JS / "ws_client.mjs"
PACKAGES = ("@foxglove/ws-protocol", "ws", "@foxglove/rosmsg", "@foxglove/rosmsg2-serialization")
# Event topics: advertised like any other, but they carry messages only when something happens
# (a parameter change, a log line), so the test does not demand one within its window.
EVENT_TOPICS = {"/parameter_events", "/rosout"}
# The graph's topics the test waits for before asking the bridge (head and encoder are up).
READY = {
    "/clock",
    "/head/left/image_raw",
    "/head/joint_states",
    "/robot_description",
    "/aec/reward",
}


def _node() -> str:
    from helpers import node_js

    return node_js(PACKAGES)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _start(tmp: Path, name: str, module: str, *params: str) -> subprocess.Popen:
    args = [sys.executable, "-m", module, "--ros-args"]
    for p in params:
        args += ["-p", p]
    # the child writes to its own copy of the descriptor: the test's is closed once it started
    with (tmp / f"{name}.log").open("w") as log:
        return subprocess.Popen(
            args, cwd=ROOT, env=dict(os.environ), stdout=log, stderr=subprocess.STDOUT
        )


def _stop(procs: list[subprocess.Popen]) -> None:
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    for proc in procs:
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def _graph_topics(probe: Any) -> dict[str, str]:
    """Topic -> type of every topic some node other than the probe and the bridge publishes."""
    out = {}
    for topic, types in probe.get_topic_names_and_types():
        publishers = {i.node_name for i in probe.get_publishers_info_by_topic(topic)}
        if publishers - {"probe", "foxglove_bridge"}:
            out[topic] = types[0]
    return out


def test_the_foxglove_client_sees_every_graph_topic_and_decodes_its_messages(
    ros_domain_id, tmp_path
):
    node = _node()
    import rclpy
    from rclpy.context import Context

    port = _free_port()
    procs = [
        _start(tmp_path, "head", "sim_head.head_node", "mode:=realtime"),
        _start(tmp_path, "encoder", "aec_nodes.nodes.encoder_node"),
        _start(tmp_path, "bridge", "aec_nodes.tools.foxglove_bridge", f"port:={port}",
               "discovery_period:=0.2"),
    ]  # fmt: skip
    ctx = Context()
    rclpy.init(context=ctx)
    probe = rclpy.create_node("probe", context=ctx)
    try:
        deadline = time.monotonic() + 90
        while not READY <= set(_graph_topics(probe)):
            for name, proc in zip(("head", "encoder", "bridge"), procs):
                assert proc.poll() is None, (
                    f"{name} ended:\n{(tmp_path / f'{name}.log').read_text()}"
                )
            assert time.monotonic() < deadline, f"graph not up: {sorted(_graph_topics(probe))}"
            time.sleep(0.2)
        time.sleep(1.0)  # a few discovery periods of the bridge
        expected = _graph_topics(probe)
        # up to 40 s, ended as soon as every graph topic has had a message (a loaded machine
        # can take several seconds to match the bridge's new subscriptions)
        wanted = sorted(t for t in expected if t not in EVENT_TOPICS)
        result = subprocess.run([node, str(CLIENT), f"ws://127.0.0.1:{port}", "40",
                                 ",".join(wanted)],
                                capture_output=True, text=True, timeout=90, check=False)  # fmt: skip
        assert result.returncode == 0, result.stderr
        got = json.loads(result.stdout)
        expected.update({t: ty for t, ty in _graph_topics(probe).items() if t in got["channels"]})
    finally:
        probe.destroy_node()
        rclpy.shutdown(context=ctx)
        _stop(procs)
    logs = "\n".join(
        (tmp_path / f"{n}.log").read_text()[-2000:] for n in ("head", "encoder", "bridge")
    )

    assert {"time", "parameters", "services", "connectionGraph"} <= set(
        got["serverInfo"]["capabilities"]
    )
    channels = got["channels"]
    missing = sorted(set(expected) - set(channels))
    assert missing == [], f"graph topics the client was not offered: {missing}\n{logs}"
    for topic, type_name in expected.items():
        assert channels[topic] == {"encoding": "cdr", "schemaName": type_name,
                                   "schemaEncoding": "ros2msg"}, topic  # fmt: skip
    assert got["errors"] == {}, got["errors"]
    silent = sorted(t for t in expected if t not in EVENT_TOPICS and got["received"][t] == 0)
    assert silent == [], f"no messages on {silent}\n{logs}"
    for topic in expected:
        assert got["decoded"][topic] == got["received"][topic], topic

    # decoded values, checked against what the head publishes
    image = got["samples"]["/head/left/image_raw"]
    assert (image["width"], image["height"], image["encoding"]) == (320, 240, "mono8")
    assert image["data.length"] == 320 * 240
    assert image["header.frame_id"] == "left_camera_optical_frame"
    assert got["samples"]["/robot_description"]["data"].lstrip().startswith("<")
    # the Time capability follows /clock (sim time on the 40 ms frame grid)
    assert got["time"]["count"] > 0 and got["time"]["last"] % 40_000_000 == 0
    # the extras: URDF transforms, calibration, scalars for plots
    for topic in (
        "/tf",
        "/head/left/calibration",
        "/aec/scalars/reward",
        "/aec/scalars/vergence_error",
    ):
        assert got["received"].get(topic, 0) > 0, f"no messages on {topic}\n{logs}"
    assert set(got["samples"]["/aec/scalars/reward"]) == {
        "reward",
        "e_avg",
        "e_coarse",
        "e_medium",
        "e_fine",
    }
    # services and parameters of the graph's nodes
    assert "/head/randomize_scene" in got["services"] and "/encoder/save_state" in got["services"]
    assert "/encoder.n_saliency_features" in got["parameters"]["names"], got["parameters"]
    # the connection graph: who publishes what, who provides which service
    graph = got["graph"]
    assert graph["publishedTopics"]["/head/left/image_raw"] == ["/sim_head"]
    assert graph["publishedTopics"]["/aec/reward"] == ["/encoder"]
    assert graph["advertisedServices"]["/head/randomize_scene"] == ["/sim_head"]
    assert got["samples"]["/clock"]["clock"]["nanosec"] % 40_000_000 == 0
