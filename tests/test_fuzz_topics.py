"""Bad messages on every subscribed topic: counted, never fatal, lock-step goes on.

Three layers: :class:`aec_wire.drops.DropCounter` alone (counts exact, warnings bounded);
each learner node in-process, its subscription callbacks fed every kind of bad message of
:mod:`aec_nodes.tools.fuzz_topics` after some good frames, each one counted exactly once on its
topic (no middleware in between, so nothing can be lost on the way); and the campaign itself
on the training graph of processes (`python -m aec_nodes.tools.fuzz_topics`), a few seconds at
ten times the frame rate, whose output must show every node alive, every bad message counted
by each of its topic's subscribers, and lock-step advancing after it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import psutil
import pytest
from helpers import ROOT

pytestmark = pytest.mark.ros


def _descendants(pid: int) -> list[psutil.Process]:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.Error:
        return []


class _FakeLogger:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, text: str) -> None:
        self.lines.append(text)


class _FakeNode:
    def __init__(self) -> None:
        self.logger = _FakeLogger()
        self.services: dict[str, object] = {}

    def get_logger(self) -> _FakeLogger:
        return self.logger

    def create_service(self, _type, name, callback):
        self.services[name] = callback

    def resolve_topic_name(self, name: str) -> str:
        return name if name.startswith("/") else "/" + name


def test_drop_counter_counts_every_drop_and_bounds_the_warnings() -> None:
    from std_srvs.srv import Trigger

    from aec_wire.drops import DROP_COUNTS_SERVICE, DropCounter, parse_drop_counts

    now = [0.0]
    node = _FakeNode()
    drops = DropCounter(node, burst=3, window_s=10.0, clock=lambda: now[0])
    for i in range(10):
        drops.drop("aec/reward", f"bad {i}")
    drops.drop("/head/command", "stale")
    assert drops.counts == {"/aec/reward": 10, "/head/command": 1} and drops.total == 11
    assert len(node.logger.lines) == 4  # 3 of the reward's, then the command's
    now[0] = 10.0  # a new window: the next warning says how many were not logged
    drops.drop("aec/reward", "bad 10")
    assert node.logger.lines[-1] == "dropping /aec/reward: bad 10 (7 more dropped on it, not logged)"
    answer = node.services[DROP_COUNTS_SERVICE](Trigger.Request(), Trigger.Response())
    assert answer.success and parse_drop_counts(answer.message) == {"/aec/reward": 11,
                                                                    "/head/command": 1}
    with pytest.raises(ValueError, match="topic -> count"):
        parse_drop_counts(json.dumps({"/a": "x"}))


def test_stamp_joiner_reports_stale_messages() -> None:
    from aec_wire.stamp_joiner import StampJoiner

    stale, done = [], []
    joiner = StampJoiner(("a", "b"), lambda k, got: done.append(k), on_stale=lambda k, s: stale.append((k, s)))
    for k in (0, 1):
        joiner.put(k, "a", k), joiner.put(k, "b", k)
    joiner.put(0, "b", "late")
    assert done == [0, 1] and stale == [(0, "b")]


def _templates():
    """A good message of each topic the learners subscribe to, as a function of the frame."""
    from rclpy.serialization import serialize_message

    from aec_wire.messages import camera_info_msg, frame_stamp, image_cdr, joint_state_msg

    def joints(k: int) -> bytes:
        return serialize_message(joint_state_msg(
            {"eyes_tilt": 0.0, "left_eye_pan": 0.05, "right_eye_pan": -0.05}, stamp=frame_stamp(k)))

    K = np.array([[256.0, 0, 159.5], [0, 256.0, 119.5], [0, 0, 1]])
    eye = np.random.default_rng(0).integers(0, 255, (240, 320), dtype=np.uint8)
    return {
        "/head/left/image_raw": lambda k: image_cdr(eye, stamp=frame_stamp(k)),
        "/head/right/image_raw": lambda k: image_cdr(eye, stamp=frame_stamp(k)),
        "/aec/vergence_features": lambda k: image_cdr(np.ones((1, 1296), np.float32), stamp=frame_stamp(k)),
        "/aec/reward": lambda k: image_cdr(np.ones((1, 5), np.float32), stamp=frame_stamp(k)),
        "/head/joint_states": joints,
        "/aec/saliency_responses": lambda k: image_cdr(np.ones((25 * 240, 320), np.float32), stamp=frame_stamp(k)),
        "/aec/saliency_map": lambda k: image_cdr(np.ones((240, 320), np.float32), stamp=frame_stamp(k)),
        "/head/left/camera_info": lambda k: serialize_message(camera_info_msg(
            K, width=320, height=240, frame_id="left_camera_optical_frame", stamp=frame_stamp(k))),
    }  # fmt: skip


_TYPES = {"camera_info": "sensor_msgs/msg/CameraInfo", "joint_states": "sensor_msgs/msg/JointState"}


@pytest.mark.parametrize("node_name", ["encoder", "vergence_policy", "saccade_scheduler", "saliency"])
def test_every_bad_message_is_counted_once_by_the_node(ros, node_name: str) -> None:
    import importlib

    from aec_nodes.tools.fuzz_topics import bad_message, kinds_for

    module, cls = {
        "encoder": ("aec_nodes.nodes.encoder_node", "EncoderNode"),
        "vergence_policy": ("aec_nodes.nodes.vergence_policy_node", "VergencePolicyNode"),
        "saccade_scheduler": ("aec_nodes.nodes.saccade_scheduler_node", "SaccadeSchedulerNode"),
        "saliency": ("aec_nodes.nodes.saliency_node", "SaliencyNode"),
    }[node_name]  # fmt: skip
    node = getattr(importlib.import_module(module), cls)(context=ros.context)
    ros.add_node(node)
    subs = {s.topic_name: s for s in node.subscriptions}
    templates = _templates()
    good = 40  # frames 0..39 first, so that stamps 20-29 frames back are stale
    for k in range(good):
        for topic, sub in subs.items():
            sub.callback(templates[topic](k))
    assert node.drops.total == 0, node.drops.counts
    rng = np.random.default_rng(1)
    for topic, sub in subs.items():
        type_name = _TYPES.get(topic.rsplit("/", 1)[-1], "sensor_msgs/msg/Image")
        for kind in kinds_for(type_name):
            for _ in range(25):
                before = node.drops.counts.get(topic, 0)
                sub.callback(bad_message(kind, type_name, templates[topic](good), good, rng))
                assert node.drops.counts.get(topic, 0) == before + 1, f"{topic} {kind} not counted"


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--depth", "0"], "expected --depth >= 1, got 0"),
        (["--seed", "-1"], "expected --seed >= 0, got -1"),
        (["--seconds", "nan"], "expected --seconds > 0, got nan"),
    ],
    ids=["depth", "seed", "seconds"],
)
def test_fuzz_topics_refuses_bad_numbers_up_front(capsys, args: list[str], says: str) -> None:
    from aec_nodes.tools.fuzz_topics import main

    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [f"fuzz_topics: error: {says}"], err


def test_fuzz_campaign_claims_its_ros_domain(monkeypatch) -> None:
    """Without ROS_DOMAIN_ID the campaign holds the lock of the domain it picks (a random one
    alone was shared with main jobs now and then); a caller's ROS_DOMAIN_ID is kept."""
    from aec_nodes.tools import fuzz_topics
    from aec_nodes.tools.ros_domain import holds_domain, release_domain

    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    fuzz_topics._ros_env()
    domain = int(os.environ["ROS_DOMAIN_ID"])
    try:
        assert 120 <= domain <= 220 and holds_domain(domain)
    finally:
        release_domain(domain)
    monkeypatch.setenv("ROS_DOMAIN_ID", "7")
    fuzz_topics._ros_env()
    assert os.environ["ROS_DOMAIN_ID"] == "7" and not holds_domain(7)


@pytest.mark.slow
def test_fuzz_campaign_on_the_graph(ros_domain_id: int, tmp_path) -> None:
    """Five seconds of bad messages at 250 Hz per topic on the graph of processes (deep
    subscription queues, so that every message reaches a node: with the graph's keep-last 5
    the flood overwrites some before a node takes them, see docs/reliability.md)."""
    log = tmp_path / "graph.log"
    proc = subprocess.Popen(
        [sys.executable, "-m", "aec_nodes.tools.fuzz_topics", "--seconds", "5", "--depth", "10000",
         "--graph-log", str(log)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=dict(os.environ),
    )  # fmt: skip
    try:
        stdout, stderr = proc.communicate(timeout=240)
    finally:
        # on a timeout (or Ctrl-C) end the launcher and its nodes too, not only fuzz_topics
        if proc.poll() is None:
            for child in _descendants(proc.pid):
                try:
                    child.kill()
                except psutil.Error:
                    pass
            proc.kill()
            proc.communicate()
    lines = dict(line.rsplit(": ", 1) for line in stdout.splitlines() if ": " in line)
    where = f"stdout:\n{stdout}\nstderr:\n{stderr[-3000:]}"
    sent = {k[: -len(" sent")]: int(v) for k, v in lines.items() if k.endswith(" sent")}
    expected = {"/head/left/image_raw", "/head/right/image_raw", "/aec/saliency_responses",
                "/aec/vergence_features", "/aec/reward", "/head/joint_states",
                "/head/left/camera_info", "/aec/saliency_map", "/head/command"}  # fmt: skip
    assert set(sent) == expected, where
    assert all(n >= 250 for n in sent.values()), where  # >= 50 Hz even on a loaded machine
    counted = [(k, int(v)) for k, v in lines.items() if " counted by " in k]
    assert len(counted) == len(expected) + 1, where  # joint states: policy and scheduler
    for key, n in counted:
        assert n == sent[key.split(" counted by ")[0]], f"{key}: {n}\n{where}"
    assert lines["node deaths"] == "0", where
    assert lines["lock-step resumed"] == "yes", where
    assert int(lines["frame after"]) >= int(lines["frame at fuzz end"]) + 20, where
    assert proc.returncode == 0, where
    assert "Traceback" not in log.read_text(), log.read_text()[-3000:]
