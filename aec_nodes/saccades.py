"""Saccade targets: inhibition of return (Eqs. 19-21), reachability, sampling, pixel -> gaze.

Coordinates: image positions are ``(row, col)`` full-resolution pixels of the left eye image;
``u`` is the column and ``v`` the row where a camera convention is meant (OpenCV / ROS
``CameraInfo``: u right, v down).

Our eye images are always centred on the current fixation, so after a saccade every remembered
fixation moves in the image. :func:`saccade_step` is the whole step, the one function both the
in-process driver (``aec_nodes.saccade_policy.SaccadeChooser``) and the saccade scheduler node
call; for the head it is wrapped with the pose and the intrinsics in :func:`head_saccade`::

    reach = reachable_mask(S.shape, K, (tilt, version, vergence), limits)
    target = saccade_step(S, ior, rng, centre=(cy, cx), reachable=reach)
    tilt, version, clamped = gaze_command(target.col, target.row, K, pose, limits)

It remembers the fixation that ends (the optical axis, the image centre), samples the target
from S x IOR (Eq. 19) among the reachable pixels, and moves the remembered fixations with the
image. A stereo-pair rig reaches a box instead (:func:`box_mask`).

Gaze signs (those of ``sim_head.kinematics``, the iCub's joints; ``docs/architecture.md``):
version positive turns the eyes to the *right*, tilt positive turns them *up*; the left eye's
pan is ``version + vergence / 2``. A target right of the image centre (u > cx) therefore needs
a positive version change, one above it (v < cy) a positive tilt change. The kinematic chain is
tilt (outer, about the baseline) then pan (inner), with each camera's optical centre on its
rotation axes, so the pose after a saccade is a closed-form function of the current pose and
the pixel (:func:`gaze_after_saccade`); no simulator is needed to know where a saccade lands.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = [
    "GazeLimits",
    "HeadSaccade",
    "InhibitionOfReturn",
    "Saccade",
    "box_mask",
    "gaze_after_saccade",
    "gaze_command",
    "head_saccade",
    "pixel_to_gaze_offset",
    "reachable_mask",
    "saccade_step",
    "sample_target",
    "sampling_entropy_ratio",
]


class InhibitionOfReturn:
    """Mask suppressing the last two fixations (Eqs. 20-21).

    ``IOR(p) = f(p, j1, sigma1) f(p, j2, sigma2)``, ``f = 1 - exp(-|p - j|^2 / (2 sigma^2))``,
    j1 the most recent fixation (sigma1 = 20 px) and j2 the one before (sigma2 = 10 px).

    Parameters
    ----------
    sigma1, sigma2 : widths in full-resolution pixels.
    """

    def __init__(self, sigma1: float = 20.0, sigma2: float = 10.0) -> None:
        if sigma1 <= 0 or sigma2 <= 0:
            raise ValueError(f"expected positive sigmas, got {sigma1} and {sigma2}")
        self.sigma1 = float(sigma1)
        self.sigma2 = float(sigma2)
        self.fixations_: list[tuple[float, float]] = []  # most recent first, at most two

    def push(self, fixation: Sequence[float]) -> None:
        """Remember ``(row, col)`` as the most recent fixation; the oldest beyond two is dropped."""
        if len(fixation) != 2 or not np.all(np.isfinite(fixation)):
            raise ValueError(f"expected a finite (row, col), got {fixation!r}")
        self.fixations_.insert(0, (float(fixation[0]), float(fixation[1])))
        del self.fixations_[2:]

    def shift(self, du: float, dv: float) -> None:
        """Move remembered fixations by ``du`` columns and ``dv`` rows (after a saccade)."""
        self.fixations_ = [(r + float(dv), c + float(du)) for r, c in self.fixations_]

    def reset(self) -> None:
        """Forget all fixations (new scene)."""
        self.fixations_ = []

    def mask(self, shape: tuple[int, int]) -> np.ndarray:
        """(H, W) float32 mask in [0, 1]; ones if nothing is remembered."""
        h, w = shape
        rows = np.arange(h, dtype=np.float32)
        cols = np.arange(w, dtype=np.float32)
        out = np.ones((h, w), dtype=np.float32)
        for (r, c), sigma in zip(self.fixations_, (self.sigma1, self.sigma2)):
            # a 2-D Gaussian is the outer product of two 1-D ones: H + W exps, not H * W
            k = np.float32(-0.5 / (sigma * sigma))
            along_rows = np.exp(k * (rows - np.float32(r)) ** 2)
            along_cols = np.exp(k * (cols - np.float32(c)) ** 2)
            out *= 1.0 - np.outer(along_rows, along_cols)
        return out

    def state_dict(self) -> dict[str, np.ndarray]:
        """Remembered fixations as a (n, 2) array, for saving with the rest of the run."""
        return {"fixations": np.asarray(self.fixations_, dtype=np.float64).reshape(-1, 2)}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore what :meth:`state_dict` returned."""
        fix = np.asarray(state["fixations"], dtype=np.float64).reshape(-1, 2)
        if len(fix) > 2:
            raise ValueError(f"expected at most 2 fixations, got {len(fix)}")
        self.fixations_ = [(float(r), float(c)) for r, c in fix]


def _valid_weights(w: np.ndarray) -> np.ndarray | None:
    w = np.asarray(w, dtype=np.float64)
    w = np.where(np.isfinite(w) & (w > 0), w, 0.0)
    return w if w.sum() > 0 else None


def sample_target(
    weights: np.ndarray, rng: np.random.Generator, fallback: np.ndarray | None = None
) -> tuple[int, int]:
    """Draw a pixel with probability proportional to ``weights`` (Eq. 19: S * IOR).

    Parameters
    ----------
    weights : (H, W) non-negative map; NaN/inf/negative entries count as zero.
    rng : the caller's generator (one uniform draw per call).
    fallback : (H, W) weights used when ``weights`` are all zero (e.g. the IOR mask alone, so
        a blank saliency map still avoids the last fixations); uniform if None or also zero.

    Returns
    -------
    (row, col) ints.
    """
    w = np.asarray(weights)
    if w.ndim != 2 or w.size == 0:
        raise ValueError(f"expected a non-empty (H, W) weight map, got shape {w.shape}")
    if fallback is not None and np.shape(fallback) != w.shape:
        raise ValueError(f"expected fallback of shape {w.shape}, got {np.shape(fallback)}")
    p = _valid_weights(w)
    if p is None and fallback is not None:
        p = _valid_weights(fallback)
    u = rng.random()
    if p is None:
        flat = min(int(u * w.size), w.size - 1)
    else:
        cdf = np.cumsum(p.ravel())
        flat = min(int(np.searchsorted(cdf, u * cdf[-1], side="right")), w.size - 1)
    row, col = divmod(flat, w.shape[1])
    return int(row), int(col)


def _intrinsics(K: np.ndarray) -> np.ndarray:
    k = np.asarray(K, dtype=np.float64)
    if k.shape != (3, 3) or not np.all(np.isfinite(k)) or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise ValueError(f"expected a 3x3 intrinsics matrix with fx, fy > 0, got {k.tolist()}")
    return k


def gaze_after_saccade(
    u: float | np.ndarray,
    v: float | np.ndarray,
    K: np.ndarray,
    pose: Sequence[float],
) -> tuple[np.ndarray, np.ndarray]:
    """Tilt and version (radians) that turn the left eye's optical axis through pixel (u, v).

    Exact for the head's chain (``sim_head.kinematics``: tilt outer, pan inner, left pan =
    version + vergence / 2, vergence kept). With ``x = (u - cx) / fx``, ``y = (v - cy) / fy``
    and the current left pan ``p`` the ray in the tilted platform is
    ``(cos p - x sin p, -(sin p + x cos p), -y)`` (forward, left, up), hence
    ``pan' = atan2(sin p + x cos p, hypot(cos p - x sin p, y))`` and
    ``tilt' = tilt + atan2(-y, cos p - x sin p)``.

    Parameters
    ----------
    u, v : column and row in pixels, scalars or arrays of one shape.
    K : (3, 3) intrinsics [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] of the left camera.
    pose : current (tilt, version, vergence), radians.

    Returns
    -------
    (tilt, version) : float64 arrays of the broadcast shape of ``u`` and ``v``.
    """
    k = _intrinsics(K)
    tilt, version, vergence = (float(a) for a in pose)
    x = (np.asarray(u, dtype=np.float64) - k[0, 2]) / k[0, 0]
    y = (np.asarray(v, dtype=np.float64) - k[1, 2]) / k[1, 1]
    pan = version + 0.5 * vergence
    c, s = np.cos(pan), np.sin(pan)
    forward = c - x * s
    new_pan = np.arctan2(s + x * c, np.hypot(forward, y))
    new_tilt = tilt + np.arctan2(-y, forward)
    return new_tilt, new_pan - 0.5 * vergence


class GazeLimits(NamedTuple):
    """Closed (low, high) ranges of the gaze joints a saccade moves, radians."""

    tilt: tuple[float, float]
    version: tuple[float, float]

    def contains(self, tilt: np.ndarray, version: np.ndarray) -> np.ndarray:
        """Elementwise whether (tilt, version) lies within the limits."""
        return ((tilt >= self.tilt[0]) & (tilt <= self.tilt[1])
                & (version >= self.version[0]) & (version <= self.version[1]))


def reachable_mask(
    shape: tuple[int, int], K: np.ndarray, pose: Sequence[float], limits: GazeLimits
) -> np.ndarray:
    """Pixels a saccade can reach from ``pose`` without a joint leaving ``limits``.

    Parameters
    ----------
    shape : (H, W) of the left image (and of the saliency map).
    K : (3, 3) left intrinsics.
    pose : current (tilt, version, vergence), radians.
    limits : the tilt and version limits.

    Returns
    -------
    (H, W) bool; true where :func:`gaze_after_saccade` stays within ``limits``.
    """
    h, w = shape
    k = _intrinsics(K)
    tilt, version, vergence = (float(a) for a in pose)
    # gaze_after_saccade's terms that depend on one axis only, computed as it computes them
    x = (np.arange(w, dtype=np.float64) - k[0, 2]) / k[0, 0]
    y = (np.arange(h, dtype=np.float64) - k[1, 2]) / k[1, 1]
    pan = version + 0.5 * vergence
    c, s = np.cos(pan), np.sin(pan)
    out = np.empty((h, w), dtype=np.bool_)
    _reachable(c - x * s, s + x * c, y, tilt, 0.5 * vergence,
               np.array((*limits.tilt, *limits.version), dtype=np.float64), out)
    return out


# Plain IEEE arithmetic (no fastmath): the same libm atan2 and hypot per pixel as numpy's
# (which calls them too on this kind of CPU), so the mask is the one the array expression of
# gaze_after_saccade and GazeLimits.contains gives, pixel for pixel (tests/test_reachability).
@njit(cache=True, nogil=True)
def _reachable(forward, across, y, tilt, half_vergence, lim, out):
    """``out[r, c]``: pixel (c, r) reachable, i.e. both new tilt and version within ``lim``
    (tilt low, high, version low, high); the version is only computed where the tilt fits."""
    for r in range(out.shape[0]):
        yr = y[r]
        for col in range(out.shape[1]):
            new_tilt = tilt + np.arctan2(-yr, forward[col])
            if not (new_tilt >= lim[0] and new_tilt <= lim[1]):
                out[r, col] = False
                continue
            new_pan = np.arctan2(across[col], np.hypot(forward[col], yr))
            new_version = new_pan - half_vergence
            out[r, col] = new_version >= lim[2] and new_version <= lim[3]


def box_mask(shape: tuple[int, int], rows: tuple[int, int], cols: tuple[int, int]) -> np.ndarray:
    """(H, W) bool, true on the inclusive pixel box ``rows`` x ``cols`` (cropped to the image).

    The reachable pixels of a rig that moves windows over a stereo pair: its fixation must stay
    where the windows fit (``sim_head.stereo_pairs``).
    """
    h, w = shape
    out = np.zeros((h, w), dtype=bool)
    r0, r1 = max(int(rows[0]), 0), min(int(rows[1]), h - 1)
    c0, c1 = max(int(cols[0]), 0), min(int(cols[1]), w - 1)
    if r0 <= r1 and c0 <= c1:
        out[r0 : r1 + 1, c0 : c1 + 1] = True
    return out


def gaze_command(
    u: float, v: float, K: np.ndarray, pose: Sequence[float], limits: GazeLimits
) -> tuple[float, float, bool]:
    """The (tilt, version) to command for a saccade to pixel (u, v), clamped into ``limits``.

    Returns
    -------
    (tilt, version, clamped) : radians, and whether a joint had to be clamped (never for a
    target drawn from :func:`reachable_mask` of the same pose).
    """
    tilt, version = (float(a) for a in gaze_after_saccade(u, v, K, pose))
    t = min(max(tilt, limits.tilt[0]), limits.tilt[1])
    vs = min(max(version, limits.version[0]), limits.version[1])
    return t, vs, (t, vs) != (tilt, version)


class Saccade(NamedTuple):
    """A sampled saccade target.

    Attributes
    ----------
    row, col : the target pixel.
    weights : (H, W) float64, the unnormalised distribution it was drawn from (Eq. 19's
        S x IOR on the reachable pixels, or the fallback when that is all zero).
    """

    row: int
    col: int
    weights: np.ndarray


def saccade_step(
    saliency: np.ndarray,
    ior: InhibitionOfReturn,
    rng: np.random.Generator,
    *,
    centre: tuple[float, float],
    reachable: np.ndarray | None = None,
) -> Saccade:
    """One saccade: remember the fixation that ends, sample the next, move the memory with it.

    ``centre`` (the current fixation, at the image centre) is pushed onto ``ior``; the target is
    drawn with p proportional to ``saliency x IOR x reachable`` (Eq. 19 restricted to where a
    saccade can land); if that is zero everywhere (a blank map), from ``IOR x reachable``; if
    no pixel is reachable, from IOR alone (the caller then clamps, see :func:`gaze_command`).
    Finally the remembered fixations move by the image displacement ``centre - target``.

    Parameters
    ----------
    saliency : (H, W) non-negative map (NaN/inf/negative count as zero).
    ior : the inhibition-of-return memory, updated in place.
    rng : the caller's generator (one uniform draw).
    centre : (row, col) of the current fixation.
    reachable : (H, W) bool from :func:`reachable_mask` or :func:`box_mask`; None = every
        pixel.
    """
    s = np.asarray(saliency)
    if s.ndim != 2 or s.size == 0:
        raise ValueError(f"expected a non-empty (H, W) saliency map, got shape {s.shape}")
    if reachable is not None and np.shape(reachable) != s.shape:
        raise ValueError(f"expected a reachable mask of shape {s.shape}, got {np.shape(reachable)}")
    ior.push(centre)
    allowed = ior.mask(s.shape).astype(np.float64)
    if reachable is not None and np.any(reachable):
        allowed *= reachable
    weights = _valid_weights(s * allowed)
    if weights is None:
        weights = _valid_weights(allowed)
    if weights is None:  # IOR zero everywhere: only on a degenerate, tiny image
        weights = np.ones(s.shape)
    row, col = sample_target(weights, rng)
    ior.shift(du=centre[1] - col, dv=centre[0] - row)
    return Saccade(row, col, weights)


class HeadSaccade(NamedTuple):
    """The head's saccade (:func:`head_saccade`).

    Attributes
    ----------
    row, col : the target pixel of the left image.
    tilt, version : the gaze joints to command, radians (within the limits).
    clamped : whether they had to be clamped (only when no pixel was reachable).
    weights : (H, W) the distribution the target was drawn from.
    reachable : (H, W) bool, the pixels reachable from the pose.
    """

    row: int
    col: int
    tilt: float
    version: float
    clamped: bool
    weights: np.ndarray
    reachable: np.ndarray


def head_saccade(
    saliency: np.ndarray,
    ior: InhibitionOfReturn,
    rng: np.random.Generator,
    K: np.ndarray,
    pose: Sequence[float],
    limits: GazeLimits,
) -> HeadSaccade:
    """The head's whole saccade step, from the pose of the fixation's last frame.

    The current fixation is the optical axis (``K``'s principal point); the target is drawn by
    :func:`saccade_step` among the pixels :func:`reachable_mask` allows, and converted by
    :func:`gaze_command` at ``pose``. The saccade scheduler node and the in-process driver
    (:class:`aec_nodes.saccade_policy.SaccadeChooser`) both take it at the last frame of a
    fixation, before that frame's vergence action is applied (the head applies the action and
    the gaze together).

    Parameters
    ----------
    saliency : (H, W) non-negative map of the left image.
    ior : the inhibition-of-return memory, updated in place.
    rng : the target generator (one uniform draw).
    K : (3, 3) left intrinsics.
    pose : (tilt, version, vergence) of that frame, radians.
    limits : the gaze joints' limits.
    """
    k = _intrinsics(K)
    reach = reachable_mask(np.shape(saliency), k, pose, limits)
    target = saccade_step(saliency, ior, rng, centre=(float(k[1, 2]), float(k[0, 2])),
                          reachable=reach)
    tilt, version, clamped = gaze_command(target.col, target.row, k, pose, limits)
    return HeadSaccade(target.row, target.col, tilt, version, clamped, target.weights, reach)


def sampling_entropy_ratio(weights: np.ndarray, support: np.ndarray | None = None) -> float:
    """Entropy of p = weights / sum(weights) over that of uniform sampling on the same pixels.

    ``H(p) / log(n)`` with ``n`` the number of pixels in ``support`` (or where ``weights > 0``):
    1 for sampling uniformly among them, lower the more the distribution concentrates; NaN for
    fewer than two such pixels (no choice to spread).

    Parameters
    ----------
    weights : (H, W) or any shape, non-negative (NaN/inf/negative count as zero).
    support : bool of the same shape, the pixels sampling could choose from (e.g. a map's
        non-border pixels that are reachable); None = where ``weights > 0``. Zero weights inside
        it count as pixels p concentrates away from; positive weights outside it are added.
    """
    w = _valid_weights(np.asarray(weights).ravel())
    if w is None:
        return float("nan")
    n = int(np.count_nonzero(w > 0))
    if support is not None:
        if np.shape(support) != np.shape(weights):
            raise ValueError(f"expected a support of shape {np.shape(weights)}, got "
                             f"{np.shape(support)}")
        n = int(np.count_nonzero(np.asarray(support, dtype=bool).ravel() | (w > 0)))
    p = w[w > 0] / w.sum()
    if n < 2:
        return float("nan")
    return float(-(p * np.log(p)).sum() / np.log(n))


def pixel_to_gaze_offset(u: float, v: float, K: np.ndarray) -> tuple[float, float]:
    """Version and tilt changes (radians) that bring the left eye's optical axis through (u, v)
    from the straight-ahead pose (zero tilt, version and vergence).

    tilt = atan((cy - v) / fy), version = atan2(x, sqrt(1 + y^2)) with ``x = (u - cx) / fx``,
    ``y = (v - cy) / fy``: :func:`gaze_after_saccade` at the zero pose. From any other pose use
    that function (added to a non-zero pose these offsets are only a small-angle
    approximation). Signs: see the module docstring.

    Parameters
    ----------
    u, v : target column and row in pixels.
    K : (3, 3) camera intrinsics [[fx, 0, cx], [0, fy, cy], [0, 0, 1]].

    Returns
    -------
    (d_version, d_tilt) in radians.
    """
    tilt, version = gaze_after_saccade(u, v, K, (0.0, 0.0, 0.0))
    return float(version), float(tilt)
