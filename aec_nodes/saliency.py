"""Saliency maps for saccade targets: BAIM (paper Eqs. 13-17) and the baselines of Fig. 5.

Two BAIM variants, selected by ``variant``:

``"paper"`` (default, the paper's text, Eqs. 13-17)
    Response maps are squared projections of the *coarse* (x4 bicubic-down-sampled) binocular
    patches at stride 1, left/right normalised separately
    (:func:`aec_nodes.patches.saliency_patches`), so a 240x320 pair gives (K, 51, 71) maps.
    Each map is scaled to 0-1 on its own; histograms have ``K = round(sqrt(P_sal))``
    equal-width bins ``[k/K, (k+1)/K)`` (the value 1 falls in the last bin, otherwise each
    map's maximum would get probability ``alpha``), ``p = alpha + (1 - alpha) h``,
    ``alpha = 1e-6``, ``S = sum_n -ln p_n``. GBAIM takes the histogram over the
    whole map, LBAIM over the 31x31 patches around the fixation (cropped at the map border), with
    ``h`` normalised by the number of patches it counts. The coarse map is zero-padded to the coarse
    image size (5 before, 4 after, so a value sits at its patch centre) and up-sampled x4
    (pixel replication) to full resolution.

``"released"`` (the authors' MATLAB code, github.com/HKUST-NISL/BAIM ``GBAIM.m`` / ``LBAIM.m``)
    Raw patches of the full-resolution images, ``im2double`` scaling (uint8 / 255), no
    normalisation, no down-sampling: (K, 231, 311) maps for 240x320. One min/max over *all* given
    subspaces' responses; ``imhist``-style bins centred on ``k/(B-1)`` (a value goes to bin
    ``round(x (B-1))``) with B = 100 (GBAIM) or 55 (LBAIM); LBAIM histograms over the 41x41
    response-map entries ``fixpoint +- 20``; ``p = count / sum(count)``; ``S = sum_n -ln(p_n +
    1e-6)``; then ``filter2(fspecial('gaussian', [30 30], 5), S)``, squaring, and padding to the
    image size with the map's minimum (5 rows/columns before, 4 after). The fixation is
    interpreted exactly as the MATLAB ``fixpoint``: 1-based response-map indices, numerically
    ``(H/2, W/2) = (120, 160)`` for the image centre as in ``run_BAIM.m``. Only three deviations,
    all where MATLAB would fail: a map with max == min gives zeros instead of NaN, the LBAIM
    window is cropped at the map border instead of raising an index error, and fixations are
    rounded to integers. Basis vectors are in this project's patch layout (left half then right,
    row-major pixels); :func:`bases_from_matlab` converts the authors' column-major bases.

Baselines: ``"random"`` (uniform map, Eq. 19 then samples uniformly), ``"itti"`` (Itti, Koch &
Niebur 1998 on the grey left image, :mod:`aec_nodes.saliency_itti`), ``"aim"`` (Bruce & Tsotsos
2009: monocular self-information of the coarse left image's responses to a fixed ICA basis,
:mod:`aec_nodes.aim_basis`, with the same histogram estimate as GBAIM in the chosen variant's
paper form). All five kinds share one call signature, see :func:`make_saliency`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aec_nodes.patches import PATCH_SIZE, image_patches, saliency_input, saliency_patches

__all__ = [
    "BAIM_KINDS",
    "KINDS",
    "SHARPENINGS",
    "VARIANTS",
    "SaliencyConfig",
    "SaliencyFn",
    "aim_maps",
    "aim_saliency",
    "baim_paper",
    "baim_released",
    "bases_from_matlab",
    "coarse_fixation_index",
    "correlation_coefficient",
    "feature_subset",
    "load_bases",
    "make_saliency",
    "response_maps",
    "saliency_support",
]

KINDS: tuple[str, ...] = ("random", "itti", "aim", "gbaim", "lbaim")
BAIM_KINDS: tuple[str, ...] = ("gbaim", "lbaim")
"""The binocular kinds: their maps come from the encoder's coarse bases (:func:`response_maps`)."""
VARIANTS: tuple[str, ...] = ("paper", "released")
SHARPENINGS: tuple[str, ...] = ("none", "smooth_square", "stretch")
COARSE_FACTOR = 4
_PAD_BEFORE = PATCH_SIZE // 2  # 5: a patch's value sits at its centre (4.5 from its corner)
_PAD_AFTER = PATCH_SIZE - 1 - _PAD_BEFORE  # 4
_RANGE_EPS = 1e-12

SaliencyFn = Callable[..., np.ndarray]


@dataclass(frozen=True)
class SaliencyConfig:
    """Hyper-parameters of the saliency maps.

    Parameters
    ----------
    variant : "paper" (Eqs. 13-17) or "released" (the authors' MATLAB code), for BAIM kinds.
    n_features : size of the random feature subset the caller passes (Eq. 13, Fig. 4).
    alpha : floor of the paper variant's probabilities (Eq. 15).
    bins : histogram bins; None = variant default (paper: round(sqrt(P_sal)); released:
        100 for GBAIM, 55 for LBAIM).
    lbaim_window : side of the LBAIM histogram window in patches; None = 31 (paper) or 41
        (released).
    itti_centres, itti_deltas : Itti-Koch centre levels c and surround offsets delta
        (s = c + delta).
    itti_orientations : Gabor orientations in degrees.
    aim_basis_path : .npz with an ``filters`` (n, 100) array; None = the shipped basis.
    sharpen : post-processing of the paper variant's BAIM self-information map before it is
        padded (an option, not the paper): "none" (default, Eqs. 13-17 and Eq. 19 as written);
        "smooth_square", the released code's contrast step at the paper's coarse scale (its
        30x30, sigma 5 px Gaussian is 8 taps, sigma 1.25 on the x4 coarse grid, then squared);
        "stretch", the map minus its minimum over the patch grid (Eq. 13's sum of 25
        self-informations carries a common offset that keeps Eq. 19 near uniform). Measured
        with ``python -m aec_nodes.selection_effects`` on the natural worlds, both concentrate
        Eq. 19 only a little (sampling entropy ratio 0.997 -> 0.98-0.99) and lower Fig. 7's
        entropy further: the paper map's unit-variance patches do not see contrast, so what
        they sharpen is not a preference for texture. ``variant="released"`` is the map that
        follows texture (ratio 0.94-0.96, Fig. 7 +0.2 to +1.2 bits over random).
    """

    variant: str = "paper"
    n_features: int = 25
    alpha: float = 1e-6
    bins: int | None = None
    lbaim_window: int | None = None
    itti_centres: tuple[int, ...] = (2, 3, 4)
    itti_deltas: tuple[int, ...] = (3, 4)
    itti_orientations: tuple[float, ...] = (0.0, 45.0, 90.0, 135.0)
    aim_basis_path: str | None = None
    sharpen: str = "none"

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"expected variant in {VARIANTS}, got {self.variant!r}")
        if self.sharpen not in SHARPENINGS:
            raise ValueError(f"expected sharpen in {SHARPENINGS}, got {self.sharpen!r}")
        if self.sharpen != "none" and self.variant != "paper":
            msg = (f"expected sharpen 'none' with variant {self.variant!r} (the released maps are "
                   f"smoothed and squared already), got {self.sharpen!r}")
            raise ValueError(msg)
        if self.n_features < 1:
            raise ValueError(f"expected n_features >= 1, got {self.n_features}")
        if not 0.0 <= self.alpha < 1.0:
            raise ValueError(f"expected alpha in [0, 1), got {self.alpha}")
        if self.bins is not None and self.bins < 2:
            raise ValueError(f"expected bins >= 2 or None, got {self.bins}")
        if self.lbaim_window is not None and (self.lbaim_window < 1 or self.lbaim_window % 2 == 0):
            raise ValueError(f"expected an odd lbaim_window >= 1 or None, got {self.lbaim_window}")


# ----------------------------------------------------------------------------- response maps


def _check_bases(bases: np.ndarray, dim: int) -> np.ndarray:
    b = np.asarray(bases, dtype=np.float32)
    if b.ndim != 3 or b.shape[1] != dim or b.shape[2] != 2:
        raise ValueError(f"expected bases of shape (K, {dim}, 2), got {b.shape}")
    return b


def response_maps(
    left: np.ndarray, right: np.ndarray, bases: np.ndarray, variant: str = "paper"
) -> np.ndarray:
    """Squared projections of every stride-1 binocular patch onto K 2-d subspaces (Eq. 2).

    Parameters
    ----------
    left, right : (H, W) greyscale images of the fixated pair.
    bases : (K, 200, 2) orthonormal (or any) subspace bases, left half first.
    variant : "paper" (coarse, normalised patches) or "released" (raw full-resolution patches
        in 0-1); see the module docstring.

    Returns
    -------
    (K, rows, cols) float32; paper: rows = H/4 - 9, released: rows = H - 9.
    """
    b = _check_bases(bases, 2 * PATCH_SIZE * PATCH_SIZE)
    k = b.shape[0]
    # (200, 2K): one GEMM for all subspaces, the expensive step of the whole saliency pipeline
    w = np.ascontiguousarray(b.transpose(1, 0, 2).reshape(b.shape[1], 2 * k))
    if variant == "paper":
        x, (rows, cols) = saliency_patches(left, right)
        proj = x @ w
    elif variant == "released":
        if left.ndim != 2 or left.shape != right.shape:
            raise ValueError(
                f"expected two greyscale images of equal shape (H, W), got {left.shape} and "
                f"{right.shape}"
            )
        scale = np.float32(1.0 / 255.0) if left.dtype == np.uint8 else np.float32(1.0)
        d = PATCH_SIZE * PATCH_SIZE
        pl = image_patches(np.asarray(left, dtype=np.float32) * scale, 1)
        pr = image_patches(np.asarray(right, dtype=np.float32) * scale, 1)
        rows, cols = pl.shape[:2]
        # two GEMMs instead of concatenating 2 x 7 M floats into one binocular array
        proj = pl.reshape(-1, d) @ w[:d] + pr.reshape(-1, d) @ w[d:]
    else:
        raise ValueError(f"expected variant in {VARIANTS}, got {variant!r}")
    proj *= proj
    energy = proj[:, 0::2] + proj[:, 1::2]  # (P, K)
    return np.ascontiguousarray(energy.T).reshape(k, rows, cols)


def feature_subset(n_total: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``n`` distinct random subspaces out of ``n_total`` (Eq. 13's subset), sorted."""
    if not 1 <= n <= n_total:
        raise ValueError(f"expected 1 <= n <= n_total = {n_total}, got {n}")
    return np.sort(rng.choice(n_total, size=n, replace=False))


def bases_from_matlab(bases1: np.ndarray, bases2: np.ndarray) -> np.ndarray:
    """Convert the authors' MATLAB bases (two (200, K) arrays, column-major 10x10 halves as
    produced by ``im2col``) to this project's (K, 200, 2) row-major layout."""
    b = np.stack([np.asarray(bases1), np.asarray(bases2)], axis=-1)  # (200, K, 2)
    if b.shape[0] != 2 * PATCH_SIZE * PATCH_SIZE:
        raise ValueError(f"expected bases of shape (200, K), got {np.shape(bases1)}")
    p = PATCH_SIZE
    # (eye, col, row, K, 2) in MATLAB's order -> (eye, row, col, K, 2)
    b = b.reshape(2, p, p, -1, 2).transpose(0, 2, 1, 3, 4).reshape(2 * p * p, -1, 2)
    return np.ascontiguousarray(b.transpose(1, 0, 2), dtype=np.float32)


def load_bases(path: str | Path) -> np.ndarray:
    """Coarse bases (N, 200, 2) from a state file (``aec_nodes.state``, an agent's or the
    encoder's, with ``encoder/coarse/bases``) or an .npz holding a ``bases`` array."""
    from aec_nodes.state import StateFormatError, load_state

    try:
        bases = load_state(path)["encoder"]["coarse"]["bases"]
    except StateFormatError:
        with np.load(path) as data:
            if "bases" not in data.files:
                raise ValueError(f"expected a state file or an .npz with 'bases' in {path}, "
                                 f"got keys {data.files}") from None
            bases = data["bases"]
    except KeyError as exc:
        raise ValueError(f"expected encoder/coarse/bases in the state file {path}") from exc
    bases = np.asarray(bases, dtype=np.float32)
    if bases.ndim != 3 or bases.shape[1:] != (200, 2):
        raise ValueError(f"expected bases of shape (N, 200, 2) in {path}, got {bases.shape}")
    return bases


# ----------------------------------------------------------------------------- BAIM, paper


def coarse_fixation_index(fixation: tuple[float, float], grid: tuple[int, int]) -> tuple[int, int]:
    """The coarse patch whose centre is nearest the full-resolution pixel ``(row, col)``.

    Coarse pixel i covers full pixels 4i..4i+3 and patch r is centred on coarse 4.5 + r, so its
    centre is full pixel 4r + 19.5; clipped into the ``grid`` of patches.
    """
    r = int(round((fixation[0] - (COARSE_FACTOR * (PATCH_SIZE - 1) / 2 + 1.5)) / COARSE_FACTOR))
    c = int(round((fixation[1] - (COARSE_FACTOR * (PATCH_SIZE - 1) / 2 + 1.5)) / COARSE_FACTOR))
    return min(max(r, 0), grid[0] - 1), min(max(c, 0), grid[1] - 1)


def _window(centre: tuple[int, int], half: int, grid: tuple[int, int]) -> tuple[slice, slice]:
    r, c = centre
    return (
        slice(max(r - half, 0), min(r + half + 1, grid[0])),
        slice(max(c - half, 0), min(c + half + 1, grid[1])),
    )


def _check_maps(maps: np.ndarray) -> np.ndarray:
    m = np.asarray(maps, dtype=np.float32)
    if m.ndim != 3 or min(m.shape) < 1:
        raise ValueError(f"expected response maps of shape (K, rows, cols), got {m.shape}")
    return m


def _self_information(
    bins_idx: np.ndarray, window: tuple[slice, slice] | None, n_bins: int, floor: float,
    released: bool,
) -> np.ndarray:
    """Sum over maps of -ln p of each entry's bin, histograms from ``window`` (None = all).

    ``bins_idx`` : (K, rows, cols) int bin indices in [0, n_bins).
    """
    k = bins_idx.shape[0]
    src = bins_idx if window is None else bins_idx[:, window[0], window[1]]
    offsets = (np.arange(k, dtype=np.intp) * n_bins)[:, None, None]
    counts = np.bincount((src + offsets).ravel(), minlength=k * n_bins).reshape(k, n_bins)
    h = counts / float(src[0].size)
    if released:
        info = -np.log(h + floor)  # -log(histo/sum(histo) + 1e-6)
    else:
        info = -np.log(floor + (1.0 - floor) * h)  # Eq. 15 with alpha = floor
    # float64 keeps the released variant's sums bit-comparable with MATLAB's doubles
    table = info.ravel() if released else info.astype(np.float32).ravel()
    return table[bins_idx + offsets].sum(axis=0)


def baim_paper(
    maps: np.ndarray,
    fixation: tuple[float, float] | None = None,
    *,
    window: int = 31,
    bins: int | None = None,
    alpha: float = 1e-6,
    image_shape: tuple[int, int] | None = None,
    sharpen: str = "none",
) -> np.ndarray:
    """GBAIM (``fixation=None``) or LBAIM saliency as in the paper's text (Eqs. 13-17).

    Parameters
    ----------
    maps : (K, rows, cols) coarse response maps from ``response_maps(..., variant="paper")``.
    fixation : full-resolution (row, col) of the current fixation; None = GBAIM.
    window : LBAIM histogram window side in patches (31).
    bins : histogram bins; None = round(sqrt(rows * cols)).
    alpha : probability floor (Eq. 15).
    image_shape : full-resolution output shape; None = 4 (rows + 9), 4 (cols + 9). A larger
        shape (image sides not multiples of 4) is zero-filled at the bottom/right, where
        :func:`aec_nodes.patches.saliency_input` cropped.
    sharpen : :data:`SHARPENINGS` post-processing of the patch grid (``SaliencyConfig.sharpen``).

    Returns
    -------
    (H, W) float32 saliency, >= 0, finite.
    """
    m = _check_maps(maps)
    k, rows, cols = m.shape
    n_bins = int(round(np.sqrt(rows * cols))) if bins is None else int(bins)
    lo = m.min(axis=(1, 2), keepdims=True)
    span = m.max(axis=(1, 2), keepdims=True) - lo
    scale = np.where(span > _RANGE_EPS, n_bins / np.maximum(span, _RANGE_EPS), 0.0)
    idx = np.minimum(((m - lo) * scale.astype(np.float32)).astype(np.intp), n_bins - 1)
    win = None
    if fixation is not None:
        win = _window(coarse_fixation_index(fixation, (rows, cols)), window // 2, (rows, cols))
    s = _self_information(idx, win, n_bins, alpha, released=False)
    return _pad_upsample(_sharpened(s, sharpen), image_shape)


def _sharpened(s: np.ndarray, how: str) -> np.ndarray:
    """``SaliencyConfig.sharpen`` applied to a (rows, cols) patch-grid map."""
    if how == "none":
        return s
    if how == "stretch":
        return s - s.min()
    if how == "smooth_square":
        taps = _GAUSS_SIZE // COARSE_FACTOR + (_GAUSS_SIZE // COARSE_FACTOR) % 2  # 8, even
        return (_filter2_same(s, _gaussian_1d(taps, _GAUSS_SIGMA / COARSE_FACTOR)) ** 2).astype(
            np.float32
        )
    raise ValueError(f"expected sharpen in {SHARPENINGS}, got {how!r}")


def _pad_upsample(s: np.ndarray, image_shape: tuple[int, int] | None) -> np.ndarray:
    padded = np.pad(s, ((_PAD_BEFORE, _PAD_AFTER), (_PAD_BEFORE, _PAD_AFTER)))
    full = np.repeat(np.repeat(padded, COARSE_FACTOR, axis=0), COARSE_FACTOR, axis=1)
    if image_shape is None or tuple(image_shape) == full.shape:
        return full
    h, w = image_shape
    if h < full.shape[0] or w < full.shape[1] or h - full.shape[0] >= COARSE_FACTOR \
            or w - full.shape[1] >= COARSE_FACTOR:
        raise ValueError(
            f"expected an image shape of {full.shape} up to +3 per side for these maps, got "
            f"{tuple(image_shape)}"
        )
    out = np.zeros((h, w), dtype=np.float32)
    out[: full.shape[0], : full.shape[1]] = full
    return out


def saliency_support(
    kind: str, image_shape: tuple[int, int], variant: str = "paper"
) -> np.ndarray:
    """Pixels where a ``kind`` map holds patch values: not its padded border.

    BAIM maps of the paper variant and AIM maps are zero-padded coarse patch grids (20 px top and
    left, 16 px bottom and right at 240x320, a quarter of the image), released-variant BAIM
    maps are padded with their minimum (5 px before, 4 after); Itti and random maps cover the
    whole image. Fig. 11's random baseline over this support keeps the border from passing for a
    preference.

    Returns
    -------
    (H, W) bool.
    """
    if kind not in KINDS:
        raise ValueError(f"expected kind in {KINDS}, got {kind!r}")
    if variant not in VARIANTS:
        raise ValueError(f"expected variant in {VARIANTS}, got {variant!r}")
    h, w = image_shape
    if kind in ("random", "itti"):
        return np.ones((h, w), dtype=bool)
    if kind in BAIM_KINDS and variant == "released":
        out = np.zeros((h, w), dtype=bool)
        out[_PAD_BEFORE : h - _PAD_AFTER, _PAD_BEFORE : w - _PAD_AFTER] = True
        return out
    grid = (h // COARSE_FACTOR - (PATCH_SIZE - 1), w // COARSE_FACTOR - (PATCH_SIZE - 1))
    return _pad_upsample(np.ones(grid, dtype=np.float32), (h, w)) > 0


# ----------------------------------------------------------------------------- BAIM, released


_GAUSS_SIZE = 30
_GAUSS_SIGMA = 5.0


def _gaussian_1d(size: int = _GAUSS_SIZE, sigma: float = _GAUSS_SIGMA) -> np.ndarray:
    """1-D factor of ``fspecial('gaussian', [size size], sigma)``, by default the released
    code's [30 30], 5 (the 2-D kernel is its outer product; no tap falls under MATLAB's eps
    cut-off)."""
    x = np.arange(size, dtype=np.float64) - (size - 1) / 2.0
    g = np.exp(-(x * x) / (2.0 * sigma**2))
    return g / g.sum()


def _filter2_same(x: np.ndarray, g: np.ndarray) -> np.ndarray:
    """MATLAB ``filter2(g' * g, x, 'same')`` for an even-length symmetric ``g``: output i
    averages inputs i - (n/2 - 1) .. i + n/2 with zero padding (conv2 'same' takes the full
    result from offset floor(n/2))."""
    n = g.size
    before, after = n // 2 - 1, n // 2
    y = np.pad(x.astype(np.float64), ((before, after), (0, 0)))
    y = np.lib.stride_tricks.sliding_window_view(y, n, axis=0) @ g
    y = np.pad(y, ((0, 0), (before, after)))
    return np.lib.stride_tricks.sliding_window_view(y, n, axis=1) @ g


def baim_released(
    maps: np.ndarray,
    fixation: tuple[float, float] | None = None,
    *,
    bins: int | None = None,
    window: int = 41,
    image_shape: tuple[int, int] | None = None,
) -> np.ndarray:
    """GBAIM (``fixation=None``) or LBAIM exactly as the authors' ``GBAIM.m`` / ``LBAIM.m``.

    Parameters
    ----------
    maps : (K, rows, cols) full-resolution maps from ``response_maps(..., variant="released")``.
    fixation : MATLAB ``fixpoint``, 1-based response-map (row, col) indices, e.g. (120, 160)
        for a 240x320 image (``size(imL)/2``); None = GBAIM.
    bins : None = 100 (GBAIM) or 55 (LBAIM).
    window : LBAIM window side (41 = +-20).
    image_shape : must be None or (rows + 9, cols + 9).

    Returns
    -------
    (rows + 9, cols + 9) float32.
    """
    m = _check_maps(maps).astype(np.float64)
    k, rows, cols = m.shape
    if image_shape is not None and tuple(image_shape) != (rows + 9, cols + 9):
        raise ValueError(
            f"expected image_shape {(rows + 9, cols + 9)} for released-variant maps of "
            f"{(rows, cols)}, got {tuple(image_shape)}"
        )
    n_bins = (100 if fixation is None else 55) if bins is None else int(bins)
    lo, hi = m.min(), m.max()
    s = (m - lo) / (hi - lo) if hi - lo > _RANGE_EPS else np.zeros_like(m)
    idx = np.clip(np.floor(s * (n_bins - 1) + 0.5), 0, n_bins - 1).astype(np.intp)
    win = None
    if fixation is not None:
        # fixpoint is 1-based in MATLAB; rounding and border cropping are the only additions
        centre = (int(round(fixation[0])) - 1, int(round(fixation[1])) - 1)
        centre = (min(max(centre[0], 0), rows - 1), min(max(centre[1], 0), cols - 1))
        win = _window(centre, window // 2, (rows, cols))
    info = _self_information(idx, win, n_bins, 1e-6, released=True)
    info = _filter2_same(info, _gaussian_1d()) ** 2
    out = np.full((rows + 9, cols + 9), info.min(), dtype=np.float64)
    out[_PAD_BEFORE : _PAD_BEFORE + rows, _PAD_BEFORE : _PAD_BEFORE + cols] = info
    return out.astype(np.float32)


# ----------------------------------------------------------------------------- AIM


def aim_maps(image: np.ndarray, filters: np.ndarray) -> np.ndarray:
    """Responses of the coarse image's stride-1 patches (DC removed, 0-1 intensities) to the
    AIM filters, as (n_filters, rows, cols) float32 maps.

    ``filters`` : (n_filters, 100) from :func:`aec_nodes.aim_basis.load_aim_basis`.
    """
    f = np.asarray(filters, dtype=np.float32)
    if f.ndim != 2 or f.shape[1] != PATCH_SIZE * PATCH_SIZE:
        raise ValueError(f"expected AIM filters of shape (n, 100), got {f.shape}")
    scale = np.float32(1.0 / 255.0) if image.dtype == np.uint8 else np.float32(1.0)
    p = image_patches(saliency_input(image) * scale, 1)
    rows, cols = p.shape[:2]
    x = p.reshape(-1, p.shape[2])
    x = x - x.mean(axis=1, keepdims=True)
    return np.ascontiguousarray((x @ f.T).T).reshape(f.shape[0], rows, cols)


def aim_saliency(
    image: np.ndarray, filters: np.ndarray, *, bins: int | None = None, alpha: float = 1e-6
) -> np.ndarray:
    """AIM (Bruce & Tsotsos 2009) on a grey image: sum of -ln p of each ICA response, with p
    the whole map's histogram (the GBAIM estimate of Eqs. 14-17), at full resolution."""
    return baim_paper(aim_maps(image, filters), None, bins=bins, alpha=alpha,
                      image_shape=image.shape)


# ----------------------------------------------------------------------------- factory


def make_saliency(kind: str, cfg: SaliencyConfig | None = None) -> SaliencyFn:
    """A saliency function with one signature for all kinds.

    The returned callable is ``sal(*, left=None, right=None, maps=None, fixation=None,
    rng=None) -> (H, W) float32``: BAIM kinds need ``maps`` (from :func:`response_maps` with
    ``cfg.variant``) and, for LBAIM, ``fixation``; ``itti``/``aim`` need ``left``; ``random``
    needs ``left`` or ``maps`` only for the shape. ``right`` and ``rng`` are accepted by all so
    callers need not branch (no kind draws random numbers: "random" is the uniform map of
    Eq. 19, the sampling happens in :func:`aec_nodes.saccades.sample_target`).
    """
    cfg = SaliencyConfig() if cfg is None else cfg
    if kind not in KINDS:
        raise ValueError(f"expected kind in {KINDS}, got {kind!r}")
    released = cfg.variant == "released"

    def shape_of(left: np.ndarray | None, maps: np.ndarray | None) -> tuple[int, int]:
        if left is not None:
            return tuple(np.shape(left)[:2])  # type: ignore[return-value]
        if maps is not None:
            _, r, c = np.shape(maps)
            pad = r + PATCH_SIZE - 1, c + PATCH_SIZE - 1
            return pad if released else (COARSE_FACTOR * pad[0], COARSE_FACTOR * pad[1])
        raise ValueError(f"saliency kind {kind!r} needs left= or maps= for the output shape")

    def need(name: str, value: object) -> None:
        if value is None:
            raise ValueError(f"saliency kind {kind!r} needs {name}=, got None")

    if kind == "random":

        def sal(*, left=None, right=None, maps=None, fixation=None, rng=None) -> np.ndarray:
            return np.ones(shape_of(left, maps), dtype=np.float32)

    elif kind == "itti":
        from aec_nodes.saliency_itti import itti_koch

        def sal(*, left=None, right=None, maps=None, fixation=None, rng=None) -> np.ndarray:
            need("left", left)
            return itti_koch(left, centres=cfg.itti_centres, deltas=cfg.itti_deltas,
                             orientations=cfg.itti_orientations)

    elif kind == "aim":
        from aec_nodes.aim_basis import load_aim_basis

        filters = load_aim_basis(cfg.aim_basis_path)

        def sal(*, left=None, right=None, maps=None, fixation=None, rng=None) -> np.ndarray:
            need("left", left)
            return aim_saliency(left, filters, bins=cfg.bins, alpha=cfg.alpha)

    else:
        local = kind == "lbaim"
        window = cfg.lbaim_window or (41 if released else 31)

        def sal(*, left=None, right=None, maps=None, fixation=None, rng=None) -> np.ndarray:
            need("maps", maps)
            if local:
                need("fixation", fixation)
            fix = fixation if local else None
            shape = None if left is None else tuple(np.shape(left)[:2])
            if released:
                return baim_released(maps, fix, bins=cfg.bins, window=window, image_shape=shape)
            return baim_paper(maps, fix, window=window, bins=cfg.bins, alpha=cfg.alpha,
                              image_shape=shape, sharpen=cfg.sharpen)

    sal.__doc__ = f"{kind} saliency ({cfg.variant} variant): see aec_nodes.saliency.make_saliency"
    return sal


def correlation_coefficient(s1: np.ndarray, s2: np.ndarray) -> float:
    """Pearson CC between two saliency maps (Eq. 18); 0 if either map is constant."""
    a = np.asarray(s1, dtype=np.float64).ravel()
    b = np.asarray(s2, dtype=np.float64).ravel()
    if a.shape != b.shape:
        raise ValueError(f"expected maps of equal size, got {np.shape(s1)} and {np.shape(s2)}")
    a = a - a.mean()
    b = b - b.mean()
    den = np.sqrt((a * a).sum() * (b * b).sum())
    return float((a * b).sum() / den) if den > 0 else 0.0
