"""Learning benchmark: does vergence emerge from random weights? (paper Fig. 5)

``python -m aec_nodes.bench_learning --frames N --saccades lbaim|random|... --env head|pairs|synthetic
--seed S --out DIR`` trains from scratch with the in-process driver and prints one
``name: value`` line per result: ``rmse_at_<frames>`` at every checkpoint, then
``rmse_untrained``, ``rmse_final``, ``frames_to_rmse_below_1`` (first checkpoint under 1 rig
unit, ``none`` if never), and the final test's ``final_abs_error_median``, ``..._max`` and
``final_fraction_within_1`` (a few diverging conditions dominate an RMSE); for ``--env pairs``
also ``rmse_final_one_surface``, ``rmse_final_no_depth_edge`` and ``rmse_final_any_fixation``
(the same test on fixations whose fine window is one surface, holds no depth edge, or any
fixation; the world names which of them ``rmse_final`` is, ``--test-max-step`` overrides it).
It writes ``learning_curve_<run>.csv``, ``learning_curve_<run>.png``
and the trained agent ``agent_<run>.npz`` (:func:`aec_nodes.state.save_state`) to DIR.
``--compare CSV... --out FILE.png`` trains nothing, overlays saved curves (seeds, policies) and
prints per set-up medians over seeds (:func:`aec_nodes.learning_curves.summarize`), with two
set-ups also which one gets below 1 first, seed by seed.

``--env synthetic`` is :class:`aec_nodes.rigs.SyntheticPlaneRig`: one frontoparallel 1/f texture
per fixation
at a random true disparity, eyes as shifted windows. It needs no simulator and renders in
microseconds, so it isolates the learning maths.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from pathlib import Path

import numpy as np

from aec_nodes.learning_curves import (
    ROBUST_COLUMNS,
    WORST_LAST,
    compare,
    first_below_1,
    frames_or_none,
    plot_curves,
)
from aec_nodes.rigs import pairs_rig_kwargs, vergence_range
from sim_head.worlds import NO_DEPTH_EDGE_STEP_PX

__all__ = ["main"]

def main(argv: list[str] | None = None) -> int:
    """Entry point ``python -m aec_nodes.bench_learning``."""
    from aec_nodes.agent import REWARDS, AecAgent, AgentConfig
    from aec_nodes.nac import NacConfig
    from aec_nodes.state import save_state
    from aec_nodes.rigs import make_rig
    from aec_nodes.saccade_policy import SACCADE_KINDS, SaccadeChooser
    from aec_nodes.training import Trainer, TrainingConfig, add_option_flags

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=20000)
    p.add_argument("--saccades", choices=SACCADE_KINDS, default="random")
    p.add_argument("--env", choices=("head", "pairs", "synthetic"), default="synthetic")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("bags/bench_learning"))
    p.add_argument("--scaling", choices=("zscore", "l2", "none"), default="zscore")
    p.add_argument("--checkpoints", type=int, default=10)
    p.add_argument("--eval-conditions", type=int, default=210,
                   help="test conditions at intermediate checkpoints (0 = full protocol)")
    p.add_argument("--final-eval-conditions", type=int, default=0,
                   help="test conditions at the last checkpoint (0 = full protocol)")
    p.add_argument("--progress-every", type=int, default=5000)
    p.add_argument("--actor-rate", type=float, default=None,
                   help="NAC actor rate (default: NacConfig's 0.5)")
    p.add_argument("--discount", type=float, default=None,
                   help="NAC discount gamma (default: NacConfig's 0.3)")
    p.add_argument("--reward", choices=REWARDS, default="error",
                   help="what the policy learns from (AgentConfig.reward; default: the paper's)")
    p.add_argument("--reset-on-scene", action="store_true",
                   help="fresh initial vergence at every scene change (rig.reset())")
    p.add_argument("--fresh-disparity", type=float, nargs=2, metavar=("LOW", "HIGH"),
                   help="diagnostic: after every saccade set the vergence error uniform in "
                        "[LOW, HIGH] rig units (ground truth; the paper keeps vergence)")
    p.add_argument("--pairs-planes", type=int, metavar="N",
                   help="pairs only: frontoparallel planes per generated pair in front of the "
                        "background (default: TsukubaLikeConfig's 16); fewer = less clutter")
    p.add_argument("--world", metavar="NAME",
                   help="a named world of sim_head.worlds for --env head or pairs, e.g. "
                        "head_natural (default: the rig's defaults, the control worlds)")
    p.add_argument("--test-max-step", type=float, default=None, metavar="PX",
                   help="pairs only: test fixations only where no two neighbouring pixels of the "
                        "fine window differ by more than PX of true disparity (default: the "
                        "world's test, no depth edge on pairs_natural; inf = any fixation, "
                        "the paper's protocol)")
    p.add_argument("--greedy-average", type=float, default=None, metavar="RATE",
                   help="greedy test actions from a moving average of the policy weights at this "
                        "rate per update (NacConfig.greedy_average; 0 = the current weights)")
    p.add_argument("--scaler-freeze-after", type=int, default=None, metavar="FRAMES",
                   help="stop updating the feature scaler after this many frames "
                        "(AgentConfig.scaler_freeze_after; 0 = never)")
    add_option_flags(p)
    p.add_argument("--depth-range", type=float, nargs=2, metavar=("NEAR", "FAR"),
                   help="head only: depths (m) of the training planes (SceneConfig.depth_range)")
    p.add_argument("--eval-draws", type=int, default=None, metavar="K",
                   help="draws of the test set per checkpoint (TrainingConfig.eval_draws)")
    p.add_argument("--compare", type=Path, nargs="+", metavar="CSV",
                   help="train nothing: overlay these learning_curve_*.csv in --out (a .png)")
    args = p.parse_args(argv)
    if args.compare:
        try:
            return compare(args.compare, args.out)
        except (OSError, ValueError) as exc:
            p.error(str(exc))

    if args.pairs_planes is not None and args.env != "pairs":
        p.error("--pairs-planes needs --env pairs")
    if args.depth_range is not None and args.env != "head":
        p.error("--depth-range needs --env head")
    if args.test_max_step is not None and args.env != "pairs":
        p.error("--test-max-step needs --env pairs")
    if args.test_max_step is not None and not args.test_max_step >= 0:
        p.error(f"expected --test-max-step >= 0 (inf = any fixation), got {args.test_max_step}")
    try:
        rig_kwargs = pairs_rig_kwargs(args.pairs_planes)
        if args.depth_range is not None:
            from sim_head.scene import SceneConfig

            rig_kwargs["scene"] = SceneConfig(depth_range=tuple(args.depth_range))
        overrides = {k: v for k, v in (("actor_rate", args.actor_rate),
                                       ("discount", args.discount),
                                       ("weight_decay", args.weight_decay),
                                       ("greedy_average", args.greedy_average),
                                       ("greedy_average_share", args.greedy_average_share))
                     if v is not None}
        agent_overrides = {k: v for k, v in (("scaler_freeze_after", args.scaler_freeze_after),
                                             ("wide_scale", args.wide_scale),
                                             ("wide_rate_gain", args.wide_rate_gain),
                                             ("vergence_code", args.vergence_code))
                           if v is not None}
        agent_overrides["vergence_code_range"] = vergence_range(args.env)
        agent_cfg = AgentConfig.with_policy(NacConfig(**overrides), scaling=args.scaling,
                                            reward=args.reward, **agent_overrides)
        cfg = TrainingConfig(
            frames=args.frames, n_checkpoints=args.checkpoints,
            eval_conditions=args.eval_conditions or None,
            final_eval_conditions=args.final_eval_conditions or None,
            progress_every=args.progress_every, reset_on_scene=args.reset_on_scene,
            fresh_disparity=tuple(args.fresh_disparity) if args.fresh_disparity else None,
            vergence_start=tuple(args.vergence_start) if args.vergence_start else None,
            vergence_kick=tuple(args.vergence_kick) if args.vergence_kick else None,
            **({} if args.eval_draws is None else {"eval_draws": args.eval_draws}),
        )
    except ValueError as exc:
        p.error(str(exc))
    try:
        rig = make_rig(args.env, seed=args.seed, world=args.world, **rig_kwargs)
        # the tests run on a rig of their own, so checkpoints do not change what is learned
        eval_rig = make_rig(args.env, seed=args.seed, world=args.world,
                            **({} if args.test_max_step is None
                               else {"test_max_disparity_step": args.test_max_step}),
                            **rig_kwargs)
    except ValueError as exc:  # e.g. an unknown world, or one of another env
        p.error(str(exc))
    agent = AecAgent(agent_cfg, seed=args.seed)
    chooser = SaccadeChooser.for_seed(args.saccades, args.seed, rig=rig)
    trainer = Trainer(rig, agent, cfg, saccades=chooser, seed=args.seed, log=sys.stderr,
                      eval_rig=eval_rig)
    checkpoints = trainer.run()

    frames = [c.frame for c in checkpoints]
    rmse = [c.rmse for c in checkpoints]
    for f, r in zip(frames, rmse):
        print(f"rmse_at_{f}: {r:.4f}")
    print(f"rmse_untrained: {rmse[0]:.4f}")
    print(f"rmse_final: {rmse[-1]:.4f}")
    print(f"frames_to_rmse_below_1: {frames_or_none(first_below_1(frames, rmse))}")
    print(f"rmse_worst_last_{WORST_LAST}: {max(rmse[-WORST_LAST:]):.4f}")
    # The RMSE of a few dozen conditions is dominated by its worst ones: say how many.
    final = np.abs(checkpoints[-1].evaluation.final_errors)
    print(f"final_abs_error_median: {np.median(final):.4f}")
    print(f"final_abs_error_max: {final.max():.4f}")
    print(f"final_fraction_within_1: {np.mean(final < 1.0):.4f}")
    if args.env == "pairs":
        # The generated pairs have 14 -> 70 px depth edges; at a fixation near one the
        # window-based reward has no single right vergence. The same test on fixations whose
        # fine window is one surface separates verging from choosing a surface.
        from aec_nodes.vergence_eval import evaluate_vergence

        one = make_rig("pairs", seed=args.seed, world=args.world, test_max_disparity_spread=1.0,
                       **rig_kwargs)
        ev = evaluate_vergence(agent, one, np.random.default_rng(cfg.eval_seed),
                               max_conditions=cfg.final_eval_conditions)
        print(f"rmse_final_one_surface: {ev.rmse:.4f}")
        print(f"final_one_surface_abs_error_median: {np.median(np.abs(ev.final_errors)):.4f}")
        # the same on fixations with no depth edge in the fine window (slanted surfaces kept),
        # and on any fixation (the paper's protocol): one of them may be the test above
        for name, step in (("no_depth_edge", NO_DEPTH_EDGE_STEP_PX), ("any_fixation", math.inf)):
            if eval_rig.config.test_max_disparity_step == (None if step == math.inf else step):
                ev = checkpoints[-1].evaluation
            else:
                ev = evaluate_vergence(
                    agent, make_rig("pairs", seed=args.seed, world=args.world,
                                    test_max_disparity_step=step, **rig_kwargs),
                    np.random.default_rng(cfg.eval_seed),
                    max_conditions=cfg.final_eval_conditions)
            print(f"rmse_final_{name}: {ev.rmse:.4f}")
            print(f"final_{name}_abs_error_median: {np.median(np.abs(ev.final_errors)):.4f}")

    args.out.mkdir(parents=True, exist_ok=True)
    stem = "_".join([args.env, args.saccades, args.scaling]
                    + (["reset"] if args.reset_on_scene else [])
                    + (["fresh{:g}_{:g}".format(*args.fresh_disparity)]
                       if args.fresh_disparity else [])
                    + ([f"actor{args.actor_rate:g}"] if args.actor_rate is not None else [])
                    + ([f"gamma{args.discount:g}"] if args.discount is not None else [])
                    + ([f"decay{args.weight_decay:g}"] if args.weight_decay is not None else [])
                    + ([f"avg{args.greedy_average:g}"] if args.greedy_average is not None else [])
                    + ([f"tail{args.greedy_average_share:g}"]
                       if args.greedy_average_share is not None else [])
                    + ([f"freeze{args.scaler_freeze_after}"]
                       if args.scaler_freeze_after is not None else [])
                    + (["depth{:g}-{:g}".format(*args.depth_range)] if args.depth_range else [])
                    + ([f"wide{args.wide_scale}"] if args.wide_scale else [])
                    + (["vstart{:g}_{:g}_{:g}".format(*args.vergence_start)]
                       if args.vergence_start else [])
                    + (["kick{:g}_{:g}".format(*args.vergence_kick)] if args.vergence_kick else [])
                    + ([f"gain{args.wide_rate_gain:g}"] if args.wide_rate_gain is not None else [])
                    + ([f"code{args.vergence_code}"] if args.vergence_code is not None else [])
                    + (["decrease"] if args.reward == "error_decrease" else [])
                    + ([f"planes{args.pairs_planes}"] if args.pairs_planes is not None else [])
                    + ([args.world] if args.world is not None else [])
                    + ([f"step{args.test_max_step:g}"] if args.test_max_step is not None else [])
                    + [f"seed{args.seed}"])
    with open(args.out / f"learning_curve_{stem}.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", f"rmse_{rig.vergence_unit}", "conditions", *ROBUST_COLUMNS])
        for c in checkpoints:
            ev = c.evaluation
            w.writerow([c.frame, f"{c.rmse:.6f}", len(ev.final_errors),
                         f"{ev.median_abs_error:.6f}", f"{ev.fraction_within_1:.6f}"])
    save_state(args.out / f"agent_{stem}.npz", agent.state_dict())
    plot_curves(args.out / f"learning_curve_{stem}.png", {stem: (frames, rmse)}, rig.vergence_unit,
          f"{args.env}, {args.saccades} saccades, {args.scaling} features, seed {args.seed}")
    print(f"curve: {args.out / f'learning_curve_{stem}.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
