"""Where is the reward best at each pairs test input, and what does that input's window hold?

``python scripts/diagnose_pairs_inputs.py AGENT.npz [--world pairs_natural] [--inputs 100]``
runs ``vergence_eval.reward_optimum``'s sweep (-40..40 px, the agent's bases, no learning) on
the same evenly spaced test inputs and prints, per input, the error at the reward's best point
and at each scale's, the fine (55x55) window's grey-level entropy and std, the spread of its
true disparities and the largest disparity step between neighbouring pixels (a depth edge);
then the optimum's RMSE over all inputs, over those at or above 5 bits, and over those without
a depth edge. Diagnostic only: it reads the ground truth.
"""

import argparse

import numpy as np

from aec_nodes.agent import AecAgent
from aec_nodes.rigs import make_rig
from aec_nodes.state import load_state
from aec_nodes.vergence_eval import EVAL_SEED, _test_setups
from sim_head.textures import window_entropy

HALF = 27  # the fine window is 55 px


def _rmse(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("agent", help="a saved pairs agent (.npz)")
    p.add_argument("--world", default=None, help="a named pairs world (default: the control)")
    p.add_argument("--seed", type=int, default=0, help="rig seed (the training run's)")
    p.add_argument("--inputs", type=int, default=100)
    a = p.parse_args(argv)
    if a.inputs < 1:
        p.error(f"expected --inputs >= 1, got {a.inputs}")
    agent = AecAgent.from_state(load_state(a.agent))
    rig = make_rig("pairs", seed=a.seed, world=a.world)
    offsets = np.arange(-40.0, 41.0)
    best, ent, step = [], [], []
    for setup in _test_setups(rig, np.random.default_rng(EVAL_SEED), a.inputs):
        setup()
        fx, fy = rig.ground_truth()["fixation"]
        win = rig.pair.disparity[fy - HALF : fy + HALF + 1, fx - HALF : fx + HALF + 1]
        jump = max(float(np.nanmax(np.abs(np.diff(win, axis=0)))),
                   float(np.nanmax(np.abs(np.diff(win, axis=1)))))
        rig.apply_vergence_delta(-rig.vergence_error())
        left = rig.render()[0]
        h, w = left.shape
        fine = left[h // 2 - HALF : h // 2 + HALF + 1, w // 2 - HALF : w // 2 + HALF + 1]
        errors, rewards, losses = [], [], []
        for o in offsets:
            rig.apply_vergence_delta(o - rig.vergence_error())
            errors.append(rig.vergence_error())
            res, _ = agent.encoder.encode_frame(*rig.render(), learn=False)
            rewards.append(res.reward)
            losses.append(res.errors)
        b = errors[int(np.argmax(rewards))]
        per_scale = {k: errors[int(np.argmin([e[k] for e in losses]))] for k in losses[0]}
        best.append(b), ent.append(window_entropy(fine)), step.append(jump)
        print(f"optimum {b:+6.1f} px  entropy {ent[-1]:.2f} bits  std {fine.std():5.1f}  "
              f"spread {np.nanmax(win) - np.nanmin(win):5.1f}  step {jump:5.2f}  "
              + " ".join(f"{k} {v:+.0f}" for k, v in per_scale.items()), flush=True)
    best, ent, step = np.array(best), np.array(ent), np.array(step)
    print(f"optimum_rmse_all: {_rmse(best):.3f} (n {best.size})")
    print(f"optimum_rmse_entropy_5_bits_or_more: {_rmse(best[ent >= 5]):.3f} (n {(ent >= 5).sum()})")
    print(f"optimum_rmse_no_depth_edge: {_rmse(best[step <= 1]):.3f} (n {(step <= 1).sum()})")
    print(f"share_below_5_bits: {np.mean(ent < 5):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
