"""Grey natural-statistics textures with disjoint train and test sets.

Three sources, each split into ``train`` and ``test`` once and for all (a texture's split
depends only on its name, never on a seed, so the two sets are disjoint by construction):

``procedural``
    1/f ("pink") noise: random phases, amplitude spectrum ``1 / f**alpha`` with ``alpha`` drawn
    in [0.9, 1.3] per texture, the range measured for natural images. Texture ``i`` of a split
    is generated from ``(seed, split, i)`` alone, so it is the same on every machine. Always
    available.
``skimage``
    The photographs that ship inside scikit-image (brick, grass, gravel, camera, coffee,
    chelsea, astronaut, ...), as grey. Optional: skipped with a warning when scikit-image is
    not installed. ``SKIMAGE_TEST`` lists the held-out ones.
``folder``
    A user folder of image files (png, jpg, tif, bmp, pgm, ppm). Files under a ``train/`` or
    ``test/`` sub-folder go to that split; the others are sorted by relative path and every
    fifth one (index 4, 9, ...) goes to ``test``.

Photographs (``skimage`` and ``folder``) are converted to grey and, unless
``normalize_contrast=False``, linearly rescaled to the procedural textures' mean 128 and
standard deviation 42 (clipped), so every texture offers a comparable binocular signal.

Names look like ``procedural/train/0007``, ``skimage/brick``, ``folder/sub/img.png``.
Textures are ``uint8`` ``(h, w)`` arrays whose longer side is at most ``max_size``.
"""

from __future__ import annotations

import threading
import warnings
import zlib
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import scipy.fft

__all__ = [
    "SPLITS",
    "SKIMAGE_TRAIN",
    "SKIMAGE_TEST",
    "TextureBank",
    "pink_noise",
]

SPLITS = ("train", "test")
SKIMAGE_TRAIN = ("astronaut", "brick", "camera", "chelsea", "coffee", "grass", "rocket", "cell")
SKIMAGE_TEST = ("gravel", "coins", "moon")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".ppm")
SOURCES = ("procedural", "skimage", "folder")


def pink_noise(shape: tuple[int, int], rng: np.random.Generator, alpha: float = 1.0) -> np.ndarray:
    """A ``uint8`` 1/f noise image: amplitude ~ ``1 / f**alpha``, mean 128, std about 42.

    Parameters
    ----------
    shape : (h, w)
    rng : numpy Generator
    alpha : float
        Amplitude-spectrum exponent (1 is the classic natural-image value).
    """
    out_h, out_w = shape
    # generate at FFT-friendly sizes and crop (a crop keeps the 1/f statistics)
    h, w = scipy.fft.next_fast_len(out_h, real=True), scipy.fft.next_fast_len(out_w, real=True)
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    f = np.sqrt(fx * fx + fy * fy)
    f[0, 0] = 1.0
    amp = f ** (-alpha)
    amp[0, 0] = 0.0
    phase = rng.uniform(0.0, 2.0 * np.pi, size=amp.shape)
    spec = amp * np.exp(1j * phase)
    img = scipy.fft.irfft2(spec, s=(h, w))[:out_h, :out_w]
    img = (img - img.mean()) / (img.std() + 1e-12)
    return np.clip(128.0 + 42.0 * img, 0, 255).round().astype(np.uint8)


def _to_grey_uint8(img: np.ndarray) -> np.ndarray:
    arr = np.asarray(img)
    if arr.dtype == bool:
        arr = arr.astype(np.uint8) * 255
    if arr.ndim == 3:
        if arr.shape[2] == 4:
            arr = arr[..., :3]
        if arr.dtype != np.uint8:
            arr = _float_to_uint8(arr)
        arr = cv2.cvtColor(np.ascontiguousarray(arr), cv2.COLOR_RGB2GRAY)
    if arr.dtype != np.uint8:
        arr = _float_to_uint8(arr)
    if arr.ndim != 2:
        msg = f"expected a grey or RGB(A) image, got shape {arr.shape}"
        raise ValueError(msg)
    return np.ascontiguousarray(arr)


def _float_to_uint8(arr: np.ndarray) -> np.ndarray:
    a = arr.astype(np.float64)
    lo, hi = float(a.min()), float(a.max())
    if hi <= lo:
        return np.zeros(a.shape, np.uint8)
    if arr.dtype.kind in "ui" and arr.dtype.itemsize > 1:
        hi = float(np.iinfo(arr.dtype).max)
        lo = 0.0
    return np.clip((a - lo) / (hi - lo) * 255.0, 0, 255).round().astype(np.uint8)


def _normalize_contrast(img: np.ndarray, mean: float = 128.0, std: float = 42.0) -> np.ndarray:
    a = img.astype(np.float64)
    s = a.std()
    if s < 1e-6:
        return np.full(img.shape, int(mean), np.uint8)
    return np.clip(mean + (a - a.mean()) * (std / s), 0, 255).round().astype(np.uint8)


def _limit_size(img: np.ndarray, max_size: int) -> np.ndarray:
    h, w = img.shape
    scale = max_size / max(h, w)
    if scale >= 1.0:
        return img
    size = (max(2, round(w * scale)), max(2, round(h * scale)))
    return cv2.resize(img, size, interpolation=cv2.INTER_AREA)


class TextureBank:
    """Named grey textures from several sources, split into disjoint train and test sets.

    Parameters
    ----------
    sources : sequence of str
        Any of ``"procedural"``, ``"skimage"``, ``"folder"`` (the latter needs ``folder``).
    folder : str or Path, optional
        A user texture folder (see the module docstring for its layout).
    n_procedural : (int, int)
        Number of procedural textures in (train, test).
    size : int
        Side of the square procedural textures, and the longest side photographs are shrunk to.
    seed : int
        Seed of the procedural textures (fixed by default so every run shares the same set).
    normalize_contrast : bool
        Rescale photographs to mean 128, std 42 (see the module docstring).
    """

    def __init__(
        self,
        sources: Sequence[str] = ("procedural", "skimage"),
        *,
        folder: str | Path | None = None,
        n_procedural: tuple[int, int] = (64, 16),
        size: int = 512,
        seed: int = 2017,
        normalize_contrast: bool = True,
    ) -> None:
        sources = tuple(sources)
        bad = [s for s in sources if s not in SOURCES]
        if bad or not sources:
            msg = f"The 'sources' parameter of TextureBank must be a non-empty subset of {SOURCES}. Got {sources!r}."
            raise ValueError(msg)
        if "folder" in sources and folder is None:
            msg = "TextureBank: source 'folder' needs the 'folder' argument"
            raise ValueError(msg)
        if folder is not None and "folder" not in sources:
            sources = (*sources, "folder")
        if len(n_procedural) != 2 or min(n_procedural) < 0:
            msg = f"The 'n_procedural' parameter of TextureBank must be two ints >= 0. Got {n_procedural!r}."
            raise ValueError(msg)
        if int(size) < 8:
            msg = f"The 'size' parameter of TextureBank must be an int >= 8. Got {size!r}."
            raise ValueError(msg)
        self.sources = sources
        self.size = int(size)
        self.seed = int(seed)
        self.normalize_contrast = bool(normalize_contrast)
        self._cache: dict[str, np.ndarray] = {}
        self._cache_lock = threading.Lock()  # get() may run on a preloading thread too
        self.max_large_cached = 8
        self._loaders: dict[str, object] = {}
        self._names: dict[str, list[str]] = {s: [] for s in SPLITS}
        if "procedural" in sources:
            for split, count in zip(SPLITS, n_procedural):
                for i in range(int(count)):
                    self._add(f"procedural/{split}/{i:04d}", split, ("procedural", split, i))
        if "skimage" in sources:
            self._add_skimage()
        if "folder" in sources:
            self._add_folder(Path(folder))
        for split in SPLITS:
            if not self._names[split]:
                msg = f"TextureBank has no '{split}' textures with sources {sources!r}"
                raise ValueError(msg)

    def _add(self, name: str, split: str, loader: object) -> None:
        self._names[split].append(name)
        self._loaders[name] = loader

    def _add_skimage(self) -> None:
        try:
            import skimage.data  # noqa: F401
        except ImportError:
            warnings.warn("scikit-image is not installed: no photograph textures", stacklevel=3)
            return
        for split, names in (("train", SKIMAGE_TRAIN), ("test", SKIMAGE_TEST)):
            for n in names:
                self._add(f"skimage/{n}", split, ("skimage", n))

    def _add_folder(self, folder: Path) -> None:
        if not folder.is_dir():
            msg = f"texture folder {str(folder)!r} does not exist or is not a directory"
            raise ValueError(msg)
        files = sorted(
            p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
        )
        if not files:
            msg = f"texture folder {str(folder)!r} holds no image files ({', '.join(IMAGE_SUFFIXES)})"
            raise ValueError(msg)
        plain = []
        for p in files:
            rel = p.relative_to(folder)
            top = rel.parts[0] if len(rel.parts) > 1 else None
            if top in SPLITS:
                self._add(f"folder/{rel.as_posix()}", top, ("folder", p))
            else:
                plain.append((rel, p))
        for i, (rel, p) in enumerate(plain):
            self._add(f"folder/{rel.as_posix()}", "test" if i % 5 == 4 else "train", ("folder", p))

    def names(self, split: str) -> tuple[str, ...]:
        """The texture names of one split, in a fixed order."""
        self._check_split(split)
        return tuple(self._names[split])

    def split_of(self, name: str) -> str:
        for split in SPLITS:
            if name in self._names[split]:
                return split
        msg = f"unknown texture {name!r}"
        raise KeyError(msg)

    def get(self, name: str, shape: tuple[int, int] | None = None) -> np.ndarray:
        """The texture ``name`` as a read-only ``uint8`` ``(h, w)`` array (cached).

        With ``shape``, a procedural texture is generated at that size (same seed and
        spectrum, so the same split; used for large planes, which would otherwise need
        tiling); other sources ignore ``shape`` and return their image. Thread-safe.
        """
        with self._cache_lock:
            return self._get(name, shape)

    def preload(self, textures: Sequence[tuple[str, tuple[int, int] | None]]) -> None:
        """:meth:`get` each ``(name, shape)`` into the cache (e.g. on a background thread)."""
        for name, shape in textures:
            self.get(name, shape)

    def _get(self, name: str, shape: tuple[int, int] | None) -> np.ndarray:
        if name not in self._loaders:
            msg = f"unknown texture {name!r}"
            raise KeyError(msg)
        loader = self._loaders[name]
        key = name
        if shape is not None and loader[0] == "procedural":
            shape = (int(shape[0]), int(shape[1]))
            if shape != (self.size, self.size):
                key = f"{name}@{shape[0]}x{shape[1]}"
            else:
                shape = None
        else:
            shape = None
        img = self._cache.get(key)
        if img is None:
            if shape is None:
                img = _limit_size(self._load(loader), self.size)
                if loader[0] != "procedural" and self.normalize_contrast:
                    img = _normalize_contrast(img)
            else:
                img = self._load(loader, shape)
                big = [k for k in self._cache if "@" in k]
                if len(big) >= self.max_large_cached:
                    del self._cache[big[0]]
            img.setflags(write=False)
            self._cache[key] = img
        return img

    def sample(self, split: str, n: int, rng: np.random.Generator) -> list[str]:
        """``n`` texture names of ``split``, without repetition while the split allows it."""
        names = self.names(split)
        out: list[str] = []
        while len(out) < n:
            k = min(n - len(out), len(names))
            out.extend(names[i] for i in rng.permutation(len(names))[:k])
        return out

    def _load(self, loader, shape: tuple[int, int] | None = None) -> np.ndarray:
        kind = loader[0]
        if kind == "procedural":
            _, split, i = loader
            key = [self.seed, SPLITS.index(split), int(i), zlib.crc32(b"pink")]
            rng = np.random.default_rng(key)
            alpha = float(rng.uniform(0.9, 1.3))
            return pink_noise(shape or (self.size, self.size), rng, alpha)
        if kind == "skimage":
            import skimage.data

            img = getattr(skimage.data, loader[1])()
            return _to_grey_uint8(img)
        path = loader[1]
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            msg = f"cannot read texture image {str(path)!r}"
            raise ValueError(msg)
        if img.ndim == 3:
            code = cv2.COLOR_BGRA2RGBA if img.shape[2] == 4 else cv2.COLOR_BGR2RGB
            img = cv2.cvtColor(img, code)
        return _to_grey_uint8(img)

    @staticmethod
    def _check_split(split: str) -> None:
        if split not in SPLITS:
            msg = f"split must be one of {SPLITS}, got {split!r}"
            raise ValueError(msg)
