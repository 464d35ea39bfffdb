"""The natural texture sources: photograph crops, dead leaves, low texture (sim_head.textures)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from sim_head.textures import TextureBank, dead_leaves, low_texture, photo_crop, window_entropy

# the photographs the train/test split is defined by, written out here rather than read from the module
SHIPPED = {"astronaut", "camera", "chelsea", "coffee", "coins", "grass", "gravel", "brick",
           "rocket", "moon", "grace_hopper"}


@pytest.fixture(scope="module")
def crops() -> TextureBank:
    return TextureBank(("photo_crops",), n_generated=(60, 30))


def test_photo_crop_splits_never_share_a_photograph(crops):
    train = {crops.photo_of(n) for n in crops.names("train")}
    test = {crops.photo_of(n) for n in crops.names("test")}
    assert train and test and not train & test
    assert train | test <= SHIPPED
    assert len(train | test) >= 9  # 90 crops reach (nearly) every photograph
    # and no test crop is a train crop
    train_px = [crops.get(n) for n in crops.names("train")[:20]]
    for name in crops.names("test")[:10]:
        img = crops.get(name)
        assert img.shape == (crops.crop_size, crops.crop_size) and img.dtype == np.uint8
        assert not any(np.array_equal(img, t) for t in train_px)


def test_photo_crops_are_deterministic_and_keep_their_contrast(crops):
    other = TextureBank(("photo_crops",), n_generated=(60, 30))
    names = crops.names("train")
    assert np.array_equal(crops.get(names[3]), other.get(names[3]))
    assert not np.array_equal(crops.get(names[3]), crops.get(names[4]))
    reseeded = TextureBank(("photo_crops",), n_generated=(60, 30), seed=5)
    assert not np.array_equal(crops.get(names[3]), reseeded.get(names[3]))
    # not rescaled to one std (the skimage source's 42): flat crops beside busy ones
    stds = [float(crops.get(n).std()) for n in names[:30]]
    assert max(stds) > 2.5 * min(stds)


def test_photo_crop_scale_and_rotation_keep_a_ramp_a_ramp():
    # a linear ramp stays a linear ramp under rotation and flip; its gradient per texel is the
    # photograph's per pixel divided by the scale (texels per photograph pixel)
    yy, xx = np.mgrid[:400, :400].astype(np.float64)
    slope = 0.3
    photo = np.round(20 + slope * (0.6 * xx + 0.8 * yy)).astype(np.uint8)
    cy, cx = np.mgrid[:64, :64]
    design = np.stack([np.ones(64 * 64), cx.ravel(), cy.ravel()], axis=1)
    for scale in (1.0, 0.5):
        for seed in range(4):
            crop = photo_crop(photo, 64, np.random.default_rng(seed), (scale, scale))
            (_, gx, gy), *_ = np.linalg.lstsq(design, crop.ravel().astype(float), rcond=None)
            assert math.hypot(gx, gy) == pytest.approx(slope / scale, rel=0.05)


def test_crop_larger_than_its_photograph_is_refused(tmp_path):
    with pytest.raises(ValueError, match="expected a photograph of at least"):
        photo_crop(np.zeros((100, 100), np.uint8), 80, np.random.default_rng(0))
    with pytest.raises(ValueError, match="expected .*crop no larger than its photograph"):
        TextureBank(("photo_crops",), crop_scale=(0.5, 1.5))
    (tmp_path / "train").mkdir()
    (tmp_path / "test").mkdir()
    for split in ("train", "test"):
        cv2.imwrite(str(tmp_path / split / "small.png"), np.full((90, 120), 77, np.uint8))
    bank = TextureBank(("photo_crops",), photo_folder=tmp_path, n_generated=(2, 1))
    with pytest.raises(ValueError, match="small.png.*expected a photograph of at least"):
        bank.get(bank.names("train")[0])


def test_photo_folder_bad_input(tmp_path):
    with pytest.raises(ValueError, match="expected image files .* got none"):
        TextureBank(("photo_crops",), photo_folder=tmp_path)
    with pytest.raises(ValueError, match="expected an existing photo folder"):
        TextureBank(("photo_crops",), photo_folder=tmp_path / "missing")
    cv2.imwrite(str(tmp_path / "only.png"), np.zeros((400, 400), np.uint8))
    with pytest.raises(ValueError, match="expected test photographs"):
        TextureBank(("photo_crops",), photo_folder=tmp_path)


def test_photo_folder_splits_by_photograph(tmp_path):
    rng = np.random.default_rng(0)
    for i in range(10):
        cv2.imwrite(str(tmp_path / f"p{i}.png"), rng.integers(0, 256, (300, 300), dtype=np.uint8))
    bank = TextureBank(("photo_crops",), photo_folder=tmp_path, n_generated=(30, 10), crop_size=64)
    train = {bank.photo_of(n) for n in bank.names("train")}
    test = {bank.photo_of(n) for n in bank.names("test")}
    assert test <= {"p4.png", "p9.png"} and train <= {f"p{i}.png" for i in range(10)} - test
    assert bank.get(bank.names("test")[0]).shape == (64, 64)


def test_unknown_texture_source_is_one_clear_error():
    with pytest.raises(ValueError, match="expected texture sources from .* got .*'web'"):
        TextureBank(("dead_leaves", "web"))
    bank = TextureBank(("low_texture",), n_generated=(2, 1))
    with pytest.raises(ValueError, match="expected a texture source of this bank"):
        bank.names("train", "dead_leaves")


def test_leaf_radii_follow_r_to_the_minus_3():
    from sim_head.textures import _leaf_radii

    rmin, rmax = 2.0, 100.0
    r = _leaf_radii(200_000, rmin, rmax, np.random.default_rng(0))
    assert r.min() >= rmin and r.max() <= rmax
    for q in (3.0, 6.0, 20.0):
        # P(R > q) for the density c r^-3 on [rmin, rmax], integrated by hand
        expected = (q**-2 - rmax**-2) / (rmin**-2 - rmax**-2)
        assert np.mean(r > q) == pytest.approx(expected, abs=0.005)


def test_dead_leaves_paints_discs_and_makes_flat_regions_with_sharp_edges():
    from sim_head.textures import _paint_discs

    img = np.zeros((200, 200), np.float32)
    _paint_discs(img, np.array([100.0]), np.array([90.0]), np.array([30.0]), np.array([200.0]))
    yy, xx = np.mgrid[:200, :200]
    dist = np.hypot(xx - 100.0, yy - 90.0)
    assert np.all(img[dist < 29] == 200) and np.all(img[dist > 31] == 0)
    assert np.sum(img > 100) == pytest.approx(math.pi * 30**2, rel=0.02)
    # many discs, no noise: most neighbours equal (flat), some differ a lot (edges)
    img = dead_leaves((256, 256), np.random.default_rng(2), noise=0).astype(int)
    step = np.abs(np.diff(img, axis=1))
    assert np.mean(step == 0) > 0.5 and np.mean(step > 40) > 0.02
    with pytest.raises(ValueError, match="expected 0 < rmin <= rmax"):
        dead_leaves((10, 10), np.random.default_rng(0), rmin=5, rmax=2)


def test_generated_sources_at_any_shape_and_reproducible():
    bank = TextureBank(("dead_leaves", "low_texture"), n_generated=(3, 2), size=64)
    assert len(bank.names("train", "dead_leaves")) == 3 and len(bank.names("test")) == 4
    for name in bank.names("train"):
        img = bank.get(name, (50, 90))
        assert img.shape == (50, 90) and img.dtype == np.uint8
        assert bank.get(name).shape == (64, 64)
    again = TextureBank(("dead_leaves", "low_texture"), n_generated=(3, 2), size=64)
    name = bank.names("test", "low_texture")[1]
    assert np.array_equal(bank.get(name, (40, 40)), again.get(name, (40, 40)))


def test_low_texture_grain_survives_minification():
    """The faint 1/f grain keeps structure a stereo match can use after the x4 minification of a
    distant wall, where pixel noise alone averages away: the grain's minified windows keep
    several times the fine contrast of the grain-free ones."""
    import cv2

    def minified_std(faint):
        out = []
        for seed in range(6):
            img = low_texture((960, 1280), np.random.default_rng(seed), faint=faint).astype(np.float32)
            small = cv2.resize(img, (320, 240), interpolation=cv2.INTER_AREA)
            # high-pass: the smooth shading removed, what is left is what a stereo match can use
            detail = small - cv2.GaussianBlur(small, (0, 0), 4)
            out.append(float(detail[92:147, 132:187].std()))
        return np.median(out)

    with_grain, without = minified_std((1.5, 4.0)), minified_std((0.0, 0.0))
    assert with_grain > 3.0 * without  # measured: 1.55 against 0.35 grey levels
    with pytest.raises(ValueError, match="faint"):
        low_texture((10, 10), np.random.default_rng(0), faint=(2.0, 1.0))


def test_low_texture_windows_are_weakly_textured():
    ents = []
    for seed in range(6):
        img = low_texture((240, 320), np.random.default_rng(seed))
        assert img.std() < 20
        ents.append(window_entropy(img, 55))
    assert max(ents) < 5.0
    assert [window_entropy(dead_leaves((240, 320), np.random.default_rng(s)), 55)
            for s in range(3)] != ents[:3]
