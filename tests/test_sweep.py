"""The sweep: a tiny real sweep through a local Dask cluster, resumability, failure reporting."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from aec_nodes.sweep import frames_below, plan_runs

ROOT = Path(__file__).resolve().parents[1]


def run_sweep(out: Path, *args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "aec_nodes.sweep", "--out", str(out), *args]
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)


def test_plan_gives_every_combination_its_own_domain():
    specs = plan_runs(["random", "lbaim"], [0, 1], ["head"], 100, domain_base=150)
    assert {(s.policy, s.seed) for s in specs} == {
        ("random", 0), ("random", 1), ("lbaim", 0), ("lbaim", 1)
    }
    assert len({s.domain_id for s in specs}) == len(specs)
    assert len({s.name for s in specs}) == len(specs)
    with pytest.raises(ValueError, match="exceed"):
        plan_runs(["random"], list(range(20)), ["head"], 100, domain_base=220)
    # the last id may be MAX_DOMAIN itself (the highest rmw accepts), not one more
    assert plan_runs(["random"], [0, 1], ["head"], 100, domain_base=231)[-1].domain_id == 232
    with pytest.raises(ValueError, match="231..233 exceed 232"):
        plan_runs(["random"], [0, 1, 2], ["head"], 100, domain_base=231)


def test_frames_below_needs_the_curve_to_stay_below():
    assert frames_below({0: 3.0, 10: 0.5, 20: 2.0, 30: 0.8, 40: 0.7}, 1.0) == 30
    assert frames_below({0: 3.0, 10: 2.0}, 1.0) is None


@pytest.mark.slow
def test_tiny_sweep_produces_the_comparison_and_resumes(tmp_path, ros_domain_id):
    out = tmp_path / "sweep"
    args = ["--policies", "random", "lbaim", "--seeds", "0", "--frames", "100",
            "--workers", "2", "--fig5-conditions", "2", "--domain-base", str(ros_domain_id)]
    first = run_sweep(out, *args)
    assert first.returncode == 0, first.stdout + first.stderr
    for name in ("head-random-s0", "head-lbaim-s0"):
        run = out / "runs" / name
        summary = json.loads((run / "summary.json").read_text())
        assert summary["frames"] == 100 and summary["saccades"] in name
        assert (run / "bag" / "metadata.yaml").exists()
        assert (run / "experiment.log").exists()
    policies = json.loads((out / "comparison" / "policies.json").read_text())
    assert set(policies) == {"head/random", "head/lbaim"}
    for row in policies.values():
        assert row["seeds"] == 1 and row["rmse_final_std"] == 0.0
    assert (out / "comparison" / "fig5_policies.png").stat().st_size > 0
    assert (out / "comparison" / "comparison.md").exists()

    again = run_sweep(out, *args)
    assert again.returncode == 0, again.stdout + again.stderr
    assert again.stdout.count("finished before, skipped") == 2


def test_failed_runs_are_reported_and_kept(tmp_path, ros_domain_id):
    # 105 frames is not a multiple of the experiment's checkpoint count: every run fails fast
    out = tmp_path / "sweep"
    result = run_sweep(out, "--policies", "random", "itti", "--seeds", "0", "--frames", "105",
                       "--workers", "1", "--domain-base", str(ros_domain_id), timeout=300)
    assert result.returncode == 1
    assert "2 run(s) failed" in result.stderr
    for name in ("head-random-s0", "head-itti-s0"):
        log = (out / "failed" / f"{name}.log").read_text()
        assert "multiple" in log
    assert not (out / "runs").exists()


@pytest.mark.slow
def test_a_cut_in_process_run_is_resumed_from_its_snapshot(tmp_path):
    """A run cut after its checkpoint at frame 30 (its folder left in <sweep>/unfinished/)
    goes on from there, to the uninterrupted run's result; its work folder goes afterwards."""
    import io

    from aec_nodes.inprocess_run import SNAPSHOT, InProcessSpec, run

    class Cut(Exception):
        pass

    class CutAt30(io.StringIO):
        def write(self, s):
            if "checkpoint 30:" in s:  # printed after the checkpoint's snapshot is written
                raise Cut(s)
            return super().write(s)

    out = tmp_path / "sweep"
    spec = InProcessSpec("synthetic", "random", 0, 60, checkpoints=2, eval_conditions=3)
    whole = run(spec, tmp_path / "whole", log=io.StringIO())
    work = out / "unfinished" / "synthetic-random-s0"
    with pytest.raises(Cut):
        run(spec, work, log=CutAt30())
    assert (work / SNAPSHOT).exists()
    result = run_sweep(out, "--runner", "in-process", "--env", "synthetic", "--policies",
                       "random", "--seeds", "0", "--frames", "60", "--workers", "1", "--",
                       "--checkpoints", "2", "--eval-conditions", "3", timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    lines = [ln for ln in result.stdout.splitlines() if "resuming" in ln]
    assert len(lines) == 1 and "synthetic-random-s0" in lines[0] and "frame 30" in lines[0]
    summary = json.loads((out / "runs" / "synthetic-random-s0" / "summary.json").read_text())
    assert summary["resumed_at_frames"] == [30]
    assert summary["rmse_curve"] == whole["rmse_curve"]
    assert summary["median_abs"] == whole["median_abs"]
    assert not work.exists()
