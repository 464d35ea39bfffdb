"""Saliency benchmark: LBAIM time per map and the paper's Fig. 4 (CC of k-feature maps).

``python -m aec_nodes.bench_saliency [--bases FILE] [--train-frames N] [--scenes pairs|synthetic]
[--curve]`` prints ``name: value`` lines; the scenes, bases and measures are described in
:mod:`aec_nodes.evaluation.fig4`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from aec_nodes.evaluation.fig4 import (
    DEFAULT_TRAIN_FRAMES,
    N_SUBSPACES,
    SCENES,
    SCENES_PER_VARIANT,
    fig4_curve,
    figures,
    seeded_bases,
)
from aec_nodes.saliency import load_bases

__all__ = ["main"]


def main(argv: list[str] | None = None) -> None:
    """Print the figures; ``--curve`` adds Fig. 4's CC for k = 1..324 (log-spaced)."""
    ap = argparse.ArgumentParser(description="saliency benchmark (Fig. 4, LBAIM time)")
    ap.add_argument("--bases", type=Path, help="state file or .npz with trained coarse bases")
    ap.add_argument("--train-frames", type=int, default=DEFAULT_TRAIN_FRAMES,
                    help="without --bases: train a GASSOM this many frames on synthetic scenes "
                         f"for the bases (default {DEFAULT_TRAIN_FRAMES}; 0 = random bases)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scenes", choices=SCENES, default="pairs",
                    help="Fig. 4 scenes: Tsukuba-like test pairs (default) or synthetic layers")
    ap.add_argument("--curve", action="store_true", help="also print the Fig. 4 curve")
    a = ap.parse_args(argv)
    if a.bases is not None:
        bases, label = load_bases(a.bases), str(a.bases)
    else:
        bases = seeded_bases(a.train_frames, a.seed)
        label = (f"gassom-trained-{a.train_frames}-frames" if a.train_frames > 0
                 else "random-orthonormal")
    print(f"bases: {label}")
    print(f"scenes: {a.scenes}")
    for name, value in figures(bases, a.seed, a.scenes).items():
        print(f"{name}: {value:.4g}")
    if a.curve:
        ks = np.unique(np.round(np.logspace(0, np.log10(N_SUBSPACES), 12)).astype(int))
        for variant in ("paper", "released"):
            curve = fig4_curve(ks, bases=bases, variant=variant, scenes=a.scenes,
                               n_scenes=SCENES_PER_VARIANT[variant], seed=a.seed + 1)
            for k, m, ci in zip(curve["k"], curve["cc_mean"], curve["cc_ci95"]):
                print(f"fig4_{variant}_cc_k{k}: {m:.4f} +- {ci:.4f}")


if __name__ == "__main__":
    main()
