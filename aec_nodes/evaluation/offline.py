"""A recorded run (bag + checkpoints) -> the numbers behind the paper's figures (no rclpy, no plots).

:func:`evaluate_run` puts the parts together: the run's layout
(:mod:`~aec_nodes.evaluation.run_layout`), one pass over the bag into per-frame arrays
(:mod:`~aec_nodes.evaluation.streams`), the measures on them
(:mod:`~aec_nodes.evaluation.metrics`), and the figures' numbers, from the streams
(:mod:`~aec_nodes.evaluation.figure_data`) and from the checkpoints, Figs. 4-6 driving the
simulator in-process, which the evaluation may do and nodes never do
(:mod:`~aec_nodes.evaluation.checkpoint_figures`).

Where each figure's numbers come from (README topic table for the layouts):

- Fig. 7: entropy (Eq. 22, 256 grey levels, log2) of the central ``window`` x ``window`` pixels of
  both eyes at the first frame of every fixation, averaged over the eyes; median over fixations.
  Fixation starts are frame 0 and the frame after each ``/aec/fixation`` stamp.
- Figs. 8-9: E_avg = -``/aec/reward[0]`` per frame against the retinal disparity of that frame,
  taken as the ground-truth vergence error (``/head/joint_states`` minus
  ``/head/ground_truth/joint_states``, ``eyes_vergence``, in degrees): at the fixation point the
  retinal disparity equals the vergence error. Binned means per training segment, fitted with
  Eq. 24 ``c - a exp(-|d - mu| / b)`` (scipy ``curve_fit``); the slope a/b over training.
- Fig. 11 (Eq. 25-26): for every recorded ``/aec/saliency_map`` (computed while fixating the image
  centre) and the ``/head/left/depth`` of the same frame (the head's ``publish_depth``), the
  expected |D_i - D_j| under p(i|j) = S(i) / sum S, with D the vergence demand of each pixel (the
  angle between the rays from the two eye centres to the pixel's scene point, from z-depth, the
  left ``camera_info`` K, the baseline and the left eye's yaw) and j the image centre. Normalised by
  the same expectation under the uniform map, i.e. the random policy on the same images.
- Fig. 12: per fixation, (E_start - E_end) / E_start from ``/aec/reward`` at its first and last
  frame, and the trailing running mean over ``running_window`` fixations (paper: 3000).
- Fig. 4: :func:`aec_nodes.evaluation.fig4.fig4_curve` with the final encoder checkpoint's coarse
  bases, on the centre windows of the rendered Tsukuba-like test pairs (as the benchmark).
- Fig. 5: :mod:`aec_nodes.vergence_eval` on every checkpoint pair (encoder + vergence policy).
- Fig. 6: the final checkpoint's greedy action probabilities vs. input disparity on the test
  protocol's rig.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aec_nodes.evaluation.checkpoint_figures import (
    fig4_cc,
    fig5_rmse,
    fig6_policy,
    fig11_in_process,
)
from aec_nodes.evaluation.config import EvalConfig, EvaluationError
from aec_nodes.evaluation.figure_data import (
    FigureData,
    fig7_entropy,
    fig8_9_v_curves,
    fig11_disparity_difference,
    fig12_fixation_decrease,
    training_curve,
)
from aec_nodes.evaluation.run_layout import RunPaths, resolve_run
from aec_nodes.evaluation.streams import Streams, read_streams
from aec_nodes.stereo_rig import StereoRig

__all__ = ["RunEvaluation", "evaluate_run"]


@dataclass
class RunEvaluation:
    """Everything the report shows about one run."""

    paths: RunPaths
    streams: Streams
    figures: dict[str, FigureData]


def _run_saccades(paths: RunPaths) -> str:
    """The saccade policy the main job wrote into the run's summary.json, else "lbaim"."""
    try:
        return str(json.loads((paths.root / "summary.json").read_text()).get("saccades", "lbaim"))
    except (OSError, ValueError, AttributeError):
        return "lbaim"


def _guarded(fig_key: str, title: str, make: Callable[[], FigureData]) -> FigureData:
    """Run a figure that needs learner code or a rig; a missing dependency becomes a skip reason."""
    try:
        return make()
    except (ImportError, EvaluationError, ValueError, KeyError) as err:
        return FigureData(fig_key, title, "", skipped=f"{type(err).__name__}: {err}")


def evaluate_run(
    path: Path | str,
    cfg: EvalConfig | None = None,
    *,
    rig_factory: Callable[[], Any] | None = None,
    env: str = "head",
    saccades: str | None = None,
) -> RunEvaluation:
    """Every figure's numbers for one run (bag + checkpoints).

    Parameters
    ----------
    path : bag directory, bare ``.mcap`` or run folder (see :func:`resolve_run`).
    rig_factory : builds the ``StereoRig`` for Figs. 5-6; default
        ``aec_nodes.rigs.make_rig(env, seed=cfg.eval_seed)``.
    env : "head" | "pairs" | "synthetic", the rig of the default factory.
    saccades : the run's saliency kind, for the in-process Fig. 11 (default: ``saccades`` of the
        run folder's ``summary.json`` as the main job writes it, else "lbaim").
    """
    cfg = cfg or EvalConfig()
    paths = resolve_run(path)
    streams = read_streams(paths.bag, cfg)
    figs = [training_curve(streams), fig7_entropy(streams, cfg), fig8_9_v_curves(streams, cfg),
            fig11_disparity_difference(streams), fig12_fixation_decrease(streams, cfg)]  # fmt: skip
    figs.append(_guarded("fig4_cc", "Saliency from feature subsets (Fig. 4)",
                         lambda: fig4_cc(paths, cfg)))  # fmt: skip
    rig: list[Any] = []

    def get_rig() -> StereoRig:
        if not rig:
            if rig_factory is not None:
                rig.append(rig_factory())
            else:
                from aec_nodes.rigs import make_rig

                rig.append(make_rig(env, seed=cfg.eval_seed))
        return rig[0]

    if figs[3].skipped is not None and paths.checkpoints:
        kind = saccades or _run_saccades(paths)
        figs[3] = _guarded(figs[3].key, figs[3].title,
                           lambda: fig11_in_process(paths, get_rig(), kind, cfg))  # fmt: skip
    if paths.checkpoints:
        figs.append(_guarded("fig5_rmse", "Vergence RMSE during training (Fig. 5)",
                             lambda: fig5_rmse(paths, get_rig(), cfg)))  # fmt: skip
        figs.append(_guarded("fig6_policy", "Learned vergence policy (Fig. 6)",
                             lambda: fig6_policy(paths, get_rig(), cfg)))  # fmt: skip
    else:
        for key, title in (("fig5_rmse", "Vergence RMSE during training (Fig. 5)"),
                           ("fig6_policy", "Learned vergence policy (Fig. 6)")):  # fmt: skip
            figs.append(FigureData(key, title, "", skipped="no checkpoints found in the run folder"))
    order = ["fig4_cc", "fig5_rmse", "fig6_policy", "fig7_entropy", "fig8_9_vcurve",
             "fig11_disparity_difference", "fig12_fixation_decrease", "training"]  # fmt: skip
    by_key = {f.key: f for f in figs}
    return RunEvaluation(paths, streams, {k: by_key[k] for k in order})
