"""World report: what the fine vergence windows of a named world look like.

``python -m sim_head.world_stats --world NAME [--fixations N] [--out DIR] [--seed S]`` draws
``N`` random fixations in random scenes of the world (a new scene every
``--fixations-per-scene``) and prints, one ``name: value`` line each:

``entropy_median_bits``, ``entropy_iqr_bits``, ``entropy_share_below_5_bits``
    The grey-level entropy (256-bin histogram, bits; Fig. 7's measure,
    ``sim_head.textures.window_entropy``) of the 55x55 fine window at the fixation
    of the left image.
``one_surface_share``
    Windows that hold one surface: the ground-truth inverse depth over the window is one
    plane's (finite everywhere, an affine fit in pixel coordinates within 0.25 px of
    disparity), so a window on an oblique floor counts, one across a depth edge does not.
``one_disparity_share``
    Windows whose true disparity spreads by at most 1 px (the stereo-pair rig's
    ``test_max_disparity_spread=1`` test; stricter: an oblique surface fails it).
``disparity_min``, ``disparity_max``, ``disparity_unit``
    Over the fixations, in the rig's units: the head's vergence that fixates the point
    (deg, the vergence error of parallel eyes), the pairs' true disparity (px).
``low_texture_share``, ``no_surface_share``
    Fixations on a surface with a ``low_texture`` texture; fixations that hit nothing.

Head fixations are random gazes: tilt and version uniform within the head's joint limits,
then the vergence that fixates what the left eye looks at (its gaze kept). Pair fixations are
uniform where the 220 px coarse window fits and the disparity is known. It also writes
``DIR/world_<NAME>.png``, example left views with the fine window outlined (matplotlib, Agg).
Bad input gives one line on stderr and exit status 2, before anything is written.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim_head.worlds import get_world, world_names

__all__ = ["FixationSample", "affine_residual", "main", "sample_fixations", "summarize"]

WINDOW = 55
COARSE = 220
ONE_SURFACE_TOL_PX = 0.25
ONE_DISPARITY_SPREAD_PX = 1.0
N_EXAMPLES = 8


@dataclass(frozen=True)
class FixationSample:
    """One fixation: its fine window and what the ground truth says about it."""

    window: np.ndarray  # (55, 55) uint8, the left image's fine window
    disparity: float  # rig units (deg head, px pairs); NaN if nothing is fixated
    one_surface: bool
    one_disparity: bool
    low_texture: bool
    hit: bool
    view: np.ndarray | None = None  # the whole left image, for the first fixation of a scene
    center: tuple[int, int] = (0, 0)  # (x, y) of the fixation in ``view``


def affine_residual(values: np.ndarray) -> float:
    """Largest absolute residual of a least-squares affine fit ``a + b x + c y`` to ``values``.

    Parameters
    ----------
    values : (h, w) float

    Returns
    -------
    float
        ``inf`` if any value is not finite.
    """
    v = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(v)):
        return math.inf
    yy, xx = np.mgrid[: v.shape[0], : v.shape[1]]
    design = np.stack([np.ones(v.size), xx.ravel(), yy.ravel()], axis=1)
    coef, *_ = np.linalg.lstsq(design, v.ravel(), rcond=None)
    return float(np.abs(design @ coef - v.ravel()).max())


def _spread(values: np.ndarray) -> float:
    v = np.asarray(values, dtype=np.float64)
    return float(v.max() - v.min()) if np.all(np.isfinite(v)) else math.inf


def _crop(image: np.ndarray, cx: int, cy: int, size: int = WINDOW) -> np.ndarray:
    half = size // 2
    return image[cy - half : cy - half + size, cx - half : cx - half + size]


def _is_low_texture(scene, index: int) -> bool:
    return index >= 0 and scene.planes[index].name.startswith("low_texture/")


def _head_samples(kwargs: dict, n: int, seed: int, split: str, per_scene: int):
    from sim_head.head import HeadConfig, HeadSimulator
    from sim_head.kinematics import HeadPose

    rng = np.random.default_rng([seed, 7])
    with HeadSimulator(HeadConfig(**kwargs), seed=seed) as sim:
        lim, cam = sim.config.limits, sim.camera
        focal_baseline = cam.fx * sim.config.baseline
        # the window Fig. 7's window_entropy takes: the central 55x55 pixels
        cx, cy = (cam.width - WINDOW) // 2 + WINDOW // 2, (cam.height - WINDOW) // 2 + WINDOW // 2
        for i in range(n):
            if i % per_scene == 0:
                sim.randomize_scene(split)
            tilt, version = rng.uniform(*lim.tilt), rng.uniform(*lim.version)
            sim.set_pose(HeadPose(tilt, version, 0.0))
            ideal = sim.ideal_vergence()
            # keep the left eye's gaze (left pan = version + vergence / 2)
            sim.set_pose(HeadPose(tilt, version - 0.5 * ideal, ideal))
            left = sim.images()[0]
            point, index = sim.fixation()
            with np.errstate(divide="ignore"):
                inv = focal_baseline / sim.depth_images()[0].astype(np.float64)
            inv[~np.isfinite(inv) | (inv <= 0)] = np.nan
            yield FixationSample(
                window=_crop(left, cx, cy).copy(),
                disparity=math.degrees(sim.ideal_vergence()) if point is not None else math.nan,
                one_surface=affine_residual(_crop(inv, cx, cy)) <= ONE_SURFACE_TOL_PX,
                one_disparity=(
                    _spread(_crop(sim.disparity_image(), cx, cy)) <= ONE_DISPARITY_SPREAD_PX
                ),
                low_texture=_is_low_texture(sim.scene, index),
                hit=point is not None,
                view=left.copy() if i % per_scene == 0 else None,
                center=(cx, cy),
            )


def _pair_scene(pairs, split: str, index: int):
    """The scene of generated pair ``index`` (as ``TsukubaLikePairs.render`` draws it)."""
    from sim_head.pairs_dataset import SPLITS
    from sim_head.scene import random_scene

    cfg = pairs.config
    rng = np.random.default_rng([pairs.seed, SPLITS.index(split), int(index)])
    return random_scene(pairs.bank, split, rng, cfg.camera, cfg.scene, index)


def _pairs_samples(kwargs: dict, n: int, seed: int, split: str, per_scene: int):
    from sim_head.pairs_dataset import TsukubaLikePairs
    from sim_head.render_fast import render_view

    n_scenes = -(-n // per_scene)
    pairs = TsukubaLikePairs(n_scenes, n_scenes, seed=seed, cache_size=1, **kwargs)
    rng = np.random.default_rng([seed, 7])
    cam, (left_pose, _) = pairs.config.camera, pairs.config.camera_poses()
    h, w = pairs.max_shape()
    half = COARSE // 2
    for j in range(n_scenes):
        pair = pairs.render(split, j)
        scene = _pair_scene(pairs, split, j)
        if not np.array_equal(render_view(scene, left_pose, cam).image, pair.left):
            msg = "the pair's scene could not be rebuilt: TsukubaLikePairs.render has changed"
            raise RuntimeError(msg)
        for k in range(min(per_scene, n - j * per_scene)):
            for _ in range(1000):
                fx = int(rng.integers(half, w - (COARSE - half) + 1))
                fy = int(rng.integers(half, h - (COARSE - half) + 1))
                if np.isfinite(pair.disparity[fy, fx]):
                    break
            disp = _crop(pair.disparity, fx, fy)
            _, index = scene.ray_cast(left_pose.position, left_pose.rotation @ cam.ray(fx, fy))
            yield FixationSample(
                window=_crop(pair.left, fx, fy).copy(),
                disparity=float(pair.disparity[fy, fx]),
                one_surface=affine_residual(disp) <= ONE_SURFACE_TOL_PX,
                one_disparity=_spread(disp) <= ONE_DISPARITY_SPREAD_PX,
                low_texture=_is_low_texture(scene, index),
                hit=index >= 0,
                view=pair.left if k == 0 else None,
                center=(fx, fy),
            )


def sample_fixations(
    world: str, n: int, seed: int = 0, split: str = "train", per_scene: int = 10
) -> list[FixationSample]:
    """``n`` random fixations in random scenes of ``world`` (module docstring).

    Raises
    ------
    ValueError
        Unknown world, ``n < 1`` or ``per_scene < 1``, unknown split.
    """
    w = get_world(world)
    if not (isinstance(n, int) and n >= 1 and isinstance(per_scene, int) and per_scene >= 1):
        msg = f"expected fixations >= 1 and fixations per scene >= 1, got {n!r} and {per_scene!r}"
        raise ValueError(msg)
    if split not in ("train", "test"):
        msg = f"expected split 'train' or 'test', got {split!r}"
        raise ValueError(msg)
    make = _head_samples if w.env == "head" else _pairs_samples
    return list(make(w.rig_kwargs(), n, seed, split, per_scene))


def summarize(samples: list[FixationSample], env: str) -> dict[str, float | int | str]:
    """The report's ``name: value`` pairs (module docstring) of ``samples``."""
    from sim_head.textures import window_entropy

    ent = np.array([window_entropy(s.window, WINDOW) for s in samples])
    disp = np.array([s.disparity for s in samples])
    disp = disp[np.isfinite(disp)]
    q25, q50, q75 = np.percentile(ent, [25, 50, 75])
    return {
        "fixations": len(samples),
        "entropy_median_bits": round(float(q50), 3),
        "entropy_iqr_bits": round(float(q75 - q25), 3),
        "entropy_share_below_5_bits": round(float(np.mean(ent < 5.0)), 3),
        "one_surface_share": round(float(np.mean([s.one_surface for s in samples])), 3),
        "one_disparity_share": round(float(np.mean([s.one_disparity for s in samples])), 3),
        "disparity_min": round(float(disp.min()), 3) if disp.size else math.nan,
        "disparity_max": round(float(disp.max()), 3) if disp.size else math.nan,
        "disparity_unit": "deg" if env == "head" else "px",
        "low_texture_share": round(float(np.mean([s.low_texture for s in samples])), 3),
        "no_surface_share": round(float(np.mean([not s.hit for s in samples])), 3),
    }


def write_examples(path: Path, world: str, samples: list[FixationSample]) -> Path:
    """A PNG of up to 8 example left views, the fine window outlined, its entropy in the title.

    Written to a temporary file first and renamed, so ``path`` is never half-written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from sim_head.textures import window_entropy

    shown = [s for s in samples if s.view is not None][:N_EXAMPLES]
    cols = min(4, len(shown))
    rows = -(-len(shown) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, s in zip(axes.ravel(), shown):
        ax.imshow(s.view, cmap="gray", vmin=0, vmax=255)
        x, y = s.center
        half = WINDOW // 2
        ax.add_patch(Rectangle((x - half - 0.5, y - half - 0.5), WINDOW, WINDOW, fill=False,
                               edgecolor="red", linewidth=1.2))
        ax.set_title(f"{window_entropy(s.window, WINDOW):.2f} bits", fontsize=9)
    fig.suptitle(f"{world}: example left views, 55x55 fine window at the fixation")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".png", dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=80)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.remove(tmp)
    return path


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit status 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def main(argv: list[str] | None = None) -> int:
    """Entry point ``python -m sim_head.world_stats``."""
    p = _Parser(prog="python -m sim_head.world_stats", description=__doc__.splitlines()[0])
    p.add_argument("--world", required=True, help=f"one of {', '.join(world_names())}")
    p.add_argument("--fixations", type=int, default=200, help="random fixations (default 200)")
    p.add_argument("--fixations-per-scene", type=int, default=10,
                   help="fixations before the next random scene (default 10)")
    p.add_argument("--split", choices=("train", "test"), default="train")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("bags/world_stats"),
                   help="folder of the example PNG (default bags/world_stats)")
    args = p.parse_args(argv)
    try:
        world = get_world(args.world)
    except ValueError as exc:
        p.error(str(exc))
    if args.fixations < 1 or args.fixations_per_scene < 1:
        p.error(f"expected --fixations >= 1 and --fixations-per-scene >= 1, got "
                f"{args.fixations} and {args.fixations_per_scene}")
    if args.out.exists() and not args.out.is_dir():
        p.error(f"expected --out to be a directory, got the file {str(args.out)!r}")
    samples = sample_fixations(world.name, args.fixations, args.seed, args.split,
                               args.fixations_per_scene)
    print(f"world: {world.name}")
    for name, value in summarize(samples, world.env).items():
        print(f"{name}: {value}")
    png = write_examples(args.out / f"world_{world.name}.png", world.name, samples)
    print(f"examples: {png}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
