"""Why does the greedy vergence policy flip between checkpoints? One run, several readings.

``python scripts/diagnose_head_stability.py --seed S [--frames N --every K] [training options]``
trains one agent in-process (as ``aec_nodes.bench_learning`` does) and at every ``K`` frames
scores, on the same Fig. 5 test set, policies that the training run itself does not act with:

- ``raw``: the current weights (what the benchmark reports);
- ``ema<r>``: a moving average of the policy weights at rate ``r`` per update (Polyak
  averaging; training is unchanged, only the greedy test uses the average);
- ``prev_scaler``: the current weights, but features scaled with the running statistics of the
  previous checkpoint (does scaler drift alone move the score?).

Training options change the run itself: ``--depth-range`` (training planes' depths),
``--discount``, ``--scaler-freeze-after``, ``--actor-rate``. Each reading prints
``<reading>_rmse_at_<frame>: value`` plus its median |error| and the worst test condition; a CSV
of every reading goes to ``--out``.
"""

from __future__ import annotations

import argparse
import copy
import csv
import math
import sys
from pathlib import Path

import numpy as np

from aec_nodes.agent import AecAgent, AgentConfig
from aec_nodes.nac import NacConfig
from aec_nodes.rigs import make_rig
from aec_nodes.saccade_policy import SACCADE_KINDS, SaccadeChooser
from aec_nodes.state import save_state
from aec_nodes.training import Trainer, TrainingConfig
from aec_nodes.vergence_eval import EVAL_SEED, evaluate_vergence


def _score(agent: AecAgent, rig, seed: int, draws: int):
    return evaluate_vergence(agent, rig, np.random.default_rng(seed), draws=draws)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--saccades", choices=SACCADE_KINDS, default="lbaim")
    p.add_argument("--frames", type=int, default=60000)
    p.add_argument("--every", type=int, default=5000)
    p.add_argument("--averages", type=float, nargs="*", default=[1e-3, 1e-4])
    p.add_argument("--eval-draws", type=int, default=1)
    p.add_argument("--eval-seed", type=int, default=EVAL_SEED)
    p.add_argument("--depth-range", type=float, nargs=2, default=None)
    p.add_argument("--discount", type=float, default=None)
    p.add_argument("--actor-rate", type=float, default=None)
    p.add_argument("--scaler-freeze-after", type=int, default=0)
    p.add_argument("--wide-scale", type=int, default=0)
    p.add_argument("--greedy-average", type=float, default=None,
                   help="train with NacConfig.greedy_average (then 'raw' is the averaged policy)")
    p.add_argument("--vergence-start", type=float, nargs=3, default=None,
                   metavar=("SHARE", "LOW", "HIGH"), help="TrainingConfig.vergence_start")
    p.add_argument("--vergence-kick", type=float, nargs=2, default=None,
                   metavar=("SHARE", "AMPLITUDE"), help="TrainingConfig.vergence_kick")
    p.add_argument("--scaler-per-scale", action="store_true",
                   help="AgentConfig.scaler_per_scale: cap each scale's features separately")
    p.add_argument("--fresh-disparity", type=float, nargs=2, default=None, metavar=("LOW", "HIGH"),
                   help="TrainingConfig.fresh_disparity (a ground-truth diagnostic: the error "
                        "after every saccade uniform in [LOW, HIGH] deg)")
    p.add_argument("--no-prev-scaler", action="store_true",
                   help="skip the prev_scaler reading (one test less per checkpoint)")
    p.add_argument("--save-agents", action="store_true",
                   help="also save the agent at every reading (OUT/agents/TAG-FRAME.npz)")
    p.add_argument("--out", type=Path, default=Path("runs/diagnose_head"))
    a = p.parse_args(argv)
    if a.frames < a.every or a.every < 1:
        p.error("expected 1 <= --every <= --frames")

    rig_kwargs = {}
    if a.depth_range is not None:
        from sim_head.scene import SceneConfig

        rig_kwargs["scene"] = SceneConfig(depth_range=tuple(a.depth_range))
    rig = make_rig("head", seed=a.seed, **rig_kwargs)
    nac = NacConfig(**{k: v for k, v in (("discount", a.discount), ("actor_rate", a.actor_rate),
                                         ("greedy_average", a.greedy_average)) if v is not None})
    agent = AecAgent(AgentConfig.with_policy(nac, scaler_freeze_after=a.scaler_freeze_after,
                                             wide_scale=a.wide_scale,
                                             scaler_per_scale=a.scaler_per_scale), seed=a.seed)
    cfg = TrainingConfig(frames=a.frames, n_checkpoints=1, progress_every=0,
                         eval_seed=a.eval_seed, eval_draws=a.eval_draws,
                         vergence_start=None if a.vergence_start is None
                         else tuple(a.vergence_start),
                         vergence_kick=None if a.vergence_kick is None else tuple(a.vergence_kick),
                         fresh_disparity=None if a.fresh_disparity is None
                         else tuple(a.fresh_disparity))
    chooser = SaccadeChooser.for_seed(a.saccades, a.seed, rig=rig)
    # the readings run on a rig of their own, so they do not change the training run
    trainer = Trainer(rig, agent, cfg, saccades=chooser, seed=a.seed, log=None,
                      eval_rig=make_rig("head", seed=a.seed, **rig_kwargs))
    nacs = agent.policy.nac
    emas = {r: nacs.theta_.copy() for r in a.averages}
    prev_scaler = copy.deepcopy(agent.encoder.scaler)
    tag = "_".join(
        [a.saccades, f"seed{a.seed}"]
        + ([f"depth{a.depth_range[0]:g}-{a.depth_range[1]:g}"] if a.depth_range else [])
        + ([f"gamma{a.discount:g}"] if a.discount is not None else [])
        + ([f"actor{a.actor_rate:g}"] if a.actor_rate is not None else [])
        + ([f"freeze{a.scaler_freeze_after}"] if a.scaler_freeze_after else [])
        + ([f"wide{a.wide_scale}"] if a.wide_scale else [])
        + ([f"avg{a.greedy_average:g}"] if a.greedy_average is not None else [])
        + (["vstart" + "-".join(f"{x:g}" for x in a.vergence_start)] if a.vergence_start else [])
        + (["perscale"] if a.scaler_per_scale else [])
        + (["fresh" + "-".join(f"{x:g}" for x in a.fresh_disparity)] if a.fresh_disparity else [])
        + (["kick" + "-".join(f"{x:g}" for x in a.vergence_kick)] if a.vergence_kick else [])
    )
    a.out.mkdir(parents=True, exist_ok=True)
    rows = []
    n_up = nacs.n_updates_
    while True:
        if trainer.frame_ % a.every == 0:
            readings = {}
            theta = nacs.theta_
            for r, ema in emas.items():
                nacs.theta_ = ema
                readings[f"ema{r:g}"] = _score(agent, trainer.eval_rig, a.eval_seed, a.eval_draws)
            nacs.theta_ = theta
            if not a.no_prev_scaler:
                scaler = agent.encoder.scaler
                agent.encoder.scaler = prev_scaler
                readings["prev_scaler"] = _score(agent, trainer.eval_rig, a.eval_seed,
                                                 a.eval_draws)
                agent.encoder.scaler = scaler
                prev_scaler = copy.deepcopy(scaler)
            # the trained policy last (Trainer.evaluate, on the same evaluation rig)
            readings = {"raw": trainer.evaluate(None).evaluation, **readings}
            for name, ev in readings.items():
                err = np.abs(ev.final_errors)
                worst = int(np.argmax(err))
                print(f"{name}_rmse_at_{trainer.frame_}: {ev.rmse:.4f} median "
                      f"{np.median(err):.3f} within1 {np.mean(err < 1):.3f} worst "
                      f"{err[worst]:.2f} from {ev.initial_errors[worst]:+.2f}", flush=True)
                rows.append([trainer.frame_, name, ev.rmse, float(np.median(err)),
                             float(np.mean(err < 1)), float(err[worst]),
                             float(ev.initial_errors[worst])])
            if a.save_agents:
                (a.out / "agents").mkdir(exist_ok=True)
                save_state(a.out / "agents" / f"{tag}-{trainer.frame_}.npz", agent.state_dict())
            with open(a.out / f"diagnose_{tag}.csv", "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(["frame", "reading", "rmse", "median_abs", "within_1", "worst_abs",
                            "worst_initial"])
                w.writerows(rows)
        if trainer.frame_ >= a.frames:
            break
        trainer.frame_step()
        if nacs.n_updates_ != n_up:
            n_up = nacs.n_updates_
            for r, ema in emas.items():
                ema += r * (nacs.theta_ - ema)
        if trainer.frame_ % 5000 == 0:
            errs = [e for _, e in trainer.fixation_errors_[-100:]]
            print(f"# frame {trainer.frame_} train_rmse_100fix "
                  f"{math.sqrt(np.mean(np.square(errs))):.3f}", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
