"""Saccade targets: inhibition of return, sampling from S * IOR, pixel -> gaze offsets."""

from __future__ import annotations

import numpy as np
import pytest

from aec_nodes.saccades import InhibitionOfReturn, pixel_to_gaze_offset, sample_target

H, W = 240, 320


def test_ior_mask_follows_eqs_20_21() -> None:
    ior = InhibitionOfReturn(sigma1=20, sigma2=10)
    np.testing.assert_array_equal(ior.mask((H, W)), 1.0)
    ior.push((100, 50))  # older
    ior.push((120, 160))  # most recent
    m = ior.mask((H, W))
    assert m[120, 160] == 0.0 and m[100, 50] == 0.0
    for r, c in [(130, 175), (90, 40), (10, 300)]:
        f1 = 1 - np.exp(-((r - 120) ** 2 + (c - 160) ** 2) / (2 * 20.0**2))
        f2 = 1 - np.exp(-((r - 100) ** 2 + (c - 50) ** 2) / (2 * 10.0**2))
        assert m[r, c] == pytest.approx(f1 * f2, rel=1e-5)
    ior.push((0, 0))  # only the last two are remembered
    m = ior.mask((H, W))
    assert m[100, 50] == pytest.approx(1.0, abs=1e-6) and m[0, 0] == 0.0


def test_last_two_fixations_are_near_impossible_targets() -> None:
    rng = np.random.default_rng(0)
    ior = InhibitionOfReturn()
    fixations = [(60, 80), (120, 160)]
    for f in fixations:
        ior.push(f)
    saliency = np.ones((H, W), np.float32)
    saliency[100:140, 140:180] = 50.0  # a salient blob right on the current fixation
    mask = ior.mask((H, W))
    targets = np.array([sample_target(saliency * mask, rng) for _ in range(1200)])
    for r, c in fixations:
        d = np.hypot(targets[:, 0] - r, targets[:, 1] - c)
        assert d.min() > 3.0
    # without IOR the blob centre is hit often
    free = np.array([sample_target(saliency, rng) for _ in range(1200)])
    assert (np.hypot(free[:, 0] - 120, free[:, 1] - 160) < 5).sum() > 8


def test_shift_moves_remembered_fixations_with_the_image() -> None:
    ior = InhibitionOfReturn()
    ior.push((120, 160))
    ior.shift(du=30, dv=-20)  # image content moved 30 px right and 20 px up
    m = ior.mask((H, W))
    assert np.unravel_index(np.argmin(m), m.shape) == (100, 190)
    state = ior.state_dict()
    other = InhibitionOfReturn()
    other.load_state_dict(state)
    np.testing.assert_array_equal(other.mask((H, W)), m)


def test_sample_target_is_proportional_and_seeded() -> None:
    w = np.zeros((4, 5))
    w[1, 2], w[3, 4] = 1.0, 3.0
    rng = np.random.default_rng(1)
    t = [sample_target(w, rng) for _ in range(4000)]
    share = np.mean([x == (3, 4) for x in t])
    assert set(t) == {(1, 2), (3, 4)} and share == pytest.approx(0.75, abs=0.03)
    a = [sample_target(w, np.random.default_rng(7)) for _ in range(3)]
    b = [sample_target(w, np.random.default_rng(7)) for _ in range(3)]
    assert a == b


@pytest.mark.parametrize("bad", [0.0, np.nan, np.inf, -1.0])
def test_degenerate_maps_fall_back(bad: float) -> None:
    rng = np.random.default_rng(2)
    w = np.full((H, W), bad)
    t = np.array([sample_target(w, rng) for _ in range(500)])
    assert (t >= 0).all() and (t[:, 0] < H).all() and (t[:, 1] < W).all()
    assert t[:, 0].std() > 40 and t[:, 1].std() > 50  # spread like a uniform draw
    ior = InhibitionOfReturn()
    ior.push((120, 160))
    m = ior.mask((H, W))
    t = np.array([sample_target(w, rng, fallback=m) for _ in range(500)])
    assert np.hypot(t[:, 0] - 120, t[:, 1] - 160).min() > 3


def test_pixel_to_gaze_offset_signs_and_geometry() -> None:
    fx, fy, cx, cy = 250.0, 257.0, 159.5, 119.5
    k = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]])
    assert pixel_to_gaze_offset(cx, cy, k) == pytest.approx((0.0, 0.0))
    dv, dt = pixel_to_gaze_offset(300, 20, k)  # right and up of the centre
    assert dv > 0 and dt > 0  # sim_head.kinematics: version positive = right, tilt positive = up
    # tilt (outer, about the camera x axis) then version (inner yaw) puts the optical axis on
    # the ray through the pixel; camera frame x right, y down, z forward
    yaw = dv
    axis = np.array([np.sin(yaw), 0.0, np.cos(yaw)])
    tilt = np.array([[1, 0, 0], [0, np.cos(dt), -np.sin(dt)], [0, np.sin(dt), np.cos(dt)]])
    axis = tilt @ axis
    ray = np.array([(300 - cx) / fx, (20 - cy) / fy, 1.0])
    np.testing.assert_allclose(axis / axis[2], ray, atol=1e-9)
    with pytest.raises(ValueError, match="3x3"):
        pixel_to_gaze_offset(0, 0, np.eye(2))
