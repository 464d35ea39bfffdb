"""How does each scale's reconstruction error depend on the vergence error?

``python scripts/diagnose_scale_errors.py AGENT.npz [--fixations 12] [--errors -8 -4 0 4 8]``
saccades a head rig (a training world the agent never saw, seed 7) to random fixations, sets
the vergence error there to each value with the ground truth (skipping fixations where the
joint limits do not allow it), and prints each scale's mean E_s (no learning) and how many
fixations each column averages. A scale whose error is flat in the vergence error gives the reward nothing
to climb; a trained agent's errors are lowest at 0 and rise on both sides.
"""

import argparse

import numpy as np

from aec_nodes.agent import AecAgent
from aec_nodes.rigs import make_rig
from aec_nodes.state import load_state


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("agent", help="a saved head agent (.npz)")
    p.add_argument("--fixations", type=int, default=12)
    p.add_argument("--errors", type=float, nargs="+", default=[-8, -6, -4, -2, 0, 2, 4, 6, 8],
                   metavar="DEG")
    a = p.parse_args(argv)
    if a.fixations < 1:
        p.error(f"expected --fixations >= 1, got {a.fixations}")
    agent = AecAgent.from_state(load_state(a.agent))
    rig = make_rig("head", seed=7)
    rng = np.random.default_rng(0)
    errors: dict[str, dict[float, list[float]]] = {}
    for _ in range(a.fixations):
        rig.saccade_to_pixel(float(rng.uniform(60, 260)), float(rng.uniform(60, 180)))
        for target in a.errors:
            rig.apply_vergence_delta(target - rig.vergence_error())
            if abs(rig.vergence_error() - target) > 0.5:  # the joint limits did not allow it
                continue
            result, _ = agent.encoder.encode_frame(*rig.render(), learn=False)
            for name, e in result.errors.items():
                errors.setdefault(name, {}).setdefault(target, []).append(e)
    print("scale   " + " ".join(f"{t:+7.1f}" for t in a.errors) + "   (deg of vergence error)")
    for name, by_error in errors.items():
        print(f"{name:7s} " + " ".join(f"{np.mean(by_error[t]):7.3f}" if t in by_error
                                        else "      -" for t in a.errors))
    first = next(iter(errors.values()), {})
    print("n       " + " ".join(f"{len(first.get(t, [])):7d}" for t in a.errors)
          + "   (fixations where the joint limits allowed the error)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
