"""Pictures of aec_nodes.visual (no ROS): the red-cyan anaglyph and the marked saliency map."""

from __future__ import annotations

import numpy as np
import pytest

from aec_nodes.visual import anaglyph, saliency_image


def test_anaglyph_puts_left_in_red_and_right_in_cyan() -> None:
    rng = np.random.default_rng(0)
    left = rng.integers(0, 256, (24, 32), dtype=np.uint8)
    right = rng.integers(0, 256, (24, 32), dtype=np.uint8)
    rgb = anaglyph(left, right)
    assert rgb.shape == (24, 32, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb[..., 0], left)
    np.testing.assert_array_equal(rgb[..., 1], right)
    np.testing.assert_array_equal(rgb[..., 2], right)
    same = anaglyph(left, left)
    assert (same[..., 0] == same[..., 1]).all()  # verged: grey
    with pytest.raises(ValueError, match="equal shape"):
        anaglyph(left, right[:, :-1])
    with pytest.raises(ValueError, match="uint8"):
        anaglyph(left.astype(np.float32), right)


def test_saliency_image_marks_the_fixations_on_a_colour_map() -> None:
    sal = np.zeros((60, 80), np.float32)
    sal[10:20, 60:70] = 5.0
    plain = saliency_image(sal)
    assert plain.shape == (60, 80, 3) and plain.dtype == np.uint8
    hot, cold = plain[15, 65], plain[50, 10]
    assert hot[0] > hot[2] and cold[2] > cold[0]  # jet: high = red, low = blue
    marked = saliency_image(sal, current=(30, 40), next_target=(15, 65), radius=5)
    assert (marked[30, 40] == 255).all()  # white cross at the current fixation
    ring = marked[15, 60]  # on the circle of radius 5 around the target
    assert tuple(ring) == (0, 255, 0)
    with pytest.raises(ValueError, match="finite"):
        saliency_image(np.full((4, 4), np.nan, np.float32))
