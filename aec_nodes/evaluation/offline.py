"""A recorded run (bag + checkpoints) -> the numbers behind the paper's figures (no rclpy, no plots).

One pass over the bag (:func:`read_streams`) keeps only per-frame scalars and per-map summaries,
never all images, so a 300k-frame run fits in memory. The figure functions then work on those
arrays; Figs. 4-6 load checkpoints and, for Figs. 5-6, drive the simulator in-process (allowed for
the evaluation, never for nodes).

Where each figure's numbers come from (README topic table for the layouts):

- Fig. 7: entropy (Eq. 22, 256 grey levels, log2) of the central ``window`` x ``window`` pixels of
  both eyes at the first frame of every fixation, averaged over the eyes; median over fixations.
  Fixation starts are frame 0 and the frame after each ``/aec/fixation`` stamp.
- Figs. 8-9: E_avg = -``/aec/reward[0]`` per frame against the retinal disparity of that frame,
  taken as the ground-truth vergence error (``/head/joint_states`` minus
  ``/head/ground_truth/joint_states``, ``eyes_vergence``, in degrees): at the fixation point the
  retinal disparity equals the vergence error. Binned means per training segment, fitted with
  Eq. 24 ``c - a exp(-|d - mu| / b)`` (scipy ``curve_fit``); the slope a/b over training.
- Fig. 11 (Eq. 25-26): for every recorded ``/aec/saliency_map`` (computed while fixating the image
  centre) and the ``/head/left/depth`` of the same frame (the head's ``publish_depth``), the
  expected |D_i - D_j| under p(i|j) = S(i) / sum S, with D the vergence demand of each pixel (the
  angle between the rays from the two eye centres to the pixel's scene point, from z-depth, the
  left ``camera_info`` K, the baseline and the left eye's yaw) and j the image centre. Normalised by
  the same expectation under the uniform map, i.e. the random policy on the same images.
- Fig. 12: per fixation, (E_start - E_end) / E_start from ``/aec/reward`` at its first and last
  frame, and the trailing running mean over ``running_window`` fixations (paper: 3000).
- Fig. 4: :func:`aec_nodes.evaluation.fig4.fig4_curve` with the final encoder checkpoint's coarse
  bases, on the centre windows of the rendered Tsukuba-like test pairs (as the benchmark).
- Fig. 5: :mod:`aec_nodes.vergence_eval` on every checkpoint pair (encoder + vergence policy).
- Fig. 6: the final checkpoint's greedy action probabilities vs. input disparity on the test
  protocol's rig.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from aec_nodes.bagio import BagError, BagReader
from aec_nodes.checkpoints import Checkpoint, agent_from_parts, find_checkpoints
from aec_nodes.stereo_rig import StereoRig
from aec_nodes.vergence_eval import EVAL_SEED
from sim_head.textures import window_entropy
from aec_wire import topics

__all__ = [
    "Checkpoint",
    "EvalConfig",
    "EvaluationError",
    "FigureData",
    "RunEvaluation",
    "RunPaths",
    "Streams",
    "VFit",
    "decode_image",
    "disparity_difference",
    "evaluate_run",
    "fig4_cc",
    "fig5_rmse",
    "fig6_policy",
    "fig7_entropy",
    "fig8_9_v_curves",
    "fig11_disparity_difference",
    "fig11_in_process",
    "fig12_fixation_decrease",
    "find_checkpoints",
    "fit_v_curve",
    "fixation_decrease",
    "fixation_spans",
    "to_jsonable",
    "policy_samples",
    "read_streams",
    "resolve_run",
    "running_mean",
    "training_curve",
    "v_curve",
    "v_shape",
    "vergence_demand",
    "window_entropy",
]

FRAME_PERIOD_NS = 40_000_000
T_LEFT, T_RIGHT = topics.image_raw("left"), topics.image_raw("right")
T_JOINTS, T_TRUTH = topics.JOINT_STATES, topics.GROUND_TRUTH_JOINT_STATES
T_REWARD, T_FIXATION, T_SALIENCY = topics.REWARD, topics.FIXATION, topics.SALIENCY_MAP
T_DEPTH, T_INFO, T_SCENE = topics.depth("left"), topics.camera_info("left"), topics.SCENE
TOPICS = (T_LEFT, T_RIGHT, T_JOINTS, T_TRUTH, T_REWARD, T_FIXATION, T_SALIENCY, T_DEPTH, T_INFO,
          T_SCENE)  # fmt: skip


class EvaluationError(Exception):
    """A run cannot be evaluated; the message is one line meant for a user."""


@dataclass(frozen=True)
class EvalConfig:
    """Settings of the offline evaluation.

    Parameters
    ----------
    frame_period_ns : simulated time per frame (stamps name frames, README).
    entropy_window : side of the central window of Fig. 7 (paper: 55, the fine scale).
    n_segments : training segments of Figs. 8-9 (one V-curve fit each).
    bin_width : disparity bin of the V-curves, in the rig's unit (deg for the head); None =
        max_disparity / 15.
    max_disparity : V-curves use |d| <= this (rig unit); None = the 95th percentile of |d| over
        the run (an untrained policy's errors reach tens of degrees, a trained one's stay small).
    min_bin_count : a bin needs this many frames to enter the fit.
    running_window : fixations in Fig. 12's running mean (paper: 3000; capped to the run).
    baseline_m : eye baseline for Fig. 11's vergence demand (SPEC 4: 68 mm).
    fig4_scenes, fig4_draws : scenes and random subsets per k of Fig. 4's CC estimate.
    fig5_conditions : Fig. 5 test conditions per checkpoint (None = the full protocol).
    fig11_scenes, fig11_fixations : held-out scenes x fixations of the in-process Fig. 11 (used
        when the run recorded no depth; the paper: 200 x 10).
    eval_seed : seed of the test conditions (identical at every checkpoint) and of Figs. 4, 11.
    """

    frame_period_ns: int = FRAME_PERIOD_NS
    entropy_window: int = 55
    n_segments: int = 5
    bin_width: float | None = None
    max_disparity: float | None = None
    min_bin_count: int = 3
    running_window: int = 3000
    baseline_m: float = 0.068
    fig4_scenes: int = 6
    fig4_draws: int = 5
    fig5_conditions: int | None = None
    fig11_scenes: int = 20
    fig11_fixations: int = 10
    eval_seed: int = EVAL_SEED

    def __post_init__(self) -> None:
        checks = {
            "frame_period_ns": self.frame_period_ns > 0,
            "entropy_window": self.entropy_window >= 1,
            "n_segments": self.n_segments >= 1,
            "bin_width": self.bin_width is None or self.bin_width > 0,
            "max_disparity": self.max_disparity is None or self.max_disparity > 0,
            "min_bin_count": self.min_bin_count >= 1,
            "running_window": self.running_window >= 1,
            "baseline_m": self.baseline_m > 0,
            "fig4_scenes": self.fig4_scenes >= 1,
            "fig4_draws": self.fig4_draws >= 2,
            "fig5_conditions": self.fig5_conditions is None or self.fig5_conditions >= 1,
            "fig11_scenes": self.fig11_scenes >= 1,
            "fig11_fixations": self.fig11_fixations >= 1,
        }
        for name, ok in checks.items():
            if not ok:
                msg = f"EvalConfig.{name} is out of range, got {getattr(self, name)!r}"
                raise ValueError(msg)


# ----------------------------------------------------------------------------- decoding


def stamp_frame(stamp: Any, period_ns: int = FRAME_PERIOD_NS) -> int:
    """Frame index of a decoded ``builtin_interfaces/Time`` (nearest frame of the grid)."""
    return int(round((int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)) / period_ns))


def decode_image(msg: Any) -> np.ndarray:
    """A decoded (rosbags) ``sensor_msgs/Image`` as an ndarray view: mono8 -> uint8, 32FC1 -> float32.

    Raises
    ------
    EvaluationError
        For another encoding or a buffer that does not match height x step.
    """
    dtypes = {"mono8": np.dtype(np.uint8), "32FC1": np.dtype(np.float32)}
    if msg.encoding not in dtypes:
        raise EvaluationError(f"expected a mono8 or 32FC1 image, got encoding {msg.encoding!r}")
    dtype = dtypes[msg.encoding].newbyteorder(">" if msg.is_bigendian else "<")
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if step < w * dtype.itemsize or data.size != h * step:
        msg_ = f"expected {h} x {step} image bytes for width {w}, got {data.size}"
        raise EvaluationError(msg_)
    rows = data.reshape(h, step)[:, : w * dtype.itemsize]
    return np.ascontiguousarray(rows).view(dtype).reshape(h, w).astype(dtypes[msg.encoding])


def _joint(msg: Any, name: str) -> float | None:
    names = list(msg.name)
    if name not in names:
        return None
    i = names.index(name)
    return float(msg.position[i]) if i < len(msg.position) else None


# ----------------------------------------------------------------------------- streams


@dataclass
class Streams:
    """What one pass over a bag keeps: per-frame scalars and per-saliency-map summaries.

    Attributes (frames are frame indices from the header stamps; arrays sorted by frame)
    -------------------------------------------------------------------------------------
    reward_frames (n,) int64, e_avg (n,) float32 (-reward), scale_errors (n, 3) float32.
    verg_frames (m,) int64, vergence_error (m,) float64 rad (current - ideal).
    fixation_frames (f,) int64: the frame each ``/aec/fixation`` was stamped with (last frame of
        the fixation that ends); fixation_targets (f, 2) float64 (row, col); fixation_index (f,).
    entropy_frames (e,) int64, entropy (e,) float64: Eq. 22 of both eyes' central windows, averaged.
    dd_frames (p,) int64, dd_policy (p,), dd_random (p,): Eq. 25 terms per saliency map (Fig. 11).
    scenes: [(frame, frame_id)] of ``/head/scene``.
    last_saliency: (frame, map) of the last recorded saliency map, for the report's picture.
    last_pair: (frame, left, right) of the last recorded eye pair, for the report's anaglyph.
    topics: message count per topic present in the bag.
    """

    reward_frames: np.ndarray
    e_avg: np.ndarray
    scale_errors: np.ndarray
    verg_frames: np.ndarray
    vergence_error: np.ndarray
    fixation_frames: np.ndarray
    fixation_targets: np.ndarray
    fixation_index: np.ndarray
    entropy_frames: np.ndarray
    entropy: np.ndarray
    dd_frames: np.ndarray
    dd_policy: np.ndarray
    dd_random: np.ndarray
    scenes: list[tuple[int, str]]
    last_saliency: tuple[int, np.ndarray] | None
    last_pair: tuple[int, np.ndarray, np.ndarray] | None
    topics: dict[str, int]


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


def read_streams(path: Path | str, cfg: EvalConfig | None = None) -> Streams:
    """One pass over a bag: the per-frame scalars and per-map summaries of every figure.

    Raises
    ------
    EvaluationError
        The bag cannot be read, or holds none of the evaluation topics.
    """
    cfg = cfg or EvalConfig()
    period = cfg.frame_period_ns
    reward: dict[int, np.ndarray] = {}
    current: dict[int, float] = {}
    ideal: dict[int, float] = {}
    yaw: dict[int, float] = {}
    fixations: dict[int, tuple[float, float, int]] = {}
    halves: dict[int, dict[str, Any]] = {}
    entropy: dict[int, float] = {}
    pending: dict[int, dict[str, Any]] = {}
    dd: dict[int, tuple[float, float]] = {}
    scenes: list[tuple[int, str]] = []
    last_saliency = None
    last_pair = None
    K: np.ndarray | None = None
    counts: dict[str, int] = {}

    def complete_fig11(frame: int) -> None:
        entry = pending[frame]
        if "saliency" not in entry or "depth" not in entry or K is None:
            return
        del pending[frame]
        sal, depth = entry["saliency"], entry["depth"]
        demand = vergence_demand(depth, K, cfg.baseline_m, yaw.get(frame, 0.0))
        centre = (sal.shape[0] // 2, sal.shape[1] // 2)
        dd[frame] = disparity_difference(sal, demand, centre)
        for old in [k for k in pending if k < frame - 50]:
            del pending[old]  # its partner never came (e.g. depth decimated)

    try:
        with BagReader(path) as reader:
            present = {t.name for t in reader.topics}
            wanted = [t for t in TOPICS if t in present]
            if T_REWARD not in present:
                msg = f"{path}: no {T_REWARD} topic, not a recording of the aec graph (topics: {sorted(present)})"
                raise EvaluationError(msg)
            for message, msg in reader.decoded(wanted):
                topic = message.topic
                counts[topic] = counts.get(topic, 0) + 1
                if topic == T_SCENE:
                    scenes.append((stamp_frame(msg.stamp, period), str(msg.frame_id)))
                    continue
                if topic == T_INFO:
                    if K is None:
                        K = np.asarray(msg.k, dtype=np.float64).reshape(3, 3)
                    continue
                frame = stamp_frame(msg.header.stamp, period)
                if topic == T_REWARD:
                    row = decode_image(msg).ravel()
                    if row.size >= 4:
                        reward[frame] = row[:4].astype(np.float32)
                elif topic == T_JOINTS:
                    verg, vers = _joint(msg, "eyes_vergence"), _joint(msg, "eyes_version")
                    if verg is not None:
                        current[frame] = verg
                        if vers is not None:
                            yaw[frame] = vers + 0.5 * verg
                elif topic == T_TRUTH:
                    verg = _joint(msg, "eyes_vergence")
                    if verg is not None:
                        ideal[frame] = verg
                elif topic == T_FIXATION:
                    p = msg.point
                    fixations[frame] = (float(p.y), float(p.x), int(round(p.z)))
                elif topic in (T_LEFT, T_RIGHT):
                    side = "left" if topic == T_LEFT else "right"
                    entry = halves.setdefault(frame, {})
                    entry[side] = decode_image(msg)
                    if len(entry) == 2:
                        del halves[frame]
                        left, right = entry["left"], entry["right"]
                        if min(left.shape) >= cfg.entropy_window:
                            entropy[frame] = 0.5 * (
                                window_entropy(left, cfg.entropy_window)
                                + window_entropy(right, cfg.entropy_window)
                            )
                        last_pair = (frame, left.copy(), right.copy())
                        for old in [k for k in halves if k < frame]:
                            del halves[old]
                elif topic == T_SALIENCY:
                    sal = decode_image(msg)
                    last_saliency = (frame, sal.copy())
                    pending.setdefault(frame, {})["saliency"] = sal.copy()
                    complete_fig11(frame)
                elif topic == T_DEPTH:
                    pending.setdefault(frame, {})["depth"] = decode_image(msg).copy()
                    complete_fig11(frame)
    except BagError as err:
        raise EvaluationError(str(err)) from err

    rf = np.array(sorted(reward), dtype=np.int64)
    rows = np.array([reward[f] for f in rf], dtype=np.float32).reshape(-1, 4)
    vf = np.array(sorted(set(current) & set(ideal)), dtype=np.int64)
    ff = np.array(sorted(fixations), dtype=np.int64)
    ef = np.array(sorted(entropy), dtype=np.int64)
    df = np.array(sorted(dd), dtype=np.int64)
    return Streams(
        reward_frames=rf,
        e_avg=-rows[:, 0],
        scale_errors=rows[:, 1:4],
        verg_frames=vf,
        vergence_error=np.array([current[f] - ideal[f] for f in vf], dtype=np.float64),
        fixation_frames=ff,
        fixation_targets=np.array([fixations[f][:2] for f in ff], dtype=np.float64).reshape(-1, 2),
        fixation_index=np.array([fixations[f][2] for f in ff], dtype=np.int64),
        entropy_frames=ef,
        entropy=np.array([entropy[f] for f in ef], dtype=np.float64),
        dd_frames=df,
        dd_policy=np.array([dd[f][0] for f in df], dtype=np.float64),
        dd_random=np.array([dd[f][1] for f in df], dtype=np.float64),
        scenes=scenes,
        last_saliency=last_saliency,
        last_pair=last_pair,
        topics=counts,
    )


# ----------------------------------------------------------------------------- analyses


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


# ----------------------------------------------------------------------------- figures' numbers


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


# ----------------------------------------------------------------------------- run layout


@dataclass(frozen=True)
class RunPaths:
    """Where a run's bag and checkpoints are."""

    name: str
    root: Path
    bag: Path
    checkpoints: list[Checkpoint] = field(default_factory=list)


def _is_bag(path: Path) -> bool:
    return (path.is_file() and path.suffix == ".mcap") or (
        path.is_dir() and ((path / "metadata.yaml").exists() or any(path.glob("*.mcap")))
    )


def resolve_run(path: Path | str) -> RunPaths:
    """A bag (directory or bare ``.mcap``) or a run folder holding one bag -> :class:`RunPaths`.

    Checkpoints are looked for in the run folder (recursively): the bag directory itself, the
    folder of a bare ``.mcap``, or the folder around the bag; plus a ``checkpoints/`` folder
    beside a bag directory.

    Raises
    ------
    EvaluationError
        Missing path, or neither a bag nor a folder with exactly one bag in it.
    """
    p = Path(path)
    if not p.exists():
        raise EvaluationError(f"{p}: no such file or directory")
    if _is_bag(p):
        bag = p
        root = p.parent if p.is_file() else p
        folders = [root] + ([p.parent / "checkpoints"] if p.is_dir() else [])
    elif p.is_dir():
        bags = [c for c in sorted(p.iterdir()) if _is_bag(c)]
        if len(bags) != 1:
            found = ", ".join(b.name for b in bags) or "none"
            msg = (f"{p}: not a bag or run folder: expected metadata.yaml or .mcap files, or one "
                   f"bag in it; found {found}")  # fmt: skip
            raise EvaluationError(msg)
        bag, root, folders = bags[0], p, [p]
    else:
        raise EvaluationError(f"{p}: not a bag: expected a bag directory, a .mcap file or a run folder")
    name = root.name if root != bag else bag.name
    return RunPaths(name=name, root=root, bag=bag, checkpoints=find_checkpoints(folders))


# ----------------------------------------------------------------------------- Figs. 4-6


def fig4_cc(paths: RunPaths, cfg: EvalConfig) -> FigureData:
    """Fig. 4: CC of saliency from k random coarse features vs from all of them (final bases)."""
    fig = FigureData(
        "fig4_cc", "Saliency from feature subsets (Fig. 4)",
        "Mean correlation coefficient (95% CI) between the LBAIM saliency map from k random coarse "
        "features and the map from all of them, with the final encoder checkpoint's bases, on "
        "the Tsukuba-like test pairs (aec_nodes.evaluation.fig4).",
    )  # fmt: skip
    for cp in reversed(paths.checkpoints):
        parts = cp.parts()
        if "encoder" in parts:
            break
    else:
        fig.skipped = "no checkpoint with an encoder state in the run"
        return fig
    from aec_nodes.evaluation.fig4 import fig4_curve

    bases = agent_from_parts({"encoder": parts["encoder"]}).encoder.coarse_bases
    ks = np.union1d(np.round(np.geomspace(1, len(bases), 12)).astype(int), [min(25, len(bases))])
    curve = fig4_curve(ks, bases=bases, n_scenes=cfg.fig4_scenes, n_draws=cfg.fig4_draws,
                       seed=cfg.eval_seed)  # fmt: skip
    fig.series = {"n_features": curve["k"].astype(np.float64), "cc_mean": curve["cc_mean"],
                  "cc_ci95": curve["cc_ci95"]}  # fmt: skip
    at25 = curve["cc_mean"][curve["k"] == 25]
    fig.values = {"checkpoint_frames": cp.frames,
                  "cc_at_25": float(at25[0]) if at25.size else math.nan}  # fmt: skip
    return fig


def fig5_rmse(paths: RunPaths, rig: StereoRig, cfg: EvalConfig) -> FigureData:
    """Fig. 5: vergence RMSE (paper protocol, greedy, 10 iterations) at every checkpoint."""
    from aec_nodes.vergence_eval import evaluate_vergence

    fig = FigureData(
        "fig5_rmse", "Vergence RMSE during training (Fig. 5)",
        "RMSE of the vergence error after 10 greedy iterations on the test protocol (held-out "
        "textures/pairs, fixed initial conditions), for every checkpoint of the run.",
    )  # fmt: skip
    frames, rmse = [], []
    for cp in paths.checkpoints:
        parts = cp.parts()
        if "encoder" in parts and "policy" in parts:
            ev = evaluate_vergence(agent_from_parts(parts), rig, np.random.default_rng(cfg.eval_seed),
                                   max_conditions=cfg.fig5_conditions)  # fmt: skip
            frames.append(cp.frames)
            rmse.append(ev.rmse)
    if not frames:
        fig.skipped = "no checkpoint with both encoder and vergence policy states in the run"
        return fig
    unit = str(rig.vergence_unit)
    fig.series = {"frames": np.asarray(frames, np.float64), f"rmse_{unit}": np.asarray(rmse)}
    below = [f for f, r in zip(frames, rmse) if r < 1.0]
    fig.values = {"unit": unit, "rmse_first": rmse[0], "rmse_final": rmse[-1],
                  "frames_to_rmse_below_1": below[0] if below else None,
                  "conditions": cfg.fig5_conditions or "all"}  # fmt: skip
    return fig


def policy_samples(
    agent: Any, rig: StereoRig, rng: np.random.Generator, *, iterations: int = 10,
    max_conditions: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Input disparity and greedy policy probabilities at every step of the Fig. 5 protocol.

    Returns
    -------
    disparity (n,) rig units, probabilities (n, n_actions).
    """
    setups = list(rig.test_conditions(rng))
    if max_conditions is not None and max_conditions < len(setups):
        pick = np.linspace(0, len(setups) - 1, max_conditions).round().astype(int)
        setups = [setups[i] for i in pick]
    actions = np.asarray(rig.vergence_actions, dtype=np.float64)
    disparity, probs = [], []
    for setup in setups:
        setup()
        for it in range(iterations):
            disparity.append(float(rig.vergence_error()))
            left, right = rig.render()
            res = agent.observe(left, right, learn=False)
            a, p = agent.vergence_step(res, it == 0, greedy=True, learn=False)
            probs.append(np.asarray(p, dtype=np.float64))
            rig.apply_vergence_delta(float(actions[a]))
    return np.asarray(disparity), np.asarray(probs).reshape(len(disparity), len(actions))


def fig6_policy(paths: RunPaths, rig: StereoRig, cfg: EvalConfig) -> FigureData:
    """Fig. 6: the final policy's action probabilities vs input disparity (binned)."""
    unit = str(rig.vergence_unit)
    fig = FigureData(
        "fig6_policy", "Learned vergence policy (Fig. 6)",
        "Mean action probabilities of the final checkpoint's policy per input-disparity bin, over "
        "every step of the test protocol; the white line is the ideal action (-disparity, clipped).",
    )  # fmt: skip
    for cp in reversed(paths.checkpoints):
        parts = cp.parts()
        if "encoder" in parts and "policy" in parts:
            break
    else:
        fig.skipped = "no checkpoint with both encoder and vergence policy states in the run"
        return fig
    d, p = policy_samples(agent_from_parts(parts), rig, np.random.default_rng(cfg.eval_seed),
                          max_conditions=cfg.fig5_conditions)  # fmt: skip
    width = 1.0 if unit == "px" else (cfg.bin_width or 0.5)
    edges = np.arange(math.floor(d.min() / width) - 0.5, math.ceil(d.max() / width) + 1.0) * width
    idx = np.clip(np.digitize(d, edges) - 1, 0, len(edges) - 2)
    counts = np.bincount(idx, minlength=len(edges) - 1)
    ok = counts > 0
    sums = np.stack([np.bincount(idx, weights=p[:, a], minlength=len(edges) - 1)
                     for a in range(p.shape[1])], axis=1)  # fmt: skip
    image = sums[ok] / counts[ok, None]
    centres = 0.5 * (edges[:-1] + edges[1:])[ok]
    fig.series = {f"disparity_{unit}": centres, "count": counts[ok].astype(np.float64)}
    for a, action in enumerate(rig.vergence_actions):
        fig.series[f"p_action_{a}"] = image[:, a]
    fig.values = {"unit": unit, "actions": [float(a) for a in rig.vergence_actions],
                  "checkpoint_frames": cp.frames, "n_samples": int(d.size)}  # fmt: skip
    return fig


def fig11_in_process(paths: RunPaths, rig: StereoRig, kind: str, cfg: EvalConfig) -> FigureData:
    """Fig. 11 recomputed in-process when the run recorded no depth (the paper's own protocol).

    With the final encoder checkpoint's coarse bases and the run's saliency ``kind``, on
    ``fig11_scenes`` held-out scenes x ``fig11_fixations`` fixations (next fixation drawn from the
    map, no IOR, Eq. 26): Eq. 25 with D = the rig's ground-truth retinal disparity image (px).
    """
    from aec_nodes.saccades import sample_target
    from aec_nodes.saliency import feature_subset, make_saliency, response_maps

    fig = FigureData(
        "fig11_disparity_difference", "Disparity difference between fixations (Fig. 11)",
        f"Expected |D_next - D_current| (Eq. 25) under {kind} saliency (p = S / sum S, no IOR), "
        "divided by the same expectation under a uniform map (random saccades), recomputed "
        f"in-process on {cfg.fig11_scenes} held-out scenes x {cfg.fig11_fixations} fixations with "
        "the final encoder checkpoint; D = ground-truth retinal disparity (px). Running ratio.",
    )  # fmt: skip
    if not hasattr(rig, "disparity_image"):
        fig.skipped = "the rig has no ground-truth disparity image and the run recorded no depth"
        return fig
    for cp in reversed(paths.checkpoints):
        parts = cp.parts()
        if "encoder" in parts:
            break
    else:
        fig.skipped = "no recorded depth and no encoder checkpoint to recompute it with"
        return fig
    bases = agent_from_parts({"encoder": parts["encoder"]}).encoder.coarse_bases
    sal = make_saliency(kind)
    rng = np.random.default_rng(cfg.eval_seed)
    pol, rnd = [], []
    for _ in range(cfg.fig11_scenes):
        rig.randomize_scene("test")
        for _ in range(cfg.fig11_fixations):
            left, right = rig.render()
            centre = (left.shape[0] / 2.0, left.shape[1] / 2.0)
            maps = response_maps(left, right, bases[feature_subset(len(bases), 25, rng)])
            s = sal(left=left, right=right, maps=maps, fixation=centre, rng=rng)
            p, r = disparity_difference(s, np.asarray(rig.disparity_image()),
                                        (left.shape[0] // 2, left.shape[1] // 2))  # fmt: skip
            pol.append(p)
            rnd.append(r)
            row, col = sample_target(s, rng)
            rig.saccade_to_pixel(float(col), float(row))
    p_arr, r_arr = np.asarray(pol), np.asarray(rnd)
    ok = np.isfinite(p_arr) & np.isfinite(r_arr)
    if not ok.any():
        fig.skipped = "no fixation with a valid disparity at the centre"
        return fig
    p_arr, r_arr = p_arr[ok], r_arr[ok]
    fig.series = {"frame": np.arange(p_arr.size, dtype=np.float64), "dd_policy_px": p_arr,
                  "dd_random_px": r_arr,
                  "running_normalised": np.cumsum(p_arr) / np.maximum(np.cumsum(r_arr), 1e-300)}  # fmt: skip
    fig.values = {"normalised_dd": float(p_arr.mean() / r_arr.mean()) if r_arr.mean() > 0 else None,
                  "kind": kind, "source": "in-process", "checkpoint_frames": cp.frames,
                  "n_maps": int(p_arr.size)}  # fmt: skip
    return fig


# ----------------------------------------------------------------------------- whole run


@dataclass
class RunEvaluation:
    """Everything the report shows about one run."""

    paths: RunPaths
    streams: Streams
    figures: dict[str, FigureData]


def _run_saccades(paths: RunPaths) -> str:
    """The saccade policy the main job wrote into the run's summary.json, else "lbaim"."""
    try:
        return str(json.loads((paths.root / "summary.json").read_text()).get("saccades", "lbaim"))
    except (OSError, ValueError, AttributeError):
        return "lbaim"


def _guarded(fig_key: str, title: str, make: Callable[[], FigureData]) -> FigureData:
    """Run a figure that needs learner code or a rig; a missing dependency becomes a skip reason."""
    try:
        return make()
    except (ImportError, EvaluationError, ValueError, KeyError) as err:
        return FigureData(fig_key, title, "", skipped=f"{type(err).__name__}: {err}")


def evaluate_run(
    path: Path | str,
    cfg: EvalConfig | None = None,
    *,
    rig_factory: Callable[[], Any] | None = None,
    env: str = "head",
    saccades: str | None = None,
) -> RunEvaluation:
    """Every figure's numbers for one run (bag + checkpoints).

    Parameters
    ----------
    path : bag directory, bare ``.mcap`` or run folder (see :func:`resolve_run`).
    rig_factory : builds the ``StereoRig`` for Figs. 5-6; default
        ``aec_nodes.training.make_rig(env, seed=cfg.eval_seed)``.
    env : "head" | "pairs" | "synthetic", the rig of the default factory.
    saccades : the run's saliency kind, for the in-process Fig. 11 (default: ``saccades`` of the
        run folder's ``summary.json`` as the main job writes it, else "lbaim").
    """
    cfg = cfg or EvalConfig()
    paths = resolve_run(path)
    streams = read_streams(paths.bag, cfg)
    figs = [training_curve(streams), fig7_entropy(streams, cfg), fig8_9_v_curves(streams, cfg),
            fig11_disparity_difference(streams), fig12_fixation_decrease(streams, cfg)]  # fmt: skip
    figs.append(_guarded("fig4_cc", "Saliency from feature subsets (Fig. 4)",
                         lambda: fig4_cc(paths, cfg)))  # fmt: skip
    rig: list[Any] = []

    def get_rig() -> StereoRig:
        if not rig:
            if rig_factory is not None:
                rig.append(rig_factory())
            else:
                from aec_nodes.rigs import make_rig

                rig.append(make_rig(env, seed=cfg.eval_seed))
        return rig[0]

    if figs[3].skipped is not None and paths.checkpoints:
        kind = saccades or _run_saccades(paths)
        figs[3] = _guarded(figs[3].key, figs[3].title,
                           lambda: fig11_in_process(paths, get_rig(), kind, cfg))  # fmt: skip
    if paths.checkpoints:
        figs.append(_guarded("fig5_rmse", "Vergence RMSE during training (Fig. 5)",
                             lambda: fig5_rmse(paths, get_rig(), cfg)))  # fmt: skip
        figs.append(_guarded("fig6_policy", "Learned vergence policy (Fig. 6)",
                             lambda: fig6_policy(paths, get_rig(), cfg)))  # fmt: skip
    else:
        for key, title in (("fig5_rmse", "Vergence RMSE during training (Fig. 5)"),
                           ("fig6_policy", "Learned vergence policy (Fig. 6)")):  # fmt: skip
            figs.append(FigureData(key, title, "", skipped="no checkpoints found in the run folder"))
    order = ["fig4_cc", "fig5_rmse", "fig6_policy", "fig7_entropy", "fig8_9_vcurve",
             "fig11_disparity_difference", "fig12_fixation_decrease", "training"]  # fmt: skip
    by_key = {f.key: f for f in figs}
    return RunEvaluation(paths, streams, {k: by_key[k] for k in order})
