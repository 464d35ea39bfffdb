"""Sweep statistics: hand-worked learning curves, bootstrap CIs and paired Wilcoxon tests."""

import math

import pytest

from aec_nodes.evaluation.stats import (
    curve_area,
    describe,
    frames_to_criterion,
    paired_test,
    run_figures,
)

FRAMES = [0, 10, 20, 30, 40]


def test_frames_to_criterion_is_where_the_curve_stays_at_most_the_criterion():
    # dips below 1 at 10, flips back up at 20, stays down from 30
    assert frames_to_criterion(FRAMES, [3.0, 0.5, 2.0, 0.8, 0.4]) == (30.0, True)
    assert frames_to_criterion(FRAMES, [0.9, 0.5, 1.0, 0.8, 0.4]) == (0.0, True)  # 1.0 counts
    assert frames_to_criterion(FRAMES, [3.0, 2.0, 0.5, 0.4, 0.45], criterion=0.5) == (20.0, True)


def test_a_run_that_never_settles_is_censored_one_interval_past_its_end():
    assert frames_to_criterion(FRAMES, [3.0, 0.5, 0.4, 0.3, 1.2]) == (50.0, False)
    assert frames_to_criterion([0, 5000, 10000], [4.0, 3.0, 2.0]) == (15000.0, False)


def test_curve_area_is_the_mean_rmse_over_the_trained_checkpoints():
    # trained part (10, 2) (20, 1) (30, 0): trapezoids 15 + 5 over 20 frames
    assert curve_area([0, 10, 20, 30], [5.0, 2.0, 1.0, 0.0]) == pytest.approx(1.0)
    assert curve_area([0, 10, 30], [9.0, 1.0, 3.0]) == pytest.approx(2.0)


def test_bad_curves_are_rejected():
    with pytest.raises(ValueError, match="increasing"):
        frames_to_criterion([0, 20, 10], [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="equal 1-D"):
        curve_area([0, 10], [1.0])
    with pytest.raises(ValueError, match="finite"):
        frames_to_criterion([0, 10], [1.0, math.nan])
    with pytest.raises(ValueError, match="a trained checkpoint"):
        curve_area([-10, 0], [1.0, 2.0])
    assert curve_area([0, 10], [1.0, 2.0]) == 2.0  # one trained checkpoint: its RMSE


def test_run_figures_collects_the_three():
    fig = run_figures(FRAMES, [3.0, 0.5, 2.0, 0.8, 0.4])
    assert (fig.frames_to_criterion, fig.reached, fig.final) == (30.0, True, 0.4)
    # (0.5+2)/2*10 + (2+0.8)/2*10 + (0.8+0.4)/2*10 = 12.5 + 14 + 6 over 30 frames
    assert fig.area == pytest.approx(32.5 / 30)


def test_describe_gives_the_median_and_a_ci_around_it():
    s = describe([1.0, 2.0, 3.0, 4.0, 100.0])
    assert (s.n, s.median) == (5, 3.0)
    assert 1.0 <= s.low <= 3.0 <= s.high <= 100.0 and s.low < s.high
    assert describe([1.0, 2.0, 3.0, 4.0, 100.0]) == s  # fixed bootstrap seed
    s3 = describe([0.2, 0.2, 0.2])
    assert (s3.n, s3.median, s3.low, s3.high) == (3, 0.2, 0.2, 0.2)
    assert (describe([0.2]).low, describe([0.2]).high) == (0.2, 0.2)
    with pytest.raises(ValueError, match="finite"):
        describe([1.0, math.inf])


def test_paired_test_pairs_by_seed_and_uses_the_exact_wilcoxon_p():
    a = {s: float(s) for s in range(6)}
    b = {s: float(2 * s + 1) for s in range(6)}  # b worse by 1..6 on every seed
    t = paired_test("lbaim", "random", a, b)
    assert (t.n, t.wins_a, t.wins_b, t.median_difference) == (6, 6, 0, -3.5)
    assert t.statistic == 0.0
    # exact two-sided p of the signed-rank sum W = 0 with n = 6: 2 / 2**6
    assert t.p_value == pytest.approx(2 / 64)
    # seeds only one side has are left out; identical values give no test
    t2 = paired_test("x", "y", {0: 1.0, 1: 2.0, 7: 5.0}, {0: 1.0, 1: 2.0, 8: 0.0})
    assert t2.n == 2 and math.isnan(t2.p_value)
    with pytest.raises(ValueError, match="at least 2 seeds"):
        paired_test("x", "y", {0: 1.0}, {0: 2.0, 1: 3.0})


def test_paired_test_with_tied_differences_gives_the_sign_flip_p_and_a_direction():
    # differences -1, -1, -2, -2, -3, -3: tied magnitudes, all one way; under the null each of
    # the 2**6 sign patterns is equally likely and only this one has W+ = 0
    t = paired_test("a", "b", dict(enumerate([0.0] * 6)),
                    dict(enumerate([1.0, 1.0, 2.0, 2.0, 3.0, 3.0])))
    assert t.p_value == pytest.approx(2 / 64)
    assert t.p_a_lower == pytest.approx(1 / 64)
    assert t.p_a_higher == pytest.approx(1.0)
