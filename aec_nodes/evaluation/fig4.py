"""The saliency figures: LBAIM time per map and the paper's Fig. 4 (CC of k-feature maps).

``python -m aec_nodes.bench_saliency [--bases FILE] [--curve]`` prints them; :func:`figures` is
what ``python -m aec_nodes.bench`` collects and :func:`fig4_curve` what the offline evaluation
runs on a run's encoder checkpoint.

Fig. 4 scenes (``--scenes``): ``pairs`` (default), the centre 320x240 windows (the eye-image
size the system's saliency runs at) of the rendered Tsukuba-like test pairs of
:class:`sim_head.pairs_dataset.TsukubaLikePairs`, the project's stand-in for the Tsukuba images
the paper's Fig. 4 averages over; or ``synthetic``, pairs made here without the simulator: a
1/f^a background and three 1/f^a rectangles (a drawn in 0.5..2 per layer, so objects differ in
texture), each layer shifted between the eyes by its own disparity (-12..12 px, painted back to
front). The synthetic scenes are also what the default bases are trained on. Bases:
``--bases`` loads trained coarse GASSOM bases from a state file
(:func:`aec_nodes.state.save_state` output with ``encoder/coarse/bases``) or an .npz with a
``bases`` (324, 200, 2) array; otherwise a fresh GASSOM is trained for
``--train-frames`` frames (default 2000, 10 frames per scene as a fixation; 0 = random
orthonormal subspaces). The ``bases:`` line says which. With random bases and the paper-text
maps every feature's self-information is nearly independent noise, so the CC grows only like
sqrt(k / 324); the paper's 0.9 at k = 25 needs learned, redundant features. Both saliency
variants are reported: in the released code's the patches are not normalised, every feature
tracks local contrast, and the CC is high even with random bases (measured 0.99). Fig. 4's CC
(Eq. 18) is taken over the patch grid (one value per coarse patch, the zero padding excluded),
with LBAIM at the image centre, the policy the paper's system uses.
"""

from __future__ import annotations

import time

import numpy as np

from aec_nodes.aim_basis import pink_noise
from aec_nodes.saliency import (
    COARSE_FACTOR,
    SaliencyConfig,
    correlation_coefficient,
    feature_subset,
    make_saliency,
    response_maps,
)

__all__ = ["stereo_scene", "fig4_scenes", "random_bases", "train_bases",
           "saliency_ms", "fig4_curve", "seeded_bases", "figures"]

H, W = 240, 320
N_SUBSPACES = 324
FIXATION = (H / 2, W / 2)


def stereo_scene(
    rng: np.random.Generator,
    shape: tuple[int, int] = (H, W),
    alpha_range: tuple[float, float] = (0.5, 2.0),
) -> tuple[np.ndarray, np.ndarray]:
    """A uint8 stereo pair of four 1/f layers at different disparities (see module docstring)."""
    h, w = shape
    left = np.zeros(shape, np.float32)
    right = np.zeros(shape, np.float32)
    layers = [(slice(0, h), slice(0, w))]
    for _ in range(3):
        rh, rw = rng.integers(h // 5, h // 2), rng.integers(w // 5, w // 2)
        r0, c0 = rng.integers(0, h - rh), rng.integers(16, w - rw - 16)
        layers.append((slice(r0, r0 + rh), slice(c0, c0 + rw)))
    for rows, cols in layers:
        d = int(rng.integers(-12, 13))
        tex = pink_noise(shape, rng, float(rng.uniform(*alpha_range)))
        left[rows, cols] = tex[rows, cols]
        shifted = slice(max(cols.start - d, 0), min(cols.stop - d, w))
        src = slice(shifted.start + d, shifted.stop + d)
        right[rows, shifted] = tex[rows, src]
    return (left * 255).astype(np.uint8), (right * 255).astype(np.uint8)


SCENES = ("pairs", "synthetic")
PAPER_SCENES = 20  # Fig. 4 scenes of the paper-text maps: CC to +-0.01
RELEASED_SCENES = 6  # its full-resolution maps take ~5 s per scene; its CC varies by < 0.01
SCENES_PER_VARIANT = {"paper": PAPER_SCENES, "released": RELEASED_SCENES}


def fig4_scenes(kind: str, n: int, rng: np.random.Generator):  # noqa: ANN201
    """``n`` (left, right) uint8 (H, W) pairs of ``kind`` in :data:`SCENES`; pairs: the centre
    windows of the first ``n`` Tsukuba-like test pairs (fixed; ``rng`` unused)."""
    if kind == "synthetic":
        return (stereo_scene(rng) for _ in range(n))
    if kind != "pairs":
        raise ValueError(f"expected scenes in {SCENES}, got {kind!r}")
    from sim_head.pairs_dataset import TsukubaLikePairs

    source = TsukubaLikePairs(n_train=0, n_test=n, cache_size=0)

    def window(index: int) -> tuple[np.ndarray, np.ndarray]:
        pair = source.get("test", index)
        top, left = (pair.left.shape[0] - H) // 2, (pair.left.shape[1] - W) // 2
        rows, cols = slice(top, top + H), slice(left, left + W)
        return pair.left[rows, cols], pair.right[rows, cols]

    return (window(i) for i in range(n))


def random_bases(rng: np.random.Generator, n: int = N_SUBSPACES) -> np.ndarray:
    """(n, 200, 2) random orthonormal 2-d subspaces (the untrained GASSOM initialisation)."""
    return np.linalg.qr(rng.standard_normal((n, 200, 2)))[0].astype(np.float32)


def train_bases(n_frames: int, rng: np.random.Generator, frames_per_scene: int = 10) -> np.ndarray:
    """Coarse bases of a GASSOM trained for ``n_frames`` frames on :func:`stereo_scene` pairs."""
    from aec_nodes.gassom import Gassom, GassomConfig
    from aec_nodes.patches import vergence_patches

    g = Gassom(GassomConfig(), rng)
    for i in range(n_frames):
        if i % frames_per_scene == 0:
            left, right = stereo_scene(rng)
            g.reset_sequence()
        g.partial_fit(vergence_patches(left, right)["coarse"])
    return np.asarray(g.bases_, dtype=np.float32)


def saliency_ms(bases: np.ndarray, rng: np.random.Generator, repeats: int = 30,
                n_features: int = 25) -> float:
    """Median ms of one LBAIM map of a 320x240 pair: subset + response maps + saliency."""
    left, right = stereo_scene(rng)
    lbaim = make_saliency("lbaim")
    times = []
    for _ in range(repeats + 2):
        t0 = time.perf_counter()
        idx = feature_subset(len(bases), n_features, rng)
        lbaim(maps=response_maps(left, right, bases[idx]), fixation=FIXATION, left=left)
        times.append(time.perf_counter() - t0)
    return float(np.median(times[2:]) * 1e3)  # the first calls warm BLAS and caches up


def _patch_values(s: np.ndarray, grid: tuple[int, int]) -> np.ndarray:
    """One value per coarse patch from a full-resolution BAIM map (drops the zero padding)."""
    start = 5 * COARSE_FACTOR  # 5 coarse pixels of padding before the first patch
    return s[start::COARSE_FACTOR, start::COARSE_FACTOR][: grid[0], : grid[1]]


def fig4_curve(
    ks: list[int] | np.ndarray,
    *,
    bases: np.ndarray | None = None,
    n_scenes: int = PAPER_SCENES,
    n_draws: int = 5,
    kind: str = "lbaim",
    variant: str = "paper",
    scenes: str = "pairs",
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Fig. 4: CC between k-random-feature and all-feature BAIM maps (``variant`` as in
    :class:`aec_nodes.saliency.SaliencyConfig`: "paper" text or the authors' "released" code)
    on ``n_scenes`` scenes of ``scenes`` (:data:`SCENES`, module docstring).

    Returns
    -------
    {"k": (n,), "cc_mean": (n,), "cc_ci95": (n,) half-width of the 95% interval of the mean}
    over ``n_scenes`` scenes x ``n_draws`` random subsets per k. Scenes, subsets and random
    bases draw from streams of their own, so the scenes do not depend on which ``ks`` are asked.
    """
    scene_rng, subset_rng, basis_rng = np.random.default_rng(seed).spawn(3)
    b = random_bases(basis_rng) if bases is None else np.asarray(bases, dtype=np.float32)
    sal = make_saliency(kind, SaliencyConfig(variant=variant))
    ks = np.asarray(ks, dtype=int)
    if ks.min() < 1 or ks.max() > len(b):
        raise ValueError(f"expected ks in [1, {len(b)}], got {ks.min()}..{ks.max()}")
    ccs = np.zeros((len(ks), n_scenes * n_draws))
    for s, (left, right) in enumerate(fig4_scenes(scenes, n_scenes, scene_rng)):
        maps = response_maps(left, right, b, variant=variant)
        grid = maps.shape[1:]
        full = _patch_values(sal(maps=maps, fixation=FIXATION), grid)
        for i, k in enumerate(ks):
            for d in range(n_draws):
                subset = feature_subset(len(b), int(k), subset_rng)
                sub = sal(maps=maps[subset], fixation=FIXATION)
                ccs[i, s * n_draws + d] = correlation_coefficient(_patch_values(sub, grid), full)
    n = ccs.shape[1]
    return {"k": ks, "cc_mean": ccs.mean(axis=1),
            "cc_ci95": 1.96 * ccs.std(axis=1, ddof=1) / np.sqrt(n) if n > 1 else np.zeros(len(ks))}


DEFAULT_TRAIN_FRAMES = 2000


def seeded_bases(train_frames: int, seed: int) -> np.ndarray:
    """The benchmark's bases for ``seed``: a GASSOM trained ``train_frames`` frames, or random
    orthonormal subspaces for 0."""
    if train_frames > 0:
        return train_bases(train_frames, np.random.default_rng(seed + 2))
    return random_bases(np.random.default_rng(seed))


def figures(
    bases: np.ndarray | None = None, seed: int = 0, scenes: str = "pairs"
) -> dict[str, float]:
    """``saliency_ms_median`` (target <= 15) and Fig. 4's CC at k = 25 (target >= 0.9).

    ``bases`` None: a GASSOM trained :data:`DEFAULT_TRAIN_FRAMES` frames on the synthetic
    scenes (Fig. 4 is about learned features; random ones are near-independent noise).
    ``fig4_cc_25_features`` follows Eqs. 13-17 as the paper writes them (the project's
    default), ``fig4_cc_25_features_released`` the authors' released code (whose un-normalised
    patches make every feature follow local contrast: it is as high with random bases), on
    the first :data:`RELEASED_SCENES` of the same scenes.
    """
    rng = np.random.default_rng(seed)
    b = seeded_bases(DEFAULT_TRAIN_FRAMES, seed) if bases is None else bases
    out = {"saliency_ms_median": saliency_ms(b, rng)}
    for name, variant in (("fig4_cc_25_features", "paper"),
                          ("fig4_cc_25_features_released", "released")):
        curve = fig4_curve([25], bases=b, variant=variant, scenes=scenes,
                           n_scenes=SCENES_PER_VARIANT[variant], seed=seed + 1)
        out[name] = float(curve["cc_mean"][0])
    return out
