"""In-process training driver (no ROS): the paper's schedule over any ``StereoRig``.

Schedule (paper, Methods): fixations of ``frames_per_fixation`` (10) frames; a vergence action
every frame; between fixations a saccade chosen by a pluggable saccade policy (vergence is kept
across saccades); a new scene every ``fixations_per_scene`` (30) fixations; Fig. 5 evaluation at
equally spaced checkpoints (frame 0 = untrained included). The per-frame work is
:meth:`aec_nodes.agent.AecAgent.step` and the per-saccade work :meth:`SaccadeChooser.choose`;
the ROS nodes call the same functions (encoder, vergence, saliency + scheduler nodes), so this
driver is the reference the graph is measured against.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TextIO

import numpy as np

from aec_nodes.agent import AecAgent, AgentConfig
from aec_nodes.vergence_eval import EVAL_SEED, VergenceEvaluation, evaluate_vergence

__all__ = [
    "SACCADE_KINDS",
    "TrainingConfig",
    "SaccadeChooser",
    "Checkpoint",
    "FrameRecord",
    "Trainer",
    "make_rig",
]

SACCADE_KINDS = ("random", "itti", "aim", "gbaim", "lbaim")
# The generated pairs' true disparities are 14 px (background, 2.5 m) to ~70 px (planes at
# 0.5 m); the Fig. 5 test starts +-20 px from them. A margin of ~20 px on either side, like
# the head's range, keeps an untrained policy near inputs that carry a disparity signal.
PAIRS_SHIFT_LIMITS = (-8, 90)
# The scenes' depths (0.4-2 m) need 1.95-9.7 deg of vergence and the Fig. 5 test starts at
# 0-10 deg. The iCub joint allows 0-50 deg, but an untrained policy random-walks ~1.6 deg per
# frame and within 1000 frames spent 85 % of them beyond 8 deg of error, past the coarse
# scale's capture range (~6 deg), where no input carries a disparity signal (measured). The
# learning rigs therefore verge within this range (an eye "near point" of 0.24 m).
HEAD_VERGENCE_LIMITS_DEG = (0.0, 16.0)


@dataclass(frozen=True)
class TrainingConfig:
    """The run's schedule.

    Attributes
    ----------
    frames : training frames in total.
    frames_per_fixation, fixations_per_scene : the paper's 10 and 30.
    n_checkpoints : evaluations at ``frames * k / n_checkpoints``, k = 0..n_checkpoints.
    eval_conditions : evaluate an evenly spaced subset of this many test conditions at
        intermediate checkpoints (None = the full protocol); the last checkpoint uses
        ``final_eval_conditions``.
    final_eval_conditions : conditions at the last checkpoint (None = full protocol).
    eval_seed : seed of the test conditions (identical at every checkpoint).
    eval_draws : draws of the test set per evaluation (``evaluate_vergence(draws=...)``; head:
        that many held-out textures for every depth and initial vergence).
    progress_every : frames between progress lines (0 = none).
    reset_on_scene : at a scene change call ``rig.reset()`` (new scene *and* a fresh initial
        vergence: pairs +-20 px retinal disparity, head the default pose) instead of
        ``rig.randomize_scene`` (vergence kept). The paper keeps vergence across saccades and
        says nothing about scene changes; resetting bounds the time an untrained policy spends
        at a vergence limit, where the input carries no disparity signal.
    fresh_disparity : None (the paper: vergence kept across saccades) or a (low, high) range in
        rig units: after every saccade the vergence is set, from the ground truth, so that the
        vergence error is uniform in that range (as the paper's Figs. 8-9 set the input
        disparities for feature learning). A diagnostic of the training distribution: it
        separates "which errors the learner sees" from "what the scenes look like".
    """

    frames: int = 100_000
    frames_per_fixation: int = 10
    fixations_per_scene: int = 30
    n_checkpoints: int = 10
    eval_conditions: int | None = 200
    final_eval_conditions: int | None = None
    eval_seed: int = EVAL_SEED
    eval_draws: int = 1
    progress_every: int = 5000
    reset_on_scene: bool = False
    fresh_disparity: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("frames", "frames_per_fixation", "fixations_per_scene", "n_checkpoints",
                     "eval_draws"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"The {name!r} parameter of TrainingConfig must be an int >= 1. Got {v}.")
        if self.progress_every < 0:
            raise ValueError(f"expected progress_every >= 0, got {self.progress_every}")
        if self.fresh_disparity is not None:
            lo, hi = self.fresh_disparity
            if not lo <= hi:
                msg = f"expected fresh_disparity (low, high) with low <= high, got {self.fresh_disparity}"
                raise ValueError(msg)

    def checkpoint_frames(self) -> list[int]:
        """Frames at which to evaluate (0 and ``frames`` included), equally spaced."""
        return sorted({round(self.frames * k / self.n_checkpoints)
                       for k in range(self.n_checkpoints + 1)})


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

    def __init__(self, kind: str, rng: np.random.Generator, saliency_config: Any = None, *,
                 rig: Any = None) -> None:
        if kind not in SACCADE_KINDS:
            raise ValueError(f"expected a saccade policy in {SACCADE_KINDS}, got {kind!r}")
        from aec_nodes.saccades import InhibitionOfReturn
        from aec_nodes.saliency import SaliencyConfig, make_saliency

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

    def reachable(self, shape: tuple[int, int]) -> np.ndarray | None:
        """(H, W) bool: the pixels of the current left image a saccade of ``rig`` reaches
        without clamping; None without a rig of a known kind."""
        from aec_nodes.saccades import GazeLimits, box_mask, reachable_mask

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
        from aec_nodes.saccades import saccade_step
        from aec_nodes.saliency import feature_subset, response_maps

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


class FrameRecord:
    """One training frame, for logs and curves (slots to stay cheap)."""

    __slots__ = ("frame", "reward", "action", "new_fixation")

    def __init__(self, frame: int, reward: float, action: int, new_fixation: bool) -> None:
        self.frame = frame
        self.reward = reward
        self.action = action
        self.new_fixation = new_fixation


@dataclass(frozen=True)
class Checkpoint:
    """A Fig. 5 evaluation during training."""

    frame: int
    rmse: float
    evaluation: VergenceEvaluation
    seconds: float


@dataclass
class Trainer:
    """Drives ``agent`` on ``rig`` with the paper's schedule.

    Parameters
    ----------
    rig : a ``StereoRig``.
    agent : the learner (``AecAgent``).
    config : TrainingConfig.
    saccades : SaccadeChooser (default: random saccades, seeded from ``seed``).
    seed : seeds the saccade chooser when it is created here, and the ``fresh_disparity`` draws.
    log : stream for progress lines (None = silent).
    """

    rig: Any
    agent: AecAgent
    config: TrainingConfig = field(default_factory=TrainingConfig)
    saccades: SaccadeChooser | None = None
    seed: int = 0
    log: TextIO | None = sys.stdout
    frame_: int = field(default=0, init=False)
    checkpoints_: list[Checkpoint] = field(default_factory=list, init=False)
    fixation_errors_: list[tuple[int, float]] = field(default_factory=list, init=False)
    _start_fixation: bool = field(default=True, init=False, repr=False)
    _image_shape: tuple[int, int] = field(default=(240, 320), init=False, repr=False)

    def __post_init__(self) -> None:
        if self.saccades is None:
            self.saccades = SaccadeChooser("random", np.random.default_rng([self.seed, 1]),
                                           rig=self.rig)
        self._disparity_rng = np.random.default_rng([self.seed, 2])
        self._actions = np.asarray(self.rig.vergence_actions, dtype=np.float64)
        if self._actions.shape != (self.agent.config.nac.n_actions,):
            msg = (f"expected the rig to offer {self.agent.config.nac.n_actions} vergence actions, "
                   f"got {len(self._actions)}")
            raise ValueError(msg)

    # --- the per-event step functions -------------------------------------------------------
    def between_fixations(self) -> None:
        """Scene change or saccade before the fixation that starts at ``frame_``."""
        fixation = self.frame_ // self.config.frames_per_fixation
        if fixation % self.config.fixations_per_scene == 0:
            if self.config.reset_on_scene:
                self.rig.reset()
            else:
                self.rig.randomize_scene("train")
            self.saccades.reset()
            return
        if self.saccades.needs_images:
            left, right = self.rig.render()
        else:
            h, w = self._image_shape
            left = right = np.zeros((h, w), np.uint8)
        u, v = self.saccades.choose(left, right, self.agent.encoder.coarse_bases)
        self.rig.saccade_to_pixel(u, v)
        if self.config.fresh_disparity is not None:
            wanted = self._disparity_rng.uniform(*self.config.fresh_disparity)
            self.rig.apply_vergence_delta(wanted - self.rig.vergence_error())

    def frame_step(self) -> FrameRecord:
        """One frame: (saccade/scene change at a fixation start,) render, learn, act."""
        fpf = self.config.frames_per_fixation
        new_fixation = self._start_fixation or self.frame_ % fpf == 0
        if new_fixation and not self._start_fixation:
            self.between_fixations()
        self._start_fixation = False
        left, right = self.rig.render()
        self._image_shape = left.shape
        action, res = self.agent.step(left, right, new_fixation=new_fixation)
        self.rig.apply_vergence_delta(float(self._actions[action]))
        rec = FrameRecord(self.frame_, res.reward, action, new_fixation)
        self.frame_ += 1
        if self.frame_ % fpf == 0:
            self.fixation_errors_.append((self.frame_, float(self.rig.vergence_error())))
        return rec

    def evaluate(self, max_conditions: int | None) -> Checkpoint:
        """Fig. 5 test now; the rig gets a fresh training scene and fixation afterwards."""
        t0 = time.perf_counter()
        ev = evaluate_vergence(self.agent, self.rig, np.random.default_rng(self.config.eval_seed),
                               max_conditions=max_conditions, draws=self.config.eval_draws)
        self.rig.randomize_scene("train")
        self.saccades.reset()
        self._start_fixation = True
        cp = Checkpoint(self.frame_, ev.rmse, ev, time.perf_counter() - t0)
        self.checkpoints_.append(cp)
        return cp

    # --- the loop ----------------------------------------------------------------------------
    def run(self, on_checkpoint: Callable[[Checkpoint], None] | None = None) -> list[Checkpoint]:
        """Train ``config.frames`` frames from ``frame_``, evaluating at the checkpoints."""
        cfg = self.config
        marks = [f for f in cfg.checkpoint_frames() if f >= self.frame_]
        t0 = time.perf_counter()
        f0 = self.frame_
        rewards: list[float] = []
        for mark in marks:
            while self.frame_ < mark:
                rewards.append(self.frame_step().reward)
                if cfg.progress_every and self.frame_ % cfg.progress_every == 0:
                    self._progress(t0, f0, rewards)
                    rewards = []
            last = mark == cfg.frames
            cp = self.evaluate(cfg.final_eval_conditions if last else cfg.eval_conditions)
            if self.log is not None:
                print(f"checkpoint frame {cp.frame}: rmse {cp.rmse:.3f} {self.rig.vergence_unit} "
                      f"({len(cp.evaluation.final_errors)} conditions, {cp.seconds:.1f} s)",
                      file=self.log, flush=True)
            if on_checkpoint is not None:
                on_checkpoint(cp)
        return self.checkpoints_

    def _progress(self, t0: float, f0: int, rewards: list[float]) -> None:
        if self.log is None:
            return
        fps = (self.frame_ - f0) / max(time.perf_counter() - t0, 1e-9)
        recent = [e for _, e in self.fixation_errors_[-100:]]
        train_rmse = math.sqrt(float(np.mean(np.square(recent)))) if recent else float("nan")
        last = self.checkpoints_[-1].rmse if self.checkpoints_ else float("nan")
        print(f"frames {self.frame_} fps {fps:.0f} reward {np.mean(rewards):.4f} "
              f"train_rmse_100fix {train_rmse:.3f} last_rmse {last:.3f}",
              file=self.log, flush=True)


def make_rig(env: str, seed: int = 0, *, world: str | None = None,
             test_max_disparity_spread: float | None = None, **kwargs: Any) -> Any:
    """A ``StereoRig`` by name: "head" (``sim_head.head.HeadSimulator``), "pairs"
    (``StereoPairSimulator`` over rendered Tsukuba-like pairs) or "synthetic"
    (:class:`aec_nodes.bench_learning.SyntheticPlaneRig`, no simulator needed).

    ``world`` (head and pairs): a world of ``sim_head.worlds`` (e.g. "head_natural"), whose
    keywords are added to ``kwargs`` (a keyword of both is an error); None = the rig's
    defaults, which are the control worlds. ``test_max_disparity_spread`` (pairs only): test
    fixations only where the fixated surface fills the fine window
    (``StereoPairConfig.test_max_disparity_spread``); None = the paper's protocol. ``kwargs`` go
    to the rig (synthetic), the pair source (pairs) or ``HeadConfig``.
    """
    if test_max_disparity_spread is not None and env != "pairs":
        raise ValueError(f"expected test_max_disparity_spread only for env 'pairs', got env {env!r}")
    if world is not None:
        from sim_head.worlds import get_world

        world_kwargs = get_world(world, env).rig_kwargs()
        both = sorted(set(world_kwargs) & set(kwargs))
        if both:
            raise ValueError(f"expected either world {world!r} or the keywords {both}, got both")
        kwargs = {**world_kwargs, **kwargs}
    if env == "synthetic":
        from aec_nodes.bench_learning import SyntheticPlaneRig

        return SyntheticPlaneRig(seed=seed, **kwargs)
    if env == "pairs":
        from sim_head.pairs_dataset import TsukubaLikePairs
        from sim_head.stereo_pairs import StereoPairConfig, StereoPairSimulator

        # A vergence range like the head's (PAIRS_SHIFT_LIMITS): with the rig's wide default a
        # random initial policy spends most frames with the right window off the pair, where no
        # input carries a disparity signal.
        rig_cfg = StereoPairConfig(shift_limits=PAIRS_SHIFT_LIMITS,
                                   test_max_disparity_spread=test_max_disparity_spread)
        return StereoPairSimulator(TsukubaLikePairs(seed=seed, **kwargs), rig_cfg, seed=seed)
    if env == "head":
        from sim_head.head import HeadConfig, HeadSimulator
        from sim_head.kinematics import JointLimits

        if "limits" not in kwargs:
            lo, hi = (math.radians(v) for v in HEAD_VERGENCE_LIMITS_DEG)
            kwargs["limits"] = JointLimits(vergence=(lo, hi))
        return HeadSimulator(HeadConfig(**kwargs), seed=seed)
    raise ValueError(f"expected env 'head', 'pairs' or 'synthetic', got {env!r}")


def default_agent(seed: int = 0, **config: Any) -> AecAgent:
    """An ``AecAgent`` with ``AgentConfig(**config)``."""
    return AecAgent(AgentConfig(**config), seed=seed)
