"""Bad parameters at start: ``aec-launch`` refuses them with one line on stderr, exit status 2,
and leaves no process behind.

Two kinds: ``--set`` items the launcher itself can judge (an unknown node, a value that is not
YAML) are refused before any node starts; values only a node can judge (out of its range,
against its own rules, a parameter it does not declare) make that node exit 2 at start-up and
the launcher stop the rest. Every process below the launcher is watched while it runs (from
/proc), and each must be gone afterwards; the children's command lines hold the launcher's
temporary folder, which lies in this test's ``TMPDIR``, so a survivor re-parented elsewhere is
found too.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import ROOT, assert_nothing_left, kill

from aec_nodes.tools.launch import descendants

pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.usefixtures("ros_domain_id")]

LAUNCH = ["aec_nodes", "train_head.launch.yaml", "record:=false"]
TIMEOUT_S = 90.0  # every node imports numpy and rclpy on a loaded 2-core machine


def _run_launcher(
    tmp_path: Path, *extra: str, launch: list[str] = LAUNCH
) -> tuple[int, str, str, set[int]]:
    """Run aec-launch ``launch`` with ``extra`` to its end; returns (status, stdout, stderr,
    every pid seen below it)."""
    env = dict(os.environ, TMPDIR=str(tmp_path))
    out, err = (tmp_path / "stdout.txt").open("w+"), (tmp_path / "stderr.txt").open("w+")
    proc = subprocess.Popen(
        [sys.executable, "-m", "aec_nodes.tools.launch", *launch, *extra],
        stdout=out, stderr=err, cwd=ROOT, env=env,
    )  # fmt: skip
    seen: set[int] = set()
    deadline = time.monotonic() + TIMEOUT_S
    try:
        while proc.poll() is None:
            seen.update(descendants(proc.pid))
            if time.monotonic() > deadline:
                pytest.fail(f"aec-launch {' '.join(extra)} still running after {TIMEOUT_S} s")
            time.sleep(0.05)
    finally:
        if proc.poll() is None:
            for pid in descendants(proc.pid):
                kill(pid)
            proc.kill()
            proc.wait()
    out.seek(0), err.seek(0)
    return proc.returncode, out.read(), err.read(), seen


def _one_error_line(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{stderr}"
    assert lines[0].startswith("aec-launch: error: "), lines[0]
    assert "Traceback" not in stderr
    return lines[0]


@pytest.mark.parametrize(
    ("item", "says"),
    [
        ("nosuchnode.x=1", "expected a node of graph 'train_head'"),
        ("encoder.wide_scale=[1,", "the value is not YAML"),
    ],
    ids=["unknown-node", "malformed-yaml"],
)
def test_launcher_refuses_before_starting_anything(tmp_path: Path, item: str, says: str) -> None:
    status, out, err, seen = _run_launcher(tmp_path, "--set", item)
    assert status == 2, (out, err)
    line = _one_error_line(err)
    assert says in line, line
    assert not seen, f"processes were started for a refused command line: {seen}"
    assert "[launch]" not in out, out


@pytest.mark.parametrize(
    ("item", "node", "says"),
    [
        ("encoder.n_features=-1", "encoder", "parameter 'n_features' follows wide_scale"),
        ("encoder.nosuchparam=1", "encoder", "unknown parameter(s) ['nosuchparam'] for node encoder"),
        ("encoder.n_saliency_features=0", "encoder", "n_saliency_features out of range"),
        ("sim_head.nosuchparam=1", "sim_head", "unknown parameter(s) ['nosuchparam'] for node sim_head"),
    ],
    ids=["read-only-mismatch", "unknown-param", "out-of-range", "unknown-head-param"],
)
def test_node_refusing_its_parameters_stops_the_graph(
    tmp_path: Path, item: str, node: str, says: str
) -> None:
    status, out, err, seen = _run_launcher(tmp_path, "--set", item)
    assert status == 2, (out, err)
    line = _one_error_line(err)
    assert f"{node} did not start (exit status 2)" in line and says in line, line
    assert seen, "the launcher started no node (the test proves nothing)"
    assert "all nodes stopped (exit status 2)" in out, out
    assert_nothing_left(str(tmp_path), seen)


def test_a_checkpoint_of_another_node_is_refused_as_initial_state(tmp_path: Path) -> None:
    """The scheduler given the encoder's checkpoint (a readable state file without the
    scheduler's parts) refuses it in one line instead of dying on a missing key."""
    import numpy as np

    from aec_nodes.state import save_state

    other = tmp_path / "encoder_00001000.npz"
    save_state(other, {"encoder": {"bases": np.zeros(3)}, "node": {"frames": np.int64(1000)}})
    status, out, err, seen = _run_launcher(tmp_path, "--set",
                                           f"saccade_scheduler.initial_state={other}")  # fmt: skip
    assert status == 2, (out, err)
    line = _one_error_line(err)
    assert "saccade_scheduler did not start (exit status 2)" in line, line
    assert "lacks the part(s) scheduler of a saccade_scheduler checkpoint" in line, line
    assert_nothing_left(str(tmp_path), seen)


def test_composed_graph_refuses_an_unknown_parameter(tmp_path: Path) -> None:
    status, out, err, seen = _run_launcher(tmp_path, "--composed", "--set",
                                           "vergence_policy.nosuchparam=1")  # fmt: skip
    assert status == 2, (out, err)
    line = _one_error_line(err)
    assert "composed did not start (exit status 2)" in line, line
    assert "unknown parameter(s) ['nosuchparam'] for node vergence_policy" in line, line
    assert_nothing_left(str(tmp_path), seen)


def test_composed_graph_refusing_a_parameter_closes_the_recorders_bag(tmp_path: Path) -> None:
    """The recorder is built before the encoder: when the encoder refuses its parameters, the
    recorder's bag must be closed (a readable bag, or none), not left without footer, metadata
    and with its ``.reserve``."""
    from rosbags.highlevel import AnyReader

    from aec_nodes.bagio import BagReader

    bag = tmp_path / "bag"
    status, out, err, seen = _run_launcher(
        tmp_path, "--composed", "--set", "encoder.wide_scale=3", "--set", f"recorder.output={bag}",
        launch=["aec_nodes", "train_head.launch.yaml", "record:=true"],
    )  # fmt: skip
    assert status == 2, (out, err)
    line = _one_error_line(err)
    assert "composed did not start (exit status 2)" in line, line
    assert_nothing_left(str(tmp_path), seen)
    if bag.exists():
        assert not (bag / ".reserve").exists(), sorted(p.name for p in bag.iterdir())
        with BagReader(bag) as reader:
            reader.summary()
        with AnyReader([bag]) as reader:
            list(reader.messages())
    assert "encoder: parameter 'wide_scale'" in line, line
