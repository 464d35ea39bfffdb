"""Saccade targets: inhibition of return (Eqs. 19-21), sampling, and pixel -> gaze offset.

Coordinates: image positions are ``(row, col)`` full-resolution pixels of the left eye image;
``u`` is the column and ``v`` the row where a camera convention is meant (OpenCV / ROS
``CameraInfo``: u right, v down).

Our eye images are always centred on the current fixation, so after a saccade every remembered
fixation moves in the image: the scheduler calls :meth:`InhibitionOfReturn.shift` with the
image displacement ``(du, dv) = (cx - u_target, cy - v_target)``. Typical use at the end of
each fixation (what the saccade scheduler node does)::

    ior.push((cy, cx))            # the fixation that ends now, at the image centre
    mask = ior.mask(S.shape)
    row, col = sample_target(S * mask, rng, fallback=mask)
    ior.shift(du=cx - col, dv=cy - row)   # the target becomes the new centre
    d_version, d_tilt = pixel_to_gaze_offset(col, row, K)

Gaze signs (REP 103, iCub): version positive turns the eyes to the *left* (a counter-clockwise
yaw about the up axis), tilt positive turns them *up*. A target right of the image centre
(u > cx) therefore needs a negative version change, one above it (v < cy) a positive tilt change.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["InhibitionOfReturn", "sample_target", "pixel_to_gaze_offset"]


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


def pixel_to_gaze_offset(u: float, v: float, K: np.ndarray) -> tuple[float, float]:
    """Version and tilt changes (radians) that bring the left eye's optical axis through (u, v).

    Exact for the iCub chain (tilt is the outer joint, version the inner one) starting from the
    straight-ahead pose: tilt = atan((cy - v) / fy), version = -atan2(x, sqrt(1 + y^2)) with
    ``x = (u - cx) / fx``, ``y = (v - cy) / fy``; added to a non-zero current pose it is the
    usual small-angle approximation. Signs: see the module docstring (REP 103).

    Parameters
    ----------
    u, v : target column and row in pixels.
    K : (3, 3) camera intrinsics [[fx, 0, cx], [0, fy, cy], [0, 0, 1]].

    Returns
    -------
    (d_version, d_tilt) in radians.
    """
    k = np.asarray(K, dtype=np.float64)
    if k.shape != (3, 3) or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise ValueError(f"expected a 3x3 intrinsics matrix with fx, fy > 0, got {k.tolist()}")
    x = (float(u) - k[0, 2]) / k[0, 0]
    y = (float(v) - k[1, 2]) / k[1, 1]
    d_tilt = float(np.arctan(-y))
    d_version = float(-np.arctan2(x, np.sqrt(1.0 + y * y)))
    return d_version, d_tilt
