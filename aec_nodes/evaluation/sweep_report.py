"""The headline report of an in-process sweep: Figs. 5, 7, 11 and 12 per world with their spread
over seeds, paired tests by seed, and the paper's claims against what was measured.

``python -m aec_nodes.evaluation.sweep_report SWEEP_DIR`` (the sweep calls it at its end) reads
every finished run (``SWEEP_DIR/runs/*/summary.json`` with ``runner: in-process``) and writes
``SWEEP_DIR/report/``: ``report.md`` (tables), ``report.json`` (every number), and per world
``fig5_<world>.png``, ``fig7_<world>.png``, ``fig11_<world>.png``, ``fig12_<world>.png``. It
also prints one ``name: value`` line per headline number.

Per run (:mod:`aec_nodes.evaluation.stats`): frames to criterion (the checkpoint from which the
RMSE stays at most 1 rig unit), the area under the learning curve, the final RMSE; from
``fixations.csv``, over the second half of the run's fixations (learned bases and policy):
the median entropy at the fixations (Fig. 7), the mean |disparity difference| between
successive fixations (Fig. 11; the report also divides it by the random run's of the same
world and seed, Fig. 11's normalisation) and the mean normalised decrease of E_avg within a
fixation (Fig. 12). Over seeds: the median and a bootstrap 95 % CI. Between policies: Wilcoxon
signed-rank tests paired by seed (:data:`stats.PAIRED_COMPARISONS`); a claim holds when the
one-sided test in its direction gives p < 0.05. Per world and policy: how many runs stay at the
stable learner's target, and, from the runs' ``evaluations.csv``, which test inputs (head:
textures; pairs: test pairs) the set-ups that end 1 unit or more off show, from half the run on.
"""

from __future__ import annotations

import csv
import json
import shutil
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from aec_nodes.evaluation.cli import OneLineParser
from aec_nodes.evaluation.pages import write_block
from aec_nodes.learning_curves import CRITERION as STABLE_RMSE
from aec_nodes.learning_curves import WORST_LAST, from_half, stays_at_most
from aec_nodes.vergence_eval import EVALUATIONS_CSV, WITHIN, input_name, read_evaluations
from aec_nodes.evaluation.stats import (
    CENSORED,
    CRITERION,
    PAIRED_COMPARISONS,
    RunFigures,
    describe,
    paired_test,
    run_figures,
)

__all__ = ["RunRecord", "load_runs", "summarise", "stability", "claims", "report_lines",
           "write_report", "against", "write_against", "main"]

POLICY_ORDER = ("random", "aim", "itti", "gbaim", "lbaim")
# the stable learner's targets: an RMSE at most this at the end and at every checkpoint from
# half the run on (deg: the head's; px: the paper's 1 px)
STABLE_TARGET = {"deg": STABLE_RMSE, "px": 1.0}
BEGIN = "<!-- sweep_report: begin (written by python -m aec_nodes.evaluation.sweep_report --docs; edits are lost) -->"
END = "<!-- sweep_report: end -->"
SIGNIFICANCE = 0.05
FAILING_INPUTS_SHOWN = 3  # test inputs named per row of the failures table
FIG12_WINDOW = 3000  # fixations of the running mean (the paper's)


@dataclass(frozen=True)
class RunRecord:
    """One finished run's numbers."""

    name: str
    world: str
    policy: str
    seed: int
    frames: list[int]
    rmse: list[float]
    unit: str
    entropy_median: float
    disparity_difference_mean: float | None  # None: a run recorded before the column existed
    fig12_decrease: float
    fig12_curve: list[float]  # running mean, every 50th fixation from the window's end on
    fig12_window: int
    median_abs: list[float] | None = None  # median |final error| at each checkpoint
    within_1: list[float] | None = None  # share of set-ups ending within 1 unit, each checkpoint
    # from evaluations.csv (None: a run without it), over the checkpoints from half the run on
    # that the file holds: how many such checkpoints, and per named test input (head texture
    # or test pair) [set-ups ending 1 unit or more off, set-ups tested]
    traced_checkpoints: int | None = None
    inputs: dict[str, list[int]] | None = None

    @property
    def worst_of_last(self) -> float:
        """The worst RMSE of the last :data:`~aec_nodes.learning_curves.WORST_LAST` checkpoints."""
        return max(self.rmse[-WORST_LAST:])

    @property
    def stable_target(self) -> float:
        """The stable learner's RMSE target in this run's unit (:data:`STABLE_TARGET`)."""
        return STABLE_TARGET.get(self.unit, 1.0)

    @cached_property
    def figures(self) -> RunFigures:
        """Frames to criterion, area and final RMSE of the learning curve (computed once)."""
        return run_figures(self.frames, self.rmse)


def _read_fixations(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"expected fixation rows in {path}, got none")
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def _running_mean(x: np.ndarray, window: int) -> np.ndarray:
    window = max(1, min(window, len(x)))
    c = np.cumsum(np.insert(x, 0, 0.0))
    return (c[window:] - c[:-window]) / window


def _failures(path: Path, frames: list[int]) -> tuple[int | None, dict[str, list[int]] | None]:
    """From a run's ``evaluations.csv``, over its checkpoints from half the run on
    (:func:`~aec_nodes.learning_curves.from_half`): how many of them the file holds, and per
    named test input (:func:`~aec_nodes.vergence_eval.input_name`) ``[set-ups ending at least
    WITHIN off, set-ups tested]``; set-ups without a name (a rig without one, a checkpoint
    restored without its conditions) are left out. (None, None) without the file."""
    if not path.exists():
        return None, None
    rows = [r for r in read_evaluations(path) if from_half(r["frame"], frames[-1])]
    inputs: dict[str, list[int]] = {}
    for r in rows:
        key = input_name(r)
        if key:
            tally = inputs.setdefault(key, [0, 0])
            tally[0] += abs(r["final_error"]) >= WITHIN
            tally[1] += 1
    return len({r["frame"] for r in rows}), inputs


def load_runs(sweep_dir: Path) -> list[RunRecord]:
    """Every finished in-process run of ``sweep_dir/runs``."""
    records = []
    for summary_path in sorted((sweep_dir / "runs").glob("*/summary.json")):
        s = json.loads(summary_path.read_text())
        if s.get("runner") != "in-process":
            continue
        fx = _read_fixations(summary_path.parent / s["fixations"])
        curve = sorted((int(k), float(v)) for k, v in s["rmse_curve"].items())
        decrease = (fx["e_first"] - fx["e_last"]) / fx["e_first"]
        late = slice(len(decrease) // 2, None)  # the second half: learned bases and policy
        dd = fx.get("disparity_difference")
        robust = {key: [float(s[key][str(f)]) for f, _ in curve]
                  if all(str(f) in s.get(key, {}) for f, _ in curve) else None
                  for key in ("median_abs", "within_1")}
        frames = [f for f, _ in curve]
        records.append(RunRecord(
            s["run"], s.get("world") or s["env"], s["saccades"], int(s["seed"]),
            frames, [r for _, r in curve], s["rmse_unit"],
            float(np.median(fx["entropy_bits"][late])),
            None if dd is None else float(np.mean(np.abs(dd[late]))),
            float(np.mean(decrease[late])), _running_mean(decrease, FIG12_WINDOW)[::50].tolist(),
            max(1, min(FIG12_WINDOW, len(decrease))), robust["median_abs"], robust["within_1"],
            *_failures(summary_path.parent / EVALUATIONS_CSV, frames),
        ))  # fmt: skip
    return records


def _by(records: list[RunRecord]) -> dict[str, dict[str, dict[int, RunRecord]]]:
    out: dict[str, dict[str, dict[int, RunRecord]]] = {}
    for r in records:
        out.setdefault(r.world, {}).setdefault(r.policy, {})[r.seed] = r
    return out


def _fig11_ratios(policies: dict[str, dict[int, RunRecord]], policy: str) -> list[float]:
    """Fig. 11: each run's mean |disparity difference| over the random run's of its seed."""
    rnd = policies.get("random", {})
    return [r.disparity_difference_mean / rnd[s].disparity_difference_mean
            for s, r in policies[policy].items()
            if s in rnd and r.disparity_difference_mean is not None
            and rnd[s].disparity_difference_mean]


def _metric_fns() -> dict[str, Callable[[RunRecord], float]]:
    return {
        "frames_to_criterion": lambda r: r.figures.frames_to_criterion,
        "area": lambda r: r.figures.area,
        "final_rmse": lambda r: r.rmse[-1],
        "entropy_median_bits": lambda r: r.entropy_median,
        "disparity_difference": lambda r: r.disparity_difference_mean,
        "fig12_decrease": lambda r: r.fig12_decrease,
    }


def summarise(records: list[RunRecord]) -> dict:
    """Per world: per policy the spread of every metric, Fig. 11 ratios, paired tests."""
    result: dict = {}
    fns = _metric_fns()
    for world, policies in sorted(_by(records).items()):
        w: dict = {"policies": {}, "tests": []}
        for policy in [p for p in POLICY_ORDER if p in policies]:
            runs = policies[policy]
            entry = {"seeds": sorted(runs), "unit": next(iter(runs.values())).unit,
                     "never_reached": sum(not r.figures.reached
                                          for r in runs.values())}
            for name, fn in fns.items():
                values = [v for v in map(fn, runs.values()) if v is not None]
                entry[name] = asdict(describe(values)) if values else None
            ratios = _fig11_ratios(policies, policy)
            entry["fig11_ratio"] = asdict(describe(ratios)) if ratios else None
            w["policies"][policy] = entry
        for a, b in PAIRED_COMPARISONS:
            if a not in policies or b not in policies:
                continue
            for name in ("final_rmse", "area", "frames_to_criterion", "entropy_median_bits",
                         "disparity_difference", "fig12_decrease"):
                fn = fns[name]
                try:
                    t = paired_test(a, b, {s: v for s, r in policies[a].items()
                                           if (v := fn(r)) is not None},
                                    {s: v for s, r in policies[b].items()
                                     if (v := fn(r)) is not None})
                except ValueError:
                    continue
                w["tests"].append({"metric": name, **asdict(t)})
        result[world] = w
    return result


def stability(records: list[RunRecord]) -> dict:
    """Per world and policy, over seeds: how many runs end at most :data:`STABLE_TARGET`, how
    many stay there at every checkpoint from half the run on
    (:func:`aec_nodes.learning_curves.stays_at_most`), the fewest runs there at any one of those
    checkpoints, and the robust figures: medians over seeds of the worst of the last
    :data:`~aec_nodes.learning_curves.WORST_LAST` checkpoints, of the final median |error| and
    of the final share within 1 unit (over the runs that recorded them)."""
    out: dict = {}
    for world, policies in sorted(_by(records).items()):
        for policy in [p for p in POLICY_ORDER if p in policies]:
            runs = list(policies[policy].values())
            unit, target = runs[0].unit, runs[0].stable_target
            late = sorted({f for r in runs for f in r.frames if from_half(f, r.frames[-1])})
            counts = {f: sum(1 for r in runs if f in r.frames and r.rmse[r.frames.index(f)] <= target)
                      for f in late}  # fmt: skip
            fewest = min(counts, key=lambda f: (counts[f], f)) if counts else None
            robust = [r for r in runs if r.median_abs is not None and r.within_1 is not None]
            traced = [r for r in runs if r.inputs is not None]
            by_input: dict[str, list[int]] = {}  # input -> [failing, tested, runs with any]
            for r in traced:
                for key, (failing, tested) in r.inputs.items():
                    tally = by_input.setdefault(key, [0, 0, 0])
                    tally[0] += failing
                    tally[1] += tested
                    tally[2] += failing > 0
            out.setdefault(world, {})[policy] = {
                "unit": unit, "target": target, "seeds": len(runs),
                "final_ok": sum(r.rmse[-1] <= target for r in runs),
                "stay_ok": sum(stays_at_most(r.frames, r.rmse, target) for r in runs),
                "late_checkpoints": late, "ok_at": counts,
                "fewest_ok": None if fewest is None else counts[fewest],
                "fewest_ok_at": fewest,
                "worst_of_last": float(np.median([r.worst_of_last for r in runs])),
                "robust_seeds": len(robust),
                "median_abs_final": (float(np.median([r.median_abs[-1] for r in robust]))
                                     if robust else None),
                "within_1_final": (float(np.median([r.within_1[-1] for r in robust]))
                                   if robust else None),
                "traced_seeds": len(traced),
                "traced_checkpoints": sum(r.traced_checkpoints for r in traced),
                "late_checkpoints_of_traced": sum(
                    sum(from_half(f, r.frames[-1]) for f in r.frames) for r in traced),
                "late_setups": sum(t[1] for t in by_input.values()),
                "failures": sum(t[0] for t in by_input.values()),
                "failing_inputs": [{"input": k, "setups": n, "tested": t, "runs": m}
                                   for k, (n, t, m) in sorted(by_input.items(),
                                                              key=lambda kv: (-kv[1][0], kv[0]))
                                   if n],
            }
    return out


def _test(world: dict, a: str, b: str, metric: str) -> dict | None:
    return next((t for t in world["tests"]
                 if (t["a"], t["b"], t["metric"]) == (a, b, metric)), None)


def _agrees(t: dict | None, lower_is_a: bool) -> str:
    """'yes' if the one-sided test in the claimed direction gives p < 0.05, 'no (opposite)' if
    the one in the other direction does, 'not significant' otherwise."""
    if t is None:
        return "not measured"
    claimed, other = ((t["p_a_lower"], t["p_a_higher"]) if lower_is_a
                      else (t["p_a_higher"], t["p_a_lower"]))
    if np.isfinite(claimed) and claimed < SIGNIFICANCE:
        return "yes"
    if np.isfinite(other) and other < SIGNIFICANCE:
        return "no (opposite)"
    return "not significant"


# The paper's claims tested pairwise: (claim, policy a, policy b, metric, a is better when lower)
PAIRED_CLAIMS = (
    ("Fig. 5: LBAIM ends with a lower RMSE than random", "lbaim", "random", "final_rmse", True),
    ("Fig. 5: GBAIM ends with a lower RMSE than random", "gbaim", "random", "final_rmse", True),
    ("Fig. 5: AIM ends with a lower RMSE than random", "aim", "random", "final_rmse", True),
    ("Fig. 5: LBAIM learns faster than GBAIM (frames to criterion)", "lbaim", "gbaim",
     "frames_to_criterion", True),
    ("Fig. 5: LBAIM learns faster than random (frames to criterion)", "lbaim", "random",
     "frames_to_criterion", True),
    ("Fig. 7: LBAIM fixates higher-entropy windows than random", "lbaim", "random",
     "entropy_median_bits", False),
    ("Fig. 7: GBAIM fixates higher-entropy windows than random", "gbaim", "random",
     "entropy_median_bits", False),
    ("Fig. 11: LBAIM's saccades cross larger disparity differences than random's", "lbaim",
     "random", "disparity_difference", False),
    ("Fig. 12: LBAIM's E_avg decreases more within a fixation than random's", "lbaim",
     "random", "fig12_decrease", False),
)


def claims(summary: dict) -> list[dict]:
    """The paper's claims (Figs. 5, 7, 11, 12) per world, with what was measured."""
    rows = []
    for world, w in summary.items():
        pol = w["policies"]
        for claim, a, b, metric, lower_is_a in PAIRED_CLAIMS:
            t = _test(w, a, b, metric)
            measured = (f"{metric}: {a} {_fmt(pol.get(a, {}).get(metric))}, "
                        f"{b} {_fmt(pol.get(b, {}).get(metric))}")
            if t is not None:
                measured += f"; p = {t['p_value']:.3g} (n = {t['n']})"
            if metric == "disparity_difference":
                measured += f"; ratio over random {_fmt(pol.get(a, {}).get('fig11_ratio'))}"
            rows.append({"world": world, "claim": claim, "measured": measured,
                         "agrees": _agrees(t, lower_is_a)})
    return rows


def _plots(records: list[RunRecord], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for world, policies in _by(records).items():
        order = [p for p in POLICY_ORDER if p in policies]
        fig, ax = plt.subplots(figsize=(6, 4))
        for p in order:
            runs = list(policies[p].values())
            frames = runs[0].frames
            m = np.array([r.rmse for r in runs if r.frames == frames])
            q1, med, q3 = np.percentile(m, [25, 50, 75], axis=0)
            ax.plot(frames, med, marker="o", label=f"{p} (n={len(m)})")
            ax.fill_between(frames, q1, q3, alpha=0.2)
        ax.set_yscale("log")
        ax.set_xlabel("training frames")
        ax.set_ylabel(f"vergence RMSE ({runs[0].unit})")
        ax.set_title(f"Fig. 5, {world}: median and IQR over seeds")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / f"fig5_{world}.png", dpi=110)
        plt.close(fig)
        for key, label, fname in (("entropy_median", "median entropy at fixations (bits)", "fig7"),
                                  ("fig11", "disparity difference / random", "fig11")):
            fig, ax = plt.subplots(figsize=(5, 3.5))
            data = [_fig11_ratios(policies, p) if key == "fig11"
                    else [r.entropy_median for r in policies[p].values()] for p in order]
            ax.boxplot(data, tick_labels=order)
            ax.set_ylabel(label)
            ax.set_title(f"{fname.replace('fig', 'Fig. ')}, {world} (over seeds)")
            fig.tight_layout()
            fig.savefig(out / f"{fname}_{world}.png", dpi=110)
            plt.close(fig)
        fig, ax = plt.subplots(figsize=(6, 3.5))
        for p in order:
            runs = list(policies[p].values())
            n = min(len(r.fig12_curve) for r in runs)
            med = np.median([r.fig12_curve[:n] for r in runs], axis=0)
            ax.plot(np.arange(n) * 50 + min(r.fig12_window for r in runs), med, label=p)
        ax.set_xlabel("fixations")
        ax.set_ylabel("normalised E_avg decrease")
        ax.set_title(f"Fig. 12A, {world}: running mean over {FIG12_WINDOW} fixations, "
                     "median over seeds", fontsize=9)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / f"fig12_{world}.png", dpi=110)
        plt.close(fig)


def _fmt(e: dict | None, digits: str = ".3g") -> str:
    if not e:
        return "-"
    return f"{e['median']:{digits}} [{e['low']:{digits}}, {e['high']:{digits}}]"


def _planned(sweep_dir: Path) -> int | None:
    try:
        return len(json.loads((sweep_dir / "sweep.json").read_text()))
    except (OSError, ValueError):
        return None


def report_lines(n_runs: int, planned: int | None, summary: dict, stable: dict,
                 table: list[dict], *, level: int = 2, images: str = "") -> list[str]:
    """The report's Markdown from :func:`summarise`, :func:`stability` and :func:`claims` of
    ``n_runs`` finished runs (of ``planned``): per world its tables and figures, the
    stable-learner table and the claim table; headings at ``level``, figures under the prefix
    ``images``."""
    h = "#" * level
    of = "" if planned is None else f" of the {planned} planned"
    lines = [f"{n_runs}{of} runs finished. Medians over seeds with bootstrap 95 % CIs. "
             f"Frames to criterion: the checkpoint from which the RMSE stays at most "
             f"{CRITERION:g}; a run that never settles counts as {CENSORED}. Paired tests: "
             f"Wilcoxon signed-rank by seed (two-sided p).", ""]
    for world, w in summary.items():
        lines += [f"{h} {world}", "",
                  "| policy | seeds | final RMSE | area under curve | frames to criterion "
                  "(never) | entropy at fixations (bits) | Fig. 11 ratio | Fig. 12 decrease |",
                  "|---|---|---|---|---|---|---|---|"]
        for p, e in w["policies"].items():
            lines.append(f"| {p} | {len(e['seeds'])} | {_fmt(e['final_rmse'])} | "
                         f"{_fmt(e['area'])} | {_fmt(e['frames_to_criterion'], '.0f')} "
                         f"({e['never_reached']}) | {_fmt(e['entropy_median_bits'])} | "
                         f"{_fmt(e['fig11_ratio'])} | {_fmt(e['fig12_decrease'])} |")
        lines += ["", "| test | metric | n | median difference | wins a / b | p |",
                  "|---|---|---|---|---|---|"]
        for t in w["tests"]:
            lines.append(f"| {t['a']} vs {t['b']} | {t['metric']} | {t['n']} | "
                         f"{t['median_difference']:.3g} | {t['wins_a']} / {t['wins_b']} | "
                         f"{t['p_value']:.3g} |")
        lines += ["", *(f"![{f} {world}]({images}{f}_{world}.png)" for f in
                        ("fig5", "fig7", "fig11", "fig12")), ""]
    lines += [f"{h} The stable learner, per run", "",
              "Runs whose RMSE is at most the target at the end, and at every checkpoint from "
              "half the run on; the fewest runs at the target at any one of those checkpoints "
              f"(and which); medians over seeds of the worst of the last {WORST_LAST} "
              "checkpoints, of the final median |error| and of the final share of set-ups "
              "within 1 unit.", "",
              "| world | policy | target | final at most target | every checkpoint from half "
              f"the run | fewest at one checkpoint (at) | worst of last {WORST_LAST} | final "
              "median \\|error\\| | final within 1 |", "|---|---|---|---|---|---|---|---|---|"]
    for world, policies in stable.items():
        for p, e in policies.items():
            n = e["seeds"]
            fewest = ("-" if e["fewest_ok"] is None
                      else f"{e['fewest_ok']} of {n} ({e['fewest_ok_at']})")
            med = "-" if e["median_abs_final"] is None else f"{e['median_abs_final']:.3g}"
            within = "-" if e["within_1_final"] is None else f"{100 * e['within_1_final']:.1f} %"
            lines.append(f"| {world} | {p} | {e['target']:g} {e['unit']} | {e['final_ok']} of "
                         f"{n} | {e['stay_ok']} of {n} | {fewest} | {e['worst_of_last']:.3g} | "
                         f"{med} | {within} |")
    lines += ["", f"{h} Where the failures are", "",
              f"From each run's `{EVALUATIONS_CSV}`, over the checkpoints from half the run on "
              f"that are in it (a run tested again afterwards may have the last one only): the "
              f"set-ups ending {WITHIN:g} unit or more off, and the test inputs (head: texture; "
              f"pairs: test pair) with most of them: failing of tested set-ups, in how many "
              f"runs.", ""]
    rows = []
    for world, policies in stable.items():
        for p, e in policies.items():
            if not e["traced_seeds"]:
                continue
            top = "; ".join(f"{f['input']}: {f['setups']} of {f['tested']} ({f['runs']} runs)"
                            for f in e["failing_inputs"][:FAILING_INPUTS_SHOWN]) or "-"
            share = e["failures"] / e["late_setups"] if e["late_setups"] else 0.0
            rows.append(f"| {world} | {p} | {e['traced_seeds']} of {e['seeds']} | "
                        f"{e['traced_checkpoints']} of {e['late_checkpoints_of_traced']} | "
                        f"{e['failures']} of {e['late_setups']} ({100 * share:.2f} %) | {top} |")
    if rows:
        lines += ["| world | policy | runs | checkpoints from half the run | set-ups off by "
                  f"{WITHIN:g} or more | the inputs with most |", "|---|---|---|---|---|---|",
                  *rows]
    else:
        lines.append(f"No run has written `{EVALUATIONS_CSV}` yet.")
    lines += ["", f"{h} The paper's claims", "", "| world | claim | measured here | agrees? |",
              "|---|---|---|---|"]
    lines += [f"| {c['world']} | {c['claim']} | {c['measured']} | {c['agrees']} |" for c in table]
    return lines


def write_report(sweep_dir: Path, *, out=None, docs: Path | None = None) -> Path | None:
    """Write ``sweep_dir/report/`` from the finished in-process runs; None if there are none.
    The headline numbers go to ``out`` (default: stdout) as ``name: value`` lines. With
    ``docs``, the report also goes into that Markdown page between :data:`BEGIN` and
    :data:`END`, and its figures into ``img/headline/`` beside the page."""
    out = out or sys.stdout
    records = load_runs(sweep_dir)
    if not records:
        return None
    report = sweep_dir / "report"
    report.mkdir(parents=True, exist_ok=True)
    summary, stable = summarise(records), stability(records)
    table = claims(summary)
    (report / "report.json").write_text(json.dumps(
        {"worlds": summary, "stability": stable, "claims": table}, indent=1) + "\n")
    _plots(records, report)
    parts = (len(records), _planned(sweep_dir), summary, stable, table)
    (report / "report.md").write_text("\n".join([f"# Sweep report: {len(records)} runs", "",
                                                 *report_lines(*parts)]) + "\n")
    if docs is not None:
        block = report_lines(*parts, level=3, images="img/headline/")
        write_block(Path(docs), "\n".join(block), BEGIN, END)  # ValueError: the page is kept
        images = Path(docs).parent / "img" / "headline"
        images.mkdir(parents=True, exist_ok=True)
        for png in report.glob("fig*.png"):
            shutil.copyfile(png, images / png.name)
    for world, w in summary.items():
        for p, e in w["policies"].items():
            for key in ("final_rmse", "frames_to_criterion", "area"):
                print(f"{world}_{p}_{key}_median: {e[key]['median']:.6g}", file=out)
        for t in w["tests"]:
            print(f"{world}_{t['a']}_vs_{t['b']}_{t['metric']}_p: {t['p_value']:.4g}", file=out)
    return report / "report.md"


# what two sweeps of one set-up but different options are compared on, run by run (lower is
# better for each)
AGAINST_METRICS: dict[str, Callable[[RunRecord], float]] = {
    "final_rmse": lambda r: r.rmse[-1],
    f"worst_of_last_{WORST_LAST}": lambda r: r.worst_of_last,
    "area": lambda r: r.figures.area,
}


def against(records_a: list[RunRecord], records_b: list[RunRecord]) -> list[dict]:
    """Two sweeps of the same worlds, policies and seeds under different options, paired run by
    run (same world, policy and seed): per world and policy, and per world over all its
    policies' runs, the Wilcoxon signed-rank test of each of :data:`AGAINST_METRICS` (a minus
    b) and how many runs of each stay at the stable target from half the run on."""
    by_a, by_b = _by(records_a), _by(records_b)
    rows = []
    for world in sorted(by_a.keys() & by_b.keys()):
        policies = [p for p in POLICY_ORDER if p in by_a[world] and p in by_b[world]]
        groups = [(p, [p]) for p in policies] + ([("all", policies)] if len(policies) > 1 else [])
        for label, members in groups:
            pairs = [(by_a[world][p][s], by_b[world][p][s]) for p in members
                     for s in sorted(by_a[world][p].keys() & by_b[world][p].keys())]
            if len(pairs) < 2:
                continue
            for x, y in pairs:
                if x.frames != y.frames or x.unit != y.unit:
                    raise ValueError(f"runs {x.name} of the two sweeps have other checkpoints "
                                     f"({x.frames} {x.unit} against {y.frames} {y.unit})")
            target = pairs[0][0].stable_target
            row = {"world": world, "policy": label, "n": len(pairs),
                   "stay_a": sum(stays_at_most(a.frames, a.rmse, target) for a, _ in pairs),
                   "stay_b": sum(stays_at_most(b.frames, b.rmse, target) for _, b in pairs),
                   "target": target, "unit": pairs[0][0].unit, "tests": {}}
            for name, fn in AGAINST_METRICS.items():
                t = paired_test("a", "b", {i: fn(a) for i, (a, _) in enumerate(pairs)},
                                {i: fn(b) for i, (_, b) in enumerate(pairs)})
                row["tests"][name] = {"median_a": float(np.median([fn(a) for a, _ in pairs])),
                                      "median_b": float(np.median([fn(b) for _, b in pairs])),
                                      **asdict(t)}
            rows.append(row)
    return rows


def write_against(sweep_a: Path, sweep_b: Path, *, out=None) -> Path | None:
    """Compare the finished runs of ``sweep_a`` with those of ``sweep_b`` (:func:`against`);
    writes ``sweep_a/report/against_<b's folder name>.md`` and prints ``name: value`` lines.
    None if the two share no pair of runs."""
    out = out or sys.stdout
    rows = against(load_runs(sweep_a), load_runs(sweep_b))
    if not rows:
        return None
    name_a, name_b = sweep_a.resolve().name, sweep_b.resolve().name
    lines = [f"# {name_a} against {name_b}, run by run", "",
             "Runs paired by world, policy and seed; a minus b; Wilcoxon signed-rank tests "
             "(two-sided p, and one-sided p that a is lower).", "",
             "| world | policies | pairs | stay at target a / b | metric | median a | median b "
             "| wins a / b | p | p (a lower) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for name, t in r["tests"].items():
            lines.append(f"| {r['world']} | {r['policy']} | {r['n']} | {r['stay_a']} / "
                         f"{r['stay_b']} (at most {r['target']:g} {r['unit']}) | {name} | "
                         f"{t['median_a']:.3g} | {t['median_b']:.3g} | {t['wins_a']} / "
                         f"{t['wins_b']} | {t['p_value']:.3g} | {t['p_a_lower']:.3g} |")
            key = f"against_{r['world']}_{r['policy']}_{name}"
            print(f"{key}_median_difference: {t['median_difference']:.6g}", file=out)
            print(f"{key}_p_a_lower: {t['p_a_lower']:.4g}", file=out)
        print(f"against_{r['world']}_{r['policy']}_pairs: {r['n']}", file=out)
        print(f"against_{r['world']}_{r['policy']}_stay_a: {r['stay_a']}", file=out)
        print(f"against_{r['world']}_{r['policy']}_stay_b: {r['stay_b']}", file=out)
    report = sweep_a / "report"
    report.mkdir(parents=True, exist_ok=True)
    path = report / f"against_{name_b}.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    p = OneLineParser(prog="python -m aec_nodes.evaluation.sweep_report",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("sweep", type=Path, help="a sweep folder (python -m aec_nodes.sweep --out)")
    p.add_argument("--docs", type=Path, metavar="PAGE",
                   help="also write the report into this Markdown page between its markers "
                        "(e.g. docs/results.md) and its figures into img/headline/ beside it")
    p.add_argument("--against", type=Path, metavar="SWEEP_B",
                   help="instead: compare this sweep's runs with those of SWEEP_B (the same "
                        "worlds, policies and seeds under other options), paired run by run")
    a = p.parse_args(argv)
    for folder in (a.sweep, *([a.against] if a.against else [])):
        if not (folder / "runs").is_dir():
            p.error(f"expected a sweep folder with runs/, got {folder}")
    if a.against is not None:
        if a.docs is not None:
            p.error("expected --docs or --against, not both")
        try:
            path = write_against(a.sweep, a.against)
        except (OSError, ValueError, KeyError) as exc:
            p.error(f"cannot compare {a.sweep} with {a.against}: {exc}")
        if path is None:
            p.error(f"{a.sweep} and {a.against} share no world and policy with 2 or more "
                    "seeds finished in both")
        print(f"report: {path}")
        return 0
    if a.docs is not None and not a.docs.is_file():
        p.error(f"--docs {a.docs} is not a page")
    try:
        path = write_report(a.sweep, docs=a.docs)
    except (OSError, ValueError, KeyError) as exc:
        where = f"the runs of {a.sweep}" if a.docs is None else f"{a.sweep} into {a.docs}"
        p.error(f"cannot report {where}: {exc}")
    if path is None:
        p.error(f"no finished in-process runs in {a.sweep / 'runs'}")
    print(f"report: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
