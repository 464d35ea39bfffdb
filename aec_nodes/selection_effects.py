"""``python -m aec_nodes.selection_effects``: the saccade policies' selection effects on a world.

Trains an agent in-process for a short run (``--frames``, random saccades by default, targets
among reachable pixels), then, with its coarse bases fixed, measures each saccade policy on the
same held-out scenes (:mod:`aec_nodes.evaluation.selection`): Fig. 7's median entropy of the
55x55 windows at the fixations it picks, Fig. 11's expected |disparity difference| between
successive fixations over random's (over the whole image, the paper's definition, and over the
map's non-border pixels) and the sampling spread of Eq. 19 (``sampling_entropy_ratio``).

Usage::

    python -m aec_nodes.selection_effects --env head --world head_natural --frames 20000 \\
        --seed 0 --out DIR [--policies random,itti,aim,gbaim,lbaim] [--scenes 20]
        [--fixations 10] [--bases STATE] [--variant paper|released] [--sharpen none|...]

Prints ``name: value`` lines (``fig7_entropy_median_lbaim: 6.12``, ``fig11_ratio_lbaim: 1.05``,
``fig11_ratio_nonborder_lbaim: 1.02``, ``sampling_entropy_ratio_lbaim: 0.97``, ...) and writes
``selection_effects.json``, ``agent.npz`` (the trained agent: ``--bases DIR/agent.npz`` measures
again without training) and bar charts ``fig7_entropy.png``, ``fig11_ratio.png``,
``sampling_entropy_ratio.png`` to ``--out``. Bad input (an unknown policy or world, frames < 1,
an unreadable bases file) is one line on stderr and exit status 2, with nothing written.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

__all__ = ["main"]

PROG = "selection_effects"


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, not usage + error
        raise UsageError(message)


def _parser() -> argparse.ArgumentParser:
    from aec_nodes.saliency import SHARPENINGS, VARIANTS

    p = _Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("--env", choices=("head", "pairs"), default="head")
    p.add_argument("--world", help="named world of the env (sim_head.worlds, e.g. head_natural; "
                                   "default: the rig's default layout)")
    p.add_argument("--frames", type=int, default=20000, help="training frames for the bases")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("bags/selection_effects"))
    p.add_argument("--policies", default="random,itti,aim,gbaim,lbaim",
                   help="comma-separated saccade policies to measure (random first for the gains)")
    p.add_argument("--train-saccades", default="random",
                   help="saccade policy during training (default random)")
    p.add_argument("--scenes", type=int, default=50, help="held-out scenes per policy")
    p.add_argument("--fixations", type=int, default=10, help="saccades per scene")
    p.add_argument("--bases", type=Path,
                   help="measure with the coarse bases of this state file (e.g. a previous "
                        "run's agent.npz) instead of training")
    p.add_argument("--variant", choices=VARIANTS, default="paper",
                   help="BAIM maps: the paper's text (default) or the authors' released code")
    p.add_argument("--sharpen", choices=SHARPENINGS, default="none",
                   help="BAIM map post-processing (SaliencyConfig.sharpen; default none = Eq. 19 "
                        "as written)")
    p.add_argument("--no-verge", action="store_true",
                   help="keep the vergence across saccades instead of fixating each new point")
    return p


def _policies(text: str) -> list[str]:
    from aec_nodes.saccade_policy import SACCADE_KINDS

    kinds = [k.strip() for k in text.split(",") if k.strip()]
    bad = [k for k in kinds if k not in SACCADE_KINDS]
    if bad or not kinds:
        raise UsageError(f"expected policies from {', '.join(SACCADE_KINDS)}, got {text!r}")
    return list(dict.fromkeys(kinds))


def _rig(env: str, seed: int, world: str | None) -> Any:
    """``make_rig(env, seed)``, with ``world=`` when given (or, where ``make_rig`` does not take
    it yet, the named world's rig keywords from ``sim_head.worlds``)."""
    import inspect

    from aec_nodes.rigs import make_rig

    if world is None:
        return make_rig(env, seed)
    if "world" in inspect.signature(make_rig).parameters:
        return make_rig(env, seed, world=world)
    try:
        from sim_head.worlds import get_world
    except ImportError as exc:
        raise UsageError(f"unknown world {world!r}: this checkout has no named worlds") from exc
    return make_rig(env, seed, **get_world(world, env).rig_kwargs())


def _train(rig: Any, a: argparse.Namespace) -> Any:
    """An agent trained ``a.frames`` frames on ``rig`` (no Fig. 5 evaluation)."""
    from aec_nodes.agent import AecAgent, AgentConfig
    from aec_nodes.nac import NacConfig
    from aec_nodes.rigs import vergence_range
    from aec_nodes.saccade_policy import SaccadeChooser
    from aec_nodes.training import Trainer, TrainingConfig

    cfg = AgentConfig.with_policy(NacConfig(), vergence_code_range=vergence_range(a.env))
    agent = AecAgent(cfg, seed=a.seed)
    chooser = SaccadeChooser.for_seed(a.train_saccades, a.seed, rig=rig)
    trainer = Trainer(rig, agent, TrainingConfig(frames=a.frames, progress_every=0),
                      saccades=chooser, seed=a.seed, log=None)
    t0 = time.perf_counter()
    for f in range(1, a.frames + 1):
        trainer.frame_step()
        if f % 5000 == 0 or f == a.frames:
            print(f"{PROG}: trained {f} frames ({f / (time.perf_counter() - t0):.0f} fps)",
                  file=sys.stderr, flush=True)
    return agent


def _write_json(path: Path, data: dict[str, Any]) -> None:
    from aec_nodes.evaluation.figure_data import to_jsonable

    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(to_jsonable(data), indent=2) + "\n")
    os.replace(tmp, path)


def _plots(values: dict[str, float], kinds: list[str], out: Path, label: str) -> list[Path]:
    from aec_nodes.evaluation.figures import plot_bars

    def group(**names: str) -> dict[str, dict[str, float]]:
        return {k: {shown: values[f"{n}_{k}"] for shown, n in names.items()} for k in kinds}

    return [
        plot_bars(group(median="fig7_entropy_median"), out / "fig7_entropy.png", ylabel="bits",
                  title=f"Fig. 7: median entropy of 55x55 windows at fixations ({label})"),
        plot_bars(group(**{"random over the whole image": "fig11_ratio",
                           "random over the non-border pixels": "fig11_ratio_nonborder"}),
                  out / "fig11_ratio.png",
                  ylabel="E|D_next - D_now| / random", reference=1.0,
                  title=f"Fig. 11: disparity difference over random ({label})"),
        plot_bars(group(ratio="sampling_entropy_ratio"), out / "sampling_entropy_ratio.png",
                  ylabel="H(p) / H(uniform)", reference=0.9,
                  title=f"Eq. 19 sampling entropy over uniform's ({label})"),
    ]


def run(argv: Sequence[str] | None = None) -> int:
    """Parse, train, measure, write; raises :class:`UsageError` on bad input."""
    from aec_nodes.evaluation.selection import SelectionConfig, measure_selection, selection_values
    from aec_nodes.saliency import SaliencyConfig, load_bases

    a = _parser().parse_args(argv)
    kinds = _policies(a.policies)
    _policies(a.train_saccades)
    if a.frames < 1:
        raise UsageError(f"expected --frames >= 1, got {a.frames}")
    if a.out.exists() and not a.out.is_dir():
        raise UsageError(f"expected --out to be a folder, got the file {a.out}")
    try:
        cfg = SelectionConfig(scenes=a.scenes, fixations=a.fixations, seed=a.seed,
                              verge=not a.no_verge)
        sal_cfg = SaliencyConfig(variant=a.variant, sharpen=a.sharpen)
        bases = load_bases(a.bases) if a.bases is not None else None
    except (OSError, ValueError) as exc:
        raise UsageError(str(exc)) from exc
    try:
        rig = _rig(a.env, a.seed, a.world)
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    agent = None
    if bases is None:
        agent = _train(rig, a)
        bases = np.asarray(agent.encoder.coarse_bases, dtype=np.float32)
    t0 = time.perf_counter()
    effects = measure_selection(rig, bases, kinds, cfg, sal_cfg)
    values = selection_values(effects)
    for name, value in values.items():
        print(f"{name}: {value:.4g}" if isinstance(value, float) else f"{name}: {value}")
    print(f"{PROG}: measured {len(kinds)} policies in {time.perf_counter() - t0:.0f} s",
          file=sys.stderr)

    a.out.mkdir(parents=True, exist_ok=True)
    if agent is not None:
        from aec_nodes.state import save_state

        save_state(a.out / "agent.npz", agent.state_dict())
    label = ", ".join([a.world or a.env, f"seed {a.seed}"]
                      + ([f"{a.variant} maps"] if a.variant != "paper" else [])
                      + ([f"sharpen {a.sharpen}"] if a.sharpen != "none" else []))
    pictures = _plots(values, kinds, a.out, label)
    _write_json(a.out / "selection_effects.json", {
        "command": [PROG, *(sys.argv[1:] if argv is None else argv)],
        "env": a.env, "world": a.world, "frames": a.frames, "seed": a.seed,
        "bases": str(a.bases) if a.bases is not None else "trained (agent.npz)",
        "train_saccades": a.train_saccades, "policies": kinds,
        "selection_config": vars(cfg), "saliency_config": vars(sal_cfg),
        "values": values,
        "samples": {k: vars(e) for k, e in effects.items()},
        "pictures": [p.name for p in pictures],
    })
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 on bad input)."""
    try:
        return run(argv)
    except UsageError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
