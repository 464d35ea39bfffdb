"""Markdown reports: one per run (every figure with caption and numbers) and one across runs.

A run's report folder holds ``report.md``, ``summary.json`` (the headline numbers), and for
each figure ``<key>.png`` + ``<key>.csv`` + ``<key>.json``; plus ``anaglyph.png`` and
``saliency.png`` of the last recorded frame. The comparison report overlays each figure's curves
of several runs (e.g. saccade policies) and tabulates the headline numbers side by side; it reads
the runs' figure files, evaluating a run first if it has no report yet.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aec_nodes.evaluation.config import EvalConfig, EvaluationError
from aec_nodes.evaluation.figure_data import FigureData, to_jsonable
from aec_nodes.evaluation.offline import RunEvaluation, evaluate_run
from aec_nodes.evaluation.run_layout import resolve_run

__all__ = ["HEADLINE", "compare_runs", "default_out", "headline", "write_run_report"]

FIGURE_KEYS = ("fig4_cc", "fig5_rmse", "fig6_policy", "fig7_entropy", "fig8_9_vcurve",
               "fig11_disparity_difference", "fig12_fixation_decrease", "training")  # fmt: skip

HEADLINE: tuple[tuple[str, str, str], ...] = (
    ("rmse_final", "fig5_rmse", "final vergence RMSE"),
    ("frames_to_rmse_below_1", "fig5_rmse", "frames to RMSE < 1"),
    ("median_entropy_bits", "fig7_entropy", "median fixation entropy (bits)"),
    ("final_slope", "fig8_9_vcurve", "final V slope a/b"),
    ("normalised_dd", "fig11_disparity_difference", "disparity difference / random"),
    ("final_running_mean", "fig12_fixation_decrease", "E_avg decrease within fixation"),
    ("cc_at_25", "fig4_cc", "CC of 25-feature saliency"),
)
"""(value key, figure key, label) of the numbers in the summary and comparison tables."""


def default_out(path: Path | str) -> Path:
    """Where a run's report goes by default: ``<run folder>/evaluation``."""
    paths = resolve_run(path)
    if paths.bag.is_file():
        return paths.bag.with_name(f"{paths.bag.stem}_evaluation")
    return paths.root / "evaluation"


def headline(figures: dict[str, FigureData]) -> dict[str, Any]:
    """The summary numbers (None where a figure was skipped or a value is undefined)."""
    out: dict[str, Any] = {}
    for value_key, fig_key, _ in HEADLINE:
        fig = figures.get(fig_key)
        value = None if fig is None or fig.skipped else fig.values.get(value_key)
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        out[value_key] = value
    unit = figures.get("fig5_rmse")
    out["rmse_unit"] = unit.values.get("unit") if unit is not None and not unit.skipped else None
    return out


def _fmt(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _write_pictures(ev: RunEvaluation, out: Path) -> list[str]:
    """anaglyph.png and saliency.png of the last recorded frame; their Markdown lines."""
    import cv2

    from aec_nodes.visual import anaglyph, saliency_image

    lines = []
    if ev.streams.last_pair is not None:
        frame, left, right = ev.streams.last_pair
        cv2.imwrite(str(out / "anaglyph.png"), cv2.cvtColor(anaglyph(left, right), cv2.COLOR_RGB2BGR))
        lines.append(f"![anaglyph of frame {frame}](anaglyph.png) red-cyan anaglyph of the eyes, "
                     f"frame {frame} (left eye red, right eye cyan)")  # fmt: skip
    if ev.streams.last_saliency is not None:
        frame, sal = ev.streams.last_saliency
        later = ev.streams.fixation_frames == frame
        target = tuple(ev.streams.fixation_targets[later][0]) if later.any() else None
        centre = (sal.shape[0] / 2.0, sal.shape[1] / 2.0)
        img = saliency_image(sal, current=centre, next_target=target)
        cv2.imwrite(str(out / "saliency.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
        lines.append(f"![saliency of frame {frame}](saliency.png) saliency map of frame {frame}: "
                     "white cross = current fixation, green circle = next target")  # fmt: skip
    return lines


def write_run_report(ev: RunEvaluation, out: Path | str) -> Path:
    """Write every figure (PNG, CSV, JSON), the pictures, ``summary.json`` and ``report.md``."""
    from aec_nodes.evaluation.figures import plot_figure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = headline(ev.figures)
    lines = [f"# Run report: {ev.paths.name}", "",
             f"Bag: `{ev.paths.bag}`; {ev.streams.reward_frames.size} frames with a reward, "
             f"{ev.streams.fixation_frames.size} saccades, {len(ev.streams.scenes)} scene messages, "
             f"{len(ev.paths.checkpoints)} checkpoints.", "",
             "| quantity | value |", "|---|---|"]  # fmt: skip
    for value_key, _, label in HEADLINE:
        unit = f" ({summary['rmse_unit']})" if value_key == "rmse_final" and summary["rmse_unit"] else ""
        lines.append(f"| {label}{unit} | {_fmt(summary[value_key])} |")
    lines += ["", *(line + "\n" for line in _write_pictures(ev, out))]
    for key in FIGURE_KEYS:
        fig = ev.figures[key]
        fig.write(out)
        lines += [f"## {fig.title}", ""]
        png = plot_figure(fig, out)
        if png is None:
            lines += [f"Skipped: {fig.skipped}", ""]
            continue
        data = ", ".join(f"[{p.name}]({p.name})" for p in sorted(out.glob(f"{key}*.csv")))
        lines += [f"![{fig.title}]({png.name})", "", fig.caption, "", f"Numbers: {data}, "
                  f"[{key}.json]({key}.json)", ""]  # fmt: skip
    (out / "summary.json").write_text(json.dumps(to_jsonable({"run": ev.paths.name, "bag": str(ev.paths.bag),
                                                           **summary}), indent=2) + "\n")  # fmt: skip
    report = out / "report.md"
    report.write_text("\n".join(lines).rstrip() + "\n")
    return report


def _is_report(folder: Path) -> bool:
    """A folder written by :func:`write_run_report` (a run folder has its own summary.json)."""
    return (folder / "report.md").exists() and (folder / "fig12_fixation_decrease.json").exists()


def _run_figures(run: Path, cfg: EvalConfig, env: str, saccades: str | None
                 ) -> tuple[str, dict[str, FigureData]]:  # fmt: skip
    """A run's figure data, from its report folder (evaluating it first if there is none)."""
    run = Path(run)
    folder = run if _is_report(run) else default_out(run)
    if not _is_report(folder):
        write_run_report(evaluate_run(run, cfg, env=env, saccades=saccades), folder)
    name = json.loads((folder / "summary.json").read_text()).get("run", run.name)
    return name, {key: FigureData.read(folder, key) for key in FIGURE_KEYS}


def compare_runs(
    runs: Sequence[Path | str],
    out: Path | str,
    *,
    labels: Sequence[str] | None = None,
    cfg: EvalConfig | None = None,
    env: str = "head",
    saccades: str | None = None,
) -> Path:
    """Comparison report: the headline table and each figure's curves of all runs overlaid.

    Parameters
    ----------
    runs : run folders, bags, or report folders (holding ``summary.json``).
    labels : one per run (default: the run names).
    cfg, env, saccades : for runs that must be evaluated first (see ``evaluate_run``).
    """
    from aec_nodes.evaluation.figures import plot_comparison

    if not runs:
        raise EvaluationError("compare needs at least one run, got none")
    if labels is not None and len(labels) != len(runs):
        raise EvaluationError(f"expected one label per run ({len(runs)}), got {len(labels)}")
    cfg = cfg or EvalConfig()
    loaded = [_run_figures(Path(r), cfg, env, saccades) for r in runs]
    names = list(labels) if labels is not None else [name for name, _ in loaded]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = [headline(figs) for _, figs in loaded]
    lines = [f"# Comparison of {len(runs)} runs", "",
             "| run | " + " | ".join(label for _, _, label in HEADLINE) + " |",
             "|---" * (len(HEADLINE) + 1) + "|"]  # fmt: skip
    for name, row in zip(names, rows):
        lines.append(f"| {name} | " + " | ".join(_fmt(row[k]) for k, _, _ in HEADLINE) + " |")
    lines.append("")
    for key in FIGURE_KEYS:
        figs = [(name, figs[key]) for name, (_, figs) in zip(names, loaded)]
        png = plot_comparison(key, figs, out)
        if png is None:
            continue
        skipped = [name for name, f in figs if f.skipped]
        note = f" (not in: {', '.join(skipped)})" if skipped else ""
        lines += [f"## {figs[0][1].title}{note}", "", f"![{key}]({png.name})", ""]
        if key == "fig7_entropy":
            medians = [f"{name}: {np.median(f.series['entropy_bits']):.3f}" for name, f in figs
                       if not f.skipped]  # fmt: skip
            lines += ["Median entropy (bits): " + ", ".join(medians), ""]
    (out / "comparison.json").write_text(json.dumps(to_jsonable(dict(zip(names, rows))), indent=2) + "\n")
    report = out / "comparison.md"
    report.write_text("\n".join(lines).rstrip() + "\n")
    return report
