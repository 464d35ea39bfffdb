"""``python -m aec_nodes.bench_realtime``: the figures of a short real-time run, bad options
refused with one line and exit status 2, and no process left behind after a run or a Ctrl-C.

Every process below the benchmark is watched while it runs (from /proc) and must be gone
afterwards; the benchmark's temporary folder lies in this test's ``TMPDIR``, so a node that
was re-parented elsewhere is found by its command line too.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import ROOT, assert_nothing_left

from aec_nodes.tools.launch import descendants
from sim_head.command_stats import CommandStats

FIGURES = ("frames_published", "frames_learned", "frames_skipped", "stereo_mismatches",
           "stale_commands_rejected", "command_latency_ms_p50", "command_latency_ms_p99",
           "rmse_after")  # fmt: skip
TIMEOUT_S = 300.0  # start-up of five node processes plus the evaluation, on a loaded machine


def _bench(*args: str) -> list[str]:
    return [sys.executable, "-m", "aec_nodes.bench_realtime", *args]


def _watch(proc: subprocess.Popen, seen: set[int], until) -> None:
    """Collect the pids below ``proc`` until ``until()`` or its end (fail after TIMEOUT_S)."""
    deadline = time.monotonic() + TIMEOUT_S
    while proc.poll() is None and not until():
        seen.update(descendants(proc.pid))
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the benchmark still ran after {TIMEOUT_S} s")
        time.sleep(0.1)


def test_command_stats_latency_late_and_stale() -> None:
    """The head's record, by hand: latency from a frame's publication, late and stale rules."""
    stats = CommandStats(keep_frames=2)
    ms = 40_000_000  # one frame in ns
    stats.published(0, at=10.0)
    stats.published(ms, at=10.04)
    stats.arrived(0, at=10.05, current_ns=ms)  # frame 0's answer after frame 1 was out: late
    assert stats.realtime_stale_reason(0, ["eyes_vergence"]) is None
    stats.taken(0, ["eyes_vergence"])
    stats.arrived(ms, at=10.047, current_ns=ms)
    stats.taken(ms, ["eyes_vergence"])
    stats.published(2 * ms, at=10.08)  # keeps 2 frames: frame 0's time is forgotten
    stats.taken(2 * ms, ["eyes_vergence"])
    # an answer to frame 1 again, after frame 2's was taken, would move the eye back: stale
    assert "stale" in stats.realtime_stale_reason(ms, ["eyes_vergence", "eyes_tilt"])
    assert stats.realtime_stale_reason(ms, ["eyes_tilt"]) is None  # another joint: not stale
    # unstamped (stamp 0, as `aec-topic pub` sends): always taken
    assert stats.realtime_stale_reason(0, ["eyes_vergence"]) is None
    stats.arrived(0, at=10.09, current_ns=2 * ms)
    got = stats.as_dict()
    assert got["latency_ms"] == pytest.approx([50.0, 7.0])
    assert (got["frames_published"], got["commands_taken"], got["commands_late"],
            got["stale_commands_rejected"], got["latencies_seen"]) == (3, 3, 1, 1, 2)  # fmt: skip
    # the age rule: with frame 10 out and at most 4 frames of age, frame 5's answer is stale,
    # frame 6's is not; an unstamped command (0) has no age
    now = 10 * ms
    assert "before the frame now out" in stats.realtime_stale_reason(
        5 * ms, ["eyes_tilt"], now, 4 * ms)
    assert stats.realtime_stale_reason(6 * ms, ["eyes_tilt"], now, 4 * ms) is None
    assert stats.realtime_stale_reason(0, ["eyes_tilt"], now, 4 * ms) is None
    assert stats.as_dict()["stale_commands_rejected"] == 2


@pytest.mark.parametrize(
    ("args", "says"),
    [(("--seconds", "-3"), "--seconds must be a number > 0, got -3"),
     (("--cpu-hog", "-1"), "--cpu-hog must be >= 0, got -1")],
    ids=["negative-seconds", "negative-hogs"],
)  # fmt: skip
def test_bad_options_are_one_line_and_exit_2(args: tuple[str, ...], says: str) -> None:
    done = subprocess.run(_bench(*args), capture_output=True, text=True, cwd=ROOT, check=False)
    assert done.returncode == 2, done
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and says in lines[0], done.stderr
    assert not done.stdout


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.usefixtures("ros_domain_id")
def test_short_run_prints_the_figures_and_cleans_up(tmp_path: Path) -> None:
    seconds = 8
    env = dict(os.environ, TMPDIR=str(tmp_path))
    proc = subprocess.Popen(_bench("--seconds", str(seconds), "--conditions", "3"), cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    seen: set[int] = set()
    _watch(proc, seen, until=lambda: False)
    out, err = proc.communicate()
    assert proc.returncode == 0, err[-3000:]
    figures = dict(line.split(": ", 1) for line in out.splitlines())
    assert set(FIGURES) <= set(figures), out
    n = {key: float(figures[key]) for key in FIGURES}
    assert n["stereo_mismatches"] == 0
    assert 0 < n["frames_learned"] <= n["frames_published"]
    assert 0.75 * 25 * seconds <= n["frames_published"] <= 1.25 * 25 * seconds + 10, n
    assert 0 < n["command_latency_ms_p50"] <= n["command_latency_ms_p99"]
    assert math.isfinite(n["rmse_after"]) and n["rmse_after"] > 0
    assert len(seen) >= 6, seen  # the launcher and its five nodes were watched
    assert_nothing_left(str(tmp_path), seen, "the benchmark")


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.usefixtures("ros_domain_id")
def test_ctrl_c_stops_the_graph_and_the_hogs(tmp_path: Path) -> None:
    env = dict(os.environ, TMPDIR=str(tmp_path))
    proc = subprocess.Popen(_bench("--seconds", "600", "--cpu-hog", "1"), cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)  # fmt: skip
    seen: set[int] = set()
    # the hog, the launcher and its five nodes: everything is up
    _watch(proc, seen, until=lambda: len(seen) >= 7)
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()  # its children die with it (die_with_parent), so nothing outlives the test
        proc.communicate()
        pytest.fail("the benchmark still ran 120 s after Ctrl-C")
    assert proc.returncode == 130, err[-3000:]
    assert "every child process stopped" in err and not out
    assert_nothing_left(str(tmp_path), seen, "the benchmark")
