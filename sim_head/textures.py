"""Grey textures with disjoint train and test sets: 1/f noise, photographs and natural models.

Each source is split into ``train`` and ``test`` once and for all (a texture's split depends
only on its name, never on a seed, so the two sets are disjoint by construction):

``procedural``
    1/f ("pink") noise: random phases, amplitude spectrum ``1 / f**alpha`` with ``alpha`` drawn
    in [0.9, 1.3] per texture, the range measured for natural images. Texture ``i`` of a split
    is generated from ``(seed, split, i)`` alone, so it is the same on every machine. Always
    available. Every window of it has about the same grey-level spread (7.0 bits of entropy).
``skimage``
    The photographs that ship inside scikit-image (brick, grass, gravel, camera, coffee,
    chelsea, astronaut, ...), as grey. Optional: skipped with a warning when scikit-image is
    not installed. ``SKIMAGE_TEST`` lists the held-out ones.
``folder``
    A user folder of image files (png, jpg, tif, bmp, pgm, ppm). Files under a ``train/`` or
    ``test/`` sub-folder go to that split; the others are sorted by relative path and every
    fifth one (index 4, 9, ...) goes to ``test``.
``photo_crops``
    Random square crops of photographs that ship inside installed wheels (``PHOTO_TRAIN`` and
    ``PHOTO_TEST``: scikit-image's data and matplotlib's ``grace_hopper.jpg``; or the images of
    ``photo_folder``, split like ``folder``): a random rotation, a random flip and a random
    scale (``crop_scale``, output texels per photograph pixel, drawn where the rotated window
    fits), ``crop_size`` texels on a side. A crop of a split only ever comes from that split's
    photographs, and crop ``i`` is a function of ``(seed, split, i)``. Their contrast is left
    as photographed: flat regions beside textured ones are what saliency feeds on.
``dead_leaves``
    The occlusion ("dead leaves") model of natural images: overlapping discs of uniform random
    grey whose radii follow ``p(r) ~ r**-3`` in ``[rmin, rmax]`` texels, plus mild noise.
    Flat regions and sharp edges at every scale.
``low_texture``
    A smooth grey gradient, a faint smooth variation and faint noise: walls and floors.

Photographs (``skimage`` and ``folder``) are converted to grey and, unless
``normalize_contrast=False``, linearly rescaled to the procedural textures' mean 128 and
standard deviation 42 (clipped), so every texture offers a comparable binocular signal.
``photo_crops`` are never rescaled. The generated sources (``procedural``, ``dead_leaves``,
``low_texture``) can be asked for at any shape (:meth:`TextureBank.get`).

Names look like ``procedural/train/0007``, ``skimage/brick``, ``folder/sub/img.png``,
``photo_crops/test/0003``. Textures are ``uint8`` ``(h, w)`` arrays whose longer side is at
most ``max_size`` unless a shape is asked for.
"""

from __future__ import annotations

import math
import threading
import warnings
import zlib
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
import scipy.fft
from numba import njit

__all__ = [
    "PHOTO_TEST",
    "PHOTO_TRAIN",
    "SKIMAGE_TEST",
    "SKIMAGE_TRAIN",
    "SOURCES",
    "SPLITS",
    "TextureBank",
    "dead_leaves",
    "low_texture",
    "photo_crop",
    "pink_noise",
    "window_entropy",
]

SPLITS = ("train", "test")
SKIMAGE_TRAIN = ("astronaut", "brick", "camera", "chelsea", "coffee", "grass", "rocket", "cell")
SKIMAGE_TEST = ("gravel", "coins", "moon")
# photo_crops: scikit-image's photographs of natural scenes and objects (not the microscopy
# "cell") and matplotlib's sample portrait; the test photographs are SKIMAGE_TEST's and that one.
PHOTO_TRAIN = ("astronaut", "brick", "camera", "chelsea", "coffee", "grass", "rocket")
PHOTO_TEST = ("coins", "gravel", "moon", "grace_hopper")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".ppm")
SOURCES = ("procedural", "skimage", "folder", "photo_crops", "dead_leaves", "low_texture")
# generated at any asked-for shape (TextureBank.get); the others have the size they have
GENERATED = ("procedural", "dead_leaves", "low_texture")


def window_entropy(image: np.ndarray, size: int = 55) -> float:
    """Entropy (Eq. 22, bits) of the grey levels in the central ``size`` x ``size`` window.

    Parameters
    ----------
    image : (H, W) uint8 with H, W >= size.
    """
    img = np.asarray(image)
    if img.ndim != 2 or img.dtype != np.uint8 or min(img.shape) < size:
        raise ValueError(f"expected a uint8 (H, W) image of at least {size} px, got {img.dtype} {img.shape}")
    r0, c0 = (img.shape[0] - size) // 2, (img.shape[1] - size) // 2
    counts = np.bincount(img[r0 : r0 + size, c0 : c0 + size].ravel(), minlength=256)
    p = counts[counts > 0] / float(size * size)
    return float(-(p * np.log2(p)).sum())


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


@njit(cache=True, nogil=True, error_model="numpy")
def _paint_discs(img, xs, ys, rs, greys):
    """Paint discs in order onto ``img`` (float32 (h, w)), later ones on top; edges
    anti-aliased over one texel (coverage ``clip(r - d + 0.5, 0, 1)`` at distance ``d``)."""
    h, w = img.shape
    for k in range(xs.shape[0]):
        x, y, r, g = xs[k], ys[k], rs[k], greys[k]
        r0, r1 = max(0, math.floor(y - r - 1.0)), min(h - 1, math.ceil(y + r + 1.0))
        c0, c1 = max(0, math.floor(x - r - 1.0)), min(w - 1, math.ceil(x + r + 1.0))
        for i in range(r0, r1 + 1):
            dy = i - y
            row = img[i]
            for j in range(c0, c1 + 1):
                dx = j - x
                a = r + 0.5 - math.sqrt(dx * dx + dy * dy)
                if a >= 1.0:
                    row[j] = g
                elif a > 0.0:
                    row[j] = a * g + (1.0 - a) * row[j]


def _checked_shape(shape: tuple[int, int]) -> tuple[int, int]:
    h, w = (int(v) for v in shape)
    if h < 1 or w < 1:
        msg = f"expected a shape (h, w) of ints >= 1, got {shape!r}"
        raise ValueError(msg)
    return h, w


def _leaf_radii(n: int, rmin: float, rmax: float, rng: np.random.Generator) -> np.ndarray:
    """``n`` radii with density ``p(r) ~ r**-3`` on ``[rmin, rmax]`` (inverse of its CDF)."""
    a2, b2 = rmin**-2.0, rmax**-2.0
    return (a2 - rng.random(n) * (a2 - b2)) ** -0.5


def dead_leaves(
    shape: tuple[int, int],
    rng: np.random.Generator,
    *,
    rmin: float = 3.0,
    rmax: float = 160.0,
    noise: float = 2.0,
    coverage: float = 4.0,
) -> np.ndarray:
    """A ``uint8`` dead-leaves image: occluding discs of random grey, radii ``~ r**-3``.

    Disc centres are uniform over the image plus a margin (so the borders are covered like the
    middle), greys uniform in 0..255, radii ``p(r) ~ r**-3`` on ``[rmin, rmax]`` (equal area
    per octave of radius: the scale invariance of natural images). ``coverage`` discs cover
    each point on average (4: about 2 % of the first grey shows through), then Gaussian noise
    of std ``noise`` grey levels.

    Parameters
    ----------
    shape : (h, w)
    rng : numpy Generator
    rmin, rmax : float
        Radius range in texels, ``0 < rmin <= rmax``.
    noise : float
        Std of the added noise, grey levels.
    coverage : float
        Mean number of discs over a point.

    Returns
    -------
    (h, w) uint8
    """
    h, w = _checked_shape(shape)
    if not (0 < rmin <= rmax and noise >= 0 and coverage > 0):
        msg = (
            "expected 0 < rmin <= rmax, noise >= 0 and coverage > 0, got "
            f"rmin={rmin}, rmax={rmax}, noise={noise}, coverage={coverage}"
        )
        raise ValueError(msg)
    a2, b2 = rmin**-2.0, rmax**-2.0
    # E[r^2] of p(r) ~ r^-3 on [rmin, rmax]
    mean_r2 = rmin * rmin if rmin == rmax else math.log(rmax / rmin) / (0.5 * (a2 - b2))
    margin = min(rmax, 0.25 * max(h, w))
    area = (h + 2 * margin) * (w + 2 * margin)
    n = max(1, math.ceil(coverage * area / (math.pi * mean_r2)))
    radii = _leaf_radii(n, rmin, rmax, rng)
    xs = rng.uniform(-margin, w + margin, n)
    ys = rng.uniform(-margin, h + margin, n)
    greys = rng.uniform(0.0, 255.0, n)
    img = np.full((h, w), rng.uniform(0.0, 255.0), np.float32)
    _paint_discs(img, xs, ys, radii, greys)
    if noise > 0:
        img += rng.normal(0.0, noise, (h, w)).astype(np.float32)
    return np.clip(img, 0, 255).round().astype(np.uint8)


def low_texture(shape: tuple[int, int], rng: np.random.Generator,
                faint: tuple[float, float] = (1.5, 4.0)) -> np.ndarray:
    """A ``uint8`` weakly textured surface: a wall's or a floor's shading and faint grain.

    A mean grey uniform in [70, 190], a linear gradient of 5-40 grey levels across the
    diagonal in a random direction, a smooth variation (bicubic up-sampling of 4x4 to 8x8
    random values) of std 1-5 grey levels, a faint 1/f grain (plaster, paint, wood; std
    uniform in ``faint`` grey levels) and pixel noise of std 0.5-2 grey levels. The grain is
    what a stereo system can still match on a wall; it is 1/f, so it survives minification,
    unlike pixel noise. ``faint=(0, 0)`` leaves it out (shading and pixel noise only, which
    rendered at a distance is flat to a grey level or two: no vergence is defined there).

    Parameters
    ----------
    shape : (h, w)
    rng : numpy Generator
    faint : (low, high) std of the 1/f grain in grey levels, 0 <= low <= high.

    Returns
    -------
    (h, w) uint8
    """
    h, w = _checked_shape(shape)
    mean = rng.uniform(70.0, 190.0)
    angle = rng.uniform(0.0, 2.0 * math.pi)
    slope = rng.uniform(5.0, 40.0) / math.hypot(h, w)
    yy = (np.arange(h, dtype=np.float32) - 0.5 * (h - 1))[:, None]
    xx = (np.arange(w, dtype=np.float32) - 0.5 * (w - 1))[None, :]
    img = mean + slope * (math.cos(angle) * xx + math.sin(angle) * yy)
    k = int(rng.integers(4, 9))
    smooth = rng.standard_normal((k, k)).astype(np.float32)
    smooth = cv2.resize(smooth, (w, h), interpolation=cv2.INTER_CUBIC)
    img += rng.uniform(1.0, 5.0) * smooth / max(float(smooth.std()), 1e-6)
    lo, hi = (float(v) for v in faint)
    if not 0.0 <= lo <= hi:
        raise ValueError(f"expected faint (low, high) with 0 <= low <= high, got {faint!r}")
    if hi > 0:
        grain = pink_noise((h, w), rng, alpha=rng.uniform(0.9, 1.3)).astype(np.float32)
        img += rng.uniform(lo, hi) * (grain - grain.mean()) / max(float(grain.std()), 1e-6)
    img += rng.normal(0.0, rng.uniform(0.5, 2.0), (h, w)).astype(np.float32)
    return np.clip(img, 0, 255).round().astype(np.uint8)


def _checked_scale(scale: tuple[float, float]) -> tuple[float, float]:
    lo, hi = (float(v) for v in scale)
    if not 0 < lo <= hi <= 1:
        msg = (
            "expected a crop scale (low, high) with 0 < low <= high <= 1 (a crop no larger than "
            f"its photograph), got {scale!r}"
        )
        raise ValueError(msg)
    return lo, hi


def photo_crop(
    photo: np.ndarray,
    size: int,
    rng: np.random.Generator,
    scale: tuple[float, float] = (0.25, 1.0),
) -> np.ndarray:
    """A random ``size`` x ``size`` crop of ``photo``, rotated, maybe mirrored and scaled.

    The rotation is uniform in [0, 360) deg, the mirror image is taken with probability 1/2,
    and the scale (output texels per photograph pixel; < 1 shrinks, with area averaging) is
    uniform in ``scale`` where the rotated window of ``size / scale`` photograph pixels fits
    inside the photograph; the window's centre is uniform where it fits.

    Parameters
    ----------
    photo : (h, w) uint8
    size : int
        Side of the crop in texels.
    rng : numpy Generator
    scale : (low, high)
        ``0 < low <= high <= 1``.

    Returns
    -------
    (size, size) uint8

    Raises
    ------
    ValueError
        When the photograph cannot hold the crop at ``scale[1]`` at every rotation (its
        shorter side is below ``size * sqrt(2) / scale[1]``).
    """
    photo = np.asarray(photo)
    if photo.ndim != 2 or photo.dtype != np.uint8:
        msg = f"expected a grey uint8 (h, w) photograph, got {photo.dtype} {photo.shape}"
        raise ValueError(msg)
    lo, hi = _checked_scale(scale)
    size = int(size)
    h, w = photo.shape
    need = math.ceil(size * math.sqrt(2.0) / hi)
    if size < 1 or min(h, w) < need:
        msg = (
            f"expected a photograph of at least {need}x{need} px for {size} px crops at scale "
            f"<= {hi:g} and any rotation (a crop larger than its photograph), got {w}x{h}"
        )
        raise ValueError(msg)
    theta = rng.uniform(0.0, 2.0 * math.pi)
    mirror = bool(rng.random() < 0.5)
    extent = abs(math.cos(theta)) + abs(math.sin(theta))  # bounding box of a unit square
    fit = min(h, w) / extent  # side of the largest square at this angle inside the photo
    s = rng.uniform(max(lo, size / fit), hi)
    half = 0.5 * size / s * extent  # half the rotated window's bounding box, photo pixels
    cx = rng.uniform(half, w - half)
    cy = rng.uniform(half, h - half)
    if s < 1.0:
        small = cv2.resize(photo, None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
        cx, cy = (cx + 0.5) * small.shape[1] / w - 0.5, (cy + 0.5) * small.shape[0] / h - 0.5
    else:
        small = photo
    # output (x, y) -> source: centre + R(theta) (flip (x, y) - c)
    c, sn = math.cos(theta), math.sin(theta)
    fx = -1.0 if mirror else 1.0
    mid = 0.5 * (size - 1)
    m = np.array([[fx * c, -sn, 0.0], [fx * sn, c, 0.0]])
    m[:, 2] = np.array([cx, cy]) - m[:, :2] @ np.array([mid, mid])
    out = cv2.warpAffine(
        small, m, (size, size), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REFLECT,
    )
    return np.ascontiguousarray(out)


def _load_photo(name: str) -> np.ndarray:
    """A built-in photograph (``PHOTO_TRAIN`` / ``PHOTO_TEST``) as grey uint8."""
    if name == "grace_hopper":
        import matplotlib.cbook

        path = matplotlib.cbook.get_sample_data("grace_hopper.jpg", asfileobj=False)
        return _read_image(Path(path))
    import skimage.data

    return _to_grey_uint8(getattr(skimage.data, name)())


def _read_image(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        msg = f"cannot read texture image {str(path)!r}"
        raise ValueError(msg)
    if img.ndim == 3:
        code = cv2.COLOR_BGRA2RGBA if img.shape[2] == 4 else cv2.COLOR_BGR2RGB
        img = cv2.cvtColor(img, code)
    return _to_grey_uint8(img)


def _folder_splits(folder: Path, what: str) -> list[tuple[str, Path, Path]]:
    """``(split, relative path, path)`` of a folder's images (module docstring's rules)."""
    if not folder.is_dir():
        msg = f"expected an existing {what} directory, got {str(folder)!r}"
        raise ValueError(msg)
    files = sorted(
        p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES
    )
    if not files:
        msg = (
            f"expected image files ({', '.join(IMAGE_SUFFIXES)}) in the {what} "
            f"{str(folder)!r}, got none"
        )
        raise ValueError(msg)
    out, plain = [], []
    for p in files:
        rel = p.relative_to(folder)
        top = rel.parts[0] if len(rel.parts) > 1 else None
        if top in SPLITS:
            out.append((top, rel, p))
        else:
            plain.append((rel, p))
    out.extend(("test" if i % 5 == 4 else "train", rel, p) for i, (rel, p) in enumerate(plain))
    return out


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
        Any of :data:`SOURCES` (``"folder"`` needs ``folder``).
    folder : str or Path, optional
        A user texture folder (see the module docstring for its layout).
    n_procedural : (int, int)
        Number of procedural textures in (train, test).
    size : int
        Side of the square generated textures, and the longest side photographs are shrunk to.
    seed : int
        Seed of the generated textures and the crops (fixed by default so every run shares
        the same set).
    normalize_contrast : bool
        Rescale ``skimage`` and ``folder`` photographs to mean 128, std 42 (module docstring).
    n_generated : (int, int)
        Number of textures in (train, test) of each of ``photo_crops``, ``dead_leaves`` and
        ``low_texture``.
    photo_folder : str or Path, optional
        Photographs for ``photo_crops`` instead of the built-in ones (split like ``folder``).
    crop_size : int
        Side of the ``photo_crops`` textures, texels.
    crop_scale : (float, float)
        Range of the crops' scale, texels per photograph pixel, ``0 < low <= high <= 1``.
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
        n_generated: tuple[int, int] = (64, 16),
        photo_folder: str | Path | None = None,
        crop_size: int = 192,
        crop_scale: tuple[float, float] = (0.25, 1.0),
    ) -> None:
        sources = (sources,) if isinstance(sources, str) else tuple(sources)
        bad = [s for s in sources if s not in SOURCES]
        if bad or not sources:
            msg = f"expected texture sources from {SOURCES}, got {sources!r}"
            raise ValueError(msg)
        if "folder" in sources and folder is None:
            msg = "TextureBank: source 'folder' needs the 'folder' argument"
            raise ValueError(msg)
        if folder is not None and "folder" not in sources:
            sources = (*sources, "folder")
        for key, counts in (("n_procedural", n_procedural), ("n_generated", n_generated)):
            if len(counts) != 2 or min(counts) < 0:
                msg = f"The '{key}' parameter of TextureBank must be two ints >= 0. Got {counts!r}."
                raise ValueError(msg)
        if int(size) < 8:
            msg = f"The 'size' parameter of TextureBank must be an int >= 8. Got {size!r}."
            raise ValueError(msg)
        lo, hi = _checked_scale(crop_scale)
        if int(crop_size) < 8:
            msg = f"expected crop_size >= 8 texels, got {crop_size!r}"
            raise ValueError(msg)
        self.sources = sources
        self.size = int(size)
        self.seed = int(seed)
        self.normalize_contrast = bool(normalize_contrast)
        self.crop_size = int(crop_size)
        self.crop_scale = (lo, hi)
        self._cache: dict[str, np.ndarray] = {}
        self._cache_lock = threading.Lock()  # get() may run on a preloading thread too
        self.max_large_cached = 8
        self._loaders: dict[str, object] = {}
        self._names: dict[str, list[str]] = {s: [] for s in SPLITS}
        self._photos: dict[str, tuple[tuple[str, object], ...]] = {}
        self._photo_cache: dict[str, np.ndarray] = {}
        if "procedural" in sources:
            for split, count in zip(SPLITS, n_procedural):
                for i in range(int(count)):
                    self._add(f"procedural/{split}/{i:04d}", split, ("procedural", split, i))
        if "skimage" in sources:
            self._add_skimage()
        if "folder" in sources:
            self._add_folder(Path(folder))
        for source in ("photo_crops", "dead_leaves", "low_texture"):
            if source not in sources:
                continue
            if source == "photo_crops":
                self._photos = self._photo_sources(photo_folder)
            for split, count in zip(SPLITS, n_generated):
                for i in range(int(count)):
                    self._add(f"{source}/{split}/{i:04d}", split, (source, split, i))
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
        for split, rel, path in _folder_splits(folder, "texture folder"):
            self._add(f"folder/{rel.as_posix()}", split, ("folder", path))

    @staticmethod
    def _photo_sources(
        photo_folder: str | Path | None,
    ) -> dict[str, tuple[tuple[str, object], ...]]:
        """Per split, the ``(label, loader)`` of the photographs ``photo_crops`` cuts from."""
        if photo_folder is not None:
            found = _folder_splits(Path(photo_folder), "photo folder")
            out = {s: tuple((r.as_posix(), p) for sp, r, p in found if sp == s) for s in SPLITS}
            for split in SPLITS:
                if not out[split]:
                    msg = (
                        f"expected {split} photographs in the photo folder {str(photo_folder)!r} "
                        f"(a {split}/ sub-folder, or at least 5 images), got none"
                    )
                    raise ValueError(msg)
            return out
        try:
            import matplotlib.cbook  # noqa: F401
            import skimage.data  # noqa: F401
        except ImportError as exc:
            msg = f"the photo_crops source needs scikit-image and matplotlib installed ({exc})"
            raise ImportError(msg) from exc
        return {
            split: tuple((n, n) for n in names)
            for split, names in (("train", PHOTO_TRAIN), ("test", PHOTO_TEST))
        }

    def photo_of(self, name: str) -> str:
        """The photograph a ``photo_crops`` texture was cut from (its built-in name, or its
        path relative to ``photo_folder``)."""
        loader = self._loaders.get(name)
        if loader is None or loader[0] != "photo_crops":
            msg = f"expected the name of a photo_crops texture, got {name!r}"
            raise KeyError(msg)
        return self._photo_choice(loader)[1][0]

    def _photo_choice(self, loader) -> tuple[np.random.Generator, tuple[str, object]]:
        """The crop's generator, after it picked the crop's photograph, and that photograph."""
        _, split, i = loader
        rng = np.random.default_rng(self._key(split, i, b"photo_crops"))
        photos = self._photos[split]
        return rng, photos[int(rng.integers(len(photos)))]

    def _key(self, split: str, index: int, source: bytes) -> list[int]:
        return [self.seed, SPLITS.index(split), int(index), zlib.crc32(source)]

    def names(self, split: str, source: str | None = None) -> tuple[str, ...]:
        """The texture names of one split (of one source, if given), in a fixed order."""
        self._check_split(split)
        if source is None:
            return tuple(self._names[split])
        if source not in self.sources:
            msg = f"expected a texture source of this bank {self.sources}, got {source!r}"
            raise ValueError(msg)
        return tuple(n for n in self._names[split] if n.startswith(f"{source}/"))

    def split_of(self, name: str) -> str:
        for split in SPLITS:
            if name in self._names[split]:
                return split
        msg = f"unknown texture {name!r}"
        raise KeyError(msg)

    def get(self, name: str, shape: tuple[int, int] | None = None) -> np.ndarray:
        """The texture ``name`` as a read-only ``uint8`` ``(h, w)`` array (cached).

        With ``shape``, a generated texture (``procedural``, ``dead_leaves``, ``low_texture``)
        is generated at that size (same seed, so the same split; used for large planes, which
        would otherwise need tiling); other sources ignore ``shape`` and return their image.
        Thread-safe.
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
        if shape is not None and loader[0] in GENERATED:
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
                if loader[0] in ("skimage", "folder") and self.normalize_contrast:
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
        shape = shape or (self.size, self.size)
        if kind == "procedural":
            _, split, i = loader
            rng = np.random.default_rng(self._key(split, i, b"pink"))
            alpha = float(rng.uniform(0.9, 1.3))
            return pink_noise(shape, rng, alpha)
        if kind == "dead_leaves":
            return dead_leaves(shape, np.random.default_rng(self._key(*loader[1:], b"leaves")))
        if kind == "low_texture":
            return low_texture(shape, np.random.default_rng(self._key(*loader[1:], b"low")))
        if kind == "photo_crops":
            rng, (label, source) = self._photo_choice(loader)
            photo = self._photo_cache.get(label)
            if photo is None:
                photo = _read_image(source) if isinstance(source, Path) else _load_photo(source)
                self._photo_cache[label] = photo
            try:
                return photo_crop(photo, self.crop_size, rng, self.crop_scale)
            except ValueError as exc:
                msg = f"photograph {label!r}: {exc}"
                raise ValueError(msg) from None
        if kind == "skimage":
            import skimage.data

            img = getattr(skimage.data, loader[1])()
            return _to_grey_uint8(img)
        return _read_image(loader[1])

    @staticmethod
    def _check_split(split: str) -> None:
        if split not in SPLITS:
            msg = f"split must be one of {SPLITS}, got {split!r}"
            raise ValueError(msg)
