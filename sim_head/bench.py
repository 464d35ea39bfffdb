"""Rendering benchmark: fast renderer vs the PyBullet reference on one seeded scene.

``python -m sim_head.bench`` prints, one per line::

    fast_render_ms_median: X        # one 320x240 stereo pair (set_pose + render), fast path
    reference_render_ms_median: Y   # the same with PyBullet ER_TINY_RENDERER
    fast_vs_reference_corr: Z       # pixel correlation over both eyes at several poses

Both simulators show the same :class:`~sim_head.scene.Scene` object; the poses are fixed and
seeded. Targets on the project's 2-core machine: X <= 5, Z >= 0.9 (TinyRenderer samples
textures nearest-neighbour and without mip-maps, so a perfect match is not expected: the fast
path's mip-mapped far planes are smooth where the reference aliases). Extra lines: the worst
pose, and ``fast_nomip_vs_reference_corr`` with mip-mapping off (same texture level as the
reference), which isolates the geometry.

Then, per named world of :mod:`sim_head.worlds` (median over ``--world-scenes`` seeded scenes)::

    fast_render_ms_median_<world>: X   # one 320x240 stereo pair of the world's scene, fast path
    pair_render_ms_median_<world>: Y   # pairs worlds: one full-size pair (640x480, with depth)

For a head world X is timed like the first line (``set_pose`` + ``render`` at the bench poses);
for a pairs world it is both parallel cameras rendering the generated pair's scene at 320x240
(the eye size; same field of view), and Y is what generating one pair costs in rendering
(done once per pair, its textures not counted). Target: every X <= 5.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import replace
from functools import partial

import numpy as np

from sim_head.head import HeadConfig, HeadSimulator
from sim_head.kinematics import HeadPose
from sim_head.worlds import WORLDS


def bench_poses(n: int, seed: int) -> list[HeadPose]:
    """``n`` fixed poses: straight ahead first, then seeded ones within +-15 deg gaze."""
    rng = np.random.default_rng(seed)
    poses = [HeadPose(0.0, 0.0, 2.0 * math.atan(0.034))]
    while len(poses) < n:
        poses.append(
            HeadPose(
                float(rng.uniform(-0.26, 0.26)), float(rng.uniform(-0.26, 0.26)), float(rng.uniform(0.0, 0.14))
            )
        )
    return poses


def _time_renders(sim: HeadSimulator, poses: list[HeadPose], repeats: int) -> list[float]:
    times = []
    for i in range(repeats):
        pose = poses[i % len(poses)]
        if i % len(poses) == 0 and len(poses) > 1 and i > 0:
            sim.set_pose(poses[-1])  # make sure the first pose re-renders too
        t0 = time.perf_counter()
        sim.set_pose(pose)
        sim.render()
        times.append(time.perf_counter() - t0)
    return times


def _median_ms(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def world_render_ms(
    name: str, poses: list[HeadPose], repeats: int, scenes: int, seed: int
) -> dict[str, float]:
    """``{line name: ms}`` of world ``name`` (module docstring), median over ``scenes`` scenes."""
    from sim_head.pairs_dataset import TsukubaLikePairs
    from sim_head.render_fast import render_stereo
    from sim_head.scene import random_scene

    world = WORLDS[name]
    per_scene = max(1, repeats // scenes)
    if world.env == "head":
        eye = []
        with HeadSimulator(HeadConfig(**world.rig_kwargs()), seed=seed) as sim:
            for i in range(scenes):
                # scenes set directly: no texture preloading runs beside the timed renders
                rng = np.random.default_rng([seed, i])
                sim.set_scene(random_scene(sim.bank, "train", rng, sim.camera, sim.config.scene, i))
                _time_renders(sim, poses, min(8, per_scene))  # warm-up (mip levels)
                eye.extend(_time_renders(sim, poses, per_scene))
        return {f"fast_render_ms_median_{name}": 1e3 * float(np.median(eye))}
    pairs = TsukubaLikePairs(seed=seed, **world.rig_kwargs())
    cfg = pairs.config
    rigs = {"fast_render_ms_median": (replace(cfg, size=(320, 240)), per_scene),
            "pair_render_ms_median": (cfg, max(1, per_scene // 4))}
    times: dict[str, list[float]] = {key: [] for key in rigs}
    for i in range(scenes):
        rng = np.random.default_rng([seed, i])
        scene = random_scene(pairs.bank, "train", rng, cfg.camera, cfg.scene, i)
        for key, (rig, n) in rigs.items():
            render = partial(render_stereo, scene, *rig.camera_poses(), rig.camera)
            render()  # warm-up (mip levels)
            times[key].append(_median_ms(render, n))
    return {f"{key}_{name}": float(np.median(t)) for key, t in times.items()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sim_head.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="scene and pose seed (default 0)")
    parser.add_argument("--poses", type=int, default=8, help="number of poses (default 8)")
    parser.add_argument("--fast-repeats", type=int, default=400, help="fast renders timed (default 400)")
    parser.add_argument("--reference-repeats", type=int, default=24, help="reference renders timed (default 24)")
    parser.add_argument("--world-scenes", type=int, default=4,
                        help="scenes per named world (default 4); 0 = no world lines")
    args = parser.parse_args(argv)
    if (args.poses < 2 or args.fast_repeats < 1 or args.reference_repeats < 1
            or args.world_scenes < 0):
        parser.error("--poses must be >= 2, the repeat counts >= 1 and --world-scenes >= 0")

    fast = HeadSimulator(HeadConfig(renderer="fast"), seed=args.seed)
    ref = HeadSimulator(HeadConfig(renderer="bullet"), seed=args.seed)
    nomip = HeadSimulator(HeadConfig(renderer="fast", mipmap=False), seed=args.seed)
    ref.set_scene(fast.scene)
    nomip.set_scene(fast.scene)
    poses = bench_poses(args.poses, args.seed)

    _time_renders(fast, poses, min(20, args.fast_repeats))  # warm-up (mip levels, caches)
    fast_ms = 1e3 * float(np.median(_time_renders(fast, poses, args.fast_repeats)))
    ref_ms = 1e3 * float(np.median(_time_renders(ref, poses, args.reference_repeats)))

    a, b, c, per_pose = [], [], [], []
    for pose in poses:
        for sim in (fast, ref, nomip):
            sim.set_pose(pose)
        x = np.concatenate([im.ravel() for im in fast.render()]).astype(np.float64)
        y = np.concatenate([im.ravel() for im in ref.render()]).astype(np.float64)
        c.append(np.concatenate([im.ravel() for im in nomip.render()]).astype(np.float64))
        a.append(x)
        b.append(y)
        per_pose.append(float(np.corrcoef(x, y)[0, 1]))
    corr = float(np.corrcoef(np.concatenate(a), np.concatenate(b))[0, 1])
    # the same texture level as the reference (no mip-maps): isolates geometry from anti-aliasing
    corr_nomip = float(np.corrcoef(np.concatenate(c), np.concatenate(b))[0, 1])
    ref.close()

    print(f"fast_render_ms_median: {fast_ms:.2f}")
    print(f"reference_render_ms_median: {ref_ms:.2f}")
    print(f"fast_vs_reference_corr: {corr:.4f}")
    print(f"fast_vs_reference_corr_min_pose: {min(per_pose):.4f}")
    print(f"fast_nomip_vs_reference_corr: {corr_nomip:.4f}")
    print(f"poses: {len(poses)} scene: {fast.scene.label} seed: {args.seed}")
    for name in WORLDS if args.world_scenes else ():
        lines = world_render_ms(name, poses, args.fast_repeats, args.world_scenes, args.seed)
        for line, ms in lines.items():
            print(f"{line}: {ms:.2f}")


if __name__ == "__main__":
    main()
