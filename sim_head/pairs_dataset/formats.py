"""The pair record (:class:`StereoPair`) and the disk formats: PFM and 16-bit PNG disparities,
one directory per pair (see :mod:`sim_head.pairs_dataset` for the layouts)."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

__all__ = ["SPLITS", "StereoPair", "load_pair", "read_disparity_png", "read_pfm", "write_disparity_png", "write_pair", "write_pfm"]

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
