"""In-process training driver (no ROS): the paper's schedule over any ``StereoRig``.

Schedule (paper, Methods): fixations of ``frames_per_fixation`` (10) frames; a vergence action
every frame; between fixations a saccade chosen by a pluggable saccade policy (vergence is kept
across saccades); a new scene every ``fixations_per_scene`` (30) fixations; Fig. 5 evaluation at
equally spaced checkpoints (frame 0 = untrained included). The per-frame work is
:meth:`aec_nodes.agent.AecAgent.step` and the per-saccade work :meth:`SaccadeChooser.plan`;
the ROS nodes call the same functions (encoder, vergence, saliency + scheduler nodes) in the
same order and from the same generators, so a lock-step graph run and this driver's run of one
seed learn the same numbers (``tests/test_runner_alignment.py``): the saccade is chosen at a
fixation's last frame, from its images and the bases before its update, and applied with its
vergence action.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TextIO

import numpy as np

from aec_nodes.agent import AecAgent, AgentConfig, vergence_kwargs
from aec_nodes.saccade_policy import SaccadeChooser, SaccadePlan
from aec_nodes.state import rng_state, set_rng_state
from aec_nodes.stereo_rig import StereoRig
from aec_nodes.vergence_eval import EVAL_SEED, VergenceEvaluation, evaluate_vergence

__all__ = [
    "TrainingConfig",
    "SaccadeChooser",
    "Checkpoint",
    "FrameRecord",
    "Trainer",
    "default_agent",
]

# The driver's own generators [seed, stream] (the saccade chooser's are SUBSET_STREAM = 1 and
# TARGET_STREAM = 3, aec_nodes.saccade_policy).
DISPARITY_STREAM = 2
KICK_STREAM = 4
VERGENCE_START_STREAM = 5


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
    eval_draws : draws of the test set per evaluation (``evaluate_vergence(draws=...)``; the
        head's default test draws nothing, so more only repeat it).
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
    vergence_start : None (the paper: vergence kept across saccades) or (share, low, high):
        after that share of the saccades the head's vergence angle is set uniform in
        [low, high] deg (the Fig. 5 test starts from 0-10 deg), without the ground truth, as
        the active-efficient-coding labs' simulators draw a fresh vergence per stimulus. So
        training also starts fixations at the joint's lower limit, where the test's
        (0.5 m, 0 deg) condition starts. Head only (the rig needs a ``pose``).
    vergence_kick : None (the paper) or (share, amplitude): after that share of the saccades
        the vergence is moved by a change drawn uniform in [-amplitude, amplitude] rig units
        (deg or px; the joint limits apply), without the ground truth. Once vergence works a
        saccade leaves errors that are mostly small, and large ones mostly of one sign
        (over-convergence after a saccade from a near surface to the background); the kick
        gives both signs of large errors equal weight, and at the lower limit it leaves the eyes
        there, where the Fig. 5 test's (0.5 m, 0 deg) condition starts.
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
    vergence_start: tuple[float, float, float] | None = None
    vergence_kick: tuple[float, float] | None = None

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
        if self.vergence_start is not None:
            share, lo, hi = self.vergence_start
            if not (0.0 < share <= 1.0 and lo <= hi):
                msg = ("The 'vergence_start' parameter of TrainingConfig must be (share, low, "
                       f"high) with 0 < share <= 1 and low <= high. Got {self.vergence_start}.")
                raise ValueError(msg)
        if self.vergence_kick is not None:
            share, amplitude = self.vergence_kick
            if not (0.0 < share <= 1.0 and amplitude > 0):
                msg = ("The 'vergence_kick' parameter of TrainingConfig must be (share, "
                       f"amplitude) with 0 < share <= 1 and amplitude > 0. Got {self.vergence_kick}.")
                raise ValueError(msg)

    def checkpoint_frames(self) -> list[int]:
        """Frames at which to evaluate (0 and ``frames`` included), equally spaced."""
        return sorted({round(self.frames * k / self.n_checkpoints)
                       for k in range(self.n_checkpoints + 1)})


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


def _conditions_entry(cp: Checkpoint, before: Checkpoint | None) -> dict[str, np.ndarray]:
    """A checkpoint's set-up conditions for :meth:`Trainer.state_dict`, as UTF-8 JSON bytes,
    or nothing when they are those of the checkpoint before (every test of a run is usually
    the same set-ups)."""
    conditions = cp.evaluation.conditions
    if before is not None and conditions == before.evaluation.conditions:
        return {}
    text = json.dumps(list(conditions), default=_plain)
    return {"conditions": np.frombuffer(text.encode(), np.uint8)}


def _plain(value: Any) -> Any:
    """A numpy scalar in a set-up's condition as the Python number it holds."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"expected numbers and strings in a test set-up's condition, got {value!r}")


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
    eval_rig : a second rig of the same construction for the Fig. 5 tests (None = test on
        ``rig``, which then gets a fresh training scene and fixation afterwards). With it a
        checkpoint leaves the training run untouched: the same frames are learned with and
        without checkpoints, as in the ROS graph, whose checkpoints are tested offline.
    """

    rig: StereoRig
    agent: AecAgent
    config: TrainingConfig = field(default_factory=TrainingConfig)
    saccades: SaccadeChooser | None = None
    seed: int = 0
    log: TextIO | None = sys.stdout
    eval_rig: StereoRig | None = None
    frame_: int = field(default=0, init=False)
    checkpoints_: list[Checkpoint] = field(default_factory=list, init=False)
    fixation_errors_: list[tuple[int, float]] = field(default_factory=list, init=False)
    _start_fixation: bool = field(default=True, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.saccades is None:
            self.saccades = SaccadeChooser.for_seed("random", self.seed, rig=self.rig)
        self._disparity_rng = np.random.default_rng([self.seed, DISPARITY_STREAM])
        self._vergence_rng = np.random.default_rng([self.seed, VERGENCE_START_STREAM])
        self._kick_rng = np.random.default_rng([self.seed, KICK_STREAM])
        if self.config.vergence_start is not None and not hasattr(self.rig, "pose"):
            raise ValueError("expected a head rig (with a pose) for TrainingConfig.vergence_start")
        self._actions = np.asarray(self.rig.vergence_actions, dtype=np.float64)
        if self._actions.shape != (self.agent.config.nac.n_actions,):
            msg = (f"expected the rig to offer {self.agent.config.nac.n_actions} vergence actions, "
                   f"got {len(self._actions)}")
            raise ValueError(msg)

    # --- the per-event step functions -------------------------------------------------------
    def _scene_change_at(self, frame: int) -> bool:
        """Whether the fixation starting at ``frame`` starts in a new scene (not a saccade)."""
        fixation = frame // self.config.frames_per_fixation
        return fixation % self.config.fixations_per_scene == 0

    def between_fixations(self) -> None:
        """Before the fixation that starts at ``frame_``: the scene change, or after the
        saccade (taken at the end of the last frame, :meth:`plan_saccade`) the options that
        set the vergence."""
        if self._scene_change_at(self.frame_):
            if self.config.reset_on_scene:
                self.rig.reset()
            else:
                self.rig.randomize_scene("train")
            self.saccades.reset()
            return
        if self.config.fresh_disparity is not None:
            wanted = self._disparity_rng.uniform(*self.config.fresh_disparity)
            self.rig.apply_vergence_delta(wanted - self.rig.vergence_error())
        if self.config.vergence_start is not None:
            share, lo, hi = self.config.vergence_start
            if self._vergence_rng.random() < share:
                angle = self._vergence_rng.uniform(lo, hi)
                self.rig.apply_vergence_delta(angle - self.rig.vergence())
        if self.config.vergence_kick is not None:
            share, amplitude = self.config.vergence_kick
            if self._kick_rng.random() < share:
                self.rig.apply_vergence_delta(self._kick_rng.uniform(-amplitude, amplitude))

    def begin_frame(self) -> bool:
        """The start of frame ``frame_`` (a scene change at a fixation start); returns whether
        a fixation starts."""
        new_fixation = self._start_fixation or self.frame_ % self.config.frames_per_fixation == 0
        if new_fixation and not self._start_fixation:
            self.between_fixations()
        self._start_fixation = False
        return new_fixation

    def plan_saccade(self, left: np.ndarray, right: np.ndarray) -> SaccadePlan | None:
        """At a fixation's last frame, the saccade that ends it (None on other frames and before
        a scene change), from this frame's images and the bases it is encoded with: call it
        before the frame learns. The graph's encoder sends its response maps then, and its
        scheduler converts the target at this frame's pose."""
        after = self.frame_ + 1
        if after % self.config.frames_per_fixation:
            return None
        if self._scene_change_at(after):
            self.saccades.skip(self.agent.encoder.coarse_bases.shape[0])
            return None
        return self.saccades.plan(left, right, self.agent.encoder.coarse_bases)

    def frame_step(self) -> FrameRecord:
        """One frame: (a scene change at a fixation start,) render, (choose the saccade at a
        fixation's last frame,) learn, act (the vergence action, then the saccade)."""
        new_fixation = self.begin_frame()
        left, right = self.rig.render()
        plan = self.plan_saccade(left, right)
        action, res = self.agent.step(left, right, new_fixation=new_fixation,
                                      **vergence_kwargs(self.agent, self.rig))
        return self._act(action, res.reward, new_fixation, plan)

    def _act(self, action: int, reward: float, new_fixation: bool,
             plan: SaccadePlan | None = None) -> FrameRecord:
        """The end of a frame: apply the chosen vergence action, count the frame (at a
        fixation's end noting its vergence error), then the saccade (the head node applies
        the action and the gaze together)."""
        self.rig.apply_vergence_delta(float(self._actions[action]))
        rec = FrameRecord(self.frame_, reward, action, new_fixation)
        self.frame_ += 1
        if self.frame_ % self.config.frames_per_fixation == 0:
            self.fixation_errors_.append((self.frame_, float(self.rig.vergence_error())))
        if plan is not None:
            self.saccades.apply(plan)
        return rec

    def evaluate(self, max_conditions: int | None) -> Checkpoint:
        """Fig. 5 test now, on ``eval_rig`` (training goes on as if untested) or else on the
        training rig, which then gets a fresh training scene and fixation."""
        t0 = time.perf_counter()
        rig = self.rig if self.eval_rig is None else self.eval_rig
        ev = evaluate_vergence(self.agent, rig, np.random.default_rng(self.config.eval_seed),
                               max_conditions=max_conditions, draws=self.config.eval_draws)
        if self.eval_rig is None:
            self.rig.randomize_scene("train")
            self.saccades.reset()
            self._start_fixation = True
        cp = Checkpoint(self.frame_, ev.rmse, ev, time.perf_counter() - t0)
        self.checkpoints_.append(cp)
        return cp

    # --- state ---------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The driver's own state, to continue a run exactly: the frame counter, the fixation
        bookkeeping, the generators, the checkpoints so far (each evaluation's errors) and the
        saccade chooser's state. The agent and the rigs keep theirs (``agent.state_dict()``,
        ``rig.get_state()``)."""
        frames, errors = zip(*self.fixation_errors_) if self.fixation_errors_ else ((), ())
        return {
            "frame": np.int64(self.frame_),
            "start_fixation": np.bool_(self._start_fixation),
            "disparity_rng": rng_state(self._disparity_rng),
            "vergence_rng": rng_state(self._vergence_rng),
            "kick_rng": rng_state(self._kick_rng),
            "fixation_frames": np.asarray(frames, np.int64),
            "fixation_errors": np.asarray(errors, np.float64),
            "checkpoints": {str(i): {"frame": np.int64(cp.frame), "rmse": np.float64(cp.rmse),
                                     "seconds": np.float64(cp.seconds),
                                     "initial_errors": cp.evaluation.initial_errors,
                                     "final_errors": cp.evaluation.final_errors,
                                     "unit": np.array(cp.evaluation.unit),
                                     **_conditions_entry(cp, self.checkpoints_[i - 1] if i else None)}
                            for i, cp in enumerate(self.checkpoints_)},
            "saccades": self.saccades.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> Trainer:
        """Restore :meth:`state_dict` output into a trainer built like the saved one."""
        self.frame_ = int(state["frame"])
        self._start_fixation = bool(state["start_fixation"])
        set_rng_state(self._disparity_rng, state["disparity_rng"])
        set_rng_state(self._vergence_rng, state["vergence_rng"])
        set_rng_state(self._kick_rng, state["kick_rng"])
        self.fixation_errors_ = [(int(f), float(e)) for f, e in
                                 zip(state["fixation_frames"], state["fixation_errors"])]
        saved = state.get("checkpoints", {})  # no entries when saved before any checkpoint
        self.checkpoints_ = []
        conditions: tuple[dict[str, Any], ...] = ()
        for i in range(len(saved)):
            c = saved[str(i)]
            # stored where they differ from the checkpoint before; a snapshot saved before
            # set-ups carried their conditions has none
            if "conditions" in c:
                conditions = tuple(json.loads(bytes(np.asarray(c["conditions"], np.uint8))))
            elif len(conditions) != len(c["final_errors"]):
                conditions = ()
            ev = VergenceEvaluation(float(c["rmse"]), np.asarray(c["initial_errors"]),
                                    np.asarray(c["final_errors"]), str(c["unit"]), conditions)
            self.checkpoints_.append(Checkpoint(int(c["frame"]), ev.rmse, ev, float(c["seconds"])))
        self.saccades.load_state_dict(state["saccades"])
        return self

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


def add_option_flags(parser: Any) -> None:
    """The options of the driver and the agent that ``bench_learning`` and ``inprocess_run``
    both take, as command-line flags of ``parser`` (an ``argparse.ArgumentParser``); each is
    None unless given, so the config's default applies."""
    parser.add_argument("--vergence-start", type=float, nargs=3, metavar=("SHARE", "LOW", "HIGH"),
                        help="head: after SHARE of the saccades set the vergence uniform in "
                             "[LOW, HIGH] deg (TrainingConfig.vergence_start; the paper keeps it)")
    parser.add_argument("--vergence-kick", type=float, nargs=2, metavar=("SHARE", "AMPLITUDE"),
                        help="after SHARE of the saccades change the vergence by up to "
                             "+-AMPLITUDE rig units (TrainingConfig.vergence_kick; the paper "
                             "keeps it)")
    parser.add_argument("--wide-scale", type=int, default=None, metavar="FACTOR",
                        help="a fourth, wide vergence scale down-sampled by FACTOR (even; "
                             "AgentConfig.wide_scale, default 12; 0 = the paper's three scales)")
    parser.add_argument("--vergence-code", type=int, default=None, metavar="K",
                        help="a population code of the current vergence (K tuning curves over "
                             "the rig's vergence range) in the policy's input "
                             "(AgentConfig.vergence_code; default 9; 0 = the paper's input)")
    parser.add_argument("--greedy-average-share", type=float, default=None, metavar="SHARE",
                        help="greedy (test) actions from a growing average of the policy "
                             "weights, an EMA whose time constant is SHARE x the updates so far "
                             "(NacConfig."
                             "greedy_average_share, default 0.5; 0 = the current weights, the "
                             "paper; training is the same either way)")
    parser.add_argument("--weight-decay", type=float, default=None, metavar="DECAY",
                        help="NAC actor weight decay, a fraction of the actor rate (NacConfig."
                             "weight_decay, default 0.01); the policy weights settle near the "
                             "natural-gradient estimate w / decay, so it sets how sharp the "
                             "policy gets and how long it remembers")
    parser.add_argument("--wide-rate-gain", type=float, default=None, metavar="GAIN",
                        help="the wide GASSOM's learning rates times GAIN "
                             "(AgentConfig.wide_rate_gain; default: 100/9, the patch-count "
                             "ratio; 1 = as the paper's scales)")


def default_agent(seed: int = 0, **config: Any) -> AecAgent:
    """An ``AecAgent`` with ``AgentConfig(**config)``."""
    return AecAgent(AgentConfig(**config), seed=seed)
