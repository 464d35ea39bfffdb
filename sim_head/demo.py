"""Demo of the simulated head: random saccades, oracle vergence, red-cyan anaglyph PNGs.

``python -m sim_head.demo --frames 300 --out bags/demo`` runs the head on its default scene
(seed 0): a random saccade every 10 frames (a fixation, as in the paper), and during each
fixation a vergence "oracle" that applies the paper's action closest to cancelling the true
vergence error (ground truth; a stand-in until the learned policy drives the eyes). The scene
is re-randomised every 300 frames. Every ``--every`` frames it writes
``frame_XXXXXX.png``, a red-cyan anaglyph (red = left eye, cyan = right eye): in fused views
the central object shows no colour fringes. Prints one progress line per fixation block.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import cv2
import numpy as np

from sim_head.head import HeadConfig, HeadSimulator, anaglyph

FIXATION_FRAMES = 10
SCENE_FRAMES = 300


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim_head.demo", description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300, help="frames to simulate (default 300)")
    parser.add_argument("--out", type=Path, default=Path("bags/demo"), help="output folder (default bags/demo)")
    parser.add_argument("--every", type=int, default=30, help="write an anaglyph every N frames (default 30)")
    parser.add_argument("--seed", type=int, default=0, help="scene and saccade seed (default 0)")
    parser.add_argument("--renderer", choices=("fast", "bullet"), default="fast")
    args = parser.parse_args(argv)
    if args.frames < 1 or args.every < 1:
        parser.error("--frames and --every must be >= 1")

    args.out.mkdir(parents=True, exist_ok=True)
    sim = HeadSimulator(HeadConfig(renderer=args.renderer), seed=args.seed)
    rng = np.random.default_rng(args.seed + 1)
    actions = np.asarray(sim.vergence_actions)
    w, h = sim.camera.width, sim.camera.height
    written = 0
    errors: list[float] = []
    for frame in range(args.frames):
        if frame > 0 and frame % SCENE_FRAMES == 0:
            sim.randomize_scene("train")
        if frame > 0 and frame % FIXATION_FRAMES == 0:
            sim.saccade_to_pixel(rng.uniform(0.2 * w, 0.8 * w), rng.uniform(0.2 * h, 0.8 * h))
        left, right = sim.render()
        if frame % args.every == 0:
            path = args.out / f"frame_{frame:06d}.png"
            cv2.imwrite(str(path), cv2.cvtColor(anaglyph(left, right), cv2.COLOR_RGB2BGR))
            written += 1
        error = sim.vergence_error()
        errors.append(error)
        sim.apply_vergence_delta(float(actions[np.argmin(np.abs(actions + error))]))
        if (frame + 1) % 50 == 0 or frame + 1 == args.frames:
            gt = sim.ground_truth()
            print(
                f"[demo] frame {frame + 1}/{args.frames} t={sim.time:.2f}s scene={gt['scene']} "
                f"vergence_error={error:+.2f} deg fixation_depth={gt['fixation_depth']:.2f} m "
                f"anaglyphs={written}",
                flush=True,
            )
    sim.close()
    rms = math.sqrt(float(np.mean(np.square(errors))))
    print(f"[demo] wrote {written} anaglyph PNGs to {args.out} (rms vergence error {rms:.2f} deg)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
