"""One matplotlib function per figure: :class:`~aec_nodes.evaluation.figure_data.FigureData` -> PNG.

matplotlib is imported lazily with the Agg backend (no display needed), so importing the
evaluation never pulls in a GUI toolkit. Each function takes one run's figure data (or, for the
comparison report, several runs' data with labels) and writes ``<out>/<key>.png``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aec_nodes.evaluation.figure_data import FigureData

__all__ = ["PLOTTERS", "plot_bars", "plot_comparison", "plot_figure"]


def _plt() -> Any:
    try:
        import matplotlib
    except ImportError as err:  # pragma: no cover - matplotlib is pinned in requirements.txt
        msg = "the evaluation's figures need matplotlib: pip install matplotlib"
        raise ImportError(msg) from err
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    _plt().close(fig)
    return path


Runs = Sequence[tuple[str, FigureData]]


def _fig4(ax: Any, runs: Runs) -> None:
    for label, d in runs:
        s = d.series
        ax.errorbar(s["n_features"], s["cc_mean"], yerr=s["cc_ci95"], marker="o", ms=3,
                    capsize=2, label=label)  # fmt: skip
    ax.set_xscale("log")
    ax.set_xlabel("number of random coarse features k")
    ax.set_ylabel("CC with the all-feature saliency map")
    ax.set_ylim(top=1.02)


def _fig5(ax: Any, runs: Runs) -> None:
    unit = runs[0][1].values.get("unit", "")
    for label, d in runs:
        ax.plot(d.series["frames"], d.series[f"rmse_{d.values['unit']}"], marker="o", label=label)
    ax.set_xlabel("training frames")
    ax.set_ylabel(f"vergence RMSE ({unit})")
    ax.set_ylim(bottom=0)


def _fig7(ax: Any, runs: Runs) -> None:
    data = [d.series["entropy_bits"] for _, d in runs]
    ax.boxplot(data, showfliers=False)
    ax.set_xticks(range(1, len(runs) + 1), [label for label, _ in runs])
    ax.set_ylabel("entropy of the 55x55 fixation window (bits)")
    for i, values in enumerate(data, start=1):
        ax.plot([i - 0.3, i + 0.3], [np.median(values)] * 2, color="k", lw=2)


def _fig11(ax: Any, runs: Runs) -> None:
    for label, d in runs:
        ax.plot(d.series["frame"], d.series["running_normalised"], label=label)
    ax.axhline(1.0, color="grey", ls="--", lw=1, label="random saccades")
    ax.set_xlabel("training frame of the saliency map")
    ax.set_ylabel("E|dD| / E|dD| under random (running)")


def _fig12(ax: Any, runs: Runs) -> None:
    for label, d in runs:
        ax.plot(d.series["fixation"], d.series["running_mean"], label=label)
    ax.axhline(0.0, color="grey", lw=0.8)
    ax.set_xlabel("fixation")
    ax.set_ylabel("normalised decrease of E_avg (running mean)")


def _fig89_slope(ax: Any, runs: Runs) -> None:
    for label, d in runs:
        segs = [s for s in d.values["segments"] if "slope" in s]
        ax.plot([0.5 * (s["start_frame"] + s["end_frame"]) for s in segs],
                [s["slope"] for s in segs], marker="o", label=label)  # fmt: skip
    unit = runs[0][1].values["unit"]
    ax.set_xlabel("training frame (segment centre)")
    ax.set_ylabel(f"slope a/b of the V fit (E_avg per {unit})")


def _training(ax: Any, runs: Runs) -> None:
    from aec_nodes.evaluation.metrics import running_mean

    for label, d in runs:
        e = d.series["e_avg"]
        ax.plot(d.series["frame"], running_mean(e, max(1, e.size // 50)), label=label)
    ax.set_xlabel("frame")
    ax.set_ylabel("E_avg (running mean)")


def _single(d: FigureData, path: Path, draw: Callable[[Any, Runs], None], label: str) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    draw(ax, [(label, d)])
    ax.set_title(d.title, fontsize=10)
    return _save(fig, path)


def plot_fig6(d: FigureData, path: Path) -> Path:
    """Action probabilities (colour) vs input disparity (x) and action (y), with the ideal."""
    plt = _plt()
    unit = d.values["unit"]
    actions = np.asarray(d.values["actions"])
    x = d.series[f"disparity_{unit}"]
    image = np.stack([d.series[f"p_action_{a}"] for a in range(len(actions))], axis=0)
    fig, ax = plt.subplots(figsize=(6, 4))
    mesh = ax.pcolormesh(x, np.arange(len(actions)), image, shading="nearest", vmin=0, vmax=1,
                         cmap="gray")  # fmt: skip
    ideal = [int(np.argmin(np.abs(actions + xi))) for xi in x]
    ax.plot(x, ideal, color="w", lw=1.5, ls="--")
    ax.set_yticks(range(len(actions)), [f"{a:g}" for a in actions])
    ax.set_xlabel(f"input disparity ({unit})")
    ax.set_ylabel(f"vergence action ({unit})")
    fig.colorbar(mesh, ax=ax, label="action probability")
    ax.set_title(d.title, fontsize=10)
    return _save(fig, path)


def plot_fig8_9(d: FigureData, path: Path) -> Path:
    """Left: binned E_avg vs disparity per segment with the Eq. 24 fit; right: a/b over training."""
    from aec_nodes.evaluation.metrics import v_shape

    plt = _plt()
    unit = d.values["unit"]
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    cmap = plt.get_cmap("viridis")
    segs = d.values["segments"]
    for k, seg in enumerate(segs):
        colour = cmap(k / max(1, len(segs) - 1))
        x, y = d.series[f"seg{k}_disparity_{unit}"], d.series[f"seg{k}_e_avg"]
        left.plot(x, y, "o", ms=3, color=colour,
                  label=f"frames {seg['start_frame']}-{seg['end_frame']}")  # fmt: skip
        if "slope" in seg and x.size:
            xx = np.linspace(x.min(), x.max(), 200)
            left.plot(xx, v_shape(xx, seg["a"], seg["mu"], seg["b"], seg["c"]), color=colour)
    left.set_xlabel(f"retinal disparity = vergence error ({unit})")
    left.set_ylabel("E_avg (mean per bin)")
    left.legend(fontsize=7)
    left.set_title("E_avg vs disparity with c - a exp(-|d-mu|/b)", fontsize=10)
    _fig89_slope(right, [("run", d)])
    right.set_title("sharpness a/b over training", fontsize=10)
    return _save(fig, path)


PLOTTERS: dict[str, Callable[[Any, Runs], None]] = {
    "fig4_cc": _fig4,
    "fig5_rmse": _fig5,
    "fig7_entropy": _fig7,
    "fig8_9_vcurve": _fig89_slope,
    "fig11_disparity_difference": _fig11,
    "fig12_fixation_decrease": _fig12,
    "training": _training,
}
"""Axes drawers that overlay several runs; used for single runs and for the comparison."""


def plot_figure(d: FigureData, out: Path) -> Path | None:
    """Write ``<out>/<key>.png`` for one run's figure; None when the figure was skipped."""
    if d.skipped is not None:
        return None
    path = Path(out) / f"{d.key}.png"
    if d.key == "fig6_policy":
        return plot_fig6(d, path)
    if d.key == "fig8_9_vcurve":
        return plot_fig8_9(d, path)
    if d.key == "training":
        return plot_training(d, path)
    return _single(d, path, PLOTTERS[d.key], "run")


def plot_training(d: FigureData, path: Path) -> Path:
    """E_avg and |vergence error| over the run (running means)."""
    from aec_nodes.evaluation.metrics import running_mean

    plt = _plt()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    _training(top, [("run", d)])
    if "abs_vergence_error_deg" in d.series:
        err = d.series["abs_vergence_error_deg"]
        bottom.plot(d.series["verg_frame"], running_mean(err, max(1, err.size // 50)))
    bottom.set_xlabel("frame")
    bottom.set_ylabel("|vergence error| (deg, running mean)")
    top.set_title(d.title, fontsize=10)
    return _save(fig, path)


def plot_comparison(key: str, runs: Runs, out: Path) -> Path | None:
    """Overlay one figure of several runs in ``<out>/<key>.png``; runs that skipped it are left out."""
    present = [(label, d) for label, d in runs if d.skipped is None]
    if not present or key not in PLOTTERS:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    PLOTTERS[key](ax, present)
    if key != "fig7_entropy":
        ax.legend(fontsize=8)
    ax.set_title(present[0][1].title, fontsize=10)
    return _save(fig, Path(out) / f"{key}.png")


def plot_bars(
    groups: dict[str, dict[str, float]], path: Path, *, title: str, ylabel: str,
    reference: float | None = None,
) -> Path:
    """Grouped bar chart: one group per key of ``groups`` (e.g. a policy), one bar per series
    inside it (e.g. a baseline); a dashed line at ``reference`` (e.g. 1 for ratios)."""
    plt = _plt()
    names = list(groups)
    series = list(dict.fromkeys(k for g in groups.values() for k in g))
    width = 0.8 / max(1, len(series))
    fig, ax = plt.subplots(figsize=(1.2 + 1.1 * len(names) * max(1, len(series)) ** 0.5, 3.6))
    for i, label in enumerate(series):
        x = np.arange(len(names)) + (i - (len(series) - 1) / 2) * width
        y = [groups[n].get(label, np.nan) for n in names]
        bars = ax.bar(x, y, width, label=label if len(series) > 1 else None)
        ax.bar_label(bars, fmt="%.3g", fontsize=7)
    if reference is not None:
        ax.axhline(reference, color="k", ls="--", lw=0.8)
    ax.set_xticks(np.arange(len(names)), names)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    if len(series) > 1:
        ax.legend(fontsize=8)
    return _save(fig, Path(path))
