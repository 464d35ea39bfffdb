"""Stereo pairs with ground-truth disparity: disk formats, loaders and a Tsukuba-like generated set.

Disparity convention (Middlebury's): ``disparity[y, x] = d`` means that pixel ``(x, y)`` of the
left image shows the same scene point as pixel ``(x - d, y)`` of the right image; for parallel
cameras ``d = f * b / z > 0``. Unknown disparities are NaN in memory.

Disk layouts (one directory per pair; images are read as grey ``uint8``, colour is converted):

``<root>/<name>/left.png, right.png, disp_left.pfm | disp_left.png``
    The project's own layout (what :func:`write_dataset` writes). ``disp_left.pfm`` is a
    single-channel float PFM in pixels (non-finite = unknown). ``disp_left.png`` is a 16-bit
    PNG holding ``round(d * scale)`` with ``scale = 256`` by default (KITTI's convention; pass
    ``disparity_scale`` for others, e.g. 4 for 8-bit Middlebury 2003 or 16 for the original
    Tsukuba ``truedisp``); 0 = unknown.
``<root>/<name>/im0.png, im1.png, disp0.pfm``
    Middlebury 2014/2021 (``calib.txt`` is ignored; ``inf`` = unknown).

A dataset root either holds ``train/`` and ``test/`` sub-directories with pairs in them, or
pairs directly, in which case the last ``ceil(test_fraction * n)`` pairs in name order are the
test split, so both splits are disjoint and fixed.

The generated Tsukuba-like set (:class:`TsukubaLikePairs`, :func:`write_dataset`) renders, with
two parallel cameras, a background plane at 2.5 m and 16 frontoparallel textured 0.25 m planes at
depths 0.5-2.3 m (so the pairs have occlusions and a wide range of disparities), with the head's
scene code (``sim_head.scene``, textures from ``sim_head.textures``, train and test textures
disjoint) and fast renderer (``sim_head.render_fast``); disparity = ``f * b / z`` per pixel of
the left depth buffer. Cameras: 640x480 by default, 64 deg horizontal field of view, square
pixels (``f = 320 / tan(32 deg) = 512`` px), baseline 68 mm (the head's), so disparities span
about 14 px (background) to 70 px (nearest planes).

Modules: :mod:`~sim_head.pairs_dataset.formats` (the pair record and the file formats),
:mod:`~sim_head.pairs_dataset.sources` (pairs on disk and in memory) and
:mod:`~sim_head.pairs_dataset.generator` (the Tsukuba-like set).
"""

from sim_head.pairs_dataset.formats import (
    SPLITS,
    StereoPair,
    load_pair,
    read_disparity_png,
    read_pfm,
    write_disparity_png,
    write_pair,
    write_pfm,
)
from sim_head.pairs_dataset.generator import TsukubaLikeConfig, TsukubaLikePairs, write_dataset
from sim_head.pairs_dataset.sources import DiskPairs, InMemoryPairs, PairSource

__all__ = [
    "SPLITS",
    "DiskPairs",
    "InMemoryPairs",
    "PairSource",
    "StereoPair",
    "TsukubaLikeConfig",
    "TsukubaLikePairs",
    "load_pair",
    "read_disparity_png",
    "read_pfm",
    "write_dataset",
    "write_disparity_png",
    "write_pair",
    "write_pfm",
]
