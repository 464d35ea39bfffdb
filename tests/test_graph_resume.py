"""Crash-resume of the graph: a run whose node is killed and respawned is the same run.

The training graph (processes, recorder, every node with state checkpointing at the same
frames) runs ``FRAMES`` frames twice at one seed: undisturbed, and with the encoder SIGKILLed
at about frame ``KILL_AT`` under ``aec-launch --respawn 1``, which stops the graph and resumes
every node from the newest complete checkpoint set (frame 2 000: a scene change falls on it,
fixations_per_scene 4). The learned weights at the end, every node's last checkpoint and the
``/head/command`` stream from the resume point on (the resumed bag, ``bag-resume1``) are the
undisturbed run's, bit for bit.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, GraphRun, children

from aec_nodes.checkpoints import checkpoint_name, newest_complete_set
from aec_nodes.experiment import savers
from aec_nodes.graph_spec import read_resume_log

FRAMES = 4000
EVERY = 1000
KILL_AT = 2500  # between the sets at 2 000 and 3 000
SAVERS = savers()  # every node of the training graph with state
LEARNERS = ("encoder", "vergence_policy")
COMMAND = "/head/command"


def _compare_bags():
    spec = importlib.util.spec_from_file_location("compare_bags", ROOT / "scripts" / "compare_bags.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(tmp: Path, *launcher_args: str) -> GraphRun:
    """The training graph (:class:`helpers.GraphRun`, seed 0) with every node with state
    checkpointing every ``EVERY`` frames into ``tmp/ckpt`` and the images decimated in the bag."""
    tmp.mkdir()
    return GraphRun(tmp, 0, "recorder.image_decimation=50",
                    "recorder.decimate_topics=image_raw$|^/aec/saliency_(responses|map)$",
                    *(f"{n}.checkpoint_dir={tmp / 'ckpt'}" for n in SAVERS),
                    *(f"{n}.checkpoint_every_frames={EVERY}" for n in SAVERS),
                    launcher_args=launcher_args)  # fmt: skip


def _wait_for_set(run: GraphRun, frames: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while (found := newest_complete_set(run.ckpt, SAVERS)) is None or found.frames < frames:
        assert run.proc.poll() is None, f"launcher ended early:\n{run.output()[-5000:]}"
        assert time.monotonic() < deadline, f"no set at {frames}:\n{run.output()[-5000:]}"
        time.sleep(0.5)


def _kill_at(run: GraphRun, node: str, frame: int, timeout: float) -> int:
    """SIGKILL ``node``'s process once the head published ``frame``; the frame it happened at."""
    from sensor_msgs.msg import JointState

    from aec_nodes.experiment import FrameMonitor

    monitor = FrameMonitor("/head/joint_states", JointState)
    try:
        deadline = time.monotonic() + timeout
        while monitor.frame < frame:
            assert run.proc.poll() is None, run.output()[-5000:]
            assert time.monotonic() < deadline, f"frame {frame} never came:\n{run.output()[-5000:]}"
            monitor.spin_for(0.05)
        pids = [p for p in children(run.tag)
                if f"aec_nodes.nodes.{node}_node" in Path(f"/proc/{p}/cmdline").read_text(errors="replace")]
        assert len(pids) == 1, pids
        os.kill(pids[0], signal.SIGKILL)
        return monitor.frame
    finally:
        monitor.close()


def _commands(bag: Path, first: int, last: int) -> dict[int, set[bytes]]:
    frames = _compare_bags().read_frames(bag, (COMMAND,))[COMMAND]
    return {f: frames[f] for f in frames if first <= f <= last}


@pytest.mark.ros
@pytest.mark.slow
def test_a_killed_node_respawned_continues_the_same_run(tmp_path, ros_domain_id) -> None:
    t0 = time.monotonic()
    plain = _run(tmp_path / "plain")
    try:
        _wait_for_set(plain, FRAMES, timeout=1200)
    finally:
        assert plain.stop(timeout=90) == 0, plain.output()[-5000:]
    t_plain = time.monotonic() - t0

    crashed = _run(tmp_path / "crashed", "--respawn", "1")
    try:
        killed_at = _kill_at(crashed, "encoder", KILL_AT, timeout=1200)
        _wait_for_set(crashed, FRAMES, timeout=1500)
    finally:
        code = crashed.stop(timeout=90)
    out = crashed.output()
    assert code == 0, out[-5000:]
    print(f"plain run {t_plain:.0f} s; respawned run {time.monotonic() - t0 - t_plain:.0f} s; "
          f"encoder killed at frame {killed_at}")

    # one restart, from the newest complete set before the kill, into a bag beside the first
    log = read_resume_log(crashed.ckpt)
    assert [e["frames"] for e in log] == [killed_at // EVERY * EVERY], log
    assert "respawn 1 of 1: encoder" in log[0]["reason"], log
    assert log[0]["bag"] == f"{crashed.bag}-resume1"
    assert sorted(log[0]["files"]) == sorted(
        checkpoint_name(n, log[0]["frames"], ".json" if n == "sim_head" else ".npz") for n in SAVERS)
    assert "restart(s)" in out and "respawn 1 of 1" in out

    # the learned weights (and every node's state) at the end: bit for bit
    for node in LEARNERS + ("saccade_scheduler",):
        with np.load(plain.ckpt / checkpoint_name(node, FRAMES)) as a, \
                np.load(crashed.ckpt / checkpoint_name(node, FRAMES)) as b:  # fmt: skip
            assert sorted(a.files) == sorted(b.files), node
            for key in a.files:
                np.testing.assert_array_equal(a[key], b[key], err_msg=f"{node}: {key}")
    head = [(r.ckpt / checkpoint_name("sim_head", FRAMES, ".json")).read_text() for r in (plain, crashed)]
    assert head[0] == head[1]

    # the command stream: the resumed bag from the resume point on, and the first bag up to
    # the kill, are the undisturbed run's (the last frames before a stop may be cut short)
    resume, last = log[0]["frames"], FRAMES - 2
    want = _commands(plain.bag, 0, last)
    after = _commands(Path(log[0]["bag"]), resume, last)
    assert sorted(after) == list(range(resume, last + 1))
    assert {f: v for f, v in after.items() if v != want[f]} == {}
    before = _commands(crashed.bag, 0, resume - 1)
    assert sorted(before) == list(range(resume))
    assert {f: v for f, v in before.items() if v != want[f]} == {}

