"""The in-process sweep's report on hand-made run folders (known curves and fixations), and the
in-process runner end to end: run folders, resume, and the report."""

import csv
import io
import math
import json
import subprocess
import sys

import numpy as np
import pytest

from aec_nodes.evaluation.sweep_report import (
    BEGIN,
    END,
    against,
    claims,
    load_runs,
    stability,
    summarise,
    write_report,
)
from aec_nodes.sweep import plan_runs

FRAMES = [0, 10000, 20000, 30000]


def _fake_run(root, policy, seed, rmse, difference, entropy, e_first, e_last, frames=FRAMES,
              **summary_extra):
    """A run folder; the fixations' first half carries other values than the second, which
    the report must leave out (early bases and policy)."""
    run = root / "runs" / f"head_natural-{policy}-s{seed}"
    run.mkdir(parents=True)
    with open(run / "fixations.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", "disparity_difference", "saccade_error", "final_error",
                    "entropy_bits", "e_first", "e_last"])
        for i in range(4):
            sign = 1 if i % 2 else -1
            late = i >= 2
            w.writerow([10 * (i + 1), sign * (difference if late else 9.0),
                        sign * difference + 0.7, 0.1, entropy if late else 1.0, e_first,
                        e_last if late else e_first])
    summary = {"run": run.name, "runner": "in-process", "env": "head", "world": "head_natural",
               "saccades": policy, "seed": seed, "rmse_unit": "deg",
               "rmse_curve": {str(f): r for f, r in zip(frames, rmse, strict=True)},
               "fixations": "fixations.csv", **summary_extra}
    (run / "summary.json").write_text(json.dumps(summary))


@pytest.fixture
def sweep(tmp_path):
    for s in range(6):
        # LBAIM better than random on every seed, by s + 1 tenths at the end
        _fake_run(tmp_path, "random", s, [4.0, 2.0, 1.5, 1.0 + 0.1 * (s + 1)], 2.0, 6.0, 0.8, 0.72)
        _fake_run(tmp_path, "lbaim", s, [4.0, 0.9, 0.5, 1.0], 3.0, 6.5 + 0.1 * s, 0.8, 0.6)
    return tmp_path


def test_the_report_reads_runs_and_computes_each_figure(sweep):
    records = load_runs(sweep)
    assert len(records) == 12
    lb = next(r for r in records if r.policy == "lbaim" and r.seed == 0)
    assert lb.disparity_difference_mean == 3.0  # mean |difference| over +-3, second half
    assert lb.entropy_median == 6.5
    assert lb.fig12_decrease == pytest.approx((0.8 - 0.6) / 0.8)
    w = summarise(records)["head_natural"]
    lbaim, rnd = w["policies"]["lbaim"], w["policies"]["random"]
    assert lbaim["final_rmse"]["median"] == 1.0
    assert rnd["final_rmse"]["median"] == pytest.approx(1.35)  # of 1.1 .. 1.6
    # LBAIM stays <= 1 from 10 000 frames; random only at its end for... never (> 1)
    assert lbaim["frames_to_criterion"]["median"] == 10000
    assert rnd["frames_to_criterion"]["median"] == 40000 and rnd["never_reached"] == 6
    assert lbaim["fig11_ratio"]["median"] == pytest.approx(1.5)
    t = next(t for t in w["tests"] if t["metric"] == "final_rmse")
    assert (t["a"], t["b"], t["n"], t["wins_a"], t["wins_b"]) == ("lbaim", "random", 6, 6, 0)
    assert t["p_value"] == pytest.approx(2 / 64)  # exact: all 6 differences one way


def test_the_claim_table_says_which_claims_hold(sweep):
    table = {c["claim"]: c["agrees"] for c in claims(summarise(load_runs(sweep)))}
    assert table["Fig. 5: LBAIM ends with a lower RMSE than random"] == "yes"
    assert table["Fig. 5: LBAIM learns faster than random (frames to criterion)"] == "yes"
    assert table["Fig. 7: LBAIM fixates higher-entropy windows than random"] == "yes"
    assert table["Fig. 11: LBAIM's saccades cross larger disparity differences than random's"] \
        == "yes"  # 3 against 2 on every seed
    assert table["Fig. 12: LBAIM's E_avg decreases more within a fixation than random's"] == "yes"
    assert table["Fig. 5: GBAIM ends with a lower RMSE than random"] == "not measured"


def test_the_claim_table_reports_an_opposite_effect(tmp_path):
    for s in range(6):
        _fake_run(tmp_path, "random", s, [4.0, 0.9, 0.5, 0.2], 2.0, 7.0, 0.8, 0.6)
        _fake_run(tmp_path, "lbaim", s, [4.0, 2.0, 1.5, 0.3 + 0.1 * s], 2.0, 6.0 - 0.1 * s,
                  0.8, 0.6)
    table = {c["claim"]: c["agrees"] for c in claims(summarise(load_runs(tmp_path)))}
    assert table["Fig. 5: LBAIM ends with a lower RMSE than random"] == "no (opposite)"
    assert table["Fig. 7: LBAIM fixates higher-entropy windows than random"] == "no (opposite)"
    assert table["Fig. 11: LBAIM's saccades cross larger disparity differences than random's"] \
        == "not significant"  # the same difference on every seed
    # the same E_avg decrease under both on every seed: no test possible
    assert table["Fig. 12: LBAIM's E_avg decreases more within a fixation than random's"] == \
        "not significant"


def test_write_report_writes_tables_figures_and_numbers(sweep, capsys):
    path = write_report(sweep)
    text = path.read_text()
    assert "| lbaim | 6 |" in text and "## The paper's claims" in text
    for fig in ("fig5", "fig7", "fig11", "fig12"):
        assert (sweep / "report" / f"{fig}_head_natural.png").stat().st_size > 1000
    out = capsys.readouterr().out
    assert "head_natural_lbaim_final_rmse_median: 1" in out


LONG = [0, 10000, 20000, 30000, 40000, 50000, 60000, 70000]


def test_the_stable_learner_table_counts_runs_at_the_target(tmp_path):
    # three LBAIM seeds, 0-70 000 frames (half the run: from 40 000 on): one always at most 0.5
    # there, one over at 60 000 only, one over at the end only; so at every checkpoint at
    # least 2 of 3 are at the target, but only 1 run stays there throughout
    curves = {0: [5, 1, 0.4, 0.3, 0.3, 0.2, 0.3, 0.4],
              1: [5, 1, 0.4, 0.3, 0.3, 0.45, 0.9, 0.5],
              2: [5, 1, 0.4, 0.3, 0.3, 0.3, 0.3, 0.51]}
    for s, rmse in curves.items():
        robust = {"median_abs": {str(f): 0.1 * (s + 1) for f in LONG},
                  "within_1": {str(f): 1.0 - 0.01 * s for f in LONG}}
        _fake_run(tmp_path, "lbaim", s, rmse, 2.0, 6.0, 0.8, 0.6, frames=LONG, **robust)
    e = stability(load_runs(tmp_path))["head_natural"]["lbaim"]
    assert (e["target"], e["seeds"], e["final_ok"], e["stay_ok"]) == (0.5, 3, 2, 1)
    assert e["late_checkpoints"] == [40000, 50000, 60000, 70000]
    assert e["ok_at"] == {40000: 3, 50000: 3, 60000: 2, 70000: 2}
    assert (e["fewest_ok"], e["fewest_ok_at"]) == (2, 60000)  # the earlier of the two
    assert e["worst_of_last"] == 0.51  # per seed 0.4, 0.9, 0.51 over 30 000..70 000
    assert e["median_abs_final"] == pytest.approx(0.2) and e["robust_seeds"] == 3
    assert e["within_1_final"] == pytest.approx(0.99)


def test_the_failures_table_names_the_inputs_that_fail_late_in_the_run(tmp_path):
    from aec_nodes.vergence_eval import VergenceEvaluation, write_evaluations

    def ev(finals, textures):
        conds = tuple({"depth_m": 1.0, "texture_name": t} for t in textures)
        finals = np.asarray(finals, float)
        return VergenceEvaluation(float(np.sqrt(np.mean(finals ** 2))), np.full(len(finals), 4.0),
                                  finals, "deg", conds)

    textures = ["gravel", "moon", "gravel", "coins"]
    frames = [0, 10000, 20000]  # half the run: 10 000, which counts
    for s in range(2):
        _fake_run(tmp_path, "lbaim", s, [4.0, 1.0, 0.4], 2.0, 6.0, 0.8, 0.6, frames=frames)
        run = tmp_path / "runs" / f"head_natural-lbaim-s{s}"
        checkpoints = [(0, ev([5.0, 5.0, 5.0, 5.0], textures)),  # before half the run: left out
                       (10000, ev([5.2, 0.1, -4.9 if s == 0 else 0.2, 0.3], textures)),
                       (20000, ev([0.2, 1.0 if s == 1 else 0.1, 0.0, -0.99], textures))]
        # seed 1 was tested again at its end only: it holds one of its two late checkpoints
        write_evaluations(run / "evaluations.csv", checkpoints[2:] if s else checkpoints)
    _fake_run(tmp_path, "random", 0, [4.0, 1.0, 0.4], 2.0, 6.0, 0.8, 0.6, frames=frames)
    e = stability(load_runs(tmp_path))["head_natural"]
    lbaim = e["lbaim"]
    assert (lbaim["traced_seeds"], lbaim["traced_checkpoints"]) == (2, 3)
    assert (lbaim["late_checkpoints_of_traced"], lbaim["late_setups"]) == (4, 12)
    # seed 0 at 10 000: gravel twice; seed 1 at 20 000: moon at exactly 1 deg (not within 1)
    assert lbaim["failures"] == 3
    assert lbaim["failing_inputs"] == [{"input": "gravel", "setups": 2, "tested": 6, "runs": 1},
                                       {"input": "moon", "setups": 1, "tested": 3, "runs": 1}]
    assert e["random"]["traced_seeds"] == 0
    write_report(tmp_path, out=io.StringIO())
    text = (tmp_path / "report" / "report.md").read_text().split("Where the failures are")[1]
    assert ("| head_natural | lbaim | 2 of 2 | 3 of 4 | 3 of 12 (25.00 %) | gravel: 2 of 6 "
            "(1 runs); moon: 1 of 3 (1 runs) |") in text
    assert "| head_natural | random |" not in text


def test_the_failures_table_says_when_no_run_traced_its_tests(sweep):
    write_report(sweep, out=io.StringIO())
    text = (sweep / "report" / "report.md").read_text().split("Where the failures are")[1]
    assert text.split("##")[0].count("|") == 0 and "No run has written `evaluations.csv` yet." in text


def test_the_report_goes_into_a_docs_page_between_its_markers(sweep, capsys):
    page = sweep / "docs" / "results.md"
    page.parent.mkdir()
    page.write_text(f"# Results\n\nintro\n\n{BEGIN}\nold\n{END}\n\n## Later\n\nkept\n")
    write_report(sweep, docs=page)
    text = page.read_text()
    before, rest = text.split(BEGIN)
    inside, after = rest.split(END)
    assert before == "# Results\n\nintro\n\n" and after == "\n\n## Later\n\nkept\n"
    assert "old" not in inside and "### head_natural" in inside and "| lbaim | 6 |" in inside
    assert "![fig5 head_natural](img/headline/fig5_head_natural.png)" in inside
    assert (page.parent / "img" / "headline" / "fig5_head_natural.png").stat().st_size > 1000
    page.write_text(f"{END}\n{BEGIN}\n")
    with pytest.raises(ValueError, match="once each"):
        write_report(sweep, docs=page)
    assert page.read_text() == f"{END}\n{BEGIN}\n"  # nothing written


def test_two_sweeps_of_other_options_are_compared_run_by_run(tmp_path, capsys):
    """Sweep a (say, with an option) against sweep b (without): the same worlds, policies and
    seeds, paired run by run; a is lower on every LBAIM seed and equal on every random seed."""
    a, b = tmp_path / "a", tmp_path / "b"
    for s in range(6):
        for root, final in ((a, 0.2), (b, 0.9 + 0.1 * s)):
            _fake_run(root, "lbaim", s, [4.0, 1.0, 0.4, final], 2.0, 6.0, 0.8, 0.6)
        for root in (a, b):
            _fake_run(root, "random", s, [4.0, 1.0, 0.6, 0.3], 2.0, 6.0, 0.8, 0.6)
    _fake_run(a, "lbaim", 9, [4.0, 1.0, 0.4, 0.2], 2.0, 6.0, 0.8, 0.6)  # no partner: left out
    rows = {r["policy"]: r for r in against(load_runs(a), load_runs(b))}
    lb = rows["lbaim"]
    assert (lb["n"], lb["stay_a"], lb["stay_b"]) == (6, 6, 0)  # half the run: 20 000 and 30 000
    final = lb["tests"]["final_rmse"]
    assert (final["wins_a"], final["wins_b"]) == (6, 0)
    assert final["median_a"] == 0.2 and final["median_b"] == pytest.approx(1.15)
    assert final["p_a_lower"] == pytest.approx(1 / 64)  # exact: all 6 differences negative
    assert rows["random"]["tests"]["final_rmse"]["wins_a"] == 0  # all equal: no test
    assert math.isnan(rows["random"]["tests"]["final_rmse"]["p_value"])
    pooled = rows["all"]
    assert pooled["n"] == 12 and pooled["tests"]["final_rmse"]["wins_a"] == 6
    # 4 checkpoints: the last 5 hold the untrained 4.0 in every run, a tie on every pair
    worst = pooled["tests"]["worst_of_last_5"]
    assert (worst["median_a"], worst["wins_a"], worst["wins_b"]) == (4.0, 0, 0)
    from aec_nodes.evaluation.sweep_report import main

    assert main([str(a), "--against", str(b)]) == 0
    out = capsys.readouterr().out
    assert "against_head_natural_lbaim_stay_a: 6\n" in out
    assert "against_head_natural_lbaim_stay_b: 0\n" in out
    assert (a / "report" / "against_b.md").read_text().count("| head_natural |") == 9
    for bad in ([str(a), "--against", str(tmp_path / "none")],  # not a sweep folder
                [str(a), "--against", str(b), "--docs", str(tmp_path / "x.md")]):  # not both
        with pytest.raises(SystemExit) as err:
            main(bad)
        assert err.value.code == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and ": error: " in lines[0], lines
    # checkpoints that differ between the paired runs are refused, not compared
    _fake_run(tmp_path / "c", "lbaim", 0, [4.0, 1.0, 0.4, 0.2], 2.0, 6.0, 0.8, 0.6,
              frames=[0, 5000, 10000, 15000])
    _fake_run(tmp_path / "c", "lbaim", 1, [4.0, 1.0, 0.4, 0.2], 2.0, 6.0, 0.8, 0.6,
              frames=[0, 5000, 10000, 15000])
    with pytest.raises(ValueError, match="other checkpoints"):
        against(load_runs(tmp_path / "c"), load_runs(b))


def test_plan_runs_in_process_by_world_and_its_errors():
    specs = plan_runs(["random", "lbaim"], [0, 1], ["head"], 500, 120, ("--wide-scale", "12"),
                      runner="in-process", worlds=["head_natural", "pairs_natural"])
    assert [s.name for s in specs][:3] == ["head_natural-random-s0", "head_natural-lbaim-s0",
                                           "head_natural-random-s1"]  # seed by seed
    assert {s.env for s in specs if s.world == "pairs_natural"} == {"pairs"}
    cmd = specs[0].command("/scratch")
    assert cmd[1:3] == ["-m", "aec_nodes.inprocess_run"]
    assert cmd[cmd.index("--world") + 1] == "head_natural"
    assert cmd[cmd.index("--out") + 1] == "/scratch/head_natural-random-s0"
    assert cmd[-2:] == ["--wide-scale", "12"]
    with pytest.raises(ValueError, match="only with --runner in-process"):
        plan_runs(["random"], [0], ["head"], 500, 120, worlds=["head_natural"])
    with pytest.raises(ValueError, match="expected worlds among"):
        plan_runs(["random"], [0], ["head"], 500, 120, runner="in-process", worlds=["moon"])
    with pytest.raises(ValueError, match="for the graph runner"):
        plan_runs(["random"], [0], ["pairs"], 500, 120)


def test_report_cli_refuses_a_folder_without_runs(tmp_path):
    r = subprocess.run([sys.executable, "-m", "aec_nodes.evaluation.sweep_report", str(tmp_path)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "expected a sweep folder" in r.stderr


@pytest.mark.slow
def test_in_process_sweep_runs_resumes_and_reports(tmp_path):
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "aec_nodes.sweep", "--runner", "in-process", "--env", "head",
           "--policies", "random", "lbaim", "--seeds", "0", "1", "--frames", "40", "--out",
           str(out), "--", "--checkpoints", "1", "--eval-conditions", "21"]  # a quick test
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    runs = sorted(p.name for p in (out / "runs").iterdir())
    assert runs == ["head-lbaim-s0", "head-lbaim-s1", "head-random-s0", "head-random-s1"]
    for name in runs:
        s = json.loads((out / "runs" / name / "summary.json").read_text())
        assert s["runner"] == "in-process" and sorted(s["rmse_curve"]) == ["0", "40"]
        with open(out / "runs" / name / "fixations.csv") as fh:
            rows = list(csv.DictReader(fh))
        assert [int(r["frame"]) for r in rows] == [10, 20, 30]  # fixations after a saccade
        assert all(0 < float(r["entropy_bits"]) <= 8 for r in rows)
    assert "## The paper's claims" in (out / "report" / "report.md").read_text()
    # a finished sweep redoes nothing; a run without its summary is redone alone
    before = {n: (out / "runs" / n / "summary.json").stat().st_mtime_ns for n in runs}
    (out / "runs" / "head-lbaim-s1" / "summary.json").unlink()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.count("finished before, skipped") == 3
    assert "1/1 head-lbaim-s1: ok" in r.stdout
    after = {n: (out / "runs" / n / "summary.json").stat().st_mtime_ns for n in runs}
    assert all(after[n] == before[n] for n in runs if n != "head-lbaim-s1")


def test_a_sweep_folder_refuses_a_plan_with_other_options(tmp_path):
    from aec_nodes.sweep import main

    out = tmp_path / "sweep"
    out.mkdir()
    first = plan_runs(["random"], [0, 1], ["head"], 500, 120, ("--wide-scale", "12"),
                      runner="in-process")
    (out / "sweep.json").write_text(json.dumps([__import__("dataclasses").asdict(s)
                                                for s in first]))
    base = ["--runner", "in-process", "--env", "head", "--policies", "random", "--out", str(out)]
    assert main([*base, "--seeds", "0", "--frames", "900", "--", "--wide-scale", "12"]) == 2
    assert main([*base, "--seeds", "1", "--frames", "500", "--", "--wide-scale", "0"]) == 2
    assert main([*base, "--seeds", "0", "0", "--frames", "500"]) == 2
    # the stored plan is unchanged by the refusals
    assert len(json.loads((out / "sweep.json").read_text())) == 2
