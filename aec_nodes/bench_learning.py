"""Learning benchmark: does vergence emerge from random weights? (paper Fig. 5)

``python -m aec_nodes.bench_learning --frames N --saccades lbaim|random|... --env head|pairs|synthetic
--seed S --out DIR`` trains from scratch with the in-process driver and prints one
``name: value`` line per result: ``rmse_at_<frames>`` at every checkpoint, then
``rmse_untrained``, ``rmse_final``, ``frames_to_rmse_below_1`` (first checkpoint under 1 rig
unit, ``none`` if never), and the final test's ``final_abs_error_median``, ``..._max`` and
``final_fraction_within_1`` (a few diverging conditions dominate an RMSE); for ``--env pairs``
also ``rmse_final_one_surface`` (the same test on fixations whose fine window is one surface). It writes ``learning_curve_<run>.csv``, ``learning_curve_<run>.png``
and the trained agent ``agent_<run>.npz`` (:func:`aec_nodes.state.save_state`) to DIR.
``--compare CSV... --out FILE.png`` trains nothing, overlays saved curves (seeds, policies) and
prints per set-up medians over seeds (:func:`summarize`), with two set-ups also which one gets
below 1 first, seed by seed.

``--env synthetic`` is :class:`SyntheticPlaneRig`: one frontoparallel 1/f texture per fixation
at a random true disparity, eyes as shifted windows. It needs no simulator and renders in
microseconds, so it isolates the learning maths (the SPEC 6 feasibility-sketch set-up).
"""

from __future__ import annotations

import argparse
import csv
import math
import re
import sys
from collections.abc import Callable, Iterator
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "pink_texture", "SyntheticPlaneRig", "read_curve", "read_curve_robust", "group_by_seed",
    "summarize", "compare", "pairs_rig_kwargs", "main",
]

SEED_SUFFIX = re.compile(r"_seed(\d+)$")  # how a run's name ends: its seed
ROBUST_COLUMNS = ("median_abs", "within_1")  # per checkpoint, beside the RMSE
WORST_LAST = 5  # "the worst of the last k checkpoints": how stable a run ends
CRITERION = 0.5  # rig units: the head target (deg), for the stability counts
VERGENCE_ACTIONS_PX = (-16.0, -8.0, -4.0, -2.0, -1.0, 0.0, 1.0, 2.0, 4.0, 8.0, 16.0)


def pink_texture(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A 1/f ("pink") noise texture, uint8 full range: natural-image amplitude spectrum."""
    h, w = shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    f = np.sqrt(fx * fx + fy * fy)
    f[0, 0] = 1.0
    spec = np.fft.rfft2(rng.standard_normal((h, w))) / f
    spec[0, 0] = 0.0
    img = np.fft.irfft2(spec, s=(h, w))
    lo, hi = np.percentile(img, [0.5, 99.5])
    return (np.clip((img - lo) / (hi - lo), 0, 1) * 255).astype(np.uint8)


class SyntheticPlaneRig:
    """A ``StereoRig`` of frontoparallel 1/f planes: the fastest vergence-learning testbed.

    Every fixation (saccade or scene change) shows a new random texture of the split at a new
    random integer true disparity ``d``; the eyes are windows of it, the right one displaced
    by the retinal disparity ``r = shift - d`` pixels with the stereo pairs' sign (right pixel
    ``c`` shows left pixel ``c - r``, as in ``sim_head.stereo_pairs``), so a policy learned on
    one rig means the same on the other. Vergence (the shift) is kept across
    saccades, so a saccade leaves a random retinal disparity as on a real head. Saccade
    targets are ignored (the plane is uniform).

    Parameters
    ----------
    seed : generator for textures and fixations.
    eye_size : (H, W) of the eye images.
    disparity_range : true disparities, uniform integers in [-r, r].
    shift_limit : |shift| is clamped to this many pixels.
    n_train, n_test : texture bank sizes (disjoint).
    test_disparities : initial retinal disparities of the Fig. 5 test.
    test_inputs : test textures/positions per initial disparity.
    """

    vergence_actions: tuple[float, ...] = VERGENCE_ACTIONS_PX
    vergence_unit: str = "px"

    def __init__(
        self,
        seed: int = 0,
        *,
        eye_size: tuple[int, int] = (240, 320),
        disparity_range: int = 20,
        shift_limit: int = 40,
        n_train: int = 16,
        n_test: int = 8,
        test_disparities: tuple[int, ...] = tuple(range(-20, 21, 2)),
        test_inputs: int = 20,
    ) -> None:
        self.eye_size = eye_size
        self.disparity_range = int(disparity_range)
        self.shift_limit = int(shift_limit)
        self.test_disparities = tuple(int(d) for d in test_disparities)
        self.test_inputs = int(test_inputs)
        self._margin = self.shift_limit + self.disparity_range
        h, w = eye_size
        self._tex_shape = (h + 64, w + 2 * self._margin + 64)
        self._bank_seed = seed
        self._counts = {"train": int(n_train), "test": int(n_test)}
        self._cache: dict[tuple[str, int], np.ndarray] = {}
        self.reset(seed)

    def _texture(self, split: str, index: int) -> np.ndarray:
        """Texture ``index`` of ``split``: a pure function of (seed, split, index), made lazily."""
        key = (split, index)
        t = self._cache.get(key)
        if t is None:
            rng = np.random.default_rng([self._bank_seed, 7, split == "test", index])
            t = self._cache[key] = pink_texture(self._tex_shape, rng)
        return t

    def reset(self, seed: int | None = None) -> None:
        """New generator (if seeded), zero shift, a random training fixation."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.shift = 0
        self.randomize_scene("train")

    def _place(self, rng: np.random.Generator, split: str) -> tuple[int, int, int, int]:
        tex = int(rng.integers(self._counts[split]))
        t = self._texture(split, tex)
        h, w = self.eye_size
        y = int(rng.integers(0, t.shape[0] - h + 1))
        x = int(rng.integers(self._margin, t.shape[1] - w - self._margin + 1))
        d = int(rng.integers(-self.disparity_range, self.disparity_range + 1))
        return tex, y, x, d

    def _set(self, split: str, tex: int, y: int, x: int, d: int) -> None:
        self.split, self.texture, self.y, self.x, self.disparity = split, tex, y, x, d

    def randomize_scene(self, split: str = "train") -> None:
        """New texture, position and true disparity from ``split``; the shift is kept."""
        if split not in self._counts:
            raise ValueError(f"expected split 'train' or 'test', got {split!r}")
        self._set(split, *self._place(self._rng, split))

    def saccade_to_pixel(self, u: float, v: float) -> None:
        """A new plane (the target pixel is irrelevant on a uniform plane); shift kept."""
        self._set(self.split, *self._place(self._rng, self.split))

    def apply_vergence_delta(self, delta: float) -> None:
        """Shift += delta (rounded), clamped to +-shift_limit."""
        if not np.isfinite(delta):
            raise ValueError(f"expected a finite vergence delta in px, got {delta}")
        self.shift = int(np.clip(self.shift + round(float(delta)), -self.shift_limit,
                                 self.shift_limit))

    def vergence_error(self) -> float:
        """Retinal disparity ``shift - true disparity``, px."""
        return float(self.shift - self.disparity)

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) uint8 windows, the right one displaced by the retinal disparity."""
        t = self._texture(self.split, self.texture)
        h, w = self.eye_size
        r = self.shift - self.disparity
        left = t[self.y : self.y + h, self.x : self.x + w]
        right = t[self.y : self.y + h, self.x - r : self.x - r + w]
        return left, right

    def test_conditions(self, rng: np.random.Generator) -> Iterator[Callable[[], None]]:
        """``test_inputs`` random test planes, each at every initial retinal disparity."""
        for _ in range(self.test_inputs):
            tex, y, x, d = self._place(rng, "test")
            for r0 in self.test_disparities:
                yield partial(self._condition, tex, y, x, d, r0)

    def _condition(self, tex: int, y: int, x: int, d: int, r0: int) -> None:
        self._set("test", tex, y, x, d)
        self.shift = d + r0


def _plot(path: Path, curves: dict[str, tuple[list[int], list[float]]], unit: str,
          title: str) -> None:
    """Learning curves ``{label: (frames, rmse)}`` on one log-scale axes, as a PNG."""
    try:
        import matplotlib
    except ImportError:  # pragma: no cover - matplotlib is in requirements.txt
        print("matplotlib is not installed: pip install matplotlib (skipping the PNG)",
              file=sys.stderr)
        return
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5) if len(curves) == 1 else (6.5, 4))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (group, labels) in enumerate(group_by_seed(list(curves)).items()):
        colour = colours[i % len(colours)]
        if len(labels) == 1:
            ax.plot(*curves[labels[0]], "o-", color=colour, label=labels[0], markersize=4)
            continue
        for label in labels:  # one thin line per seed, the median bold
            ax.plot(*curves[label], "-", color=colour, alpha=0.35, linewidth=1)
        frames = curves[labels[0]][0]
        if all(curves[label][0] == frames for label in labels):
            median = np.median([curves[label][1] for label in labels], axis=0)
            ax.plot(frames, median, "o-", color=colour, linewidth=2.2, markersize=4,
                    label=f"{group}: median of {len(labels)} seeds")
    ax.set_xlabel("training frames")
    ax.set_ylabel(f"vergence RMSE ({unit})")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(title, fontsize=9)
    if len(curves) > 1:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def group_by_seed(labels: list[str]) -> dict[str, list[str]]:
    """Run names grouped by what they share once ``_seed<N>`` is dropped, in first-seen order."""
    groups: dict[str, list[str]] = {}
    for label in labels:
        groups.setdefault(SEED_SUFFIX.sub("", label), []).append(label)
    return groups


def read_curve(path: Path) -> tuple[list[int], list[float], str]:
    """``(frames, rmse, unit)`` of a ``learning_curve_<run>.csv`` this benchmark wrote."""
    frames, rmse, unit, _ = read_curve_robust(path)
    return frames, rmse, unit


def read_curve_robust(path: Path) -> tuple[list[int], list[float], str, dict[str, list[float]]]:
    """:func:`read_curve` plus the robust columns (``median_abs``, ``within_1``) where the CSV
    has them (curves written before they existed have none)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0] if rows else []
    if len(header) < 2 or header[0] != "frame" or not header[1].startswith("rmse_"):
        raise ValueError(f"expected a learning-curve CSV (frame, rmse_<unit>, ...), got {path} "
                         f"with header {header}")
    robust = {name: [float(r[header.index(name)]) for r in rows[1:]]
              for name in ROBUST_COLUMNS if name in header}
    return ([int(r[0]) for r in rows[1:]], [float(r[1]) for r in rows[1:]],
            header[1].removeprefix("rmse_"), robust)


def _by_seed(labels: list[str]) -> dict[str, str]:
    """``{seed: label}`` of the labels ending in ``_seed<N>``."""
    return {m.group(1): label for label in labels if (m := SEED_SUFFIX.search(label))}


def _first_below_1(frames: list[int], rmse: list[float]) -> float:
    """Frames to the first checkpoint with RMSE < 1 (inf if none)."""
    return next((float(f) for f, r in zip(frames, rmse) if r < 1.0), math.inf)


def _frames_or_none(frames: float) -> str:
    return f"{frames:.0f}" if math.isfinite(frames) else "none"


def summarize(curves: dict[str, tuple[list[int], list[float]]],
              robust: dict[str, dict[str, list[float]]] | None = None,
              criterion: float = CRITERION) -> dict[str, str]:
    """``name: value`` figures of saved runs, seeds grouped (:func:`group_by_seed`).

    Per set-up, medians over its seeds: final RMSE, the worst RMSE of the last
    :data:`WORST_LAST` checkpoints, mean RMSE over the trained checkpoints (frame > 0; the area
    under the curve, less sensitive to one checkpoint's flip) and frames to the first checkpoint
    below 1 ("none" if at least half the seeds never get there); the number of seeds whose final
    RMSE is at most ``criterion``, and whose every checkpoint from half the run on is. Where
    ``robust[label]`` gives the per-checkpoint ``median_abs`` and ``within_1``, also their final
    values' medians. With exactly two set-ups, seed by seed over the seeds they share: which
    reaches below 1 first (the paper's "learns faster"), at the same checkpoint, or neither ever.
    """
    groups = group_by_seed(list(curves))
    robust = robust or {}
    out: dict[str, str] = {}
    for group, labels in groups.items():
        runs = [curves[label] for label in labels]
        below = float(np.median([_first_below_1(*run) for run in runs]))
        out[f"{group}_seeds"] = str(len(labels))
        out[f"{group}_rmse_final_median"] = f"{np.median([r[-1] for _, r in runs]):.4f}"
        worst = [max(r[-WORST_LAST:]) for _, r in runs]
        out[f"{group}_rmse_worst_last_{WORST_LAST}_median"] = f"{np.median(worst):.4f}"
        trained = [np.mean([r for f, r in zip(*run) if f > 0] or run[1]) for run in runs]
        out[f"{group}_rmse_mean_median"] = f"{np.median(trained):.4f}"
        out[f"{group}_frames_to_rmse_below_1_median"] = _frames_or_none(below)
        final_ok = sum(r[-1] <= criterion for _, r in runs)
        late_ok = sum(all(x <= criterion for f, x in zip(fr, r) if 2 * f >= fr[-1])
                      for fr, r in runs)
        out[f"{group}_seeds_final_at_most_{criterion:g}"] = f"{final_ok}/{len(runs)}"
        out[f"{group}_seeds_second_half_at_most_{criterion:g}"] = f"{late_ok}/{len(runs)}"
        for name in ROBUST_COLUMNS:
            finals = [robust[label][name][-1] for label in labels
                      if name in robust.get(label, {})]
            if finals:
                out[f"{group}_final_{name}_median"] = f"{np.median(finals):.4f}"
    if len(groups) == 2:
        (a, a_labels), (b, b_labels) = groups.items()
        a_by_seed, b_by_seed = _by_seed(a_labels), _by_seed(b_labels)
        shared = sorted(a_by_seed.keys() & b_by_seed.keys(), key=int)
        firsts = [(_first_below_1(*curves[a_by_seed[s]]), _first_below_1(*curves[b_by_seed[s]]))
                  for s in shared]
        out["paired_seeds"] = str(len(shared))
        out[f"{a}_below_1_first"] = str(sum(x < y for x, y in firsts))
        out[f"{b}_below_1_first"] = str(sum(y < x for x, y in firsts))
        out["below_1_same_checkpoint"] = str(sum(x == y < math.inf for x, y in firsts))
        out["below_1_neither"] = str(sum(x == y == math.inf for x, y in firsts))
    return out


def compare(paths: list[Path], out: Path) -> int:
    """Overlay saved learning curves (``--compare``) and print :func:`summarize`'s figures."""
    curves, robust, units = {}, {}, set()
    for path in paths:
        frames, rmse, unit, extra = read_curve_robust(path)
        label = path.stem.removeprefix("learning_curve_")
        curves[label], robust[label] = (frames, rmse), extra
        units.add(unit)
    if len(units) != 1:
        raise ValueError(f"expected curves in one unit, got {sorted(units)}")
    out.parent.mkdir(parents=True, exist_ok=True)
    _plot(out, curves, units.pop(), f"{len(curves)} learning curves")
    for name, value in summarize(curves, robust).items():
        print(f"{name}: {value}")
    print(f"curves: {out}", file=sys.stderr)
    return 0


def pairs_rig_kwargs(n_planes: int | None) -> dict[str, Any]:
    """``make_rig`` keywords for generated pairs of ``n_planes`` planes (None: the default set)."""
    if n_planes is None:
        return {}
    from sim_head.pairs_dataset import TsukubaLikeConfig

    default = TsukubaLikeConfig()
    return {"config": replace(default, scene=replace(default.scene, n_planes=n_planes))}


def main(argv: list[str] | None = None) -> int:
    """Entry point ``python -m aec_nodes.bench_learning``."""
    from aec_nodes.agent import REWARDS, AecAgent, AgentConfig
    from aec_nodes.nac import NacConfig
    from aec_nodes.state import save_state
    from aec_nodes.training import SACCADE_KINDS, SaccadeChooser, Trainer, TrainingConfig, make_rig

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
    p.add_argument("--weight-decay", type=float, default=None,
                   help="NAC actor weight decay (default: NacConfig's 0.01); the policy weights "
                        "settle near the natural-gradient estimate w / decay, so it sets how "
                        "sharp the policy gets")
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
    p.add_argument("--greedy-average", type=float, default=None, metavar="RATE",
                   help="greedy test actions from a moving average of the policy weights at this "
                        "rate per update (NacConfig.greedy_average; 0 = the current weights)")
    p.add_argument("--scaler-freeze-after", type=int, default=None, metavar="FRAMES",
                   help="stop updating the feature scaler after this many frames "
                        "(AgentConfig.scaler_freeze_after; 0 = never)")
    p.add_argument("--wide-scale", type=int, default=None, metavar="FACTOR",
                   help="a fourth, wide vergence scale down-sampled by FACTOR (even; "
                        "AgentConfig.wide_scale; 0 = the paper's three scales)")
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
    try:
        rig_kwargs = pairs_rig_kwargs(args.pairs_planes)
        if args.depth_range is not None:
            from sim_head.scene import SceneConfig

            rig_kwargs["scene"] = SceneConfig(depth_range=tuple(args.depth_range))
        overrides = {k: v for k, v in (("actor_rate", args.actor_rate),
                                       ("discount", args.discount),
                                       ("weight_decay", args.weight_decay),
                                       ("greedy_average", args.greedy_average)) if v is not None}
        agent_overrides = {k: v for k, v in (("scaler_freeze_after", args.scaler_freeze_after),
                                             ("wide_scale", args.wide_scale)) if v is not None}
        agent_cfg = AgentConfig.with_policy(NacConfig(**overrides), scaling=args.scaling,
                                            reward=args.reward, **agent_overrides)
        cfg = TrainingConfig(
            frames=args.frames, n_checkpoints=args.checkpoints,
            eval_conditions=args.eval_conditions or None,
            final_eval_conditions=args.final_eval_conditions or None,
            progress_every=args.progress_every, reset_on_scene=args.reset_on_scene,
            fresh_disparity=tuple(args.fresh_disparity) if args.fresh_disparity else None,
            **({} if args.eval_draws is None else {"eval_draws": args.eval_draws}),
        )
    except ValueError as exc:
        p.error(str(exc))
    try:
        rig = make_rig(args.env, seed=args.seed, world=args.world, **rig_kwargs)
    except ValueError as exc:  # e.g. an unknown world, or one of another env
        p.error(str(exc))
    agent = AecAgent(agent_cfg, seed=args.seed)
    chooser = SaccadeChooser(args.saccades, np.random.default_rng([args.seed, 1]), rig=rig)
    trainer = Trainer(rig, agent, cfg, saccades=chooser, log=sys.stderr)
    checkpoints = trainer.run()

    frames = [c.frame for c in checkpoints]
    rmse = [c.rmse for c in checkpoints]
    for f, r in zip(frames, rmse):
        print(f"rmse_at_{f}: {r:.4f}")
    print(f"rmse_untrained: {rmse[0]:.4f}")
    print(f"rmse_final: {rmse[-1]:.4f}")
    print(f"frames_to_rmse_below_1: {_frames_or_none(_first_below_1(frames, rmse))}")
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

    args.out.mkdir(parents=True, exist_ok=True)
    stem = "_".join([args.env, args.saccades, args.scaling]
                    + (["reset"] if args.reset_on_scene else [])
                    + (["fresh{:g}_{:g}".format(*args.fresh_disparity)]
                       if args.fresh_disparity else [])
                    + ([f"actor{args.actor_rate:g}"] if args.actor_rate is not None else [])
                    + ([f"gamma{args.discount:g}"] if args.discount is not None else [])
                    + ([f"decay{args.weight_decay:g}"] if args.weight_decay is not None else [])
                    + ([f"avg{args.greedy_average:g}"] if args.greedy_average is not None else [])
                    + ([f"freeze{args.scaler_freeze_after}"]
                       if args.scaler_freeze_after is not None else [])
                    + (["depth{:g}-{:g}".format(*args.depth_range)] if args.depth_range else [])
                    + ([f"wide{args.wide_scale}"] if args.wide_scale else [])
                    + (["decrease"] if args.reward == "error_decrease" else [])
                    + ([f"planes{args.pairs_planes}"] if args.pairs_planes is not None else [])
                    + ([args.world] if args.world is not None else [])
                    + [f"seed{args.seed}"])
    with open(args.out / f"learning_curve_{stem}.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["frame", f"rmse_{rig.vergence_unit}", "conditions", *ROBUST_COLUMNS])
        for c in checkpoints:
            ev = c.evaluation
            w.writerow([c.frame, f"{c.rmse:.6f}", len(ev.final_errors),
                         f"{ev.median_abs_error:.6f}", f"{ev.fraction_within_1:.6f}"])
    save_state(args.out / f"agent_{stem}.npz", agent.state_dict())
    _plot(args.out / f"learning_curve_{stem}.png", {stem: (frames, rmse)}, rig.vergence_unit,
          f"{args.env}, {args.saccades} saccades, {args.scaling} features, seed {args.seed}")
    print(f"curve: {args.out / f'learning_curve_{stem}.png'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
