"""Itti-Koch-Niebur (1998) saliency on grey images: the intensity and orientation channels.

The paper's Itti baseline sees grey images, so the colour channel is absent. Intensity feature
maps are centre-surround differences ``|I(c) - I(s)|`` across a Gaussian pyramid (centre levels
c in {2, 3, 4}, surround s = c + {3, 4}, surround interpolated to the centre's size);
orientation maps are the same differences of ``|Gabor_theta * L(level)|`` on the Laplacian
pyramid at 0, 45, 90 and 135 degrees. Every map goes through the normalisation operator N(.):
scale to [0, 1], then multiply by ``(1 - m)^2`` with m the mean of the map's other local maxima,
which promotes maps with one strong peak and suppresses maps with many comparable ones.
Conspicuity maps are summed at level 4 and ``S = (N(I) + N(O)) / 2`` is resized to the image.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy.ndimage import maximum_filter

__all__ = ["itti_koch", "normalise_map"]

_LEVEL_OUT = 4
_GABOR_SIZE = 9
_GABOR_SIGMA = 2.0
_GABOR_WAVELENGTH = 4.0  # cycles of ~4 px on each level: tuned to the Laplacian band


def normalise_map(m: np.ndarray, neighbourhood: int = 3) -> np.ndarray:
    """Itti's N(.) with M = 1: scale to [0, 1], then weight by (1 - mean other local max)^2.

    Local maxima are strictly positive points equal to the maximum of their ``neighbourhood``;
    one occurrence of the global maximum is excluded. A zero map stays zero.
    """
    m = np.asarray(m, dtype=np.float32)
    top = float(m.max()) if m.size else 0.0
    if not np.isfinite(top) or top <= 0.0:
        return np.zeros_like(m)
    m = np.maximum(m, 0.0) / top
    peaks = m[(m == maximum_filter(m, size=neighbourhood, mode="constant")) & (m > 0)]
    others = np.sort(peaks)[:-1]  # drop one global maximum (value 1)
    mean_other = float(others.mean()) if others.size else 0.0
    return m * np.float32((1.0 - mean_other) ** 2)


def _pyramid(image: np.ndarray, levels: int) -> list[np.ndarray]:
    pyr = [image]
    for _ in range(levels):
        pyr.append(cv2.pyrDown(pyr[-1]))
    return pyr


def _resize(m: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    return cv2.resize(m, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)


def _centre_surround(
    pyr: list[np.ndarray], centres: tuple[int, ...], deltas: tuple[int, ...], out: tuple[int, int]
) -> np.ndarray:
    """Across-scale sum at the output level of N(|P(c) - P(c + delta)|)."""
    acc = np.zeros(out, dtype=np.float32)
    for c in centres:
        for d in deltas:
            diff = np.abs(pyr[c] - _resize(pyr[c + d], pyr[c].shape))
            acc += _resize(normalise_map(diff), out)
    return acc


def itti_koch(
    image: np.ndarray,
    *,
    centres: tuple[int, ...] = (2, 3, 4),
    deltas: tuple[int, ...] = (3, 4),
    orientations: tuple[float, ...] = (0.0, 45.0, 90.0, 135.0),
) -> np.ndarray:
    """Itti-Koch saliency of a grey image.

    Parameters
    ----------
    image : (H, W) grey image, uint8 (scaled to 0-1) or float.
    centres, deltas : pyramid centre levels and surround offsets.
    orientations : Gabor orientations in degrees.

    Returns
    -------
    (H, W) float32 saliency in [0, 1], finite (zeros for a constant image).
    """
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 2:
        raise ValueError(f"expected a 2-D grey image, got shape {img.shape}")
    if image.dtype == np.uint8:
        img = img / np.float32(255.0)
    if not centres or not deltas or min(centres) < 0 or min(deltas) < 1:
        raise ValueError(f"expected centres >= 0 and deltas >= 1, got {centres} and {deltas}")
    top = max(centres) + max(deltas)
    gauss = _pyramid(img, top)
    out = gauss[_LEVEL_OUT if _LEVEL_OUT <= top else top].shape
    intensity = _centre_surround(gauss, centres, deltas, out)

    # Laplacian levels: band-pass, so the Gabor sees local structure not the mean
    lap = [g - _resize(gauss[i + 1], g.shape) for i, g in enumerate(gauss[:-1])] + [gauss[-1]]
    orientation = np.zeros(out, dtype=np.float32)
    for theta in orientations:
        kern = cv2.getGaborKernel(
            (_GABOR_SIZE, _GABOR_SIZE), _GABOR_SIGMA, np.deg2rad(theta), _GABOR_WAVELENGTH, 1.0, 0.0
        ).astype(np.float32)
        kern -= kern.mean()  # zero DC: a flat level gives no orientation energy
        opyr = [np.abs(cv2.filter2D(level, -1, kern, borderType=cv2.BORDER_REFLECT))
                for level in lap]
        orientation += normalise_map(_centre_surround(opyr, centres, deltas, out))

    s = 0.5 * (normalise_map(intensity) + normalise_map(orientation))
    s = _resize(s, img.shape)
    top_value = float(s.max())
    return s / np.float32(top_value) if top_value > 0 else np.zeros_like(s)
