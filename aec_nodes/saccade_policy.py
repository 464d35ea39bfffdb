"""The driver's saccade step: saliency x inhibition of return, sampled among reachable pixels.

:class:`SaccadeChooser` wraps :func:`aec_nodes.saccades.saccade_step` (the step the saccade
scheduler node takes too) with a saliency model of :mod:`aec_nodes.saliency` and the rig's
reachable pixels; numpy only.
"""

from __future__ import annotations

import numpy as np

from aec_nodes.saccades import (
    GazeLimits,
    InhibitionOfReturn,
    box_mask,
    reachable_mask,
    saccade_step,
)
from aec_nodes.saliency import (
    KINDS,
    SaliencyConfig,
    feature_subset,
    make_saliency,
    response_maps,
)
from aec_nodes.state import StateFormatError, rng_state, set_rng_state
from aec_nodes.stereo_rig import StereoRig

__all__ = ["SACCADE_KINDS", "SaccadeChooser"]

SACCADE_KINDS = KINDS
"""The saccade policies: "random" and the saliency models (one definition, in saliency)."""


class SaccadeChooser:
    """Next fixation from a saccade policy: saliency (``aec_nodes.saliency``) x IOR, sampled
    among the pixels the rig can reach (:func:`aec_nodes.saccades.saccade_step`, the step the
    saccade scheduler node takes too).

    Parameters
    ----------
    kind : "random" (uniform target over the reachable image) or a
        :data:`aec_nodes.saliency.KINDS` kind.
    rng : generator for feature subsets and target sampling.
    saliency_config : ``aec_nodes.saliency.SaliencyConfig`` (variant, n_features, ...).
    rig : the rig the targets are for, read at every choice for where a saccade can land:
        a head (``pose``, ``camera.K``, ``config.limits``: the joint limits), a stereo-pair rig
        (``pair``, ``fixation``, ``shift``: where its windows fit) or None / any other rig (no
        restriction, as before). Without it targets beyond the limits are clamped by the rig
        and land elsewhere than the saliency chose.

    Attributes
    ----------
    saccades_, clamps_ : saccades chosen, and how many of them the rig will clamp (a target
        beyond its limits; 0 with a known rig unless nothing was reachable).
    last_map_, last_weights_ : (H, W) the last saliency map and the distribution the target
        was drawn from (Eq. 19 on the reachable pixels).
    last_reachable_ : (H, W) bool, the reachable pixels of the last choice (None: all).
    """

    def __init__(self, kind: str, rng: np.random.Generator, saliency_config: SaliencyConfig | None = None, *,
                 rig: StereoRig | None = None) -> None:
        if kind not in SACCADE_KINDS:
            raise ValueError(f"expected a saccade policy in {SACCADE_KINDS}, got {kind!r}")
        self.kind = kind
        self.rng = rng
        self.config = saliency_config or SaliencyConfig()
        self.saliency = make_saliency(kind, self.config)
        self.ior = InhibitionOfReturn()
        self.rig = rig
        self.saccades_ = 0
        self.clamps_ = 0
        self.last_map_: np.ndarray | None = None
        self.last_weights_: np.ndarray | None = None
        self.last_reachable_: np.ndarray | None = None

    @property
    def needs_images(self) -> bool:
        """Whether :meth:`choose` looks at the images at all (random does not)."""
        return self.kind != "random"

    def reset(self) -> None:
        """New scene: forget the inhibited fixations."""
        self.ior.reset()

    def state_dict(self) -> dict[str, np.ndarray]:
        """What the next choices depend on: the generator, the inhibited fixations and the
        counters (the ``last_*`` diagnostics are not kept)."""
        return {"kind": np.array(self.kind), "rng": rng_state(self.rng),
                "ior": self.ior.state_dict(), "saccades": np.int64(self.saccades_),
                "clamps": np.int64(self.clamps_)}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> SaccadeChooser:
        """Restore :meth:`state_dict` output; rejects a state of another saccade policy."""
        kind = str(np.asarray(state["kind"]))
        if kind != self.kind:
            msg = f"expected a {self.kind!r} saccade chooser's state, got {kind!r}'s"
            raise StateFormatError(msg)
        set_rng_state(self.rng, state["rng"])
        self.ior.load_state_dict(state["ior"])
        self.saccades_ = int(state["saccades"])
        self.clamps_ = int(state["clamps"])
        return self

    def reachable(self, shape: tuple[int, int]) -> np.ndarray | None:
        """(H, W) bool: the pixels of the current left image a saccade of ``rig`` reaches
        without clamping; None without a rig of a known kind."""
        rig = self.rig
        if hasattr(rig, "camera") and hasattr(rig, "pose"):  # sim_head.head.HeadSimulator
            p, lim = rig.pose, rig.config.limits
            return reachable_mask(shape, rig.camera.K, (p.tilt, p.version, p.vergence),
                                  GazeLimits(tilt=lim.tilt, version=lim.version))
        if hasattr(rig, "pair") and hasattr(rig, "fixation"):  # sim_head.stereo_pairs
            # saccade_to_pixel moves the fixation by (u - W // 2, v - H // 2) and clamps it
            # into this box, where both eyes' coarse windows fit at the current shift
            x_lo, x_hi, y_lo, y_hi = rig._fixation_box(rig.pair, rig.shift, rig.shift)
            fx, fy = rig.fixation
            h, w = shape
            return box_mask(shape, (y_lo - fy + h // 2, y_hi - fy + h // 2),
                            (x_lo - fx + w // 2, x_hi - fx + w // 2))
        return None

    def choose(self, left: np.ndarray, right: np.ndarray,
               coarse_bases: np.ndarray) -> tuple[float, float]:
        """Target pixel (u, v) in the current left image; updates the IOR memory.

        Parameters
        ----------
        left, right : (H, W) current eye images (fixation at the centre).
        coarse_bases : (N, 200, 2) the encoder's coarse bases (BAIM response maps).
        """
        h, w = left.shape
        centre = (h // 2, w // 2)
        maps = None
        if self.kind in ("gbaim", "lbaim"):
            subset = feature_subset(coarse_bases.shape[0], self.config.n_features, self.rng)
            maps = response_maps(left, right, coarse_bases[subset], self.config.variant)
        sal = self.saliency(left=left, right=right, maps=maps, fixation=centre, rng=self.rng)
        reach = self.reachable(sal.shape)
        target = saccade_step(sal, self.ior, self.rng, centre=centre, reachable=reach)
        self.saccades_ += 1
        self.clamps_ += bool(reach is not None and not reach[target.row, target.col])
        self.last_map_, self.last_weights_, self.last_reachable_ = sal, target.weights, reach
        return float(target.col), float(target.row)
