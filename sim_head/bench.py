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
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from sim_head.head import HeadConfig, HeadSimulator
from sim_head.kinematics import HeadPose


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


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sim_head.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="scene and pose seed (default 0)")
    parser.add_argument("--poses", type=int, default=8, help="number of poses (default 8)")
    parser.add_argument("--fast-repeats", type=int, default=400, help="fast renders timed (default 400)")
    parser.add_argument("--reference-repeats", type=int, default=24, help="reference renders timed (default 24)")
    args = parser.parse_args(argv)
    if args.poses < 2 or args.fast_repeats < 1 or args.reference_repeats < 1:
        parser.error("--poses must be >= 2 and the repeat counts >= 1")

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


if __name__ == "__main__":
    main()
