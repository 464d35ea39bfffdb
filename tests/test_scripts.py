"""The diagnose scripts still import and parse their options (their modules move with the code)."""

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = sorted((Path(__file__).parent.parent / "scripts").glob("*.py"))


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_script_help_runs(script):
    r = subprocess.run([sys.executable, str(script), "--help"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert "usage:" in r.stdout


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_a_bad_option_exits_2_with_one_error_line(script):
    r = subprocess.run([sys.executable, str(script), "--no-such-option"],
                       capture_output=True, text=True, timeout=120)
    errors = [line for line in r.stderr.splitlines() if ": error: " in line]
    assert r.returncode == 2 and len(errors) == 1, r.stderr


def test_compare_bags_exits_2_for_a_bag_it_cannot_read(tmp_path):
    """Status 1 means "the bags differ": a missing or unreadable bag is an error (2), one line."""
    script = Path(__file__).parent.parent / "scripts" / "compare_bags.py"
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "bag_0.mcap").touch()
    for bag in (tmp_path / "missing", tmp_path / "empty"):
        r = subprocess.run([sys.executable, str(script), str(bag), str(bag)],
                           capture_output=True, text=True, timeout=120, check=False)  # fmt: skip
        lines = r.stderr.splitlines()
        assert r.returncode == 2 and len(lines) == 1, r.stderr
        assert lines[0].startswith(f"compare_bags: error: {bag}"), r.stderr


def test_backfill_evaluations_rewrites_a_runs_file_only_when_its_test_is_the_runs(tmp_path):
    """A finished run's evaluations.csv, removed, comes back the same for its final checkpoint
    (testing the final agent again); with a final RMSE that is not the run's it is refused."""
    import io
    import json

    from aec_nodes.inprocess_run import InProcessSpec, run

    script = Path(__file__).parent.parent / "scripts" / "backfill_evaluations.py"
    spec = InProcessSpec("synthetic", "lbaim", 1, 60, checkpoints=2, progress_every=0,
                         eval_conditions=5)
    folder = tmp_path / "sweep" / "runs" / spec.name
    run(spec, folder, log=io.StringIO())
    written = (folder / "evaluations.csv").read_text().splitlines()
    (folder / "evaluations.csv").unlink()
    r = subprocess.run([sys.executable, str(script), str(tmp_path / "sweep")],
                       capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0 and "wrote 1 checkpoints" in r.stdout, r.stdout + r.stderr
    again = (folder / "evaluations.csv").read_text().splitlines()
    assert again[0] == written[0] and again[1:] == [x for x in written[1:]
                                                    if x.startswith("60,")]
    (folder / "evaluations.csv").unlink()
    summary = json.loads((folder / "summary.json").read_text())
    summary["rmse_after"] += 1e-9
    (folder / "summary.json").write_text(json.dumps(summary))
    r = subprocess.run([sys.executable, str(script), str(tmp_path / "sweep")],
                       capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 1 and "not written" in r.stdout, r.stdout + r.stderr
    assert not (folder / "evaluations.csv").exists()
