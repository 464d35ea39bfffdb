"""aec-node, aec-param and aec-service as a user runs them, against a live head and encoder.

The head (real-time mode, so it renders without a commander) and the encoder run as processes
of their own on the test domain; a probe node of the test offers a writable parameter and a
std_srvs/SetBool service, and watches the head's scene and left image.
"""

from __future__ import annotations

import os
import queue
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip("rclpy")

from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import Image
from std_msgs.msg import Header
from std_srvs.srv import SetBool

from aec_nodes.nodes.encoder_node import EncoderConfig
from aec_wire import topics
from aec_wire.messages import image_to_array, stamp_to_frame
from aec_wire.qos import FRAME_QOS

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
RANDOMIZE = topics.resolve(topics.RANDOMIZE_SCENE)
N_SALIENCY = EncoderConfig().n_saliency_features  # the encoder's default, the expected value


def _cli(tool: str, *args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", f"aec_nodes.tools.{tool}", *args], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=timeout, check=False)


def _one_line_error(out: subprocess.CompletedProcess, prog: str) -> str:
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{prog}: error: "), out.stderr
    return lines[0]


class Probe:
    """The test's own node: parameter ``gain`` (writable), service ``/probe/set_flag``
    (SetBool), and the head's scene announcements and left images as they arrive."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("cli_probe", context=self.context)
        self.node.declare_parameter("gain", 1.5)
        self.flags: list[bool] = []
        self.node.create_service(SetBool, "/probe/set_flag", self._on_flag)
        self.scenes: queue.Queue = queue.Queue()
        self.images: queue.Queue = queue.Queue()
        latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(Header, topics.SCENE, self.scenes.put, latched)
        self.node.create_subscription(Image, topics.image_raw("left"), self.images.put,
                                      FRAME_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _on_flag(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.flags.append(request.data)
        response.success = True
        response.message = f"flag {request.data}"
        return response

    def nodes(self) -> set[str]:
        return {f"{ns.rstrip('/')}/{n}" for n, ns in self.node.get_node_names_and_namespaces()}

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(timeout=5.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


@pytest.fixture(scope="module")
def graph(ros_domain_id: int) -> Iterator[Probe]:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    procs = [
        subprocess.Popen([sys.executable, "-m", "sim_head.head_node", "--ros-args", "-p",
                          "mode:=realtime"], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                         stderr=subprocess.DEVNULL),
        subprocess.Popen([sys.executable, "-m", "aec_nodes.nodes.encoder_node"], cwd=ROOT,
                         env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
    ]  # fmt: skip
    probe = Probe()
    try:
        deadline = time.monotonic() + 60
        while not {"/sim_head", "/encoder"} <= probe.nodes():
            assert all(p.poll() is None for p in procs), "a node process ended early"
            assert time.monotonic() < deadline, f"nodes not up: {probe.nodes()}"
            time.sleep(0.1)
        yield probe
    finally:
        probe.close()
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_node_list_and_info(graph: Probe) -> None:
    for spin in (2, 5, 10, 20):  # a fresh process rediscovers the graph: longer under load
        out = _cli("node_cli", "list", "--spin-time", str(spin))
        if {"/sim_head", "/encoder", "/cli_probe"} <= set(out.stdout.splitlines()):
            break
    assert out.returncode == 0, out.stderr
    listed = out.stdout.splitlines()
    assert {"/sim_head", "/encoder", "/cli_probe"} <= set(listed), out.stdout
    assert not any(name.startswith("/_") for name in listed)  # the tool's own node is hidden

    out = _cli("node_cli", "info", "/encoder", "--spin-time", "10")  # returns once found
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "/encoder"
    sections: dict[str, list[str]] = {}
    title = ""
    for line in lines[1:]:  # "  Title:" then "    name: type" rows, as ros2 node info
        if line.startswith("    "):
            sections[title].append(line.strip())
        elif line.strip():
            title = line.strip().rstrip(":")
            sections[title] = []
    assert list(sections) == ["Subscribers", "Publishers", "Service Servers", "Service Clients",
                              "Action Servers", "Action Clients"]
    subscribers, servers = sections["Subscribers"], sections["Service Servers"]
    assert f"{topics.resolve(topics.image_raw('left'))}: sensor_msgs/msg/Image" in subscribers
    assert f"{topics.resolve(topics.REWARD)}: sensor_msgs/msg/Image" in sections["Publishers"]
    assert "/encoder/save_state: std_srvs/srv/Trigger" in servers
    assert "/encoder/get_parameters: rcl_interfaces/srv/GetParameters" in servers
    assert sections["Action Servers"] == []

    _one_line_error(_cli("node_cli", "info", "/nope", "--spin-time", "0.5"), "aec-node")


def test_param_get_set_describe_list_dump(graph: Probe) -> None:
    out = _cli("param_cli", "get", "/encoder", "n_saliency_features")
    assert out.returncode == 0, out.stderr
    assert out.stdout == f"Integer value is: {N_SALIENCY}\n"
    out = _cli("param_cli", "get", "/encoder", "n_features")  # the features' width, derived
    assert out.returncode == 0 and out.stdout == "Integer value is: 1296\n", out.stderr

    # The graph's parameters are read-only: a clear refusal, nothing changed.
    line = _one_line_error(_cli("param_cli", "set", "/encoder", "n_saliency_features", "3"),
                           "aec-param")
    assert "n_saliency_features" in line and "read-only" in line
    out = _cli("param_cli", "get", "/encoder", "n_saliency_features", "--hide-type")
    assert out.stdout == f"{N_SALIENCY}\n"

    out = _cli("param_cli", "describe", "/encoder", "n_saliency_features")
    assert out.returncode == 0, out.stderr
    assert "  Type: integer\n" in out.stdout and "    Read only: true\n" in out.stdout
    assert "    Min value: 1\n    Max value: 324\n" in out.stdout

    out = _cli("param_cli", "set", "/cli_probe", "gain", "2.25")
    assert out.returncode == 0 and out.stdout == "Set parameter successful\n", out.stderr
    assert graph.node.get_parameter("gain").value == 2.25

    out = _cli("param_cli", "list", "/encoder")
    assert out.returncode == 0 and out.stdout.startswith("/encoder:\n"), out.stderr
    assert "  n_saliency_features" in out.stdout.splitlines()

    out = _cli("param_cli", "dump", "/encoder")
    assert out.returncode == 0, out.stderr
    params = yaml.safe_load(out.stdout)["/encoder"]["ros__parameters"]
    assert params["n_saliency_features"] == N_SALIENCY
    left = topics.resolve(topics.image_raw("left"))
    assert params["qos_overrides"][left]["subscription"]["reliability"] == "reliable"

    line = _one_line_error(_cli("param_cli", "get", "/encoder", "n_feature"), "aec-param")
    assert "no parameter 'n_feature'" in line


def test_service_call_randomize_scene_changes_the_scene(graph: Probe) -> None:
    first = graph.scenes.get(timeout=30)
    before = graph.images.get(timeout=30)
    out = _cli("service_cli", "call", RANDOMIZE, "std_srvs/srv/Trigger")
    assert out.returncode == 0, out.stderr
    assert "response:\nstd_srvs.srv.Trigger_Response(success=True" in out.stdout
    scene = graph.scenes.get(timeout=30)
    assert scene.frame_id != first.frame_id and scene.frame_id in out.stdout
    # The head has not moved (nobody commands it): the images differ by the scene alone.
    changed_at = stamp_to_frame(scene.stamp)  # /head/scene is a Header: the first new frame
    while True:
        after = graph.images.get(timeout=30)
        if stamp_to_frame(after.header.stamp) >= changed_at:
            break
    diff = np.abs(image_to_array(after, encoding="mono8").astype(int)
                  - image_to_array(before, encoding="mono8"))  # fmt: skip
    assert diff.mean() > 5.0


def test_service_list_type_and_calls_with_requests(graph: Probe) -> None:
    wanted = {f"{RANDOMIZE} [std_srvs/srv/Trigger]", "/probe/set_flag [std_srvs/srv/SetBool]"}
    for _ in range(3):  # a fresh process rediscovers the graph: retry until it has seen both
        out = _cli("service_cli", "list", "-t")
        if wanted <= set(out.stdout.splitlines()):
            break
    assert out.returncode == 0, out.stderr
    assert f"{RANDOMIZE} [std_srvs/srv/Trigger]" in out.stdout.splitlines()
    assert "/probe/set_flag [std_srvs/srv/SetBool]" in out.stdout.splitlines()
    assert "/_" not in out.stdout

    out = _cli("service_cli", "type", RANDOMIZE)
    assert out.stdout == "std_srvs/srv/Trigger\n", out.stderr

    out = _cli("service_cli", "call", "/probe/set_flag", "std_srvs/srv/SetBool", "{data: true}")
    assert out.returncode == 0, out.stderr
    assert graph.flags == [True]
    assert "SetBool_Response(success=True, message='flag True')" in out.stdout

    out = _cli("service_cli", "call", "/encoder/get_parameters",
               "rcl_interfaces/srv/GetParameters", "{names: [n_saliency_features]}")
    assert out.returncode == 0, out.stderr
    assert f"integer_value={N_SALIENCY}" in out.stdout


@pytest.mark.parametrize(("args", "says"), [
    (["call", "/probe/set_flag", "std_srvs/srv/Trigger"], "is a std_srvs/srv/SetBool"),
    (["call", "/probe/set_flag", "std_srvs/srv/SetBool", "{data: maybe}"], "expected true"),
    (["call", "/probe/set_flag", "std_srvs/srv/SetBool", "{flag: true}"], "no field 'flag'"),
    (["call", "/probe/set_flag", "std_srvs/srv/Nope"], "not installed"),
    (["call", "/not/there", "std_srvs/srv/Trigger", "--spin-time", "0.5"], "not available"),
])
def test_bad_service_calls_are_one_line(graph: Probe, args: list[str], says: str) -> None:
    assert says in _one_line_error(_cli("service_cli", *args), "aec-service")


def test_param_set_of_a_value_that_is_no_yaml_is_one_line(ros_domain_id: int) -> None:
    """Rejected before the node is looked for: no graph needed."""
    line = _one_line_error(_cli("param_cli", "set", "/nobody", "gain", "a: b: c"), "aec-param")
    assert "expected a YAML value" in line and "'a: b: c'" in line
