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

The generated Tsukuba-like set renders, with two parallel cameras, a background plane and many
frontoparallel textured planes at many depths (so the pairs have occlusions and a wide range of
disparities), using the head's scene textures (train and test textures disjoint) and the fast
plane renderer. Camera: 640x480 by default, 64 deg horizontal field of view
(``f = 320 / tan(32 deg) = 512`` px at 640 px width), baseline 68 mm (the head's), so depths
0.5-2.5 m give disparities of about 70-14 px.
"""

from __future__ import annotations

import math
import os
import re
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

__all__ = [
    "StereoPair",
    "PairSource",
    "DiskPairs",
    "InMemoryPairs",
    "TsukubaLikeConfig",
    "TsukubaLikePairs",
    "read_pfm",
    "write_pfm",
    "read_disparity_png",
    "write_disparity_png",
    "load_pair",
    "write_pair",
    "write_dataset",
    "SPLITS",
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
                msg = f"{self.name}: expected {label} image as 2-D uint8, got {img.dtype} {img.shape}"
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


def write_disparity_png(path: str | os.PathLike, disparity: np.ndarray, scale: float = 256.0) -> None:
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
            msg = f"{disp_path}: expected a single-channel (Pf) disparity PFM, got {disparity.shape}"
            raise ValueError(msg)
        disparity[~np.isfinite(disparity)] = np.nan
    else:
        disparity = read_disparity_png(disp_path, disparity_scale)
    return StereoPair(_read_grey(left_path), _read_grey(right_path), disparity, directory.name)


def write_pair(directory: str | os.PathLike, pair: StereoPair, *, disparity_format: str = "pfm") -> Path:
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


class DiskPairs:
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

    def __len__(self) -> int:
        return sum(len(d) for d in self._dirs.values())

    def count(self, split: str) -> int:
        """Number of pairs in ``split``."""
        _check_split(split)
        return len(self._dirs[split])

    def names(self, split: str) -> tuple[str, ...]:
        """Pair directory names of ``split``, in index order."""
        _check_split(split)
        return tuple(p.name for p in self._dirs[split])

    def get(self, split: str, index: int) -> StereoPair:
        """The ``index``-th pair of ``split``."""
        _check_split(split)
        dirs = self._dirs[split]
        if not 0 <= index < len(dirs):
            msg = f"expected a {split} pair index in [0, {len(dirs)}), got {index}"
            raise IndexError(msg)
        return self._cache.get(
            (split, index), lambda: load_pair(dirs[index], disparity_scale=self.disparity_scale)
        )

    def max_shape(self) -> tuple[int, int]:
        """Largest (H, W) over all pairs, from the PNG headers of the left images."""
        shapes = []
        for path in (p for dirs in self._dirs.values() for p in dirs):
            image = path / "left.png" if (path / "left.png").exists() else path / "im0.png"
            shapes.append(_png_shape(image))
        return max(s[0] for s in shapes), max(s[1] for s in shapes)


class InMemoryPairs:
    """Pairs already in memory, e.g. from another loader or built by a test."""

    def __init__(self, train: list[StereoPair], test: list[StereoPair]) -> None:
        self._pairs = {"train": list(train), "test": list(test)}

    def __len__(self) -> int:
        return sum(len(p) for p in self._pairs.values())

    def count(self, split: str) -> int:
        """Number of pairs in ``split``."""
        _check_split(split)
        return len(self._pairs[split])

    def get(self, split: str, index: int) -> StereoPair:
        """The ``index``-th pair of ``split``."""
        _check_split(split)
        pairs = self._pairs[split]
        if not 0 <= index < len(pairs):
            msg = f"expected a {split} pair index in [0, {len(pairs)}), got {index}"
            raise IndexError(msg)
        return pairs[index]

    def max_shape(self) -> tuple[int, int]:
        """Largest (H, W) over all pairs."""
        shapes = [p.shape for pairs in self._pairs.values() for p in pairs]
        return max(s[0] for s in shapes), max(s[1] for s in shapes)


# --------------------------------------------------------------------------- generated set


@dataclass(frozen=True)
class TsukubaLikeConfig:
    """Geometry of the generated Tsukuba-like pairs (metres, pixels).

    Attributes
    ----------
    size : (W, H) of the images.
    hfov_deg : horizontal field of view; ``focal_px = W / 2 / tan(hfov / 2)``, square pixels.
    baseline_m : distance between the parallel cameras' centres.
    background_depth_m : depth of the plane filling the view behind everything.
    n_planes : frontoparallel planes in front of the background.
    depth_range_m : their depths, uniform in inverse depth (so disparities are uniform).
    angular_size_deg : their side lengths as seen from the cameras, uniform in this range.
    """

    size: tuple[int, int] = (640, 480)
    hfov_deg: float = 64.0
    baseline_m: float = 0.068
    background_depth_m: float = 2.5
    n_planes: int = 16
    depth_range_m: tuple[float, float] = (0.5, 2.3)
    angular_size_deg: tuple[float, float] = (6.0, 25.0)

    @property
    def focal_px(self) -> float:
        """Focal length in pixels."""
        return self.size[0] / 2.0 / math.tan(math.radians(self.hfov_deg) / 2.0)

    def disparity_from_depth(self, depth: np.ndarray) -> np.ndarray:
        """Left-image disparity ``f * b / z`` in pixels (parallel cameras)."""
        return (self.focal_px * self.baseline_m / np.asarray(depth, dtype=np.float32)).astype(np.float32)
