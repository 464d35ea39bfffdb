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
"""

from __future__ import annotations

import math
import os
import re
from abc import ABC, abstractmethod
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from sim_head.camera import CameraModel, CameraPose
from sim_head.render_fast import render_view
from sim_head.scene import SceneConfig, random_scene
from sim_head.textures import TextureBank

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

SPLITS = ("train", "test")


@dataclass(frozen=True, eq=False)
class StereoPair:
    """One rectified stereo pair with the left image's disparity.

    Attributes
    ----------
    left, right : (H, W) uint8
    disparity : (H, W) float32
        Left-image disparity in pixels (see the module docstring), NaN where unknown.
    name : str
    """

    left: np.ndarray
    right: np.ndarray
    disparity: np.ndarray
    name: str = ""

    def __post_init__(self) -> None:
        for label, img in (("left", self.left), ("right", self.right)):
            if img.ndim != 2 or img.dtype != np.uint8:
                msg = (
                    f"{self.name}: expected {label} image as 2-D uint8, got {img.dtype} {img.shape}"
                )
                raise ValueError(msg)
        if self.left.shape != self.right.shape or self.disparity.shape != self.left.shape:
            msg = (
                f"{self.name}: expected left, right and disparity of one shape, got "
                f"{self.left.shape}, {self.right.shape} and {self.disparity.shape}"
            )
            raise ValueError(msg)
        if self.disparity.dtype != np.float32:
            object.__setattr__(self, "disparity", self.disparity.astype(np.float32))

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the images."""
        return self.left.shape  # type: ignore[return-value]


# --------------------------------------------------------------------------- file formats


def read_pfm(path: str | os.PathLike) -> np.ndarray:
    """Read a PFM file into a float32 array, top row first.

    Returns ``(H, W)`` for ``Pf`` (grey) files and ``(H, W, 3)`` for ``PF`` (colour) files.
    """
    path = Path(path)
    with path.open("rb") as fh:
        header = fh.readline().strip()
        if header not in (b"Pf", b"PF"):
            msg = f"{path}: expected a PFM header 'Pf' or 'PF', got {header[:10]!r}"
            raise ValueError(msg)
        dims = fh.readline()
        while dims.startswith(b"#"):
            dims = fh.readline()
        match = re.fullmatch(rb"\s*(\d+)\s+(\d+)\s*", dims)
        if match is None:
            msg = f"{path}: expected 'width height' in the PFM header, got {dims[:40]!r}"
            raise ValueError(msg)
        width, height = int(match.group(1)), int(match.group(2))
        scale = float(fh.readline().strip())
        channels = 3 if header == b"PF" else 1
        dtype = np.dtype("<f4" if scale < 0 else ">f4")
        count = width * height * channels
        data = np.frombuffer(fh.read(count * 4), dtype=dtype)
    if data.size != count:
        msg = f"{path}: expected {count} floats for {width}x{height}x{channels}, got {data.size}"
        raise ValueError(msg)
    shape = (height, width, 3) if channels == 3 else (height, width)
    # PFM stores rows bottom to top.
    return np.ascontiguousarray(np.flipud(data.reshape(shape)).astype(np.float32))


def write_pfm(path: str | os.PathLike, array: np.ndarray) -> None:
    """Write a ``(H, W)`` or ``(H, W, 3)`` array as a little-endian PFM (scale -1)."""
    array = np.asarray(array, dtype=np.float32)
    if array.ndim == 2:
        header = b"Pf"
    elif array.ndim == 3 and array.shape[2] == 3:
        header = b"PF"
    else:
        msg = f"expected an (H, W) or (H, W, 3) array for PFM, got shape {array.shape}"
        raise ValueError(msg)
    height, width = array.shape[:2]
    with Path(path).open("wb") as fh:
        fh.write(header + b"\n" + f"{width} {height}\n-1\n".encode("ascii"))
        fh.write(np.flipud(array).astype("<f4").tobytes())


def read_disparity_png(path: str | os.PathLike, scale: float = 256.0) -> np.ndarray:
    """Read a PNG disparity map as float32 pixels: ``value / scale``, 0 -> NaN (unknown)."""
    raw = cv2.imread(os.fspath(path), cv2.IMREAD_ANYDEPTH | cv2.IMREAD_GRAYSCALE)
    if raw is None:
        msg = f"{path}: not a readable PNG disparity map"
        raise ValueError(msg)
    disparity = raw.astype(np.float32) / np.float32(scale)
    disparity[raw == 0] = np.nan
    return disparity


def write_disparity_png(
    path: str | os.PathLike, disparity: np.ndarray, scale: float = 256.0
) -> None:
    """Write disparities as a 16-bit PNG of ``round(d * scale)``; NaN/inf -> 0 (unknown).

    Raises if a known disparity is not in ``(0, 65535 / scale]``: the format cannot hold it.
    """
    disparity = np.asarray(disparity, dtype=np.float64)
    known = np.isfinite(disparity)
    values = np.zeros(disparity.shape, dtype=np.float64)
    values[known] = np.round(disparity[known] * scale)
    if known.any() and (values[known].min() < 1 or values[known].max() > 65535):
        lo, hi = disparity[known].min(), disparity[known].max()
        msg = (
            f"expected disparities in [{1 / scale:g}, {65535 / scale:g}] px for a PNG with "
            f"scale {scale:g}, got {lo:g}..{hi:g}; use PFM instead"
        )
        raise ValueError(msg)
    if not cv2.imwrite(os.fspath(path), values.astype(np.uint16)):
        msg = f"{path}: could not write PNG"
        raise OSError(msg)


def _read_grey(path: Path) -> np.ndarray:
    image = cv2.imread(os.fspath(path), cv2.IMREAD_GRAYSCALE)
    if image is None:
        msg = f"{path}: not a readable image"
        raise ValueError(msg)
    return image


def load_pair(directory: str | os.PathLike, *, disparity_scale: float = 256.0) -> StereoPair:
    """Load one pair directory in either layout of the module docstring."""
    directory = Path(directory)
    if (directory / "left.png").exists():
        left_path, right_path = directory / "left.png", directory / "right.png"
        disp_candidates = (directory / "disp_left.pfm", directory / "disp_left.png")
    elif (directory / "im0.png").exists():
        left_path, right_path = directory / "im0.png", directory / "im1.png"
        disp_candidates = (directory / "disp0.pfm",)
    else:
        msg = (
            f"{directory}: expected left.png, right.png, disp_left.pfm|disp_left.png "
            "or Middlebury im0.png, im1.png, disp0.pfm"
        )
        raise FileNotFoundError(msg)
    missing = [p.name for p in (right_path,) if not p.exists()]
    disp_path = next((p for p in disp_candidates if p.exists()), None)
    if disp_path is None:
        missing.append("|".join(p.name for p in disp_candidates))
    if missing:
        msg = f"{directory}: missing {', '.join(missing)}"
        raise FileNotFoundError(msg)
    if disp_path.suffix == ".pfm":
        disparity = read_pfm(disp_path)
        if disparity.ndim != 2:
            msg = (
                f"{disp_path}: expected a single-channel (Pf) disparity PFM, got {disparity.shape}"
            )
            raise ValueError(msg)
        disparity[~np.isfinite(disparity)] = np.nan
    else:
        disparity = read_disparity_png(disp_path, disparity_scale)
    return StereoPair(_read_grey(left_path), _read_grey(right_path), disparity, directory.name)


def write_pair(
    directory: str | os.PathLike, pair: StereoPair, *, disparity_format: str = "pfm"
) -> Path:
    """Write a pair in the project's layout (``left.png, right.png, disp_left.<format>``)."""
    if disparity_format not in ("pfm", "png"):
        msg = f"expected disparity_format 'pfm' or 'png', got {disparity_format!r}"
        raise ValueError(msg)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    for name, image in (("left.png", pair.left), ("right.png", pair.right)):
        if not cv2.imwrite(os.fspath(directory / name), image):
            msg = f"{directory / name}: could not write PNG"
            raise OSError(msg)
    if disparity_format == "pfm":
        disparity = np.where(np.isfinite(pair.disparity), pair.disparity, np.inf)
        write_pfm(directory / "disp_left.pfm", disparity)
    else:
        write_disparity_png(directory / "disp_left.png", pair.disparity)
    return directory


# --------------------------------------------------------------------------- pair sources


class PairSource(Protocol):
    """What the stereo-pair simulator draws pairs from: a fixed, indexed set per split."""

    def __len__(self) -> int: ...
    def count(self, split: str) -> int: ...
    def get(self, split: str, index: int) -> StereoPair: ...
    def max_shape(self) -> tuple[int, int]: ...


def _check_split(split: str) -> None:
    if split not in SPLITS:
        msg = f"expected split 'train' or 'test', got {split!r}"
        raise ValueError(msg)


def _png_shape(path: Path) -> tuple[int, int]:
    """(H, W) from a PNG's IHDR chunk, without decoding the image."""
    with path.open("rb") as fh:
        head = fh.read(24)
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n":
        msg = f"{path}: expected a PNG file"
        raise ValueError(msg)
    return int.from_bytes(head[20:24], "big"), int.from_bytes(head[16:20], "big")


class _LruCache:
    """A few decoded/generated pairs: a pair is used for 300 frames, then revisited rarely."""

    def __init__(self, size: int) -> None:
        self._size = size
        self._items: OrderedDict[tuple[str, int], StereoPair] = OrderedDict()

    def get(self, key: tuple[str, int], make) -> StereoPair:
        if key in self._items:
            self._items.move_to_end(key)
            return self._items[key]
        item = make()
        self._items[key] = item
        while len(self._items) > self._size:
            self._items.popitem(last=False)
        return item


class _IndexedPairs(ABC):
    """``len``/``count``/``get`` with uniform checks over ``_counts`` and ``_fetch``."""

    _counts: dict[str, int]

    @abstractmethod
    def _fetch(self, split: str, index: int) -> StereoPair:
        """The pair, ``index`` already checked."""

    def __len__(self) -> int:
        return sum(self._counts.values())

    def count(self, split: str) -> int:
        """Number of pairs in ``split``."""
        _check_split(split)
        return self._counts[split]

    def get(self, split: str, index: int) -> StereoPair:
        """The ``index``-th pair of ``split``."""
        n = self.count(split)
        if not 0 <= index < n:
            msg = f"expected a {split} pair index in [0, {n}), got {index}"
            raise IndexError(msg)
        return self._fetch(split, index)


class DiskPairs(_IndexedPairs):
    """Pairs read from a dataset root (layouts in the module docstring), decoded on demand.

    Parameters
    ----------
    root : path
    test_fraction : float
        Only for a flat root without ``train/``/``test/``: share of pairs (last by name) held out.
    disparity_scale : float
        Scale of PNG disparity maps.
    cache_size : int
        Decoded pairs kept in memory.
    """

    def __init__(
        self,
        root: str | os.PathLike,
        *,
        test_fraction: float = 0.2,
        disparity_scale: float = 256.0,
        cache_size: int = 4,
    ) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            msg = f"{self.root}: expected a dataset directory, it does not exist"
            raise FileNotFoundError(msg)
        self.disparity_scale = disparity_scale
        self._cache = _LruCache(cache_size)
        if (self.root / "train").is_dir() or (self.root / "test").is_dir():
            self._dirs = {s: self._pair_dirs(self.root / s) for s in SPLITS}
        else:
            if not 0.0 < test_fraction < 1.0:
                msg = f"expected test_fraction in (0, 1), got {test_fraction}"
                raise ValueError(msg)
            dirs = self._pair_dirs(self.root)
            n_test = math.ceil(test_fraction * len(dirs))
            self._dirs = {"train": dirs[: len(dirs) - n_test], "test": dirs[len(dirs) - n_test :]}
        self._counts = {split: len(dirs) for split, dirs in self._dirs.items()}
        if not self._dirs["train"] and not self._dirs["test"]:
            msg = f"{self.root}: no pair directories (left.png or im0.png) found"
            raise FileNotFoundError(msg)

    @staticmethod
    def _pair_dirs(folder: Path) -> list[Path]:
        if not folder.is_dir():
            return []
        return sorted(
            p for p in folder.iterdir() if (p / "left.png").exists() or (p / "im0.png").exists()
        )

    def names(self, split: str) -> tuple[str, ...]:
        """Pair directory names of ``split``, in index order."""
        _check_split(split)
        return tuple(p.name for p in self._dirs[split])

    def _fetch(self, split: str, index: int) -> StereoPair:
        path = self._dirs[split][index]
        return self._cache.get(
            (split, index), lambda: load_pair(path, disparity_scale=self.disparity_scale)
        )

    def max_shape(self) -> tuple[int, int]:
        """Largest (H, W) over all pairs, from the PNG headers of the left images."""
        shapes = []
        for path in (p for dirs in self._dirs.values() for p in dirs):
            image = path / "left.png" if (path / "left.png").exists() else path / "im0.png"
            shapes.append(_png_shape(image))
        return max(s[0] for s in shapes), max(s[1] for s in shapes)


class InMemoryPairs(_IndexedPairs):
    """Pairs already in memory, e.g. from another loader or built by a test."""

    def __init__(self, train: list[StereoPair], test: list[StereoPair]) -> None:
        self._pairs = {"train": list(train), "test": list(test)}
        self._counts = {split: len(pairs) for split, pairs in self._pairs.items()}

    def _fetch(self, split: str, index: int) -> StereoPair:
        return self._pairs[split][index]

    def max_shape(self) -> tuple[int, int]:
        """Largest (H, W) over all pairs."""
        shapes = [p.shape for pairs in self._pairs.values() for p in pairs]
        return max(s[0] for s in shapes), max(s[1] for s in shapes)


# --------------------------------------------------------------------------- generated set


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
