"""Pair sources: the :class:`PairSource` protocol, pairs on disk (:class:`DiskPairs`, split into
train and test) and in memory (:class:`InMemoryPairs`)."""

from __future__ import annotations

import math
import os
from abc import ABC, abstractmethod
from collections import OrderedDict
from pathlib import Path
from typing import Protocol

from sim_head.pairs_dataset.formats import SPLITS, StereoPair, load_pair

__all__ = ["DiskPairs", "InMemoryPairs", "PairSource"]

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
