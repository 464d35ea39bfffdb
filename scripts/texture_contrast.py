"""How much contrast each held-out head test texture keeps at each vergence scale.

``python scripts/texture_contrast.py [--depth M] [--vergence DEG]`` shows every test texture on
the Fig. 5 test's frontoparallel plane at ``--depth`` (default 1.75 m), renders the left eye,
and prints per texture the median standard deviation (grey levels) of the 10x10 patches, at
stride 5, of the centred window of each scale after block-averaging by its factor (fine 55 px
x1, medium 110 px x2, coarse 220 px x4, wide 240 px x12), sorted by the wide scale's, and the
correlation of the image's centre with itself shifted 10 and 20 px sideways (``corr10``,
``corr20``; about 4.5 px per degree of vergence error). A texture whose patches keep little
contrast at a scale gives that scale little to match; one that decorrelates within a few
pixels gives no binocular signal at large vergence errors except where it keeps coarse
structure.
"""

import argparse
import math

import numpy as np

from aec_nodes.rigs import make_rig
from sim_head.kinematics import HeadPose

SCALES = (("fine", 1, 55), ("medium", 2, 110), ("coarse", 4, 220), ("wide", 12, 240))


def patch_contrast(image: np.ndarray, factor: int, window: int) -> float:
    """Median std of the 10x10 patches (stride 5) of the centred ``window`` of ``image``,
    block-averaged by ``factor``."""
    h, w = image.shape
    top, left = max(0, h // 2 - window // 2), max(0, w // 2 - window // 2)
    crop = image[top:top + window, left:left + window]
    hh, ww = (crop.shape[0] // factor) * factor, (crop.shape[1] // factor) * factor
    small = crop[:hh, :ww].reshape(hh // factor, factor, ww // factor, factor).mean(axis=(1, 3))
    stds = [small[i:i + 10, j:j + 10].std() for i in range(0, small.shape[0] - 9, 5)
            for j in range(0, small.shape[1] - 9, 5)]
    return float(np.median(stds))


def shifted_correlation(image: np.ndarray, shift: int) -> float:
    """Correlation of the image's centre (120 x 200 px) with itself ``shift`` px to the side."""
    h, w = image.shape
    g = image[h // 2 - 60:h // 2 + 60, w // 2 - 100:w // 2 + 100]
    g = g - g.mean()
    a, b = g[:, :-shift], g[:, shift:]
    return float(np.sum(a * b) / np.sqrt(np.sum(a * a) * np.sum(b * b)))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--depth", type=float, default=1.75, help="plane depth (m)")
    p.add_argument("--vergence", type=float, default=2.0, help="vergence angle (deg)")
    a = p.parse_args(argv)
    if not 0.3 <= a.depth <= 5.0:
        p.error(f"expected --depth in 0.3..5 m, got {a.depth}")
    rig = make_rig("head", seed=0)
    names = rig.bank.names("test")
    rows = []
    for tex, name in enumerate(names):
        rig.set_frontoparallel_scene(a.depth, tex, split="test")
        rig.set_pose(HeadPose(0.0, 0.0, math.radians(a.vergence)))
        left, _ = rig.render()
        image = left.astype(np.float64)
        rows.append((name, [*(patch_contrast(image, f, w) for _, f, w in SCALES),
                            shifted_correlation(image, 10), shifted_correlation(image, 20)]))
    columns = [s for s, _, _ in SCALES] + ["corr10", "corr20"]
    print(f"{'texture':28s} " + " ".join(f"{c:>7s}" for c in columns))
    for name, values in sorted(rows, key=lambda r: r[1][len(SCALES) - 1]):
        print(f"{name:28s} " + " ".join(f"{v:7.2f}" for v in values))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
