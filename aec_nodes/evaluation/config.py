"""Settings and the error type of the offline evaluation (no rclpy)."""

from __future__ import annotations

from dataclasses import dataclass

from aec_nodes.vergence_eval import EVAL_SEED
from aec_wire.messages import FRAME_PERIOD_NS

__all__ = ["EvalConfig", "EvaluationError"]


class EvaluationError(Exception):
    """A run cannot be evaluated; the message is one line meant for a user."""


@dataclass(frozen=True)
class EvalConfig:
    """Settings of the offline evaluation.

    Parameters
    ----------
    frame_period_ns : simulated time per frame (stamps name frames).
    entropy_window : side of the central window of Fig. 7 (paper: 55, the fine scale).
    n_segments : training segments of Figs. 8-9 (one V-curve fit each).
    bin_width : disparity bin of the V-curves, in the rig's unit (deg for the head); None =
        max_disparity / 15.
    max_disparity : V-curves use |d| <= this (rig unit); None = the 95th percentile of |d| over
        the run (an untrained policy's errors reach tens of degrees, a trained one's stay small).
    min_bin_count : a bin needs this many frames to enter the fit.
    running_window : fixations in Fig. 12's running mean (paper: 3000; capped to the run).
    baseline_m : eye baseline for Fig. 11's vergence demand (the head's: 68 mm).
    fig4_scenes, fig4_draws : scenes and random subsets per k of Fig. 4's CC estimate.
    fig5_conditions : Fig. 5 test conditions per checkpoint (None = the full protocol).
    fig11_scenes, fig11_fixations : held-out scenes x fixations of the in-process Fig. 11 (used
        when the run recorded no depth; the paper: 200 x 10).
    eval_seed : seed of the test conditions (identical at every checkpoint) and of Figs. 4, 11.
    """

    frame_period_ns: int = FRAME_PERIOD_NS
    entropy_window: int = 55
    n_segments: int = 5
    bin_width: float | None = None
    max_disparity: float | None = None
    min_bin_count: int = 3
    running_window: int = 3000
    baseline_m: float = 0.068
    fig4_scenes: int = 6
    fig4_draws: int = 5
    fig5_conditions: int | None = None
    fig11_scenes: int = 20
    fig11_fixations: int = 10
    eval_seed: int = EVAL_SEED

    def __post_init__(self) -> None:
        checks = {
            "frame_period_ns": self.frame_period_ns > 0,
            "entropy_window": self.entropy_window >= 1,
            "n_segments": self.n_segments >= 1,
            "bin_width": self.bin_width is None or self.bin_width > 0,
            "max_disparity": self.max_disparity is None or self.max_disparity > 0,
            "min_bin_count": self.min_bin_count >= 1,
            "running_window": self.running_window >= 1,
            "baseline_m": self.baseline_m > 0,
            "fig4_scenes": self.fig4_scenes >= 1,
            "fig4_draws": self.fig4_draws >= 2,
            "fig5_conditions": self.fig5_conditions is None or self.fig5_conditions >= 1,
            "fig11_scenes": self.fig11_scenes >= 1,
            "fig11_fixations": self.fig11_fixations >= 1,
        }
        for name, ok in checks.items():
            if not ok:
                msg = f"EvalConfig.{name} is out of range, got {getattr(self, name)!r}"
                raise ValueError(msg)
