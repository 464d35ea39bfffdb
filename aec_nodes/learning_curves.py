"""Learning curves of the vergence benchmark: the CSV files, their plot and summaries over seeds.

A curve is ``learning_curve_<run>.csv`` (columns ``frame``, ``rmse_<unit>``, ``conditions`` and
:data:`ROBUST_COLUMNS`), one row per checkpoint, as ``python -m aec_nodes.bench_learning``
writes it; :func:`compare` overlays several and prints :func:`summarize` of them.
"""

from __future__ import annotations

import csv
import math
import re
import sys
from pathlib import Path

import numpy as np

__all__ = [
    "CRITERION", "ROBUST_COLUMNS", "WORST_LAST", "compare", "first_below_1", "frames_or_none",
    "from_half", "group_by_seed", "plot_curves", "read_curve", "read_curve_robust", "stays_at_most",
    "summarize",
]

SEED_SUFFIX = re.compile(r"_seed(\d+)$")  # how a run's name ends: its seed
ROBUST_COLUMNS = ("median_abs", "within_1")  # per checkpoint, beside the RMSE
WORST_LAST = 5  # "the worst of the last k checkpoints": how stable a run ends
CRITERION = 0.5  # rig units: the head target (deg), for the stability counts


def plot_curves(path: Path, curves: dict[str, tuple[list[int], list[float]]], unit: str,
          title: str) -> None:
    """Learning curves ``{label: (frames, rmse)}`` on one log-scale axes, as a PNG."""
    try:
        import matplotlib
    except ImportError:  # pragma: no cover - matplotlib is in requirements.txt
        print("matplotlib is not installed: pip install matplotlib (skipping the PNG)",
              file=sys.stderr)
        return
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5) if len(curves) == 1 else (6.5, 4))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (group, labels) in enumerate(group_by_seed(list(curves)).items()):
        colour = colours[i % len(colours)]
        if len(labels) == 1:
            ax.plot(*curves[labels[0]], "o-", color=colour, label=labels[0], markersize=4)
            continue
        for label in labels:  # one thin line per seed, the median bold
            ax.plot(*curves[label], "-", color=colour, alpha=0.35, linewidth=1)
        frames = curves[labels[0]][0]
        if all(curves[label][0] == frames for label in labels):
            median = np.median([curves[label][1] for label in labels], axis=0)
            ax.plot(frames, median, "o-", color=colour, linewidth=2.2, markersize=4,
                    label=f"{group}: median of {len(labels)} seeds")
    ax.set_xlabel("training frames")
    ax.set_ylabel(f"vergence RMSE ({unit})")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(title, fontsize=9)
    if len(curves) > 1:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def group_by_seed(labels: list[str]) -> dict[str, list[str]]:
    """Run names grouped by what they share once ``_seed<N>`` is dropped, in first-seen order."""
    groups: dict[str, list[str]] = {}
    for label in labels:
        groups.setdefault(SEED_SUFFIX.sub("", label), []).append(label)
    return groups


def read_curve(path: Path) -> tuple[list[int], list[float], str]:
    """``(frames, rmse, unit)`` of a ``learning_curve_<run>.csv`` this benchmark wrote."""
    frames, rmse, unit, _ = read_curve_robust(path)
    return frames, rmse, unit


def read_curve_robust(path: Path) -> tuple[list[int], list[float], str, dict[str, list[float]]]:
    """:func:`read_curve` plus the robust columns (``median_abs``, ``within_1``) where the CSV
    has them (curves written before they existed have none)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0] if rows else []
    if len(header) < 2 or header[0] != "frame" or not header[1].startswith("rmse_"):
        raise ValueError(f"expected a learning-curve CSV (frame, rmse_<unit>, ...), got {path} "
                         f"with header {header}")
    robust = {name: [float(r[header.index(name)]) for r in rows[1:]]
              for name in ROBUST_COLUMNS if name in header}
    return ([int(r[0]) for r in rows[1:]], [float(r[1]) for r in rows[1:]],
            header[1].removeprefix("rmse_"), robust)


def _by_seed(labels: list[str]) -> dict[str, str]:
    """``{seed: label}`` of the labels ending in ``_seed<N>``."""
    return {m.group(1): label for label in labels if (m := SEED_SUFFIX.search(label))}


def first_below_1(frames: list[int], rmse: list[float]) -> float:
    """Frames to the first checkpoint with RMSE < 1 (inf if none)."""
    return next((float(f) for f, r in zip(frames, rmse) if r < 1.0), math.inf)


def frames_or_none(frames: float) -> str:
    return f"{frames:.0f}" if math.isfinite(frames) else "none"


def from_half(frame: int, last: int) -> bool:
    """Whether a checkpoint at ``frame`` lies in the second half of a run whose last
    checkpoint is at ``last`` (frame >= half the last): the learned part of a run."""
    return 2 * frame >= last


def stays_at_most(frames: list[int], rmse: list[float], criterion: float) -> bool:
    """Whether every checkpoint of a learning curve from half the run on
    (:func:`from_half`) has an RMSE at most ``criterion``: a run that stays learned."""
    return all(x <= criterion for f, x in zip(frames, rmse, strict=True)
               if from_half(f, frames[-1]))


def summarize(curves: dict[str, tuple[list[int], list[float]]],
              robust: dict[str, dict[str, list[float]]] | None = None,
              criterion: float = CRITERION) -> dict[str, str]:
    """``name: value`` figures of saved runs, seeds grouped (:func:`group_by_seed`).

    Per set-up, medians over its seeds: final RMSE, the worst RMSE of the last
    :data:`WORST_LAST` checkpoints, mean RMSE over the trained checkpoints (frame > 0; the area
    under the curve, less sensitive to one checkpoint's flip) and frames to the first checkpoint
    below 1 ("none" if at least half the seeds never get there); the number of seeds whose final
    RMSE is at most ``criterion``, and whose every checkpoint from half the run on is. Where
    ``robust[label]`` gives the per-checkpoint ``median_abs`` and ``within_1``, also their final
    values' medians. With exactly two set-ups, seed by seed over the seeds they share: which
    reaches below 1 first (the paper's "learns faster"), at the same checkpoint, or neither ever.
    """
    groups = group_by_seed(list(curves))
    robust = robust or {}
    out: dict[str, str] = {}
    for group, labels in groups.items():
        runs = [curves[label] for label in labels]
        below = float(np.median([first_below_1(*run) for run in runs]))
        out[f"{group}_seeds"] = str(len(labels))
        out[f"{group}_rmse_final_median"] = f"{np.median([r[-1] for _, r in runs]):.4f}"
        worst = [max(r[-WORST_LAST:]) for _, r in runs]
        out[f"{group}_rmse_worst_last_{WORST_LAST}_median"] = f"{np.median(worst):.4f}"
        trained = [np.mean([r for f, r in zip(*run) if f > 0] or run[1]) for run in runs]
        out[f"{group}_rmse_mean_median"] = f"{np.median(trained):.4f}"
        out[f"{group}_frames_to_rmse_below_1_median"] = frames_or_none(below)
        final_ok = sum(r[-1] <= criterion for _, r in runs)
        late_ok = sum(stays_at_most(fr, r, criterion) for fr, r in runs)
        out[f"{group}_seeds_final_at_most_{criterion:g}"] = f"{final_ok}/{len(runs)}"
        out[f"{group}_seeds_second_half_at_most_{criterion:g}"] = f"{late_ok}/{len(runs)}"
        for name in ROBUST_COLUMNS:
            finals = [robust[label][name][-1] for label in labels
                      if name in robust.get(label, {})]
            if finals:
                out[f"{group}_final_{name}_median"] = f"{np.median(finals):.4f}"
    if len(groups) == 2:
        (a, a_labels), (b, b_labels) = groups.items()
        a_by_seed, b_by_seed = _by_seed(a_labels), _by_seed(b_labels)
        shared = sorted(a_by_seed.keys() & b_by_seed.keys(), key=int)
        firsts = [(first_below_1(*curves[a_by_seed[s]]), first_below_1(*curves[b_by_seed[s]]))
                  for s in shared]
        out["paired_seeds"] = str(len(shared))
        out[f"{a}_below_1_first"] = str(sum(x < y for x, y in firsts))
        out[f"{b}_below_1_first"] = str(sum(y < x for x, y in firsts))
        out["below_1_same_checkpoint"] = str(sum(x == y < math.inf for x, y in firsts))
        out["below_1_neither"] = str(sum(x == y == math.inf for x, y in firsts))
    return out


def compare(paths: list[Path], out: Path) -> int:
    """Overlay saved learning curves (``--compare``) and print :func:`summarize`'s figures."""
    curves, robust, units = {}, {}, set()
    for path in paths:
        frames, rmse, unit, extra = read_curve_robust(path)
        label = path.stem.removeprefix("learning_curve_")
        curves[label], robust[label] = (frames, rmse), extra
        units.add(unit)
    if len(units) != 1:
        raise ValueError(f"expected curves in one unit, got {sorted(units)}")
    out.parent.mkdir(parents=True, exist_ok=True)
    plot_curves(out, curves, units.pop(), f"{len(curves)} learning curves")
    for name, value in summarize(curves, robust).items():
        print(f"{name}: {value}")
    print(f"curves: {out}", file=sys.stderr)
    return 0


def run_summary(name: str, *, frames: int, saccades: str, env: str, seed: int, wall: float,
                unit: str, curve: dict[int, float]) -> dict:
    """The keys every run's ``summary.json`` starts with (graph and in-process runs alike):
    the run, its budget and set-up, wall time, and the learning curve {frame: RMSE}."""
    return {
        "run": name,
        "frames": frames,
        "saccades": saccades,
        "env": env,
        "seed": seed,
        "wall_seconds": round(wall, 1),
        "frames_per_second": round(frames / wall, 1),
        "rmse_unit": unit,
        "rmse_before": curve[min(curve)],
        "rmse_after": curve[frames],
        "rmse_curve": {str(k): v for k, v in curve.items()},
    }
