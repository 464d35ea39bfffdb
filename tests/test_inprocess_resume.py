"""Resuming an in-process run: a run killed after a checkpoint and resumed from its snapshot
ends exactly as the same command run without a break (agent bit for bit, summary, fixation
log); a snapshot of other options is refused with one line and exit 2."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from aec_nodes.inprocess_run import (
    SNAPSHOT,
    SNAPSHOT_VERSION,
    InProcessSpec,
    main,
    run,
    snapshot_version,
)
from aec_nodes.state import load_state, save_state

ROOT = Path(__file__).resolve().parents[1]
# differ between any two runs, resumed or not
WALL_CLOCK = ("wall_seconds", "frames_per_second")
# 1000 frames, checkpoints at 0, 500 and 1000: the run is cut after the snapshot at 500, in
# the middle of a scene (scenes change every 300 frames), so the resumed run restores a scene
# and draws new ones. The vergence options use the driver's own generators too.
FRAMES, CUT = 1000, 500
OPTIONS = {
    "head": ("--vergence-start", "0.3", "0", "10", "--vergence-kick", "0.5", "3"),
    "pairs": ("--vergence-kick", "0.5", "6"),
}


def _command(env: str, out: Path) -> list[str]:
    return [sys.executable, "-m", "aec_nodes.inprocess_run", "--env", env, "--saccades", "lbaim",
            "--seed", "3", "--frames", str(FRAMES), "--checkpoints", "2",
            "--eval-conditions", "42", "--progress-every", "100", *OPTIONS[env], "--out", str(out)]


def _env() -> dict[str, str]:
    return dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")


def _run_and_kill_after(cmd: list[str], log: Path, line: str, timeout: float) -> None:
    """Start ``cmd`` and SIGKILL it as soon as its stderr holds ``line``."""
    with open(log, "w") as err:
        proc = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, stderr=err)
    deadline = time.monotonic() + timeout
    try:
        while line not in log.read_text():
            assert proc.poll() is None, f"the run ended before {line!r}:\n{log.read_text()}"
            assert time.monotonic() < deadline, f"no {line!r} in {timeout} s:\n{log.read_text()}"
            time.sleep(0.1)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == -signal.SIGKILL


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _assert_same_run(whole: Path, cut: Path, resumed_at: list[int]) -> None:
    a, b = _arrays(whole / "agent.npz"), _arrays(cut / "agent.npz")
    assert sorted(a) == sorted(b)
    for key in a:  # weights, GASSOM beliefs, scaler, counters, the policy's generator
        assert a[key].dtype == b[key].dtype and np.array_equal(a[key], b[key]), key
    sa = json.loads((whole / "summary.json").read_text())
    sb = json.loads((cut / "summary.json").read_text())
    assert sb.pop("resumed_at_frames") == resumed_at and "resumed_at_frames" not in sa
    for key in WALL_CLOCK:
        sa.pop(key), sb.pop(key)
    assert sb == sa  # learning curve, every checkpoint's median and share within 1, ...
    assert (cut / "fixations.csv").read_bytes() == (whole / "fixations.csv").read_bytes()
    # every checkpoint's set-ups with their conditions, the earlier ones from the snapshot
    evaluations = (whole / "evaluations.csv").read_text()
    assert (cut / "evaluations.csv").read_text() == evaluations
    header = evaluations.splitlines()[0].split(",")
    assert header[:2] == ["frame", "setup"] and len(header) > 5  # the rig's condition columns
    assert ",," not in evaluations  # every set-up's condition filled in
    assert not (whole / SNAPSHOT).exists() and not (cut / SNAPSHOT).exists()


@pytest.mark.slow
@pytest.mark.parametrize("env", ["head", "pairs"])
def test_a_killed_run_resumes_to_the_uninterrupted_result(env, tmp_path):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    done = subprocess.run(_command(env, whole), cwd=ROOT, env=_env(), capture_output=True,
                          text=True, timeout=1800, check=False)
    assert done.returncode == 0, done.stderr
    summary = json.loads((whole / "summary.json").read_text())
    assert list(summary["rmse_curve"]) == ["0", str(CUT), str(FRAMES)]
    rows = (whole / "fixations.csv").read_text().splitlines()
    assert any(int(r.split(",")[0]) > CUT for r in rows[1:])  # fixations after the cut count

    _run_and_kill_after(_command(env, cut), tmp_path / "cut.log", f"checkpoint {CUT}:", 1800)
    assert (cut / SNAPSHOT).exists() and not (cut / "summary.json").exists()
    again = subprocess.run(_command(env, cut), cwd=ROOT, env=_env(), capture_output=True,
                           text=True, timeout=1800, check=False)
    assert again.returncode == 0, again.stderr
    assert f"resuming at frame {CUT}" in again.stderr
    assert f"checkpoint {CUT}:" not in again.stderr  # not evaluated again
    _assert_same_run(whole, cut, [CUT])


class _Crash(Exception):
    pass


class _CrashingLog(io.StringIO):
    """A progress stream that raises at the first line holding ``text``: the run dies there,
    as a killed one would (the snapshot of a checkpoint is written before its line)."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.text = text

    def write(self, s: str) -> int:
        if self.text in s:
            raise _Crash(s)
        return super().write(s)


def _synthetic(**kw) -> InProcessSpec:
    return InProcessSpec("synthetic", "lbaim", 1, 90, checkpoints=3, progress_every=0,
                         eval_conditions=5, vergence_kick=(0.5, 4.0), **kw)


def test_a_run_resumes_twice_to_the_uninterrupted_result(tmp_path):
    """In-process, on the synthetic rig: cut after the checkpoints at 30 and at 60."""
    spec = _synthetic()
    run(spec, tmp_path / "whole", log=io.StringIO())
    for frame in (30, 60):
        with pytest.raises(_Crash):
            run(spec, tmp_path / "cut", log=_CrashingLog(f"checkpoint {frame}:"))
        assert (tmp_path / "cut" / SNAPSHOT).exists()
    log = io.StringIO()
    run(spec, tmp_path / "cut", log=log)
    assert "resuming at frame 60" in log.getvalue()
    _assert_same_run(tmp_path / "whole", tmp_path / "cut", [30, 60])


def test_a_snapshot_without_set_up_conditions_resumes_with_them(tmp_path):
    """A snapshot written before test set-ups carried their conditions: the resumed run's
    evaluations.csv still names every checkpoint's set-ups, as the uninterrupted run's does."""
    spec = _synthetic()
    run(spec, tmp_path / "whole", log=io.StringIO())
    with pytest.raises(_Crash):
        run(spec, tmp_path / "cut", log=_CrashingLog("checkpoint 30:"))
    snapshot = tmp_path / "cut" / SNAPSHOT
    state = load_state(snapshot)
    checkpoints = state["trainer"]["checkpoints"]
    assert "conditions" in checkpoints["0"] and "conditions" not in checkpoints["1"]  # stored once
    for c in checkpoints.values():
        c.pop("conditions", None)
    save_state(snapshot, state)
    run(spec, tmp_path / "cut", log=io.StringIO())
    text = (tmp_path / "cut" / "evaluations.csv").read_text()
    assert text == (tmp_path / "whole" / "evaluations.csv").read_text()
    assert ",," not in text  # no empty condition column


def test_a_snapshot_of_other_options_is_refused_with_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    with pytest.raises(_Crash):
        run(_synthetic(), out, log=_CrashingLog("checkpoint 0:"))
    before = (out / SNAPSHOT).read_bytes()
    argv = ["--env", "synthetic", "--saccades", "lbaim", "--frames", "90", "--checkpoints", "3",
            "--eval-conditions", "5", "--vergence-kick", "0.5", "4", "--out", str(out)]
    assert main([*argv, "--seed", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "holds a snapshot of another run" in err[0] and "seed 1" in err[0], err[0]
    assert "seed 2" in err[0]
    assert (out / SNAPSHOT).read_bytes() == before  # left as it was
    assert not (out / "summary.json").exists()
    # the progress interval is not an option of the run: it resumes
    assert main([*argv, "--seed", "1", "--progress-every", "7"]) == 0
    assert (out / "summary.json").exists() and not (out / SNAPSHOT).exists()


@pytest.mark.parametrize("damage", ["old_version", "no_version", "no_trainer_rng"])
def test_an_older_or_incomplete_snapshot_is_refused_with_one_line(tmp_path, capsys, damage):
    """A snapshot of an older layout (it learned in another order) or one missing a part is
    refused with one line, exit 2, and left as it was; it is never resumed into a wrong run."""
    out = tmp_path / "run"
    with pytest.raises(_Crash):
        run(_synthetic(), out, log=_CrashingLog("checkpoint 30:"))
    state = load_state(out / SNAPSHOT)
    assert int(state["meta"]["version"]) == SNAPSHOT_VERSION
    if damage == "old_version":
        state["meta"]["version"] = np.int64(SNAPSHOT_VERSION + 1)
        wanted = f"version {SNAPSHOT_VERSION + 1} snapshot"
    elif damage == "no_version":  # written before snapshots had versions: version 1
        del state["meta"]["version"]
        wanted = "version 1 snapshot"
    else:
        del state["trainer"]["vergence_rng"]
        wanted = "does not fit this run"
    save_state(out / SNAPSHOT, state)
    if damage != "no_trainer_rng":
        assert snapshot_version(out) == int(wanted.split()[1])
    before = (out / SNAPSHOT).read_bytes()
    argv = ["--env", "synthetic", "--saccades", "lbaim", "--seed", "1", "--frames", "90",
            "--checkpoints", "3", "--eval-conditions", "5", "--vergence-kick", "0.5", "4",
            "--out", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and wanted in err[0], err
    assert (out / SNAPSHOT).read_bytes() == before
    assert not (out / "summary.json").exists()


def test_the_head_simulator_state_makes_the_same_frames(tmp_path):
    """A second simulator given the first's state renders what the first renders, at once and
    after new scenes (drawn from the restored generator)."""
    from sim_head.head import HeadSimulator

    a, b = HeadSimulator(seed=5), HeadSimulator(seed=6)
    for _ in range(3):
        a.randomize_scene("train")
    a.saccade_to_pixel(200.0, 90.0)
    a.apply_vergence_delta(1.5)
    a.render()
    b.set_state(json.loads(json.dumps(a.get_state())))  # through JSON, as in a snapshot
    for _ in range(2):
        for x, y in zip(a.render(), b.render()):
            assert np.array_equal(x, y)
        assert a.vergence_error() == b.vergence_error() and a.frame_index == b.frame_index
        a.randomize_scene("train"), b.randomize_scene("train")
    a.set_frontoparallel_scene(0.75, 2)
    b.set_state(a.get_state())
    assert np.array_equal(a.render()[1], b.render()[1]) and a.scene.label == b.scene.label
    a.close(), b.close()


def test_the_weight_decay_is_an_option_of_the_run(tmp_path, capsys):
    """``--weight-decay`` reaches the NAC; a snapshot without it is not resumed with it, and a
    snapshot that predates the option (no such key) resumes without it."""
    assert _synthetic(weight_decay=0.002).agent_config().nac.weight_decay == 0.002
    assert _synthetic().agent_config().nac.weight_decay == 0.01  # NacConfig's default
    out = tmp_path / "run"
    with pytest.raises(_Crash):
        run(_synthetic(), out, log=_CrashingLog("checkpoint 0:"))
    state = load_state(out / SNAPSHOT)
    spec = json.loads(str(state["meta"]["spec"]))
    del spec["weight_decay"]  # as written before the option existed
    state["meta"]["spec"] = np.array(json.dumps(spec))
    save_state(out / SNAPSHOT, state)
    argv = ["--env", "synthetic", "--saccades", "lbaim", "--seed", "1", "--frames", "90",
            "--checkpoints", "3", "--eval-conditions", "5", "--vergence-kick", "0.5", "4",
            "--out", str(out)]
    assert main([*argv, "--weight-decay", "0.002"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "weight_decay None" in err[0] and "weight_decay 0.002" in err[0], err
    assert main(argv) == 0
    assert "resuming at frame 0" in capsys.readouterr().err
    assert (out / "summary.json").exists()
