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
