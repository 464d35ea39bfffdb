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
