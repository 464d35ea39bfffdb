"""Stereo-pair environment: disk formats, loader, sub-window eyes, Fig. 5 protocol, Gym env."""

from __future__ import annotations

import functools

import cv2
import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sim_head.pairs_dataset import (
    DiskPairs,
    InMemoryPairs,
    StereoPair,
    TsukubaLikeConfig,
    TsukubaLikePairs,
    load_pair,
    read_disparity_png,
    read_pfm,
    write_dataset,
    write_disparity_png,
    write_pair,
    write_pfm,
)
from sim_head.stereo_pairs import (
    StereoPairConfig,
    StereoPairEnv,
    StereoPairSimulator,
    central_correlation,
)
from sim_head.textures import TextureBank

BG_DISPARITY, FG_DISPARITY = 20, 40
FG_BOX = ((150 / 480, 330 / 480), (250 / 640, 450 / 640))  # near rectangle, fractions of (H, W)


def _texture(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """Smoothed noise: correlated over a few pixels, like natural texture at this scale."""
    noise = rng.standard_normal(shape).astype(np.float32)
    smooth = cv2.GaussianBlur(noise, (0, 0), 2.0)
    smooth = (smooth - smooth.mean()) / smooth.std()
    return np.clip(128 + 40 * smooth, 0, 255).astype(np.uint8)


@functools.lru_cache(maxsize=32)  # pairs are never mutated by the tests; blurring costs time
def _layered_pair(seed: int, name: str = "", shape: tuple[int, int] = (480, 640)) -> StereoPair:
    """A background at disparity 20 px and a near rectangle at 40 px, built by exact shifts.

    The right image shows left-image pixel x at x - d, so the construction is independent of the
    code under test.
    """
    rng = np.random.default_rng(seed)
    bg, fg = _texture(rng, shape), _texture(rng, shape)
    (r0, r1), (c0, c1) = FG_BOX
    rows = slice(round(r0 * shape[0]), round(r1 * shape[0]))
    cols = slice(round(c0 * shape[1]), round(c1 * shape[1]))
    left = bg.copy()
    left[rows, cols] = fg[rows, cols]
    right = np.roll(bg, -BG_DISPARITY, axis=1)
    right_cols = slice(cols.start - FG_DISPARITY, cols.stop - FG_DISPARITY)
    right[rows, right_cols] = fg[rows, cols]
    disparity = np.full(shape, BG_DISPARITY, dtype=np.float32)
    disparity[rows, cols] = FG_DISPARITY
    return StereoPair(left, right, disparity, name)


def _source(n_train: int = 3, n_test: int = 2) -> InMemoryPairs:
    train = [_layered_pair(i, f"train{i}") for i in range(n_train)]
    test = [_layered_pair(100 + i, f"test{i}") for i in range(n_test)]
    return InMemoryPairs(train, test)


# ------------------------------------------------------------------ file formats


def test_pfm_round_trip_and_row_order(tmp_path):
    grey = np.arange(12, dtype=np.float32).reshape(3, 4) * 0.5
    grey[0, 1] = np.inf
    grey[2, 3] = np.nan
    write_pfm(tmp_path / "g.pfm", grey)
    back = read_pfm(tmp_path / "g.pfm")
    assert back.dtype == np.float32 and back.shape == (3, 4)
    np.testing.assert_array_equal(back, grey)  # equal_nan by default
    raw = (tmp_path / "g.pfm").read_bytes()
    assert raw.startswith(b"Pf\n4 3\n-1\n")
    first_row_in_file = np.frombuffer(raw[len(b"Pf\n4 3\n-1\n") :][:16], "<f4")
    np.testing.assert_array_equal(first_row_in_file, grey[2])  # PFM is bottom row first

    colour = np.random.default_rng(0).random((2, 5, 3)).astype(np.float32)
    write_pfm(tmp_path / "c.pfm", colour)
    np.testing.assert_array_equal(read_pfm(tmp_path / "c.pfm"), colour)


def test_pfm_big_endian_and_bad_header(tmp_path):
    data = np.array([[1.5, -2.0], [3.25, 4.0]], dtype=np.float32)
    (tmp_path / "be.pfm").write_bytes(b"Pf\n2 2\n1.0\n" + np.flipud(data).astype(">f4").tobytes())
    np.testing.assert_array_equal(read_pfm(tmp_path / "be.pfm"), data)
    (tmp_path / "bad.pfm").write_bytes(b"P6\n2 2\n255\n")
    with pytest.raises(ValueError, match="expected a PFM header"):
        read_pfm(tmp_path / "bad.pfm")
    (tmp_path / "short.pfm").write_bytes(b"Pf\n2 2\n-1\n" + b"\0" * 8)
    with pytest.raises(ValueError, match="expected 4 floats"):
        read_pfm(tmp_path / "short.pfm")


def test_disparity_png_round_trip_and_range(tmp_path):
    disparity = np.array([[1.0, 17.25], [np.nan, 200.5]], dtype=np.float32)
    write_disparity_png(tmp_path / "d.png", disparity)
    raw = cv2.imread(str(tmp_path / "d.png"), cv2.IMREAD_ANYDEPTH)
    assert raw.dtype == np.uint16 and raw[0, 1] == round(17.25 * 256) and raw[1, 0] == 0
    back = read_disparity_png(tmp_path / "d.png")
    np.testing.assert_allclose(back, disparity, atol=1 / 256)
    with pytest.raises(ValueError, match="use PFM instead"):
        write_disparity_png(tmp_path / "neg.png", np.array([[-3.0]]))


# ------------------------------------------------------------------ loader


def test_loader_reads_written_dataset_both_layouts(tmp_path):
    pairs = {
        "train": [_layered_pair(1, "a"), _layered_pair(2, "b")],
        "test": [_layered_pair(3, "c")],
    }
    for split, items in pairs.items():
        for fmt, pair in zip(("pfm", "png"), items):
            write_pair(tmp_path / split / pair.name, pair, disparity_format=fmt)
    # A Middlebury-style colour pair in the test split.
    mb = tmp_path / "test" / "mb"
    mb.mkdir()
    ref = _layered_pair(4)
    cv2.imwrite(str(mb / "im0.png"), cv2.merge([ref.left] * 3))
    cv2.imwrite(str(mb / "im1.png"), cv2.merge([ref.right] * 3))
    disp = ref.disparity.copy()
    disp[:5] = np.inf
    write_pfm(mb / "disp0.pfm", disp)

    ds = DiskPairs(tmp_path)
    assert ds.count("train") == 2 and ds.count("test") == 2 and len(ds) == 4
    assert ds.names("test") == ("c", "mb") and ds.max_shape() == (480, 640)
    for split, items in pairs.items():
        for i, pair in enumerate(items):
            got = ds.get(split, i)
            np.testing.assert_array_equal(got.left, pair.left)
            np.testing.assert_array_equal(got.right, pair.right)
            np.testing.assert_allclose(got.disparity, pair.disparity, atol=1 / 256)
    got = ds.get("test", 1)
    np.testing.assert_array_equal(got.left, ref.left)
    assert np.isnan(got.disparity[:5]).all() and np.isfinite(got.disparity[5:]).all()


def test_flat_root_splits_by_name(tmp_path):
    for i in range(5):
        write_pair(tmp_path / f"p{i}", _layered_pair(i, f"p{i}", shape=(240, 260)))
    ds = DiskPairs(tmp_path, test_fraction=0.4)
    assert ds.names("train") == ("p0", "p1", "p2") and ds.names("test") == ("p3", "p4")


def test_loader_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="expected a dataset directory"):
        DiskPairs(tmp_path / "nope")
    with pytest.raises(FileNotFoundError, match="no pair directories"):
        DiskPairs(tmp_path)
    pair_dir = write_pair(tmp_path / "x", _layered_pair(0, shape=(240, 260)))
    (pair_dir / "disp_left.pfm").unlink()
    with pytest.raises(FileNotFoundError, match="missing disp_left.pfm"):
        load_pair(pair_dir)
    (pair_dir / "right.png").unlink()
    with pytest.raises(FileNotFoundError, match="missing right.png"):
        load_pair(pair_dir)
    with pytest.raises(FileNotFoundError, match="expected left.png"):
        load_pair(tmp_path)
    bad = write_pair(tmp_path / "y", _layered_pair(0, shape=(240, 260)))
    cv2.imwrite(str(bad / "right.png"), np.zeros((240, 250), np.uint8))
    with pytest.raises(ValueError, match="one shape"):
        load_pair(bad)


def test_pair_validation():
    img = np.zeros((10, 12), np.uint8)
    with pytest.raises(ValueError, match="one shape"):
        StereoPair(img, img, np.zeros((10, 11), np.float32), "p")
    with pytest.raises(ValueError, match="2-D uint8"):
        StereoPair(img.astype(np.float32), img, np.zeros((10, 12)), "p")


# ------------------------------------------------------------------ simulator


def _sim(**cfg) -> StereoPairSimulator:
    return StereoPairSimulator(_source(), StereoPairConfig(**cfg), seed=0)


@pytest.mark.parametrize("where,true", [((550, 400), BG_DISPARITY), ((350, 240), FG_DISPARITY)])
def test_shift_equal_true_disparity_aligns_windows(where, true):
    sim = _sim()
    sim.set_fixation(*where, shift=true)
    assert sim.true_disparity() == true and sim.vergence_error() == 0
    left, right = sim.render()
    assert left.shape == right.shape == (240, 320) and left.dtype == np.uint8
    aligned = central_correlation(left, right)
    assert aligned >= 0.9
    sim.apply_vergence_delta(4)
    assert sim.vergence_error() == 4
    assert central_correlation(*sim.render()) < aligned - 0.3


def test_windows_centre_on_fixations_and_pad_with_zeros():
    sim = _sim()
    sim.set_fixation(150, 115, shift=30)  # right fixation at x = 120: 40 columns outside
    assert sim.fixation == (150, 115)
    left, right = sim.render()
    pair = sim.pair
    assert left[120, 160] == pair.left[115, 150]
    assert right[120, 160] == pair.right[115, 120]
    # fy = 115: the windows start 5 rows above the image
    assert (right[:, :40] == 0).all() and (right[:5] == 0).all()
    np.testing.assert_array_equal(right[5:, 40:], pair.right[:235, :280])
    assert (left[:, :10] == 0).all()
    np.testing.assert_array_equal(left[5:, 10:], pair.left[:235, :310])
    reflect = StereoPairSimulator(_source(), StereoPairConfig(pad_mode="reflect"), seed=0)
    reflect.set_fixation(150, 115, shift=30)
    _, right_r = reflect.render()
    np.testing.assert_array_equal(right_r[5:, 39], pair.right[:235, 1])  # mirrored about column 0


def test_saccade_keeps_shift_and_clamps():
    sim = _sim()
    sim.set_fixation(400, 240, shift=25)
    sim.saccade_to_pixel(160, 120)
    assert sim.fixation == (400, 240) and sim.shift == 25
    sim.saccade_to_pixel(160 + 30, 120 - 20)
    assert sim.fixation == (430, 220) and sim.shift == 25
    sim.saccade_to_pixel(-1e4, 1e4)  # clamped: both coarse windows stay inside the pair
    assert sim.fixation == (110 + 25, 480 - 110) and sim.shift == 25
    sim.apply_vergence_delta(-50)
    sim.saccade_to_pixel(1e4, -1e4)
    assert sim.fixation == (640 - 110 - 25, 110) and sim.shift == -25


@pytest.mark.parametrize("shift", [BG_DISPARITY, -7])
def test_saccade_view_is_the_largest_aligned_pair(shift):
    sim = _sim()
    sim.set_fixation(550, 400, shift=shift)
    left, right, x0 = sim.saccade_view()
    assert left.shape == right.shape == (480, 640 - abs(shift))
    assert x0 == max(shift, 0)
    # the left fixation sits at the same column of both sub-windows
    c, r = sim.fixation[0] - x0, sim.fixation[1]
    assert left[r, c] == sim.pair.left[r, sim.fixation[0]]
    assert right[r, c] == sim.pair.right[r, sim.fixation[0] - shift]
    if shift == BG_DISPARITY:  # zero retinal disparity on the background: identical there
        np.testing.assert_array_equal(left[:100, :200], right[:100, :200])


def test_shift_clamped_to_limits():
    sim = _sim(shift_limits=(-10, 50))
    for _ in range(10):
        sim.apply_vergence_delta(16)
    assert sim.shift == 50
    sim.set_fixation(320, 240, shift=-1e3)
    assert sim.shift == -10
    assert sim.vergence_actions == (-16, -8, -4, -2, -1, 0, 1, 2, 4, 8, 16)
    assert sim.vergence_unit == "px"


def test_reset_and_randomize_are_deterministic_per_seed():
    def trace(seed: int) -> list:
        sim = StereoPairSimulator(_source(), seed=seed)
        out = []
        for k in range(6):
            sim.randomize_scene("test" if k % 3 == 2 else "train")
            out.append((sim.split, sim.pair.name, sim.fixation, sim.shift, sim.render()[1].sum()))
        sim.reset(seed=seed + 1)
        out.append((sim.pair.name, sim.fixation, sim.shift))
        return out

    assert trace(3) == trace(3)
    assert trace(3) != trace(4)


def test_randomize_changes_pair_and_keeps_shift():
    sim = _sim()
    lo, hi = sim.config.reset_disparity_range
    assert lo <= sim.vergence_error() <= hi and sim.split == "train"
    names = set()
    for _ in range(5):
        before, shift = sim.pair.name, sim.shift
        sim.randomize_scene("train")
        assert sim.pair.name != before and sim.shift == shift
        names.add(sim.pair.name)
    assert names == {"train0", "train1", "train2"}
    sim.randomize_scene("test")
    assert sim.pair.name.startswith("test")
    with pytest.raises(ValueError, match="expected split"):
        sim.randomize_scene("validation")


def test_test_conditions_follow_fig5_protocol():
    disparities = (-20, -5, 0, 7, 20)
    sim = _sim(test_disparities=disparities, test_inputs_per_disparity=4)
    setups = list(sim.test_conditions(np.random.default_rng(1)))
    assert len(setups) == 4 * len(disparities)
    seen = []
    for k, setup in enumerate(setups):
        sim.randomize_scene("train")  # whatever happened before, the set-up restores the condition
        setup()
        assert sim.split == "test"
        assert sim.vergence_error() == disparities[k % len(disparities)]
        assert sim.render()[0].shape == (240, 320)
        seen.append((sim.pair.name, sim.fixation))
    again = [
        (s(), (sim.pair.name, sim.fixation))[1]
        for s in sim.test_conditions(np.random.default_rng(1))
    ]
    assert again == seen


def test_test_conditions_can_require_one_surface_in_the_fine_window():
    def spreads(sim):
        out = []
        for setup in sim.test_conditions(np.random.default_rng(2)):
            setup()
            fx, fy = sim.fixation
            win = sim.pair.disparity[fy - 27 : fy + 28, fx - 27 : fx + 28]
            out.append(float(win.max() - win.min()))
        return np.array(out)

    paper = spreads(_sim(test_disparities=(0,), test_inputs_per_disparity=60))
    assert (paper > 0).any()  # the paper's protocol also fixates near the rectangle's edges
    uniform = spreads(
        _sim(test_disparities=(0,), test_inputs_per_disparity=60, test_max_disparity_spread=0.5)
    )
    assert (uniform <= 0.5).all()
    with pytest.raises(ValueError, match="test_max_disparity_spread"):
        StereoPairConfig(test_max_disparity_spread=-1.0)


def test_test_conditions_can_exclude_depth_edges_but_keep_slanted_surfaces():
    """``test_max_disparity_step``: a slanted ramp (0.1 px of disparity per pixel) passes, the
    edge of a block 20 px nearer does not."""
    shape = (480, 640)
    disparity = np.tile(20.0 + 0.1 * np.arange(shape[1], dtype=np.float32), (shape[0], 1))
    disparity[150:330, 250:450] += 20.0
    img = np.random.default_rng(0).integers(0, 256, shape, dtype=np.uint8)
    pairs = [StereoPair(img, img, disparity.copy(), f"ramp{i}") for i in range(2)]

    def windows(**cfg):
        sim = StereoPairSimulator(InMemoryPairs(pairs, pairs),
                                  StereoPairConfig(test_disparities=(0,), test_inputs_per_disparity=80,
                                                   **cfg), seed=0)
        out = []
        for setup in sim.test_conditions(np.random.default_rng(3)):
            setup()
            fx, fy = sim.fixation
            out.append(disparity[fy - 27 : fy + 28, fx - 27 : fx + 28])
        return out

    def jump(w):
        return max(np.abs(np.diff(w, axis=0)).max(), np.abs(np.diff(w, axis=1)).max())

    assert any(jump(w) > 1 for w in windows())  # the paper's protocol fixates near the edge
    kept = windows(test_max_disparity_step=1.0)
    assert all(jump(w) <= 1 for w in kept)
    assert any(np.ptp(w) > 1 for w in kept)  # slanted windows pass (the spread test drops them)
    with pytest.raises(ValueError, match="test_max_disparity_step"):
        StereoPairConfig(test_max_disparity_step=-1.0)


def test_bad_inputs():
    sim = _sim()
    with pytest.raises(ValueError, match="finite vergence delta"):
        sim.apply_vergence_delta(float("nan"))
    with pytest.raises(ValueError, match="finite saccade target"):
        sim.saccade_to_pixel(float("inf"), 0)
    with pytest.raises(ValueError, match="finite fixation"):
        sim.set_fixation(1, float("nan"), 0)
    with pytest.raises(ValueError, match="eye_size"):
        StereoPairConfig(eye_size=(200, 240))
    with pytest.raises(ValueError, match="pad_mode"):
        StereoPairConfig(pad_mode="wrap")
    tiny = _layered_pair(0, shape=(200, 300))
    with pytest.raises(ValueError, match="at least 220x220"):
        StereoPairSimulator(InMemoryPairs([tiny], []))
    with pytest.raises(IndexError, match="train pair index in \\[0, 3\\), got 3"):
        _source().get("train", 3)
    with pytest.raises(ValueError, match="at least one train pair"):
        StereoPairSimulator(InMemoryPairs([], [tiny]))


# ------------------------------------------------------------------ Gymnasium env


def test_env_passes_checker_and_reports_ground_truth():
    env = StereoPairEnv(source=_source(), episode_frames=5)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"left", "right"} and obs["left"].shape == (240, 320)
    assert env.action_space.shape == (3,)
    obs, reward, terminated, truncated, info = env.step(np.array([550, 400, BG_DISPARITY + 3]))
    assert info["true_disparity"] == BG_DISPARITY and info["retinal_disparity"] == 3
    assert reward == -3 and not terminated and not truncated
    for _ in range(4):
        *_, truncated, _ = env.step(env.action_space.sample())
    assert truncated
    with pytest.raises(ValueError, match="shape \\(3,\\)"):
        env.step(np.zeros(2))


def test_env_same_seed_same_rollout():
    def rollout(seed: int) -> list:
        env = StereoPairEnv(source=_source())
        env.action_space.seed(seed)
        obs, info = env.reset(seed=seed)
        out = [(info["pair_name"], info["fixation"], obs["right"].sum())]
        for _ in range(3):
            obs, reward, *_ = env.step(env.action_space.sample())
            out.append((reward, obs["left"].sum()))
        return out

    assert rollout(5) == rollout(5)
    assert rollout(5) != rollout(6)


# ------------------------------------------------------------------ generated Tsukuba-like set

SMALL = TsukubaLikeConfig(size=(480, 360))


@functools.lru_cache(maxsize=1)
def _bank() -> TextureBank:
    return TextureBank(("procedural",), n_procedural=(8, 4), size=128)


def _generated(seed: int = 1, n_train: int = 3, n_test: int = 2) -> TsukubaLikePairs:
    return TsukubaLikePairs(n_train, n_test, seed=seed, config=SMALL, bank=_bank())


def test_generated_pairs_have_many_depths_and_parallel_camera_disparity():
    pair = _generated().get("train", 0)
    assert pair.shape == (360, 480) and pair.left.dtype == np.uint8
    focal = 240 / np.tan(np.radians(32))  # 64 deg over 480 px
    far, near = focal * 0.068 / 2.5, focal * 0.068 / 0.5  # background at 2.5 m, nearest plane 0.5 m
    d = pair.disparity
    assert np.isfinite(d).all()  # the background fills the view
    assert np.isclose(np.median(d), far, atol=1e-3)  # most pixels see the background
    assert d.min() >= far - 1e-3 and d.max() <= near + 1e-3
    assert len(np.unique(np.round(d))) >= 5  # objects at many depths


def test_generated_shift_equal_true_disparity_aligns_windows():
    sim = StereoPairSimulator(_generated(), seed=0)
    aligned, off = [], []
    while len(aligned) < 6:
        sim.randomize_scene("train")
        fx, fy = sim.fixation
        window = sim.pair.disparity[fy - 27 : fy + 28, fx - 27 : fx + 28]
        if np.ptp(window) > 0.5:
            continue  # the window straddles an occlusion edge: no single shift aligns it
        sim.set_fixation(fx, fy, shift=round(sim.true_disparity()))
        aligned.append(central_correlation(*sim.render()))
        sim.apply_vergence_delta(4)
        off.append(central_correlation(*sim.render()))
    assert min(aligned) >= 0.9
    assert np.mean(off) < np.mean(aligned) - 0.2


def test_generated_set_is_deterministic_and_splits_differ():
    a, b = _generated(seed=1), _generated(seed=1)
    np.testing.assert_array_equal(a.render("train", 1).left, b.get("train", 1).left)
    np.testing.assert_array_equal(a.render("test", 0).disparity, b.get("test", 0).disparity)
    assert not np.array_equal(a.get("train", 0).left, _generated(seed=2).get("train", 0).left)
    assert not np.array_equal(a.get("train", 0).left, a.get("test", 0).left)
    assert a.get("train", 0).name != a.get("test", 0).name


def test_write_dataset_round_trips_through_loader(tmp_path):
    written = write_dataset(tmp_path, 2, seed=1, split="train", config=SMALL, bank=_bank())
    write_dataset(
        tmp_path, 1, seed=5, split="test", config=SMALL, bank=_bank(), disparity_format="png"
    )
    assert [p.parent.name for p in written] == ["train", "train"]
    ds = DiskPairs(tmp_path)
    assert ds.count("train") == 2 and ds.count("test") == 1
    ref = _generated(seed=1)
    for i in range(2):
        np.testing.assert_array_equal(ds.get("train", i).left, ref.get("train", i).left)
        np.testing.assert_array_equal(ds.get("train", i).right, ref.get("train", i).right)
        np.testing.assert_array_equal(ds.get("train", i).disparity, ref.get("train", i).disparity)
    test_ref = _generated(seed=5).get("test", 0)
    np.testing.assert_allclose(ds.get("test", 0).disparity, test_ref.disparity, atol=1 / 512)
    sim = StereoPairSimulator(ds, seed=0)
    sim.randomize_scene("test")
    assert sim.render()[0].shape == (240, 320)


def test_registered_env_runs_on_generated_pairs():
    env = gymnasium.make("sim_head/StereoPairs-v0", n_train=2, n_test=1)
    obs, info = env.reset(seed=0)
    assert obs["left"].shape == (240, 320) and np.isfinite(info["true_disparity"])
    _, reward, *_, info = env.step(env.action_space.sample())
    assert reward == -abs(info["retinal_disparity"])
    env.close()


def test_disk_pairs_in_both_layouts_train_and_test(tmp_path):
    """Pairs on disk, the project layout (left/right/disparity files, PFM and PNG disparities)
    and the Middlebury layout (im0/im1/disp0.pfm), drive the in-process trainer: the policy
    learns (its weights move) and the Fig. 5 test scores finite errors on the disk test split."""
    from aec_nodes.agent import AecAgent, AgentConfig
    from aec_nodes.training import Trainer, TrainingConfig

    write_pair(tmp_path / "train" / "a", _layered_pair(1, "a"), disparity_format="pfm")
    write_pair(tmp_path / "train" / "b", _layered_pair(2, "b"), disparity_format="png")
    mb = tmp_path / "test" / "mb"
    mb.mkdir(parents=True)
    ref = _layered_pair(4)
    cv2.imwrite(str(mb / "im0.png"), cv2.merge([ref.left] * 3))
    cv2.imwrite(str(mb / "im1.png"), cv2.merge([ref.right] * 3))
    write_pfm(mb / "disp0.pfm", ref.disparity)

    def rig():
        return StereoPairSimulator(DiskPairs(tmp_path), StereoPairConfig(shift_limits=(-8, 90),
                                   test_disparities=(-4, 0, 4), test_inputs_per_disparity=2),
                                   seed=0)

    agent = AecAgent(AgentConfig(), seed=0)
    before = {k: np.copy(v) for k, v in agent.policy.state_dict()["nac"].items()}
    trainer = Trainer(rig(), agent, TrainingConfig(frames=60, n_checkpoints=1,
                                                   eval_conditions=None,
                                                   final_eval_conditions=None,
                                                   progress_every=0),
                      seed=0, log=None, eval_rig=rig())
    checkpoints = trainer.run()
    after = agent.policy.state_dict()["nac"]
    assert int(after["n_updates"]) > 40  # about one update per frame within fixations
    for name in ("theta", "w", "v"):
        assert not np.array_equal(before[name], after[name]), f"{name} did not learn"
    final = checkpoints[-1].evaluation
    assert final.final_errors.size == 6 and np.all(np.isfinite(final.final_errors))
