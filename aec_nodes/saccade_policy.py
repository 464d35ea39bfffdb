"""The driver's saccade step: saliency x inhibition of return, sampled among reachable pixels.

:class:`SaccadeChooser` wraps the saccade step with a saliency model of
:mod:`aec_nodes.saliency` and the rig's reachable pixels: for the head
:func:`aec_nodes.saccades.head_saccade` (the step the saccade scheduler node takes), for other
rigs :func:`aec_nodes.saccades.saccade_step` on the pixels they reach; numpy only.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aec_nodes.saccades import (
    GazeLimits,
    InhibitionOfReturn,
    box_mask,
    head_saccade,
    reachable_mask,
    saccade_step,
)
from aec_nodes.saliency import (
    BAIM_KINDS,
    KINDS,
    SaliencyConfig,
    feature_subset,
    make_saliency,
    response_maps,
)
from aec_nodes.state import StateFormatError, rng_state, set_rng_state
from aec_nodes.stereo_rig import StereoRig

__all__ = ["SACCADE_KINDS", "SUBSET_STREAM", "TARGET_STREAM", "SaccadeChooser", "SaccadePlan"]

SACCADE_KINDS = KINDS
"""The saccade policies: "random" and the saliency models (one definition, in saliency)."""
SUBSET_STREAM = 1
"""Generator ``[seed, SUBSET_STREAM]`` draws the BAIM feature subsets (the encoder node's)."""
TARGET_STREAM = 3
"""Generator ``[seed, TARGET_STREAM]`` draws the saccade targets (the scheduler node's)."""


class SaccadePlan(NamedTuple):
    """A saccade chosen at a fixation's last frame, applied after that frame's vergence action.

    Attributes
    ----------
    saliency : (H, W) float32, the map of that frame (as it travels on the wire).
    target : (u, v), the pixel (column, row) of that frame's left image; for a head drawn at
        planning, as the saccade scheduler node draws it; None for other rigs, which draw it
        when the plan is applied, among the pixels they reach then.
    gaze : for a head, the (tilt, version) to command, radians, converted at the pose of the
        frame the target was chosen on; None for other rigs, which move to the pixel itself.
    """

    saliency: np.ndarray
    target: tuple[float, float] | None
    gaze: tuple[float, float] | None


class SaccadeChooser:
    """Next fixation from a saccade policy: saliency (``aec_nodes.saliency``) x IOR, sampled
    among the pixels the rig can reach (:func:`aec_nodes.saccades.saccade_step`, the step the
    saccade scheduler node takes too).

    Parameters
    ----------
    kind : "random" (uniform target over the reachable image) or a
        :data:`aec_nodes.saliency.KINDS` kind.
    rng : generator for target sampling (and for the feature subsets unless ``subset_rng``).
    subset_rng : generator for the BAIM feature subsets. :meth:`for_seed` gives both the
        ROS graph's streams, so the driver draws what the nodes draw.
    saliency_config : ``aec_nodes.saliency.SaliencyConfig`` (variant, n_features, ...).
    rig : the rig the targets are for, read at every choice for where a saccade can land:
        a head (``joint_state_pose()``, ``camera.K``, ``config.limits``: the joint limits;
        ``set_gaze`` moves it), a stereo-pair rig (``pair``, ``fixation``, ``shift``: where
        its windows fit; ``saccade_to_pixel``) or None / any other rig (no restriction). Without it targets beyond the limits are clamped by the rig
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
                 rig: StereoRig | None = None, subset_rng: np.random.Generator | None = None) -> None:
        if kind not in SACCADE_KINDS:
            raise ValueError(f"expected a saccade policy in {SACCADE_KINDS}, got {kind!r}")
        self.kind = kind
        self.rng = rng
        self.subset_rng = rng if subset_rng is None else subset_rng
        self.config = saliency_config or SaliencyConfig()
        self.saliency = make_saliency(kind, self.config)
        self.ior = InhibitionOfReturn()
        self.rig = rig
        self.saccades_ = 0
        self.clamps_ = 0
        self.last_map_: np.ndarray | None = None
        self.last_weights_: np.ndarray | None = None
        self.last_reachable_: np.ndarray | None = None

    @classmethod
    def for_seed(cls, kind: str, seed: int, saliency_config: SaliencyConfig | None = None, *,
                 rig: StereoRig | None = None) -> SaccadeChooser:
        """A chooser drawing from the streams of the graph's nodes for ``seed``: the targets
        from ``[seed, TARGET_STREAM]`` (the scheduler's), the subsets from
        ``[seed, SUBSET_STREAM]`` (the encoder's)."""
        return cls(kind, np.random.default_rng([seed, TARGET_STREAM]), saliency_config, rig=rig,
                   subset_rng=np.random.default_rng([seed, SUBSET_STREAM]))

    def reset(self) -> None:
        """New scene: forget the inhibited fixations."""
        self.ior.reset()

    def state_dict(self) -> dict[str, np.ndarray]:
        """What the next choices depend on: the generator, the inhibited fixations and the
        counters (the ``last_*`` diagnostics are not kept)."""
        return {"kind": np.array(self.kind), "rng": rng_state(self.rng),
                "subset_rng": rng_state(self.subset_rng),
                "ior": self.ior.state_dict(), "saccades": np.int64(self.saccades_),
                "clamps": np.int64(self.clamps_)}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> SaccadeChooser:
        """Restore :meth:`state_dict` output; rejects a state of another saccade policy."""
        kind = str(np.asarray(state["kind"]))
        if kind != self.kind:
            msg = f"expected a {self.kind!r} saccade chooser's state, got {kind!r}'s"
            raise StateFormatError(msg)
        set_rng_state(self.rng, state["rng"])
        if self.subset_rng is not self.rng:
            if "subset_rng" not in state:
                raise StateFormatError("expected the feature subsets' generator ('subset_rng') "
                                       "in the saccade chooser's state")
            set_rng_state(self.subset_rng, state["subset_rng"])
        self.ior.load_state_dict(state["ior"])
        self.saccades_ = int(state["saccades"])
        self.clamps_ = int(state["clamps"])
        return self

    def reachable(self, shape: tuple[int, int]) -> np.ndarray | None:
        """(H, W) bool: the pixels of the current left image a saccade of ``rig`` reaches
        without clamping; None without a rig of a known kind."""
        rig = self.rig
        if _is_head(rig):
            return reachable_mask(shape, rig.camera.K, *_head_pose_limits(rig))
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
        """Target pixel (u, v) in the current left image, drawn now; updates the IOR memory
        (:meth:`plan` and, for a rig other than the head, the draw of :meth:`apply`, without
        moving the rig)."""
        plan = self.plan(left, right, coarse_bases)
        return plan.target if plan.target is not None else self._draw(plan.saliency)

    def plan(self, left: np.ndarray, right: np.ndarray, coarse_bases: np.ndarray) -> SaccadePlan:
        """The saccade from the current view; updates the generators (and, for the head, which
        draws its target now, the IOR memory).

        Taken at a fixation's last frame, from its images and the bases that frame is encoded
        with (before its update), and applied (:meth:`apply`) after its vergence action: the
        order of the ROS graph, whose encoder sends the response maps before it learns, whose
        scheduler converts the target at that frame's pose and whose head applies the gaze and
        the vergence action together.

        Parameters
        ----------
        left, right : (H, W) current eye images (fixation at the centre).
        coarse_bases : (N, 200, 2) the encoder's coarse bases (BAIM response maps).
        """
        h, w = left.shape
        maps = None
        if self.kind in BAIM_KINDS:
            subset = feature_subset(coarse_bases.shape[0], self.config.n_features,
                                    self.subset_rng)
            maps = response_maps(left, right, coarse_bases[subset], self.config.variant)
        # float32, as the saliency map travels on the wire (32FC1); LBAIM's local window is
        # around the image centre, as the saliency node's
        sal = np.asarray(self.saliency(left=left, right=right, maps=maps, fixation=(h // 2, w // 2)),
                         dtype=np.float32)
        if not _is_head(self.rig):
            self.last_map_ = sal
            return SaccadePlan(sal, None, None)
        s = head_saccade(sal, self.ior, self.rng, self.rig.camera.K, *_head_pose_limits(self.rig))
        self._count(sal, s.weights, s.reachable, s.clamped)
        return SaccadePlan(sal, (float(s.col), float(s.row)), (s.tilt, s.version))

    def _draw(self, sal: np.ndarray) -> tuple[float, float]:
        """A target from ``sal`` among the pixels the (non-head) rig reaches now."""
        h, w = sal.shape
        reach = self.reachable(sal.shape)
        target = saccade_step(sal, self.ior, self.rng, centre=(h // 2, w // 2), reachable=reach)
        self._count(sal, target.weights, reach,
                    reach is not None and not reach[target.row, target.col])
        return float(target.col), float(target.row)

    def _count(self, sal: np.ndarray, weights: np.ndarray, reach: np.ndarray | None,
               clamped: bool) -> None:
        self.saccades_ += 1
        self.clamps_ += bool(clamped)
        self.last_map_, self.last_weights_, self.last_reachable_ = sal, weights, reach

    def skip(self, n_bases: int) -> None:
        """A fixation's last frame without a saccade (a scene change follows): the encoder node
        still draws that frame's feature subset, so the driver draws it too."""
        if self.kind in BAIM_KINDS:
            feature_subset(n_bases, self.config.n_features, self.subset_rng)

    def apply(self, plan: SaccadePlan) -> None:
        """Move the rig's eyes as ``plan`` says: the head to its gaze (vergence kept), another
        rig to a target drawn now from the plan's map, among the pixels it reaches after the
        vergence action (a stereo-pair rig's windows must fit at its new shift)."""
        if plan.gaze is not None:
            self.rig.set_gaze(*plan.gaze)
            return
        target = plan.target if plan.target is not None else self._draw(plan.saliency)
        self.rig.saccade_to_pixel(*target)


def _head_pose_limits(rig: object) -> tuple[tuple[float, float, float], GazeLimits]:
    """The head's pose as its joint state reports it (what the scheduler node sees) and its
    gaze limits."""
    p, lim = rig.joint_state_pose(), rig.config.limits
    return (p.tilt, p.version, p.vergence), GazeLimits(tilt=lim.tilt, version=lim.version)


def _is_head(rig: object) -> bool:
    """A ``sim_head.head.HeadSimulator`` (or a wrapper of one)."""
    return all(hasattr(rig, a) for a in ("camera", "joint_state_pose", "set_gaze", "config"))
