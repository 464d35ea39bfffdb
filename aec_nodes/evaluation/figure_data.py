"""A figure's numbers (:class:`FigureData`, written as CSV + JSON) and the figures computed from a
bag's streams alone: Figs. 7, 8-9, 11 (recorded depth), 12 and the training overview.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aec_nodes.evaluation.config import EvalConfig, EvaluationError
from aec_nodes.evaluation.metrics import (
    fit_v_curve,
    fixation_decrease,
    fixation_spans,
    running_mean,
    v_curve,
)
from aec_nodes.evaluation.streams import Streams

__all__ = [
    "FigureData",
    "fig7_entropy",
    "fig8_9_v_curves",
    "fig11_disparity_difference",
    "fig12_fixation_decrease",
    "to_jsonable",
    "training_curve",
]


@dataclass
class FigureData:
    """One figure's numbers: ``series`` (name -> 1-d arrays, written as CSV), ``values`` (JSON).

    ``skipped`` holds the reason when the run lacks what the figure needs; the report says so.
    """

    key: str
    title: str
    caption: str
    series: dict[str, np.ndarray] = field(default_factory=dict)
    values: dict[str, Any] = field(default_factory=dict)
    skipped: str | None = None

    def write(self, out: Path) -> list[Path]:
        """``<key>.csv`` (columns of equal length; other lengths in ``<key>_<i>.csv``), ``<key>.json``."""
        written = []
        groups: dict[int, dict[str, np.ndarray]] = {}
        for name, arr in self.series.items():
            groups.setdefault(len(arr), {})[name] = np.asarray(arr)
        for i, (_, cols) in enumerate(sorted(groups.items(), key=lambda kv: -kv[0])):
            path = Path(out) / (f"{self.key}.csv" if i == 0 else f"{self.key}_{i}.csv")
            names = list(cols)
            table = np.column_stack([cols[n].astype(np.float64) for n in names])
            np.savetxt(path, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
            written.append(path)
        meta = {"key": self.key, "title": self.title, "caption": self.caption,
                "skipped": self.skipped, "values": to_jsonable(self.values)}  # fmt: skip
        path = Path(out) / f"{self.key}.json"
        path.write_text(json.dumps(meta, indent=2) + "\n")
        written.append(path)
        return written

    @classmethod
    def read(cls, out: Path, key: str) -> FigureData:
        """Load what :meth:`write` wrote (comparison reports need no re-evaluation)."""
        path = Path(out) / f"{key}.json"
        try:
            meta = json.loads(path.read_text())
        except (OSError, ValueError) as err:
            raise EvaluationError(f"{path}: cannot read figure data ({err})") from err
        fig = cls(key, meta["title"], meta["caption"], values=meta["values"] or {},
                  skipped=meta["skipped"])  # fmt: skip
        for csv in sorted(Path(out).glob(f"{key}*.csv")):
            if csv.stem != key and not re.fullmatch(rf"{re.escape(key)}_\d+", csv.stem):
                continue
            names = csv.read_text().splitlines()[0].split(",")
            table = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
            for i, name in enumerate(names):
                fig.series[name] = table[:, i] if table.shape[0] else np.zeros(0)
        return fig


def to_jsonable(x: Any) -> Any:
    """``x`` with numpy arrays/scalars as lists/numbers and non-finite floats as None."""
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, np.generic):
        return to_jsonable(x.item())
    if isinstance(x, Path):
        return str(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def fig7_entropy(streams: Streams, cfg: EvalConfig) -> FigureData:
    """Fig. 7: entropy of the central windows at every fixation start; the median."""
    fig = FigureData(
        "fig7_entropy", "Entropy at chosen fixations (Fig. 7)",
        f"Entropy (Eq. 22) of the central {cfg.entropy_window}x{cfg.entropy_window} windows of both "
        "eyes at the first frame of each fixation, averaged over the eyes (box: quartiles, bar: "
        "median).",
    )  # fmt: skip
    starts, _ = fixation_spans(streams)
    if starts.size == 0 and streams.reward_frames.size:
        starts = streams.reward_frames[:1]
    lookup = dict(zip(streams.entropy_frames.tolist(), streams.entropy.tolist()))
    hit = [(i, lookup[s]) for i, s in enumerate(starts.tolist()) if s in lookup]
    if not hit:
        fig.skipped = "no eye images recorded at fixation starts"
        return fig
    idx = np.array([i for i, _ in hit])
    ent = np.array([e for _, e in hit])
    fig.series = {"fixation": idx.astype(np.float64), "start_frame": starts[idx].astype(np.float64),
                  "entropy_bits": ent}  # fmt: skip
    fig.values = {"median_entropy_bits": float(np.median(ent)), "n_fixations": int(ent.size)}
    return fig


def fig8_9_v_curves(streams: Streams, cfg: EvalConfig, unit: str = "deg") -> FigureData:
    """Figs. 8-9: binned E_avg vs retinal disparity per training segment, Eq. 24 fits, a/b."""
    fig = FigureData(
        "fig8_9_vcurve", "Reconstruction error vs retinal disparity (Figs. 8-9)",
        "Mean E_avg per disparity bin (retinal disparity = ground-truth vergence error) for each "
        "training segment, with the fit c - a exp(-|d - mu|/b) (Eq. 24); right: slope a/b per "
        "segment.",
    )  # fmt: skip
    common, ri, vi = np.intersect1d(streams.reward_frames, streams.verg_frames, return_indices=True)
    if common.size == 0:
        fig.skipped = "no frames with both /aec/reward and vergence ground truth"
        return fig
    scale = 180.0 / math.pi if unit == "deg" else 1.0
    d = streams.vergence_error[vi] * scale
    e = streams.e_avg[ri].astype(np.float64)
    finite = np.isfinite(d)
    if not finite.any():
        fig.skipped = "no finite vergence errors"
        return fig
    d_max = cfg.max_disparity or max(float(np.percentile(np.abs(d[finite]), 95)), 1e-3)
    width = cfg.bin_width or d_max / 15.0
    segments = np.array_split(np.arange(common.size), min(cfg.n_segments, common.size))
    fits: list[dict[str, Any]] = []
    for k, seg in enumerate(segments):
        centres, means, counts = v_curve(d[seg], e[seg], bin_width=width, max_disparity=d_max,
                                         min_count=cfg.min_bin_count)  # fmt: skip
        fig.series[f"seg{k}_disparity_{unit}"] = centres
        fig.series[f"seg{k}_e_avg"] = means
        fig.series[f"seg{k}_count"] = counts.astype(np.float64)
        entry: dict[str, Any] = {"segment": k, "start_frame": int(common[seg[0]]),
                                 "end_frame": int(common[seg[-1]])}  # fmt: skip
        try:
            fit = fit_v_curve(centres, means, counts, min_b=width)
            entry.update(a=fit.a, mu=fit.mu, b=fit.b, c=fit.c, slope=fit.slope)
        except EvaluationError as err:
            entry["fit_error"] = str(err)
        fits.append(entry)
    fig.values = {"unit": unit, "segments": fits, "final_slope": fits[-1].get("slope"),
                  "bin_width": width, "max_disparity": d_max}  # fmt: skip
    return fig


def fig11_disparity_difference(streams: Streams) -> FigureData:
    """Fig. 11: expected |disparity difference| to the next fixation, normalised by random."""
    fig = FigureData(
        "fig11_disparity_difference", "Disparity difference between fixations (Fig. 11)",
        "Expected |D_next - D_current| (Eq. 25) under the recorded saliency maps (p = S / sum S, "
        "no IOR), divided by the same expectation under a uniform map (random saccades) on the "
        "same images; D = vergence demand from the recorded left depth. Running ratio over maps.",
    )  # fmt: skip
    ok = np.isfinite(streams.dd_policy) & np.isfinite(streams.dd_random)
    if not ok.any():
        fig.skipped = ("needs /aec/saliency_map with /head/left/depth of the same frames "
                       "(start the head with publish_depth:=true) and /head/left/camera_info")  # fmt: skip
        return fig
    pol, rnd = streams.dd_policy[ok], streams.dd_random[ok]
    cum = np.cumsum(pol) / np.maximum(np.cumsum(rnd), 1e-300)
    fig.series = {"frame": streams.dd_frames[ok].astype(np.float64), "dd_policy_deg": pol,
                  "dd_random_deg": rnd, "running_normalised": cum}  # fmt: skip
    fig.values = {"normalised_dd": float(pol.mean() / rnd.mean()) if rnd.mean() > 0 else None,
                  "dd_policy_deg": float(pol.mean()), "dd_random_deg": float(rnd.mean()),
                  "n_maps": int(pol.size), "source": "recorded"}  # fmt: skip
    return fig


def fig12_fixation_decrease(streams: Streams, cfg: EvalConfig) -> FigureData:
    """Fig. 12: normalised decrease of E_avg within each fixation, running mean over fixations."""
    starts, ends = fixation_spans(streams)
    window = max(1, min(cfg.running_window, starts.size))
    fig = FigureData(
        "fig12_fixation_decrease", "Decrease of E_avg within a fixation (Fig. 12)",
        "(E_avg at the first frame - E_avg at the last frame) / E_avg at the first frame of each "
        f"fixation; line: running mean over {window} fixations (paper: 3000).",
    )  # fmt: skip
    if starts.size == 0:
        fig.skipped = "no /aec/fixation messages (fixation boundaries unknown)"
        return fig
    dec = fixation_decrease(streams.reward_frames, streams.e_avg, starts, ends)
    run = running_mean(dec, window)
    fig.series = {"fixation": np.arange(dec.size, dtype=np.float64),
                  "start_frame": starts.astype(np.float64), "end_frame": ends.astype(np.float64),
                  "normalised_decrease": dec, "running_mean": run}  # fmt: skip
    finite = np.isfinite(dec)
    fig.values = {"window": window, "n_fixations": int(dec.size),
                  "final_running_mean": float(run[-1]),
                  "mean_decrease": float(dec[finite].mean()) if finite.any() else None}  # fmt: skip
    return fig


def training_curve(streams: Streams) -> FigureData:
    """Reward and |vergence error| over training (not a paper figure; the run at a glance)."""
    fig = FigureData("training", "Training at a glance",
                     "E_avg per frame and |vergence error| per frame (running means over 2% of "
                     "the run).")  # fmt: skip
    if streams.reward_frames.size == 0:
        fig.skipped = "no /aec/reward messages"
        return fig
    fig.series = {"frame": streams.reward_frames.astype(np.float64), "e_avg": streams.e_avg}
    if streams.verg_frames.size:
        fig.series["verg_frame"] = streams.verg_frames.astype(np.float64)
        fig.series["abs_vergence_error_deg"] = np.degrees(np.abs(streams.vergence_error))
    fig.values = {"frames": int(streams.reward_frames.size), "topics": streams.topics,
                  "scenes": len(streams.scenes)}  # fmt: skip
    return fig
