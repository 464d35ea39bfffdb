"""The generated Tsukuba-like set: :class:`TsukubaLikePairs` renders pairs on demand,
:func:`write_dataset` writes them to disk (see :mod:`sim_head.pairs_dataset`)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim_head.camera import CameraModel, CameraPose
from sim_head.pairs_dataset.formats import SPLITS, StereoPair, write_pair
from sim_head.pairs_dataset.sources import _check_split, _IndexedPairs, _LruCache
from sim_head.render_fast import render_view
from sim_head.scene import SceneConfig, random_scene
from sim_head.textures import TextureBank

__all__ = ["TsukubaLikeConfig", "TsukubaLikePairs", "write_dataset"]

def _default_scene() -> SceneConfig:
    # 16 planes of 0.25 m span 28 deg at 0.5 m down to 6 deg at 2.3 m: objects of many
    # apparent sizes at many depths, with frequent occlusions; about one background texel per
    # pixel at 2.5 m for the 512 px focal length.
    return SceneConfig(
        background_depth=2.5,
        background_texel=2.5 / 512.0,
        n_planes=16,
        plane_size=0.25,
        depth_range=(0.5, 2.3),
        offset_fraction=0.9,
    )


@dataclass(frozen=True)
class TsukubaLikeConfig:
    """Geometry of the generated Tsukuba-like pairs.

    Attributes
    ----------
    size : (W, H) of the images.
    hfov_deg : horizontal field of view; square pixels, ``focal_px = W / 2 / tan(hfov / 2)``.
    baseline_m : distance between the parallel cameras' centres, metres.
    scene : the planes (:func:`sim_head.scene.random_scene`): background depth, count, size and
        depth range of the frontoparallel planes in front of it.
    """

    size: tuple[int, int] = (640, 480)
    hfov_deg: float = 64.0
    baseline_m: float = 0.068
    scene: SceneConfig = field(default_factory=_default_scene)

    def __post_init__(self) -> None:
        if len(self.size) != 2 or min(self.size) < 2:
            msg = f"expected size (W, H) of ints >= 2, got {self.size}"
            raise ValueError(msg)
        if not (0.0 < self.hfov_deg < 180.0 and self.baseline_m > 0.0):
            msg = (
                "expected hfov_deg in (0, 180) and baseline_m > 0, got "
                f"{self.hfov_deg}, {self.baseline_m}"
            )
            raise ValueError(msg)

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (both axes)."""
        return self.size[0] / 2.0 / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def camera(self) -> CameraModel:
        """Intrinsics of both cameras (vertical field of view from square pixels)."""
        vfov = 2.0 * math.degrees(math.atan(self.size[1] / 2.0 / self.focal_px))
        return CameraModel(
            width=self.size[0], height=self.size[1], hfov_deg=self.hfov_deg, vfov_deg=vfov
        )

    def camera_poses(self) -> tuple[CameraPose, CameraPose]:
        """Left and right parallel cameras at ``y = +-b/2`` of the head frame, looking along +x."""
        # optical x = image right = -y, optical y = image down = -z, optical z = forward = +x
        rotation = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
        half = self.baseline_m / 2.0
        return CameraPose(rotation, np.array([0.0, half, 0.0])), CameraPose(
            rotation, np.array([0.0, -half, 0.0])
        )

    def disparity_from_depth(self, depth: np.ndarray) -> np.ndarray:
        """Left-image disparity ``f * b / z`` in pixels; NaN where nothing was hit."""
        depth = np.asarray(depth, dtype=np.float32)
        with np.errstate(divide="ignore"):
            disparity = np.float32(self.focal_px * self.baseline_m) / depth
        disparity[~np.isfinite(depth) | (depth <= 0)] = np.nan
        return disparity


class TsukubaLikePairs(_IndexedPairs):
    """A generated, fixed set of Tsukuba-like pairs (module docstring), rendered on demand.

    Pair ``i`` of a split is a pure function of ``(seed, split, i)`` and the config: its planes
    come from :func:`sim_head.scene.random_scene` with textures of that split only (the bank's
    train and test textures are disjoint), both views from :func:`sim_head.render_fast.render_view`,
    the disparity from the left view's depth buffer.

    Parameters
    ----------
    n_train, n_test : int
        Pairs per split.
    seed : int
    config : TsukubaLikeConfig
    bank : TextureBank, optional
        Default: procedural 1/f plus scikit-image photographs.
    cache_size : int
        Rendered pairs kept in memory (about 1.8 MB each at 640x480; the default holds a
        20-pair test split plus a few training pairs, so evaluation passes do not re-render).
    """

    def __init__(
        self,
        n_train: int = 100,
        n_test: int = 20,
        *,
        seed: int = 0,
        config: TsukubaLikeConfig | None = None,
        bank: TextureBank | None = None,
        cache_size: int = 24,
    ) -> None:
        if n_train < 0 or n_test < 0:
            msg = f"expected n_train, n_test >= 0, got {n_train}, {n_test}"
            raise ValueError(msg)
        self._counts = {"train": int(n_train), "test": int(n_test)}
        self.seed = int(seed)
        self.config = config or TsukubaLikeConfig()
        self.bank = bank or TextureBank()
        self._cache = _LruCache(cache_size)

    def _fetch(self, split: str, index: int) -> StereoPair:
        return self._cache.get((split, index), lambda: self.render(split, index))

    def render(self, split: str, index: int) -> StereoPair:
        """Render pair ``index`` of ``split`` (no cache)."""
        _check_split(split)
        rng = np.random.default_rng([self.seed, SPLITS.index(split), int(index)])
        cfg = self.config
        scene = random_scene(self.bank, split, rng, cfg.camera, cfg.scene, index)
        left_pose, right_pose = cfg.camera_poses()
        left = render_view(scene, left_pose, cfg.camera)
        right = render_view(scene, right_pose, cfg.camera)
        disparity = cfg.disparity_from_depth(left.depth)
        return StereoPair(left.image, right.image, disparity, f"{split}_{self.seed}_{index:04d}")

    def max_shape(self) -> tuple[int, int]:
        """(H, W) of every pair."""
        return self.config.size[1], self.config.size[0]


def write_dataset(
    root: str | os.PathLike,
    n: int,
    seed: int,
    *,
    split: str = "train",
    config: TsukubaLikeConfig | None = None,
    bank: TextureBank | None = None,
    disparity_format: str = "pfm",
) -> list[Path]:
    """Render ``n`` Tsukuba-like pairs of ``split`` and write them to ``<root>/<split>/<name>/``.

    The result is a :class:`DiskPairs` root; write the other split into the same root (its own
    seed and, by the split, its own textures) for a complete train/test dataset.
    """
    _check_split(split)
    pairs = TsukubaLikePairs(
        n if split == "train" else 0,
        n if split == "test" else 0,
        seed=seed,
        config=config,
        bank=bank,
    )
    out = []
    for i in range(n):
        pair = pairs.render(split, i)
        out.append(
            write_pair(Path(root) / split / pair.name, pair, disparity_format=disparity_format)
        )
    return out
