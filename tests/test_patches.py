"""Binocular patches: shapes, Eq. 1 normalisation, down-sampling, flat images."""

import numpy as np
import pytest

from aec_nodes.patches import (
    SCALES,
    downsample,
    image_patches,
    normalise_patches,
    saliency_patches,
    vergence_patches,
)


def _pair(seed=0, shape=(240, 320)):
    rng = np.random.default_rng(seed)
    left = rng.integers(0, 256, shape).astype(np.uint8)
    return left, np.roll(left, 3, axis=1)


def test_vergence_patches_shapes_and_normalisation():
    left, right = _pair()
    out = vergence_patches(left, right)
    assert set(out) == {s.name for s in SCALES}
    for x in out.values():
        assert x.shape == (100, 200) and x.dtype == np.float32
        halves = x.reshape(100, 2, 100) * np.sqrt(200)
        np.testing.assert_allclose(halves.mean(axis=2), 0, atol=1e-5)
        np.testing.assert_allclose(halves.std(axis=2), 1, atol=1e-4)


def test_fine_scale_is_the_central_55_window():
    left, right = _pair(1)
    x = vergence_patches(left, right)["fine"]
    r0, c0 = (240 - 55) // 2, (320 - 55) // 2
    # third patch of the second row: window offset (5, 10)
    raw = left[r0 + 5 : r0 + 15, c0 + 10 : c0 + 20].astype(np.float64).ravel()
    want = (raw - raw.mean()) / raw.std() / np.sqrt(200)
    np.testing.assert_allclose(x[12, :100], want, atol=1e-5)


def test_downsample_keeps_constants_and_low_frequencies():
    np.testing.assert_allclose(downsample(np.full((40, 40), 7.0), 4), 7.0, atol=1e-4)
    # a slow cosine sampled at the output pixel centres (4 i + 1.5) survives anti-aliasing
    cols = np.arange(400)
    img = np.tile(np.cos(2 * np.pi * cols / 200.0), (8, 1))
    got = downsample(img, 4)[1]
    centres = 4 * np.arange(100) + 1.5
    want = np.cos(2 * np.pi * centres / 200.0)
    np.testing.assert_allclose(got[5:-5], want[5:-5], atol=0.01)
    with pytest.raises(ValueError, match="divisible"):
        downsample(np.zeros((10, 10)), 4)


def test_saliency_patches_grid():
    left, right = _pair(2)
    x, grid = saliency_patches(left, right)
    assert grid == (240 // 4 - 9, 320 // 4 - 9)
    assert x.shape == (grid[0] * grid[1], 200)


def test_one_flat_eye_gives_a_unit_monocular_vector():
    _, textured = _pair(4)
    flat = np.full((240, 320), 9, np.uint8)
    x = vergence_patches(textured, flat)["coarse"]
    assert np.all(x[:, 100:] == 0)
    np.testing.assert_allclose(np.linalg.norm(x, axis=1), 1, rtol=1e-5)


def test_flat_and_constant_images_give_finite_zeros():
    flat = np.full((240, 320), 128, np.uint8)
    _, textured = _pair(3)
    for left, right in ((flat, flat), (flat, textured)):
        for x in vergence_patches(left, right).values():
            assert np.isfinite(x).all()
            assert np.all(x[:, :100] == 0)
    x, _ = saliency_patches(flat, flat)
    assert np.isfinite(x).all() and not x.any()


def test_image_patches_and_mismatched_inputs():
    img = np.arange(30 * 30, dtype=np.float32).reshape(30, 30)
    p = image_patches(img, stride=5)
    assert p.shape == (5, 5, 100)
    np.testing.assert_array_equal(p[1, 2], img[5:15, 10:20].ravel())
    with pytest.raises(ValueError, match="equal shape"):
        normalise_patches(np.zeros((3, 100)), np.zeros((4, 100)))
    with pytest.raises(ValueError, match="equal shape"):
        vergence_patches(np.zeros((240, 320)), np.zeros((240, 300)))
