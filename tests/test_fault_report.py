"""``python -m aec_nodes.fault_report``: its table goes between the page's markers and nowhere
else, bad options are one line and exit 2, and a small piece of the campaign (one node killed
twice under ``--respawn``) counts two restarts and reaches its budget.

The whole ``--quick`` campaign takes longer than a test should here (several graph starts on a
loaded 2-core machine), so only the node-kill step runs, on the smallest budget that has a
checkpoint set before each kill.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from aec_nodes.fault_report import (
    BEGIN,
    END,
    FaultReportError,
    Row,
    node_kill_campaign,
    replace_between_markers,
    write_table,
)

ROOT = Path(__file__).resolve().parents[1]
PAGE = """# A page

Intro by someone else.

## Section one

Text one.

{begin}
| old | table |
{end}

## Section two

Text two, kept.
"""


def _rows() -> list[Row]:
    return [Row("fault a", "tried a", "yes", "none", ok=True, figures={"a": 1}),
            Row("fault | b", "tried b", "NO", "some", ok=False)]  # fmt: skip


def test_the_table_replaces_only_what_lies_between_the_markers(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text(PAGE.format(begin=BEGIN, end=END))
    write_table(page, _rows(), "python -m aec_nodes.fault_report --seed 0")
    text = page.read_text()
    before, rest = text.split(BEGIN)
    inside, after = rest.split(END)
    assert before == PAGE.split("{begin}")[0]
    assert after == PAGE.split("{end}")[1]
    assert "| old | table |" not in text
    assert "| fault | tried | survived | data lost |" in inside
    assert "| fault \\| b | tried b | NO | some |" in inside  # a pipe in a cell is escaped
    assert "`python -m aec_nodes.fault_report --seed 0`" in inside
    write_table(page, _rows()[:1], "cmd")  # written again: still one block, the rest unchanged
    again = page.read_text()
    assert again.count(BEGIN) == again.count(END) == 1
    assert again.split(END)[1] == after and again.split(BEGIN)[0] == before
    assert "fault \\| b" not in again


def test_a_page_without_markers_gets_them_before_its_first_section() -> None:
    text = replace_between_markers("# T\n\nintro\n\n## S\n\nbody\n", "TABLE")
    assert text == f"# T\n\nintro\n\n{BEGIN}\nTABLE\n{END}\n\n## S\n\nbody\n"
    assert replace_between_markers("# T\n", "X") == f"# T\n\n{BEGIN}\nX\n{END}\n"
    with pytest.raises(FaultReportError, match="once each"):
        replace_between_markers(f"{END}\n{BEGIN}\n", "X")
    with pytest.raises(FaultReportError, match="once each"):
        replace_between_markers(f"{BEGIN}\n{BEGIN}\n{END}\n", "X")


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--seed", "-1"], "expected --seed >= 0, got -1"),
        (["--out", "/nonexistent-dir/x.md"], "--out: expected a file in an existing folder"),
        (["--out", "{bad}"], "expected the markers"),
    ],
    ids=["negative-seed", "no-folder", "broken-markers"],
)
def test_bad_options_are_one_line_and_exit_2(tmp_path: Path, args: list[str], says: str) -> None:
    bad = tmp_path / "bad.md"
    bad.write_text(f"{END}\n{BEGIN}\n")
    args = [str(bad) if a == "{bad}" else a for a in args]
    done = subprocess.run([sys.executable, "-m", "aec_nodes.fault_report", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60, check=False)  # fmt: skip
    assert done.returncode == 2, done
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fault_report: error: "), done.stderr
    assert says in lines[0], lines[0]
    assert bad.read_text() == f"{END}\n{BEGIN}\n"  # nothing written


@pytest.mark.ros
@pytest.mark.slow
def test_one_node_killed_twice_is_respawned_twice(tmp_path: Path, ros_domain_id: int) -> None:
    t0 = time.monotonic()
    row = node_kill_campaign(tmp_path, nodes=("saliency",), kills=2, frames=750, every=250,
                             seed=1, compare=False)  # fmt: skip
    print(f"node kills: {time.monotonic() - t0:.0f} s; {row.figures}")
    assert row.ok, row
    assert row.figures["node kills done"] == 2
    assert row.figures["node kills restarts counted"] == 2
    assert row.figures["node kills exit status"] == 0
    assert 0 <= row.figures["node kills frames redone max"] <= 250 + 30  # since the set, give or take
