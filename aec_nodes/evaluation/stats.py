"""Statistics of a sweep: learning-curve figures per run, their spread over seeds, paired tests.

Per run (one learning curve: RMSE at equally spaced checkpoints):

- :func:`frames_to_criterion`: the first checkpoint from which the RMSE *stays* at most the
  criterion (1 deg or 1 px) to the end of the run. A run that never settles is censored: it
  counts as one checkpoint interval past its last frame (:data:`CENSORED` says so), which keeps
  the rank order (a run that never settles is slower than any that does) for the rank tests.
- :func:`curve_area`: the area under the learning curve over the trained checkpoints, divided
  by the frames it spans (a mean RMSE, in the rig's unit; less sensitive to one checkpoint's flip
  than the final value).
- the final RMSE.

Over seeds, :func:`describe` gives the median and a bootstrap 95 % confidence interval of the
median (``scipy.stats.bootstrap``, percentile method, fixed seed). Between policies,
:func:`paired_test` pairs runs by seed and applies the Wilcoxon signed-rank test
(``scipy.stats.wilcoxon``, two-sided). No statistic is written by hand here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = [
    "CRITERION", "CENSORED", "PAIRED_COMPARISONS", "RunFigures", "Spread", "PairedTest",
    "frames_to_criterion", "curve_area", "run_figures", "describe", "paired_test",
]

CRITERION = 1.0  # 1 deg (head) or 1 px (pairs)
# frames_to_criterion of a run that never settles: its last frame plus one checkpoint interval
CENSORED = "one checkpoint interval past the last frame"
# The paper's comparisons (Fig. 5): (policy, baseline).
PAIRED_COMPARISONS = (("lbaim", "random"), ("gbaim", "random"), ("lbaim", "gbaim"),
                      ("aim", "random"))
BOOTSTRAP_RESAMPLES = 9999
BOOTSTRAP_SEED = 0


def _curve(frames: Sequence[float], rmse: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    f = np.asarray(frames, dtype=np.float64)
    r = np.asarray(rmse, dtype=np.float64)
    if f.ndim != 1 or f.shape != r.shape or f.size < 2:
        raise ValueError(f"expected two equal 1-D sequences of at least 2 checkpoints, got "
                         f"{f.shape} and {r.shape}")
    if np.any(np.diff(f) <= 0):
        raise ValueError(f"expected increasing checkpoint frames, got {f.tolist()}")
    if not np.all(np.isfinite(r)):
        raise ValueError(f"expected finite RMSE values, got {r.tolist()}")
    return f, r


def frames_to_criterion(frames: Sequence[float], rmse: Sequence[float],
                        criterion: float = CRITERION) -> tuple[float, bool]:
    """(frames, reached): the first checkpoint from which every later RMSE is at most
    ``criterion``; when the last checkpoint is above it, (last frame + last interval, False)."""
    f, r = _curve(frames, rmse)
    above = np.flatnonzero(r > criterion)
    if above.size == 0:
        return float(f[0]), True
    last_above = int(above[-1])
    if last_above == f.size - 1:
        return float(f[-1] + (f[-1] - f[-2])), False
    return float(f[last_above + 1]), True


def curve_area(frames: Sequence[float], rmse: Sequence[float]) -> float:
    """Trapezoidal area under the curve from the first trained checkpoint (frame > 0) on,
    divided by the frames it spans: the curve's mean RMSE over training (with one trained
    checkpoint, its RMSE)."""
    f, r = _curve(frames, rmse)
    keep = f > 0
    if keep.sum() == 0:
        raise ValueError(f"expected a trained checkpoint (frame > 0), got {f.tolist()}")
    f, r = f[keep], r[keep]
    if f.size == 1:
        return float(r[0])
    return float(np.trapezoid(r, f) / (f[-1] - f[0]))


@dataclass(frozen=True)
class RunFigures:
    """The three figures of one run."""

    frames_to_criterion: float
    reached: bool
    area: float
    final: float


def run_figures(frames: Sequence[float], rmse: Sequence[float],
                criterion: float = CRITERION) -> RunFigures:
    """:func:`frames_to_criterion`, :func:`curve_area` and the final RMSE of one curve."""
    ftc, reached = frames_to_criterion(frames, rmse, criterion)
    return RunFigures(ftc, reached, curve_area(frames, rmse), float(np.asarray(rmse)[-1]))


@dataclass(frozen=True)
class Spread:
    """Median over seeds and its bootstrap 95 % CI (low == high == median for one value or
    identical values, where there is no spread to resample)."""

    n: int
    median: float
    low: float
    high: float


def describe(values: Sequence[float]) -> Spread:
    """Median and percentile-bootstrap 95 % CI of the median of ``values`` (one per seed)."""
    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1 or x.size == 0 or not np.all(np.isfinite(x)):
        raise ValueError(f"expected a non-empty 1-D sequence of finite values, got {values!r}")
    med = float(np.median(x))
    if x.size < 2 or np.all(x == x[0]):
        return Spread(int(x.size), med, med, med)
    res = stats.bootstrap((x,), np.median, n_resamples=BOOTSTRAP_RESAMPLES,
                          confidence_level=0.95, method="percentile",
                          rng=np.random.default_rng(BOOTSTRAP_SEED))
    ci = res.confidence_interval
    return Spread(int(x.size), med, float(ci.low), float(ci.high))


@dataclass(frozen=True)
class PairedTest:
    """A paired comparison over the seeds both policies ran: ``a`` minus ``b``.

    wins_a, wins_b : seeds where ``a``'s (``b``'s) value is the lower one.
    statistic, p_value : ``scipy.stats.wilcoxon`` (two-sided); NaN when every difference is 0
        (no test possible).
    p_a_lower, p_a_higher : the one-sided tests (``alternative="less"`` / ``"greater"``): the
        direction of an effect, which neither the two-sided p nor the median difference gives.
    """

    a: str
    b: str
    n: int
    median_difference: float
    wins_a: int
    wins_b: int
    statistic: float
    p_value: float
    p_a_lower: float
    p_a_higher: float


def paired_test(a: str, b: str, values_a: Mapping[int, float],
                values_b: Mapping[int, float]) -> PairedTest:
    """Wilcoxon signed-rank test of ``a`` against ``b`` on the seeds both have."""
    seeds = sorted(values_a.keys() & values_b.keys())
    if len(seeds) < 2:
        raise ValueError(f"expected at least 2 seeds shared by {a!r} and {b!r}, got {seeds}")
    x = np.array([values_a[s] for s in seeds], dtype=np.float64)
    y = np.array([values_b[s] for s in seeds], dtype=np.float64)
    d = x - y
    if np.all(d == 0):
        statistic = p = lower = higher = math.nan
    else:
        res = stats.wilcoxon(x, y, alternative="two-sided")
        statistic, p = float(res.statistic), float(res.pvalue)
        lower = float(stats.wilcoxon(x, y, alternative="less").pvalue)
        higher = float(stats.wilcoxon(x, y, alternative="greater").pvalue)
    return PairedTest(a, b, len(seeds), float(np.median(d)), int(np.sum(d < 0)),
                      int(np.sum(d > 0)), statistic, p, lower, higher)
