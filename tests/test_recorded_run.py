"""The tools on a bag the graph really recorded: bag info counts, and the offline evaluation.

One short run of the main job (the whole graph, composed, with the recorder) is made once for
the module; the checks read its bag independently of the code under test (BagReader, the mcap
reader) and compare.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aec_nodes.bagio import BagReader
from aec_nodes.evaluation.figure_data import FigureData
from aec_wire.messages import FRAME_PERIOD_NS

pytestmark = pytest.mark.slow

FIGURES = ("fig4_cc", "fig5_rmse", "fig6_policy", "fig7_entropy", "fig8_9_vcurve",
           "fig11_disparity_difference", "fig12_fixation_decrease")  # fmt: skip


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory, ros_domain_id) -> Path:
    from aec_nodes.experiment import ExperimentConfig, run_experiment

    root = tmp_path_factory.mktemp("recorded")
    with (root / "experiment.txt").open("w") as out:
        run_experiment(ExperimentConfig(frames=200, run_name="run", bags_dir=root, seed=3), out=out)
    return root / "run"


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=600)


def test_bag_info_counts_equal_the_bags_own(recorded_run: Path) -> None:
    bag = recorded_run / "bag"
    with BagReader(bag) as reader:
        counts: dict[str, int] = {}
        for message in reader.messages():
            counts[message.topic] = counts.get(message.topic, 0) + 1
    result = _cli("-m", "aec_nodes.tools.bag", "info", str(bag))
    assert result.returncode == 0, result.stderr
    printed = {
        m.group(1): int(m.group(2))
        for m in re.finditer(r"Topic: (\S+)\s+\|\s+Type: \S+\s+\|\s+Count: (\d+)", result.stdout)
    }
    assert printed == counts
    assert counts["/aec/reward"] >= 200
    total = re.search(r"Messages:\s+(\d+)", result.stdout)
    assert total and int(total.group(1)) == sum(counts.values())


def test_evaluation_makes_every_figure_and_fig12_matches_the_reward_stream(
    recorded_run: Path, tmp_path: Path
) -> None:
    out = tmp_path / "evaluation"
    result = _cli("-m", "aec_nodes.evaluation", str(recorded_run), "--out", str(out),
                  "--fig5-conditions", "2")  # fmt: skip
    assert result.returncode == 0, result.stdout + result.stderr
    report = (out / "report.md").read_text()
    for key in FIGURES:
        assert (out / f"{key}.png").stat().st_size > 1000, key
        assert (out / f"{key}.json").exists() and (out / f"{key}.csv").exists(), key
        assert f"({key}.png)" in report, key

    # Fig. 12 recomputed here from the recorded streams: E_avg = -reward per frame, and a
    # fixation ends at each /aec/fixation stamp (the next one starts on the following frame).
    with BagReader(recorded_run / "bag") as reader:
        e_avg, ends = {}, []
        for message, msg in reader.decoded(["/aec/reward", "/aec/fixation"]):
            stamp = msg.header.stamp
            frame = round((stamp.sec * 1_000_000_000 + stamp.nanosec) / FRAME_PERIOD_NS)
            if message.topic == "/aec/reward":
                e_avg[frame] = -float(np.frombuffer(bytes(msg.data), np.float32)[0])
            else:
                ends.append(frame)
    first = min(e_avg)
    ends = sorted(e for e in ends if e >= first)
    starts = [first] + [e + 1 for e in ends[:-1]]
    expected = [(e_avg[s] - e_avg[e]) / e_avg[s] for s, e in zip(starts, ends)]
    got = FigureData.read(out, "fig12_fixation_decrease").series["normalised_decrease"]
    assert len(expected) >= 10
    np.testing.assert_allclose(got, expected, rtol=1e-5)
