"""Replay: ``aec-bag play`` of a bag the graph recorded, into a fresh encoder node
started from the recorded run's initial state, reproduces the encoder's recorded outputs.

The graph records undecimated eye images (the experiment decimates them in its bag; a replay
needs every frame). The fresh encoder runs in this process; only the eyes are played.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
pytest.importorskip("sim_head.head")

from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402

from aec_nodes.bagio import BagReader  # noqa: E402
from aec_wire.messages import FRAME_PERIOD_NS, stamp_to_ns  # noqa: E402
from helpers import FPF, FRAMES, ROOT, GraphRun  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]

EYES = ["/head/left/image_raw", "/head/right/image_raw"]
OUTPUTS = ["/aec/vergence_features", "/aec/reward", "/aec/saliency_responses"]
SEED = 5


def _first_by_stamp(pairs) -> dict[int, bytes]:
    """stamp ns -> pixel bytes of the first message with that stamp (a head stall repeats one)."""
    out: dict[int, bytes] = {}
    for stamp, data in pairs:
        out.setdefault(stamp, data)
    return out


def _recorded(bag: Path) -> dict[str, dict[int, bytes]]:
    """The encoder's outputs in the bag by topic and stamp (checks the eyes are complete)."""
    with BagReader(bag) as reader:
        topics = {t.name: t.count for t in reader.topics}
        assert set(EYES + OUTPUTS) <= set(topics), topics
        # every frame's eyes from frame 0 on (decimation would leave 9 in 10 out); counting
        # against another topic is racy at start and stop
        eye_frames = sorted({stamp_to_ns(m.header.stamp) // FRAME_PERIOD_NS
                             for _, m in reader.decoded([EYES[0]])})
        assert eye_frames == list(range(len(eye_frames))), "eye images were decimated"
        by_topic = defaultdict(list)
        for message, msg in reader.decoded(OUTPUTS):
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            by_topic[message.topic].append((stamp, bytes(msg.data)))
    return {t: _first_by_stamp(v) for t, v in by_topic.items()}


def test_play_into_a_fresh_encoder_reproduces_its_recorded_outputs(
    tmp_path, ros_domain_id, spin_until
) -> None:
    (tmp_path / "run").mkdir()
    run = GraphRun(tmp_path / "run", SEED, "recorder.image_decimation=1", composed=True)
    try:
        run.wait_checkpoints(FRAMES)
    finally:
        code = run.stop()
    assert code == 0, run.output()
    recorded = _recorded(run.bag)
    assert len(recorded["/aec/vergence_features"]) >= FRAMES
    assert min(recorded["/aec/vergence_features"]) == 0  # the head waited for the recorder
    start_state = run.ckpt / "encoder_00000000.npz"
    assert start_state.exists()

    context = rclpy.context.Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    player = None
    try:
        from aec_nodes.nodes.encoder_node import EncoderNode

        encoder = EncoderNode(context=context, parameter_overrides=[
            Parameter("seed", value=SEED + 1),  # the state file, not the seed, decides
            Parameter("frames_per_fixation", value=FPF),
            Parameter("initial_state", value=str(start_state)),
        ])  # fmt: skip
        probe = rclpy.node.Node("replay_probe", context=context)
        got: dict[str, list] = defaultdict(list)
        deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE)
        subscriptions = [
            probe.create_subscription(
                Image, topic,
                lambda m, t=topic: got[t].append((stamp_to_ns(m.header.stamp), bytes(m.data))),
                deep,
            )
            for topic in OUTPUTS
        ]  # fmt: skip
        executor.add_node(encoder)
        executor.add_node(probe)
        # the encoder's first outputs are lost unless the probe has discovered it
        spin_until(executor, lambda: all(s.get_publisher_count() for s in subscriptions), 30)
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        player = subprocess.Popen(
            [sys.executable, "-m", "aec_nodes.tools.bag", "play", str(run.bag), "--topics", *EYES,
             "--wait-for-subscribers", "1", "--wait-timeout", "30",
             # a quarter speed: frames must not outrun an encoder that shares a loaded 2-core
             # machine (the eyes' QoS is keep-last 5, as recorded, so a backlog drops frames)
             "--rate", "0.25"],
            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        want = len(recorded["/aec/vergence_features"])
        deadline = time.monotonic() + 120
        while player.poll() is None or len(got["/aec/vergence_features"]) < want:
            assert time.monotonic() < deadline, f"replay produced {len(got[OUTPUTS[0]])}/{want}"
            if player.poll() not in (None, 0):
                pytest.fail(f"aec-bag play failed:\n{player.communicate()[0]}")
            executor.spin_once(timeout_sec=0.02)
        out = player.communicate(timeout=10)[0]
        assert player.returncode == 0, out
        for _ in range(20):  # the last frame's messages may still be in flight
            executor.spin_once(timeout_sec=0.02)
    finally:
        if player is not None and player.poll() is None:
            player.kill()
            player.wait()
        for node in list(executor.get_nodes()):
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.shutdown(context=context)

    for topic in OUTPUTS:
        replayed = _first_by_stamp(got[topic])
        assert len(got[topic]) == len(replayed), f"{topic}: a frame was answered twice"
        # every output the encoder recorded, bit for bit; the replay may answer a last frame
        # whose images were recorded before the graph stopped but whose answer was not
        assert recorded[topic].keys() <= replayed.keys(), topic
        extra = sorted(replayed.keys() - recorded[topic].keys())
        assert all(s > max(recorded[topic]) for s in extra), f"{topic}: frames missing {extra}"
        mismatched = [s for s in recorded[topic] if replayed[s] != recorded[topic][s]]
        frames = [s // 40_000_000 for s in mismatched]
        assert not mismatched, f"{topic}: differs at {len(frames)} frames, from frame {frames[:1]}"
