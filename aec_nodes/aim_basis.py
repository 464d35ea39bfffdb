"""The fixed monocular ICA basis of the AIM baseline (Bruce & Tsotsos 2009), learned reproducibly.

AIM needs basis functions learned beforehand on natural images. This module learns them with
FastICA (symmetric, log-cosh contrast; numpy only) on 10x10 grey patches, DC removed, of the
natural photographs shipped inside scikit-image plus procedural 1/f images, all with a fixed
seed, after PCA whitening to ``n_components`` dimensions. The shipped
``aec_nodes/data/aim_basis.npz`` was written by ``python -m aec_nodes.aim_basis`` with the
defaults; :func:`load_aim_basis` re-learns it if the file is missing.
Patches are sampled at the x2 and x4 down-sampled scales, since AIM runs on the coarse image.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from aec_nodes.patches import PATCH_SIZE, downsample

__all__ = [
    "DEFAULT_PATH",
    "SKIMAGE_IMAGES",
    "fastica",
    "pink_noise",
    "training_patches",
    "learn_aim_basis",
    "load_aim_basis",
    "main",
]

DEFAULT_PATH = Path(__file__).resolve().parent / "data" / "aim_basis.npz"
SKIMAGE_IMAGES: tuple[str, ...] = (
    "astronaut", "camera", "chelsea", "coffee", "rocket", "brick", "grass", "gravel",
)
_FORMAT_VERSION = 1


def pink_noise(
    shape: tuple[int, int], rng: np.random.Generator, alpha: float = 1.0
) -> np.ndarray:
    """A random image with amplitude spectrum 1/f**alpha (natural images: alpha ~ 1), scaled to
    [0, 1], float32. (sim_head.textures has the sim's own; cores may not import sim_head.)"""
    h, w = shape
    fy = np.fft.fftfreq(h)[:, None]
    fx = np.fft.rfftfreq(w)[None, :]
    f = np.sqrt(fx * fx + fy * fy)
    f[0, 0] = 1.0
    spec = (rng.standard_normal(f.shape) + 1j * rng.standard_normal(f.shape)) / f**alpha
    spec[0, 0] = 0.0
    img = np.fft.irfft2(spec, s=(h, w))
    img -= img.min()
    return (img / max(img.max(), 1e-12)).astype(np.float32)


def _grey(name: str) -> np.ndarray:
    import skimage.data

    img = np.asarray(getattr(skimage.data, name)(), dtype=np.float32)
    if img.ndim == 3:
        img = img[..., :3] @ np.array([0.299, 0.587, 0.114], dtype=np.float32)
    return img / np.float32(255.0)


def training_patches(n_patches: int, rng: np.random.Generator, n_pink: int = 4) -> np.ndarray:
    """(n_patches, 100) float64 DC-removed patches, drawn evenly from every image and scale."""
    images = [_grey(n) for n in SKIMAGE_IMAGES]
    images += [pink_noise((512, 512), rng) for _ in range(n_pink)]
    scaled = []
    for img in images:
        h, w = img.shape
        for factor in (2, 4):
            scaled.append(downsample(img[: h - h % factor, : w - w % factor], factor))
    per_image = -(-n_patches // len(scaled))
    chunks = []
    for img in scaled:
        # a strided view, so only the drawn patches are copied (image_patches copies them all)
        win = np.lib.stride_tricks.sliding_window_view(img, (PATCH_SIZE, PATCH_SIZE))
        rows = rng.integers(0, win.shape[0], per_image)
        cols = rng.integers(0, win.shape[1], per_image)
        chunks.append(win[rows, cols].reshape(per_image, PATCH_SIZE * PATCH_SIZE))
    x = np.concatenate(chunks)
    x = x[rng.permutation(len(x))[:n_patches]].astype(np.float64)
    return x - x.mean(axis=1, keepdims=True)


def _sym_decorrelate(w: np.ndarray) -> np.ndarray:
    """(W W^T)^(-1/2) W: the symmetric orthonormalisation of FastICA."""
    s, u = np.linalg.eigh(w @ w.T)
    return (u / np.sqrt(np.maximum(s, 1e-12))) @ u.T @ w


def fastica(
    z: np.ndarray, rng: np.random.Generator, *, max_iter: int = 400, tol: float = 1e-5
) -> tuple[np.ndarray, int]:
    """Symmetric FastICA (log-cosh) on whitened data.

    Parameters
    ----------
    z : (n, d) whitened samples (zero mean, identity covariance).

    Returns
    -------
    w : (d, d) orthonormal unmixing matrix (sources = z @ w.T).
    n_iter : iterations used (max_iter if it did not converge).
    """
    n, d = z.shape
    w = _sym_decorrelate(rng.standard_normal((d, d)))
    for it in range(1, max_iter + 1):
        g = np.tanh(z @ w.T)
        w_new = _sym_decorrelate((g.T @ z) / n - (1.0 - g * g).mean(axis=0)[:, None] * w)
        done = np.max(np.abs(np.abs(np.einsum("ij,ij->i", w_new, w)) - 1.0)) < tol
        w = w_new
        if done:
            return w, it
    return w, max_iter


def learn_aim_basis(
    seed: int = 0, n_components: int = 50, n_patches: int = 20000
) -> tuple[np.ndarray, dict[str, object]]:
    """Learn the AIM filters: PCA whitening to ``n_components`` dims, then FastICA.

    Returns
    -------
    filters : (n_components, 100) float32; responses of DC-removed 0-1 patches are
        ``patches @ filters.T`` (unit variance on the training set). Sign fixed so each
        filter's largest coefficient is positive; ordered by decreasing PCA-space norm
        of the mixing column so the order is reproducible.
    info : seed, sizes, FastICA iterations.
    """
    if not 1 <= n_components < PATCH_SIZE * PATCH_SIZE:
        raise ValueError(f"expected 1 <= n_components < 100 (DC is removed), got {n_components}")
    rng = np.random.default_rng(seed)
    x = training_patches(n_patches, rng)
    x -= x.mean(axis=0)
    evals, evecs = np.linalg.eigh(np.cov(x, rowvar=False))
    order = np.argsort(evals)[::-1][:n_components]
    whiten = evecs[:, order].T / np.sqrt(evals[order])[:, None]  # (c, 100)
    w, n_iter = fastica(x @ whiten.T, rng)
    filters = w @ whiten
    mixing_norm = np.linalg.norm(np.linalg.pinv(filters), axis=0)
    filters = filters[np.argsort(-mixing_norm)]
    peak = filters[np.arange(len(filters)), np.argmax(np.abs(filters), axis=1)]
    filters *= np.sign(peak)[:, None]
    info = {"seed": seed, "n_components": n_components, "n_patches": n_patches,
            "n_iter": n_iter, "images": ",".join(SKIMAGE_IMAGES)}
    return filters.astype(np.float32), info


def load_aim_basis(path: str | Path | None = None) -> np.ndarray:
    """The AIM filters (n, 100) float32 from ``path`` (default: the shipped file; re-learned
    with the defaults, not written, if that file is missing)."""
    p = DEFAULT_PATH if path is None else Path(path)
    if not p.exists():
        if path is not None:
            raise FileNotFoundError(f"expected an AIM basis .npz at {p}, found none")
        return learn_aim_basis()[0]
    with np.load(p) as data:
        if int(data.get("format_version", -1)) != _FORMAT_VERSION:
            raise ValueError(
                f"expected AIM basis format_version {_FORMAT_VERSION} in {p}, got "
                f"{int(data.get('format_version', -1))}"
            )
        filters = np.asarray(data["filters"], dtype=np.float32)
    if filters.ndim != 2 or filters.shape[1] != PATCH_SIZE * PATCH_SIZE:
        raise ValueError(f"expected filters of shape (n, 100) in {p}, got {filters.shape}")
    return filters


def main(argv: list[str] | None = None) -> None:
    """Re-learn the basis and write it (default: the shipped file)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_PATH)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--components", type=int, default=50)
    ap.add_argument("--patches", type=int, default=20000)
    a = ap.parse_args(argv)
    filters, info = learn_aim_basis(a.seed, a.components, a.patches)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(a.out, filters=filters, format_version=_FORMAT_VERSION,
                        **{k: np.asarray(v) for k, v in info.items()})
    print(f"wrote {a.out}: filters {filters.shape}, fastica iterations {info['n_iter']}")


if __name__ == "__main__":
    main()
