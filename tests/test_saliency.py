"""Saliency cores: response maps, BAIM (paper and released variants), Itti-Koch, AIM."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import convolve2d

from aec_nodes.aim_basis import learn_aim_basis, load_aim_basis, pink_noise
from aec_nodes.patches import saliency_patches
from aec_nodes.saliency import (
    KINDS,
    SaliencyConfig,
    baim_released,
    bases_from_matlab,
    correlation_coefficient,
    make_saliency,
    response_maps,
)

H, W = 240, 320


def _bases(k: int, seed: int = 0) -> np.ndarray:
    q = np.linalg.qr(np.random.default_rng(seed).standard_normal((k, 200, 2)))[0]
    return q.astype(np.float32)


def _grating(shape: tuple[int, int], period: float, vertical: bool) -> np.ndarray:
    rows, cols = np.mgrid[: shape[0], : shape[1]]
    phase = cols if vertical else rows
    return 0.5 + 0.4 * np.sin(2 * np.pi * phase / period)


def _u8(img: np.ndarray) -> np.ndarray:
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def _odd_patch_image() -> tuple[np.ndarray, tuple[slice, slice]]:
    """Vertical grating with one square of horizontal grating."""
    img = _grating((H, W), 16, vertical=True)
    box = (slice(64, 112), slice(200, 248))
    img[box] = _grating((48, 48), 16, vertical=False)
    return _u8(img), box


def _peak_in(s: np.ndarray, box: tuple[slice, slice], margin: int) -> bool:
    r, c = np.unravel_index(np.argmax(s), s.shape)
    return (box[0].start - margin <= r < box[0].stop + margin
            and box[1].start - margin <= c < box[1].stop + margin)


def test_response_maps_are_squared_projections() -> None:
    rng = np.random.default_rng(1)
    left = _u8(pink_noise((H, W), rng))
    right = np.roll(left, 2, axis=1)
    b = _bases(6)
    maps = response_maps(left, right, b)
    x, (rows, cols) = saliency_patches(left, right)
    assert maps.shape == (6, rows, cols) == (6, 51, 71) and maps.dtype == np.float32
    for k in range(6):
        expected = ((x @ b[k, :, 0]) ** 2 + (x @ b[k, :, 1]) ** 2).reshape(rows, cols)
        np.testing.assert_allclose(maps[k], expected, rtol=1e-4, atol=1e-6)


def test_gbaim_aim_itti_peak_at_odd_patch() -> None:
    img, box = _odd_patch_image()
    maps = response_maps(img, img, _bases(25))
    fixation = (H / 2, W / 2)
    for kind in ("gbaim", "aim", "itti"):
        s = make_saliency(kind)(left=img, right=img, maps=maps, fixation=fixation)
        assert s.shape == (H, W)
        assert _peak_in(s, box, margin=8), kind
        # the odd square as a whole is more salient than the background
        inside = s[box].mean()
        assert inside > 2 * np.delete(s.ravel(), np.ravel_multi_index(
            np.mgrid[box].reshape(2, -1), s.shape)).mean(), kind


def test_lbaim_depends_on_fixation_and_gbaim_does_not() -> None:
    img = np.concatenate(
        [_grating((H, W // 2), 16, vertical=True), _grating((H, W // 2), 10, vertical=False)],
        axis=1,
    )
    img = _u8(img)
    maps = response_maps(img, img, _bases(25))
    lbaim, gbaim = make_saliency("lbaim"), make_saliency("gbaim")
    at_left, at_right = (H / 2, W / 4), (H / 2, 3 * W / 4)
    s_l = lbaim(maps=maps, fixation=at_left)
    s_r = lbaim(maps=maps, fixation=at_right)
    half = W // 2
    # the half unlike the fixated neighbourhood is the salient one
    assert s_l[:, half + 20 :].mean() > 2 * s_l[:, : half - 20].mean()
    assert s_r[:, : half - 20].mean() > 2 * s_r[:, half + 20 :].mean()
    np.testing.assert_array_equal(gbaim(maps=maps, fixation=at_left),
                                  gbaim(maps=maps, fixation=at_right))


@pytest.mark.parametrize("variant", ["paper", "released"])
@pytest.mark.parametrize("value", [0, 128, 255])
def test_constant_images_give_finite_maps(variant: str, value: int) -> None:
    img = np.full((H, W), value, dtype=np.uint8)
    maps = response_maps(img, img, _bases(4), variant=variant)
    assert np.isfinite(maps).all()
    for kind in KINDS:
        s = make_saliency(kind, SaliencyConfig(variant=variant))(
            left=img, right=img, maps=maps, fixation=(120, 160))
        assert s.shape == (H, W) and s.dtype == np.float32, kind
        assert np.isfinite(s).all() and (s >= 0).all(), kind


def _matlab_reference(
    im_l: np.ndarray, im_r: np.ndarray, b1: np.ndarray, b2: np.ndarray,
    fixpoint: tuple[int, int] | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Line-by-line transcription of GBAIM.m / LBAIM.m (HKUST-NISL/BAIM) with explicit loops."""
    im_l = im_l.astype(np.float64) / 255.0  # im2double
    im_r = im_r.astype(np.float64) / 255.0
    p = 10
    rows, cols = im_l.shape[0] - p + 1, im_l.shape[1] - p + 1
    k = b1.shape[1]
    response = np.zeros((k, rows, cols))
    for c in range(cols):  # im2col 'sliding': column-major blocks, column-major pixels
        for r in range(rows):
            x = np.concatenate([im_l[r : r + p, c : c + p].ravel(order="F"),
                                im_r[r : r + p, c : c + p].ravel(order="F")])
            response[:, r, c] = (b1.T @ x) ** 2 + (b2.T @ x) ** 2
    bins = 100 if fixpoint is None else 55
    lo, hi = response.min(), response.max()
    infomap = np.zeros((rows, cols))
    for z in range(k):
        s = (response[z] - lo) / (hi - lo)
        src = s if fixpoint is None else s[fixpoint[0] - 1 - 20 : fixpoint[0] + 20,
                                           fixpoint[1] - 1 - 20 : fixpoint[1] + 20]
        histo = np.zeros(bins)
        for v in src.ravel():  # imhist: bin centres k/(bins-1)
            histo[int(np.floor(v * (bins - 1) + 0.5))] += 1
        ts = histo[np.floor(s * (bins - 1) + 0.5).astype(int)] / histo.sum()
        infomap -= np.log(ts + 0.000001)
    x, y = np.meshgrid(np.arange(30) - 14.5, np.arange(30) - 14.5)
    h = np.exp(-(x**2 + y**2) / (2 * 5.0**2))  # fspecial('gaussian', [30 30], 5)
    h /= h.sum()
    # filter2(h, X, 'same') = conv2(X, rot90(h, 2), 'same'): full result from offset floor(30/2)
    full = convolve2d(infomap, np.rot90(h, 2), mode="full")
    infomap = full[15 : 15 + rows, 15 : 15 + cols] ** 2
    out = np.full(im_l.shape, infomap.min())
    out[5 : 5 + rows, 5 : 5 + cols] = infomap
    return response, out


@pytest.mark.parametrize("fixpoint", [None, (22, 24)])
def test_released_variant_matches_matlab_transcription(fixpoint) -> None:
    rng = np.random.default_rng(3)
    im_l = rng.integers(0, 256, (52, 56), dtype=np.uint8)
    im_r = np.roll(im_l, 1, axis=1)
    b1, b2 = rng.standard_normal((2, 200, 3)) * 0.1
    ref_response, ref_map = _matlab_reference(im_l, im_r, b1, b2, fixpoint)

    maps = response_maps(im_l, im_r, bases_from_matlab(b1, b2), variant="released")
    np.testing.assert_allclose(maps, ref_response, rtol=1e-4, atol=1e-6)
    # the histogram stage on the reference maps: float64 in, so bins agree exactly
    ours = baim_released(ref_response, fixpoint)
    np.testing.assert_allclose(ours, ref_map, rtol=1e-5)
    kind = "gbaim" if fixpoint is None else "lbaim"
    via_factory = make_saliency(kind, SaliencyConfig(variant="released"))(
        maps=ref_response, fixation=fixpoint, left=im_l)
    np.testing.assert_array_equal(via_factory, ours)


def test_factory_rejects_bad_kind_and_missing_inputs() -> None:
    with pytest.raises(ValueError, match="expected kind"):
        make_saliency("nope")
    with pytest.raises(ValueError, match="fixation"):
        make_saliency("lbaim")(maps=np.zeros((2, 51, 71), np.float32))
    with pytest.raises(ValueError, match="left"):
        make_saliency("itti")(maps=np.zeros((2, 51, 71), np.float32))
    with pytest.raises(ValueError, match=r"\(K, 200, 2\)"):
        response_maps(np.zeros((H, W), np.uint8), np.zeros((H, W), np.uint8),
                      np.zeros((3, 100, 2)))


def test_correlation_coefficient_is_pearson() -> None:
    rng = np.random.default_rng(4)
    a, b = rng.random((2, 30, 40))
    assert correlation_coefficient(a, b + 0.5 * a) == pytest.approx(
        np.corrcoef(a.ravel(), (b + 0.5 * a).ravel())[0, 1])
    assert correlation_coefficient(a, np.ones_like(a)) == 0.0


def test_aim_basis_is_reproducible_and_whitening() -> None:
    f1, info = learn_aim_basis(seed=5, n_components=6, n_patches=3000)
    f2, _ = learn_aim_basis(seed=5, n_components=6, n_patches=3000)
    np.testing.assert_array_equal(f1, f2)
    assert f1.shape == (6, 100) and info["seed"] == 5
    shipped = load_aim_basis()
    assert shipped.shape[1] == 100 and np.isfinite(shipped).all()


def test_aim_filters_decorrelate_natural_patches() -> None:
    from aec_nodes.aim_basis import training_patches

    filters = load_aim_basis()
    x = training_patches(4000, np.random.default_rng(9))
    y = (x - x.mean(axis=0)) @ filters.T.astype(np.float64)
    cov = np.cov(y, rowvar=False)
    # unit variance and uncorrelated on fresh patches of the same sources (ICA after whitening)
    np.testing.assert_allclose(np.diag(cov), 1.0, atol=0.25)
    off = cov - np.diag(np.diag(cov))
    assert np.abs(off).max() < 0.2
