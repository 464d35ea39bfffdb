"""The measures behind the figures, on arrays: vergence demand and Eq. 25's disparity difference
(Fig. 11), fixation spans and E_avg decrease (Fig. 12), V-curves and their Eq. 24 fit (Figs. 8-9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from aec_nodes.evaluation.config import EvaluationError

if TYPE_CHECKING:
    from aec_nodes.evaluation.streams import Streams

__all__ = [
    "VFit",
    "disparity_difference",
    "fit_v_curve",
    "fixation_decrease",
    "fixation_spans",
    "running_mean",
    "v_curve",
    "v_shape",
    "vergence_demand",
]


def vergence_demand(
    depth: np.ndarray, K: np.ndarray, baseline: float, left_yaw: float = 0.0
) -> np.ndarray:
    """Vergence angle (deg) that would fixate each pixel's scene point; a disparity map.

    The difference of two pixels' demands is their relative disparity, which is what Eq. 25
    compares. Left eye at the origin of its optical frame (x right, y down, z forward); the right
    eye sits ``baseline`` away along the head's baseline, which the left eye's pan
    (``sim_head.kinematics``: version + vergence / 2, right positive) turns within that frame;
    tilt turns about the baseline and so does not matter.

    Parameters
    ----------
    depth : (H, W) z-depth of the left eye in metres (inf/NaN/<=0 where there is nothing).
    K : (3, 3) left intrinsics.

    Returns
    -------
    (H, W) float64 degrees, NaN where the depth is invalid.
    """
    z = np.asarray(depth, dtype=np.float64)
    h, w = z.shape
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    x = (u - K[0, 2]) / K[0, 0] * z
    y = (v - K[1, 2]) / K[1, 1] * z
    # turning the eye right brings the head's right (where the right eye sits) forward
    right = np.array([baseline * math.cos(left_yaw), 0.0, baseline * math.sin(left_yaw)])
    px, py, pz = x - right[0], y - right[1], z - right[2]
    dot = x * px + y * py + z * pz
    norms = np.sqrt((x * x + y * y + z * z) * (px * px + py * py + pz * pz))
    with np.errstate(invalid="ignore", divide="ignore"):
        angle = np.degrees(np.arccos(np.clip(dot / norms, -1.0, 1.0)))
    angle[~(np.isfinite(z) & (z > 0))] = np.nan
    return angle


def disparity_difference(
    saliency: np.ndarray, disparity: np.ndarray, current: tuple[int, int]
) -> tuple[float, float]:
    """Eq. 25's inner sum for one current fixation j: (E_S|D_i - D_j|, E_uniform|D_i - D_j|).

    p(i|j) = S(i) / sum_k S(k) (Eq. 26, no IOR); the uniform map is the random policy. Pixels
    without a valid disparity are left out of both sums.
    """
    s = np.asarray(saliency, dtype=np.float64)
    d = np.asarray(disparity, dtype=np.float64)
    if s.shape != d.shape:
        raise ValueError(f"expected saliency and disparity of equal shape, got {s.shape} and {d.shape}")
    dj = d[current]
    valid = np.isfinite(d) & np.isfinite(s)
    if not np.isfinite(dj) or not valid.any():
        return math.nan, math.nan
    diff = np.abs(d[valid] - dj)
    weights = np.clip(s[valid], 0.0, None)
    total = weights.sum()
    policy = float((diff * weights).sum() / total) if total > 0 else math.nan
    return policy, float(diff.mean())


def fixation_spans(streams: Streams) -> tuple[np.ndarray, np.ndarray]:
    """(start, end) frames of every complete fixation, from the ``/aec/fixation`` stamps.

    A fixation message stamped k ends the fixation whose last frame is k; the next starts at
    k + 1. The first fixation starts at the first recorded reward frame. The fixation still
    running when the recording stopped is left out (its end is unknown).
    """
    ends = streams.fixation_frames
    if streams.reward_frames.size == 0 or ends.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    first = int(streams.reward_frames[0])
    ends = ends[ends >= first]
    starts = np.concatenate([[first], ends[:-1] + 1]).astype(np.int64)
    return starts, ends.astype(np.int64)


def running_mean(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` values (fewer at the start), NaNs ignored."""
    v = np.asarray(x, dtype=np.float64)
    ok = np.isfinite(v)
    csum = np.concatenate([[0.0], np.cumsum(np.where(ok, v, 0.0))])
    ccount = np.concatenate([[0], np.cumsum(ok)])
    idx = np.arange(1, v.size + 1)
    lo = np.maximum(0, idx - window)
    n = ccount[idx] - ccount[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (csum[idx] - csum[lo]) / np.maximum(n, 1), np.nan)


def fixation_decrease(
    frames: np.ndarray, e_avg: np.ndarray, starts: np.ndarray, ends: np.ndarray
) -> np.ndarray:
    """Normalised decrease of E_avg over each fixation, (E_start - E_end) / E_start (Fig. 12).

    NaN for a fixation whose first or last frame has no reward message.
    """
    lookup = dict(zip(np.asarray(frames).tolist(), np.asarray(e_avg, np.float64).tolist()))
    out = np.full(len(starts), np.nan)
    for i, (s, e) in enumerate(zip(np.asarray(starts).tolist(), np.asarray(ends).tolist())):
        if s in lookup and e in lookup and lookup[s] != 0:
            out[i] = (lookup[s] - lookup[e]) / lookup[s]
    return out


def v_shape(d: np.ndarray, a: float, mu: float, b: float, c: float) -> np.ndarray:
    """Eq. 24: c - a exp(-|d - mu| / b)."""
    return c - a * np.exp(-np.abs(np.asarray(d, dtype=np.float64) - mu) / b)


@dataclass(frozen=True)
class VFit:
    """Eq. 24's parameters; ``slope`` = a / b, the sharpness of the "V" (Fig. 9C)."""

    a: float
    mu: float
    b: float
    c: float

    @property
    def slope(self) -> float:
        return self.a / self.b


def v_curve(
    disparity: np.ndarray, e_avg: np.ndarray, *, bin_width: float, max_disparity: float,
    min_count: int = 1,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Mean E_avg per disparity bin: (centres, means, counts), only bins with >= min_count frames."""
    d = np.asarray(disparity, dtype=np.float64)
    e = np.asarray(e_avg, dtype=np.float64)
    n_half = int(math.ceil(max_disparity / bin_width - 0.5))
    edges = (np.arange(-n_half, n_half + 2) - 0.5) * bin_width
    keep = np.isfinite(d) & np.isfinite(e) & (d >= edges[0]) & (d < edges[-1])
    idx = np.digitize(d[keep], edges) - 1
    counts = np.bincount(idx, minlength=len(edges) - 1)
    sums = np.bincount(idx, weights=e[keep], minlength=len(edges) - 1)
    centres = 0.5 * (edges[:-1] + edges[1:])
    ok = counts >= min_count
    return centres[ok], sums[ok] / counts[ok], counts[ok]


def fit_v_curve(
    d: np.ndarray, e: np.ndarray, weights: np.ndarray | None = None, *, min_b: float | None = None
) -> VFit:
    """Least-squares fit of Eq. 24 to (disparity, E_avg) points with ``scipy.optimize.curve_fit``.

    ``weights`` (e.g. frames per bin) weight the points; ``min_b`` bounds the V's width from below
    (binned data cannot resolve a V narrower than a bin, and a spike through one bin would give a
    meaningless slope a/b). Default: 1e-3 of the disparity span.

    Raises
    ------
    EvaluationError
        Fewer than 5 points or the fit does not converge.
    """
    from scipy.optimize import curve_fit

    x = np.asarray(d, dtype=np.float64)
    y = np.asarray(e, dtype=np.float64)
    if x.size < 5:
        raise EvaluationError(f"a V-curve fit needs at least 5 disparity bins, got {x.size}")
    span = float(x.max() - x.min()) or 1.0
    c0, depth = float(y.max()), float(y.max() - y.min()) or 1e-3
    p0 = (depth, float(x[np.argmin(y)]), span / 4.0, c0)
    sigma = None if weights is None else 1.0 / np.sqrt(np.maximum(weights, 1e-12))
    b_lo = 1e-3 * span if min_b is None else float(min_b)
    p0 = (p0[0], p0[1], max(p0[2], 2 * b_lo), p0[3])
    lower = [0.0, float(x.min()), b_lo, -np.inf]
    upper = [np.inf, float(x.max()), max(10 * span, 4 * b_lo), np.inf]
    bounds = (lower, upper)
    try:
        popt, _ = curve_fit(v_shape, x, y, p0=p0, sigma=sigma, bounds=bounds, maxfev=20000)
    except (RuntimeError, ValueError) as err:
        raise EvaluationError(f"V-curve fit did not converge: {err}") from err
    return VFit(*map(float, popt))
