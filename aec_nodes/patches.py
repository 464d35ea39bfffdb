"""Binocular patches (paper Eq. 1): multi-scale vergence windows and the coarse saliency input.

Both rigs put the fixation point at the centre of both eye images, so every window here is
centred on the image centre. Down-sampling reproduces MATLAB's ``imresize(..., 'bicubic')`` for
integer factors (Keys cubic, a = -0.5, kernel stretched by the factor so it also low-pass
filters, symmetric edges): the paper's authors used MATLAB, and plain cubic sampling without the
stretch aliases badly at factor 4.

Normalisation: each eye's 10x10 patch is set to zero mean and unit variance separately (Eq. 1),
then the 200-d binocular vector is scaled to unit length. When both eyes are textured that is
Eq. 1 divided by the constant ``sqrt(200)``: no direction or ranking changes, and the GASSOM
emission model gets the unit-length inputs it assumes (energies in [0, 1], reconstruction
error = 1 - best response). A flat (zero-variance) eye patch becomes zeros, never NaN; the
other eye's half then gets the whole unit length. Without that, a patch whose one eye sees
nothing (an eye window off the stereo pair, zero-padded) has half the energy and hence half
the reconstruction error of any binocular patch, and the vergence learner is rewarded for
looking off the image (docs/deviations.md, "Binocular patch length"). All-flat patches stay
zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from aec_nodes._compiled import jit

__all__ = [
    "PATCH_SIZE",
    "VERGENCE_STRIDE",
    "ScaleSpec",
    "SCALES",
    "SCALE_NAMES",
    "downsample",
    "centre_window",
    "image_patches",
    "normalise_patches",
    "vergence_patches",
    "WIDE_SIZE",
    "wide_scale_spec",
    "scale_patches",
    "saliency_patches",
    "saliency_input",
]

PATCH_SIZE = 10
VERGENCE_STRIDE = 5
_EPS = 1e-6


@dataclass(frozen=True)
class ScaleSpec:
    """One vergence scale: a ``window`` x ``window`` crop down-sampled by ``factor``."""

    name: str
    window: int
    factor: int

    @property
    def size(self) -> int:
        """Side of the down-sampled input in pixels (55 for all three paper scales)."""
        return self.window // self.factor

    @property
    def positions(self) -> int:
        """Patch positions at the vergence stride (100 for the paper's scales, 9 for the wide
        scale): how many patches each frame's GASSOM update sums over."""
        return ((self.size - PATCH_SIZE) // VERGENCE_STRIDE + 1) ** 2


SCALES: tuple[ScaleSpec, ...] = (
    ScaleSpec("coarse", 220, 4),
    ScaleSpec("medium", 110, 2),
    ScaleSpec("fine", 55, 1),
)
SCALE_NAMES: tuple[str, ...] = tuple(s.name for s in SCALES)
# The optional fourth, "wide" scale (not in the paper): a WIDE_SIZE x WIDE_SIZE input, so 3 x 3
# patches at the vergence stride, each covering 10 x factor image pixels. Its capture range
# grows with the factor (see AgentConfig.wide_scale).
WIDE_SIZE = 20


def wide_scale_spec(factor: int) -> ScaleSpec:
    """The wide scale of down-sampling ``factor``: a ``WIDE_SIZE * factor`` px window."""
    if not (isinstance(factor, int) and factor >= 2 and factor % 2 == 0):
        raise ValueError(f"expected an even integer wide-scale factor >= 2, got {factor!r}")
    return ScaleSpec("wide", WIDE_SIZE * factor, factor)


def _cubic(x: np.ndarray) -> np.ndarray:
    """Keys cubic kernel with a = -0.5 (MATLAB's ``cubic``)."""
    ax = np.abs(x)
    ax2, ax3 = ax * ax, ax * ax * ax
    return np.where(
        ax <= 1,
        1.5 * ax3 - 2.5 * ax2 + 1,
        np.where(ax <= 2, -0.5 * ax3 + 2.5 * ax2 - 4 * ax + 2, 0.0),
    )


_KERNELS: dict[int, np.ndarray] = {}


def _kernel(factor: int) -> np.ndarray:
    """The 4*factor taps of the anti-aliased cubic for an even integer factor (cached)."""
    k = _KERNELS.get(factor)
    if k is None:
        taps = np.arange(4 * factor, dtype=np.float64) - (2 * factor - 0.5)
        w = _cubic(taps / factor)
        k = (w / w.sum()).astype(np.float32)
        _KERNELS[factor] = k
    return k


@lru_cache(maxsize=32)
def _resize_matrix(n: int, factor: int) -> np.ndarray:
    """(n // factor, n) float32: the anti-aliased cubic of ``factor`` with symmetric edges
    folded in, so down-sampling one axis is one matrix product (read-only, cached)."""
    k = _kernel(factor).astype(np.float64)
    pad = 3 * factor // 2  # output i reads input f*i - 1.5f .. f*i + 2.5f - 1
    src = factor * np.arange(n // factor)[:, None] + np.arange(k.size)[None, :] - pad
    src = np.where(src < 0, -src - 1, np.where(src >= n, 2 * n - src - 1, src))  # symmetric
    mat = np.zeros((n // factor, n))
    np.add.at(mat, (np.repeat(np.arange(n // factor), k.size), src.ravel()), np.tile(k, n // factor))
    mat = mat.astype(np.float32)
    mat.setflags(write=False)
    return mat


def downsample(image: np.ndarray, factor: int) -> np.ndarray:
    """Down-sample by an integer factor like MATLAB ``imresize(image, 1/factor, 'bicubic')``.

    Parameters
    ----------
    image : (H, W) array, H and W multiples of ``factor``.
    factor : 1 (copy as float32) or an even integer.

    Returns
    -------
    (H // factor, W // factor) float32
    """
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2:
        raise ValueError(f"expected a 2-D greyscale image, got shape {img.shape}")
    if factor == 1:
        return img.copy()
    if factor < 1 or factor % 2:
        raise ValueError(f"expected factor 1 or an even integer >= 2, got {factor}")
    h, w = img.shape
    if h % factor or w % factor:
        raise ValueError(f"expected image sides divisible by {factor}, got shape {img.shape}")
    return _resize_matrix(h, factor) @ img @ _resize_matrix(w, factor).T


def centre_window(image: np.ndarray, size: int) -> np.ndarray:
    """The ``size`` x ``size`` crop centred on the image centre (the fixation point)."""
    h, w = image.shape[:2]
    if size > h or size > w:
        raise ValueError(f"expected an image of at least {size}x{size}, got {h}x{w}")
    r0 = (h - size) // 2
    c0 = (w - size) // 2
    return image[r0 : r0 + size, c0 : c0 + size]


def image_patches(image: np.ndarray, stride: int, size: int = PATCH_SIZE) -> np.ndarray:
    """All ``size`` x ``size`` patches at ``stride``, raw (no normalisation).

    Returns
    -------
    (rows, cols, size * size) float32, row-major pixel order inside each patch.
    """
    img = np.asarray(image, dtype=np.float32)
    win = np.lib.stride_tricks.sliding_window_view(img, (size, size))[::stride, ::stride]
    rows, cols = win.shape[:2]
    return win.reshape(rows, cols, size * size)


def normalise_patches(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Binocular vectors from matching monocular patches (Eq. 1), unit length when not flat.

    Parameters
    ----------
    left, right : (n, 100) raw patches of the left and right eye.

    Returns
    -------
    (n, 200) float32: each half zero mean and unit variance, then the vector scaled to unit
    length (``1 / sqrt(200)`` when neither half is flat). A flat half is zero.
    """
    if left.shape != right.shape or left.ndim != 2:
        raise ValueError(
            f"expected two (n, d) arrays of equal shape, got {left.shape} and {right.shape}"
        )
    # np.stack returns a new array, so the in-place normalisation never touches the inputs
    return _normalise_halves(np.stack([left, right], axis=1).astype(np.float32, copy=False))


def _normalise_halves(halves: np.ndarray) -> np.ndarray:
    """:func:`normalise_patches` of (..., 2, d) float32 monocular pairs -> (..., 2d), in place.

    ``halves`` must be a C-contiguous array the caller owns: it is overwritten.
    """
    d = halves.shape[-1]
    _normalise_pairs(halves.reshape(-1, 2, d))
    return halves.reshape(*halves.shape[:-2], 2 * d)


@jit
def _normalise_pairs(pairs):  # noqa: ANN001, ANN202
    """Normalise (n, 2, d) float32 pairs in place, one pass per half (sums in float64)."""
    n, _, d = pairs.shape
    std = np.empty(2)
    for j in range(n):
        for e in range(2):
            total = 0.0
            for i in range(d):
                total += pairs[j, e, i]
            mean = np.float32(total / d)
            sq = 0.0
            for i in range(d):
                c = pairs[j, e, i] - mean
                pairs[j, e, i] = c
                sq += c * c
            std[e] = np.sqrt(sq / d)
        # unit variance per textured half, then unit length: each textured half has norm
        # sqrt(d) after the first step, so the vector's squared norm is d * n_textured
        n_textured = (std[0] > _EPS) + (std[1] > _EPS)
        for e in range(2):
            scale = np.float32(0.0)
            if std[e] > _EPS:
                scale = np.float32(1.0 / (std[e] * np.sqrt(d * n_textured)))
            for i in range(d):
                pairs[j, e, i] *= scale


def _binocular_halves(eyes: np.ndarray, stride: int) -> np.ndarray:
    """Raw patches of (..., 2, H, W) eye images at ``stride`` -> (..., positions, 2, 100) float32.

    A fresh contiguous array (row-major positions) :func:`_normalise_halves` may overwrite.
    """
    h, w = eyes.shape[-2:]
    rows, cols = (h - PATCH_SIZE) // stride + 1, (w - PATCH_SIZE) // stride + 1
    lead = eyes.shape[:-3]
    flat = np.ascontiguousarray(eyes, dtype=np.float32).reshape(-1, 2, h, w)
    halves = np.empty((flat.shape[0], rows * cols, 2, PATCH_SIZE * PATCH_SIZE), np.float32)
    _copy_windows(flat, stride, cols, halves)
    return halves.reshape(*lead, rows * cols, 2, PATCH_SIZE * PATCH_SIZE)


@jit
def _copy_windows(eyes, stride, cols, out):  # noqa: ANN001, ANN202
    """``out[s, p, e]`` = the row-major window of eye ``e`` of stack ``s`` at position ``p``."""
    for s in range(out.shape[0]):
        for p in range(out.shape[1]):
            r0, c0 = (p // cols) * stride, (p % cols) * stride
            for e in range(2):
                for r in range(PATCH_SIZE):
                    for c in range(PATCH_SIZE):
                        out[s, p, e, r * PATCH_SIZE + c] = eyes[s, e, r0 + r, c0 + c]


def vergence_patches(left: np.ndarray, right: np.ndarray) -> dict[str, np.ndarray]:
    """The three-scale vergence input: 100 binocular patches per scale, fixation at the centre.

    Parameters
    ----------
    left, right : (H, W) greyscale images (uint8 or float), H, W >= 220.

    Returns
    -------
    {"coarse", "medium", "fine"} -> (100, 200) float32, see :func:`normalise_patches`.
    """
    _check_pair(left, right)
    # the three scales' inputs share one size, so patches and normalisation run on them stacked
    size = SCALES[0].size
    inputs = np.empty((len(SCALES), 2, size, size), np.float32)
    for s, spec in enumerate(SCALES):
        for e, image in enumerate((left, right)):
            inputs[s, e] = downsample(centre_window(image, spec.window), spec.factor)
    x = _normalise_halves(_binocular_halves(inputs, VERGENCE_STRIDE))
    return {spec.name: x[s] for s, spec in enumerate(SCALES)}


def scale_patches(left: np.ndarray, right: np.ndarray, spec: ScaleSpec) -> np.ndarray:
    """The binocular patches of one scale ``spec`` at the vergence stride, fixation at the
    centre: (positions, 200) float32, normalised like :func:`vergence_patches`."""
    _check_pair(left, right)
    eyes = np.stack([downsample(centre_window(image, spec.window), spec.factor)
                     for image in (left, right)])
    return _normalise_halves(_binocular_halves(eyes, VERGENCE_STRIDE))


def saliency_input(image: np.ndarray, factor: int = 4) -> np.ndarray:
    """The coarse whole-image input for saliency: the largest centred crop whose sides are
    multiples of ``factor``, down-sampled by ``factor`` (the rig already aligned the fixations)."""
    h, w = image.shape[:2]
    return downsample(image[: h - h % factor, : w - w % factor], factor)


def saliency_patches(
    left: np.ndarray, right: np.ndarray
) -> tuple[np.ndarray, tuple[int, int]]:
    """Coarse-scale binocular patches at stride 1 over the whole image pair (saliency input).

    Returns
    -------
    x : (rows * cols, 200) float32, row-major over patch positions.
    grid : (rows, cols) = (H/4 - 9, W/4 - 9), e.g. (51, 71) for 240x320.
    """
    _check_pair(left, right)
    eyes = np.stack([saliency_input(image) for image in (left, right)])
    rows, cols = (n - PATCH_SIZE + 1 for n in eyes.shape[1:])
    if rows < 1 or cols < 1:
        raise ValueError(f"expected images of at least {4 * PATCH_SIZE} px a side, got {left.shape}")
    return _normalise_halves(_binocular_halves(eyes, 1)), (rows, cols)


def _check_pair(left: np.ndarray, right: np.ndarray) -> None:
    if left.ndim != 2 or left.shape != right.shape:
        raise ValueError(
            f"expected two greyscale images of equal shape (H, W), got {left.shape} and "
            f"{right.shape}"
        )
