"""The saccade policies' selection effects on a rig, with the bases held fixed (Figs. 7, 11).

For each policy the same held-out scenes are visited (the rig is re-seeded per policy) by the
policy's own chain of saccades (:class:`aec_nodes.training.SaccadeChooser` with the rig, so only
reachable targets are drawn, as in training). At every current fixation j of a scene:

- the policy's map S(.|j) gives Fig. 11's Eq. 25 term: E_S |D_i - D_j| with p(i|j) = S / sum S
  (Eq. 26, no IOR), D the ground-truth disparity of the left view in pixels; over the
  expectation under random saccades on the whole image (the paper's normalisation) and on the
  map's support only (:func:`aec_nodes.saliency.saliency_support`: without the zero-padded
  border, a quarter of the image where a BAIM map is 0 but random saccades land);
- the distribution the target is drawn from (Eq. 19: S x IOR on the reachable pixels) gives
  the sampling spread, :func:`aec_nodes.saccades.sampling_entropy_ratio`, against uniform
  sampling on the map's reachable non-border pixels;
- after the saccade, the grey-level entropy (Eq. 22) of the 55x55 central (fine) window of the
  left eye at the new fixation is Fig. 7's sample.

By default the vergence is set from the ground truth to fixate each new fixation point
(``verge=True``): the maps are then those of a system that verges well, as the trained system
of the paper's figures does, independent of how far a short run's vergence learning got.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aec_nodes.evaluation.metrics import disparity_difference
from aec_nodes.saccades import sampling_entropy_ratio
from aec_nodes.saliency import SaliencyConfig, saliency_support
from aec_nodes.stereo_rig import StereoRig
from sim_head.textures import window_entropy

__all__ = [
    "PolicyEffects",
    "SelectionConfig",
    "disparity_view",
    "fig11_terms",
    "measure_policy",
    "measure_selection",
    "selection_values",
]


@dataclass(frozen=True)
class SelectionConfig:
    """How the selection effects are measured.

    Parameters
    ----------
    scenes : held-out scenes per policy (the same for every policy).
    fixations : saccades per scene (the paper's Fig. 11: 200 images x 10 fixations).
    entropy_window : side of Fig. 7's central window (the fine scale, 55).
    split : scene split to measure on ("test": textures/pairs never trained on).
    verge : after every saccade set the vergence to fixate the new point (ground truth).
    seed : seeds the rig's scenes and the choosers' draws, identically for every policy.
    """

    scenes: int = 50
    fixations: int = 10
    entropy_window: int = 55
    split: str = "test"
    verge: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("scenes", "fixations", "entropy_window"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                msg = f"The {name!r} parameter of SelectionConfig must be an int >= 1. Got {value!r}."
                raise ValueError(msg)
        if self.split not in ("train", "test"):
            raise ValueError(f"expected split 'train' or 'test', got {self.split!r}")


@dataclass
class PolicyEffects:
    """One policy's samples: Fig. 7 per saccade, Fig. 11 and the sampling spread per map."""

    kind: str
    entropy_bits: list[float] = field(default_factory=list)
    dd_policy: list[float] = field(default_factory=list)
    dd_random: list[float] = field(default_factory=list)
    dd_random_support: list[float] = field(default_factory=list)
    sampling_ratio: list[float] = field(default_factory=list)
    saccades: int = 0
    clamps: int = 0

    def summary(self) -> dict[str, float]:
        """Fig. 7's median, Fig. 11's two ratios and the mean sampling entropy ratio."""
        pol, rnd, sup = (np.asarray(x, dtype=np.float64) for x in
                         (self.dd_policy, self.dd_random, self.dd_random_support))
        ok = np.isfinite(pol) & np.isfinite(rnd) & np.isfinite(sup)
        ratio = np.asarray(self.sampling_ratio, dtype=np.float64)
        ratio = ratio[np.isfinite(ratio)]

        def over(den: np.ndarray) -> float:
            return float(pol[ok].mean() / den[ok].mean()) if ok.any() and den[ok].mean() > 0 \
                else math.nan

        ent = np.asarray(self.entropy_bits, dtype=np.float64)
        return {
            "fig7_entropy_median": float(np.median(ent)) if ent.size else math.nan,
            "fig11_ratio": over(rnd),
            "fig11_ratio_nonborder": over(sup),
            "sampling_entropy_ratio": float(ratio.mean()) if ratio.size else math.nan,
            "fig11_dd_policy_px": float(pol[ok].mean()) if ok.any() else math.nan,
            "n_maps": int(ok.sum()),
            "n_fixations": int(ent.size),
            "clamped_share": self.clamps / self.saccades if self.saccades else math.nan,
        }


def disparity_view(rig: StereoRig) -> np.ndarray:
    """Ground-truth disparity (px, NaN where unknown) of each pixel of the rig's left view.

    A head (``disparity_image()``): retinal disparity. A stereo-pair rig (``pair``,
    ``fixation``, ``config.eye_size``): the pair's true disparity under the left eye window
    (the same window as its ``render``; NaN outside the pair). Only differences between pixels
    enter Eq. 25, so either is a disparity map in its sense.
    """
    if hasattr(rig, "disparity_image"):
        return np.asarray(rig.disparity_image(), dtype=np.float64)
    if not (hasattr(rig, "pair") and hasattr(rig, "fixation")):
        raise ValueError(f"expected a rig with ground-truth disparity, got {type(rig).__name__}")
    disparity = np.asarray(rig.pair.disparity, dtype=np.float64)
    w, h = rig.config.eye_size
    fx, fy = rig.fixation
    x0, y0 = fx - w // 2, fy - h // 2
    out = np.full((h, w), np.nan)
    rows, cols = disparity.shape
    sy0, sx0 = max(y0, 0), max(x0, 0)
    sy1, sx1 = min(y0 + h, rows), min(x0 + w, cols)
    if sy0 < sy1 and sx0 < sx1:
        out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = disparity[sy0:sy1, sx0:sx1]
    return out


def fig11_terms(
    saliency: np.ndarray, disparity: np.ndarray, current: tuple[int, int], support: np.ndarray
) -> tuple[float, float, float]:
    """Eq. 25's term at one current fixation j under three distributions of the next one.

    Parameters
    ----------
    saliency : (H, W) the policy's map S(.|j); p(i|j) = S(i|j) / sum S (Eq. 26).
    disparity : (H, W) ground-truth disparity, NaN where unknown (left out of every sum).
    current : (row, col) of j.
    support : (H, W) bool, the map's non-border pixels (``saliency_support``).

    Returns
    -------
    (E_S |D_i - D_j|, E over the whole image, E over ``support``), uniform for the last two.
    """
    policy, random_all = disparity_difference(saliency, disparity, current)
    random_support, _ = disparity_difference(np.asarray(support, dtype=np.float64), disparity,
                                             current)
    return policy, random_all, random_support


def _verge(rig: StereoRig) -> None:
    """Vergence error to zero (ground truth), where the fixated point has a disparity."""
    error = float(rig.vergence_error())
    if math.isfinite(error):
        rig.apply_vergence_delta(-error)


def measure_policy(
    rig: StereoRig,
    kind: str,
    bases: np.ndarray,
    cfg: SelectionConfig | None = None,
    saliency_config: SaliencyConfig | None = None,
) -> PolicyEffects:
    """Figs. 7 and 11 and the sampling spread of saccade policy ``kind`` on ``rig``.

    Parameters
    ----------
    rig : a ``StereoRig`` with ground truth (``sim_head.head.HeadSimulator`` or
        ``sim_head.stereo_pairs.StereoPairSimulator``); it is re-seeded with ``cfg.seed``.
    kind : one of ``aec_nodes.saccade_policy.SACCADE_KINDS``.
    bases : (N, 200, 2) coarse GASSOM bases (fixed).
    """
    from aec_nodes.saccade_policy import SaccadeChooser

    cfg = cfg or SelectionConfig()
    sal_cfg = saliency_config or SaliencyConfig()
    chooser = SaccadeChooser(kind, np.random.default_rng([cfg.seed, 7]), sal_cfg, rig=rig)
    out = PolicyEffects(kind)
    rig.reset(seed=cfg.seed)
    support: np.ndarray | None = None
    for _ in range(cfg.scenes):
        rig.randomize_scene(cfg.split)
        chooser.reset()
        if cfg.verge:
            _verge(rig)
        left, right = rig.render()
        if support is None:
            support = saliency_support(kind, left.shape, sal_cfg.variant)
        for _ in range(cfg.fixations):
            u, v = chooser.choose(left, right, bases)
            centre = (left.shape[0] // 2, left.shape[1] // 2)
            policy, random_all, random_support = fig11_terms(
                chooser.last_map_, disparity_view(rig), centre, support)
            out.dd_policy.append(policy)
            out.dd_random.append(random_all)
            out.dd_random_support.append(random_support)
            reach = chooser.last_reachable_
            choices = support if reach is None else support & reach
            out.sampling_ratio.append(sampling_entropy_ratio(chooser.last_weights_, choices))
            rig.saccade_to_pixel(u, v)
            if cfg.verge:
                _verge(rig)
            left, right = rig.render()
            out.entropy_bits.append(window_entropy(left, cfg.entropy_window))
    out.saccades, out.clamps = chooser.saccades_, chooser.clamps_
    return out


def measure_selection(
    rig: StereoRig,
    bases: np.ndarray,
    kinds: Sequence[str],
    cfg: SelectionConfig | None = None,
    saliency_config: SaliencyConfig | None = None,
) -> dict[str, PolicyEffects]:
    """:func:`measure_policy` for each of ``kinds`` on the same scenes."""
    return {k: measure_policy(rig, k, bases, cfg, saliency_config) for k in kinds}


def selection_values(effects: dict[str, PolicyEffects]) -> dict[str, float]:
    """``<figure>_<kind>: value`` for every policy, figure by figure, plus each policy's Fig. 7
    median minus random's (``fig7_entropy_gain_<kind>``, bits) when random was measured."""
    summaries = {k: e.summary() for k, e in effects.items()}
    names = list(next(iter(summaries.values()))) if summaries else []
    values = {f"{n}_{k}": s[n] for n in names for k, s in summaries.items()}
    if "random" in summaries:
        base = summaries["random"]["fig7_entropy_median"]
        for kind, s in summaries.items():
            values[f"fig7_entropy_gain_{kind}"] = s["fig7_entropy_median"] - base
    return values
