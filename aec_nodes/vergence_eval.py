"""The paper's vergence test (Fig. 5): greedy policy from fixed initial conditions, RMSE.

Every set-up of ``rig.test_conditions(rng)`` (head: frontoparallel test plane at 0.5-2 m with a
held-out texture and an initial vergence error; pairs: a test fixation at an initial retinal
disparity) is followed by ``iterations`` greedy vergence steps; the RMSE of the remaining
vergence errors (rig units: deg or px) is the score. The agent runs in evaluation mode
(``learn=False``): bases, scaler, policy weights, counters and generators stay untouched, so
evaluating during training does not change the training run.

:func:`reward_optimum` asks the converse question, with the ground truth: at each test input,
which vergence error does the reward itself (-E_avg, Eq. 10, under the given bases) prefer? Its
RMSE is the score of a policy that always ended at the reward's best point of the sweep.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from aec_nodes.agent import vergence_kwargs
from aec_nodes.stereo_rig import StereoRig

__all__ = ["EVAL_SEED", "EVALUATIONS_CSV", "INPUT_COLUMNS", "WITHIN", "input_name",
           "VergenceEvaluation", "evaluate_vergence", "EvalAgent", "RewardEncoder",
           "RewardOptimum", "reward_optimum", "write_evaluations", "read_evaluations"]

# The one seed of the test set: every checkpoint of every run, the summary and the report
# draw the same test conditions, so one checkpoint has one score.
EVAL_SEED = 12345

# A set-up ends "within 1" rig unit (deg or px) when its |final error| is below this; the
# others are the test's failures.
WITHIN = 1.0

# The condition key that names a set-up's test input, by rig: the head's texture names are
# the same in every run; a test pair's name carries the seed it was generated from (the
# synthetic rig's textures have no name that holds across seeds).
INPUT_COLUMNS = ("texture_name", "pair_name")

# A run's every test, set-up by set-up: one row per (checkpoint frame, set-up), the set-up's
# condition (rig-specific columns), its initial and final vergence error (rig units).
EVALUATIONS_CSV = "evaluations.csv"


class EvalAgent(Protocol):
    """What the evaluation needs from an agent (``AecAgent`` has it)."""

    def step(self, left: np.ndarray, right: np.ndarray, *, new_fixation: bool, learn: bool = True,
             greedy: bool = False) -> tuple[int, Any]: ...


class RewardEncoder(Protocol):
    """What :func:`reward_optimum` needs (``AecEncoder`` has it): per-scale errors and reward."""

    def encode_frame(self, left: np.ndarray, right: np.ndarray, *,
                     learn: bool = True) -> tuple[Any, Any]: ...


@dataclass(frozen=True)
class VergenceEvaluation:
    """Result of one Fig. 5 test.

    rmse : RMSE of the final vergence errors, rig units.
    initial_errors, final_errors : (n_conditions,) vergence errors before / after the steps.
    unit : "deg" | "px".
    conditions : per set-up, what the rig says it is (its set-up's ``condition`` dict, e.g. the
        head's depth, initial vergence and texture; empty dicts where a rig says nothing, and
        an empty tuple for an evaluation restored without them).
    """

    rmse: float
    initial_errors: np.ndarray
    final_errors: np.ndarray
    unit: str
    conditions: tuple[dict[str, Any], ...] = ()

    @property
    def median_abs_error(self) -> float:
        """Median |final error|: the typical condition, blind to a few diverging ones."""
        return float(np.median(np.abs(self.final_errors)))

    @property
    def fraction_within_1(self) -> float:
        """Share of conditions ending within 1 rig unit (1 deg or 1 px)."""
        return float(np.mean(np.abs(self.final_errors) < WITHIN))


def evaluate_vergence(
    agent: EvalAgent,
    rig: StereoRig,
    rng: np.random.Generator,
    *,
    iterations: int = 10,
    max_conditions: int | None = None,
    on_step: Callable[[int], None] | None = None,
    greedy: bool = True,
    draws: int = 1,
) -> VergenceEvaluation:
    """Run the Fig. 5 protocol; leaves ``rig`` at the last test condition.

    Parameters
    ----------
    agent : anything with ``AecAgent.step``.
    rig : a ``StereoRig``.
    rng : generator for ``rig.test_conditions`` (pass a freshly seeded one for identical
        conditions at every checkpoint).
    iterations : vergence steps per condition (paper: 10).
    max_conditions : evaluate only an evenly spaced subset of this many conditions (quick
        checkpoints); None = all (paper protocol).
    on_step : called with the condition's index after its set-up and after every step, to
        inspect the rig there (diagnostics); None = nothing.
    greedy : the policy's most probable action (the protocol) or, False, actions sampled from
        it as in training (diagnostics).
    draws : the rig's test set is drawn this many times from ``rng`` in turn, so that which
        input a condition happens to get weighs less in the score; 1 = one draw (the first draw
        is the same for every value). The head's default test shows every held-out texture at
        every condition and draws nothing, so more draws only repeat it (with
        ``HeadConfig.test_textures_per_condition=k`` each draw is k other textures).
    """
    if iterations < 1:
        raise ValueError(f"expected iterations >= 1, got {iterations}")
    setups = _test_setups(rig, rng, max_conditions, draws)
    actions = np.asarray(rig.vergence_actions, dtype=np.float64)
    initial = np.empty(len(setups))
    final = np.empty(len(setups))
    for i, setup in enumerate(setups):
        setup()
        initial[i] = rig.vergence_error()
        if on_step is not None:
            on_step(i)
        for it in range(iterations):
            left, right = rig.render()
            a, _ = agent.step(left, right, new_fixation=it == 0, learn=False, greedy=greedy,
                              **vergence_kwargs(agent, rig))
            rig.apply_vergence_delta(float(actions[a]))
            if on_step is not None:
                on_step(i)
        final[i] = rig.vergence_error()
    conditions = tuple(dict(getattr(setup, "condition", {})) for setup in setups)
    return VergenceEvaluation(_rmse(final), initial, final, str(rig.vergence_unit), conditions)


@dataclass(frozen=True)
class RewardOptimum:
    """Where the reward is best at each test input (:func:`reward_optimum`).

    errors : (n_inputs,) vergence error at the largest reward (smallest E_avg), rig units.
    scale_errors : scale name -> (n_inputs,) vergence error at that scale's smallest E_s.
    unit : "deg" | "px".
    """

    errors: np.ndarray
    scale_errors: dict[str, np.ndarray]
    unit: str

    @property
    def rmse(self) -> float:
        """RMSE of :attr:`errors`: the test score of a policy that always found the optimum."""
        return _rmse(self.errors)


def reward_optimum(
    encoder: RewardEncoder,
    rig: StereoRig,
    rng: np.random.Generator,
    offsets: np.ndarray,
    *,
    max_conditions: int | None = None,
) -> RewardOptimum:
    """Sweep the vergence error over ``offsets`` at each test set-up; where is the reward best?

    Each set-up of the Fig. 5 test (the subset :func:`evaluate_vergence` would use with the same
    ``rng`` and ``max_conditions``) is moved with the ground truth to each vergence error in
    ``offsets`` in turn; the encoder scores each view without learning. Errors are read back
    from the rig, so rounding (pairs: whole-pixel shifts) and joint limits are accounted for.
    Diagnostic only: it reads the ground truth that learners never see.
    """
    offsets = np.asarray(offsets, dtype=np.float64)
    if offsets.ndim != 1 or offsets.size < 2 or not np.all(np.isfinite(offsets)):
        raise ValueError(f"expected at least two finite offsets, got {offsets}")
    setups = _test_setups(rig, rng, max_conditions)
    best: list[float] = []
    best_scale: dict[str, list[float]] = {}
    for setup in setups:
        setup()
        errors, rewards, scale_losses = [], [], []
        for offset in offsets:
            rig.apply_vergence_delta(offset - rig.vergence_error())
            errors.append(rig.vergence_error())
            result, _ = encoder.encode_frame(*rig.render(), learn=False)
            rewards.append(result.reward)
            scale_losses.append(result.errors)
        best.append(errors[int(np.argmax(rewards))])
        for name in scale_losses[0]:
            loss = [e[name] for e in scale_losses]
            best_scale.setdefault(name, []).append(errors[int(np.argmin(loss))])
    return RewardOptimum(np.asarray(best), {k: np.asarray(v) for k, v in best_scale.items()},
                         str(rig.vergence_unit))


def input_name(condition: dict[str, Any]) -> str:
    """The name of a set-up's test input (:data:`INPUT_COLUMNS`), "" if its rig gives none."""
    return next((str(condition[k]) for k in INPUT_COLUMNS if condition.get(k, "") != ""), "")


def write_evaluations(path: Path, evaluations: Iterable[tuple[int, VergenceEvaluation]]) -> None:
    """Write ``(frame, evaluation)`` pairs as :data:`EVALUATIONS_CSV` rows: ``frame``,
    ``setup`` (the set-up's index in its test), the condition's keys (in their first order;
    empty where an evaluation has none), ``unit``, ``initial_error``, ``final_error`` (repr
    precision, so the RMSE computed from the file is the evaluation's own)."""
    evaluations = list(evaluations)
    keys: list[str] = []
    for _, ev in evaluations:
        for cond in ev.conditions:
            keys += [k for k in cond if k not in keys]
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frame", "setup", *keys, "unit", "initial_error", "final_error"])
        for frame, ev in evaluations:
            conds = ev.conditions or ({},) * len(ev.final_errors)
            rows = zip(conds, ev.initial_errors, ev.final_errors, strict=True)
            for i, (cond, e0, e1) in enumerate(rows):
                w.writerow([int(frame), i, *(cond.get(k, "") for k in keys), ev.unit,
                            repr(float(e0)), repr(float(e1))])
    tmp.replace(path)


def read_evaluations(path: Path) -> list[dict[str, Any]]:
    """Rows of an :data:`EVALUATIONS_CSV` file: ``frame`` and ``setup`` as int, the errors as
    float, the condition's columns as written (strings; empty where a set-up had none).
    Raises ValueError naming the file and line for a row that cannot be read."""
    with Path(path).open(newline="") as f:
        rows = list(csv.DictReader(f))
    for line, row in enumerate(rows, start=2):
        try:
            row["frame"], row["setup"] = int(row["frame"]), int(row["setup"])
            row["initial_error"] = float(row["initial_error"])
            row["final_error"] = float(row["final_error"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}, line {line}: expected frame, setup and two errors, "
                             f"got {row} ({exc})") from None
    return rows


def _rmse(errors: np.ndarray) -> float:
    """The Fig. 5 score of final vergence errors."""
    return float(np.sqrt(np.mean(errors * errors)))


def _test_setups(rig: StereoRig, rng: np.random.Generator, max_conditions: int | None,
                 draws: int = 1) -> list[Callable[[], None]]:
    """The rig's test set-ups (``draws`` draws in turn), or an evenly spaced subset of
    ``max_conditions`` of each draw."""
    if not (isinstance(draws, int) and draws >= 1):
        raise ValueError(f"expected draws to be an int >= 1, got {draws!r}")
    setups: list[Callable[[], None]] = []
    for _ in range(draws):
        setups += _one_draw(rig, rng, max_conditions)
    return setups


def _one_draw(rig: StereoRig, rng: np.random.Generator,
              max_conditions: int | None) -> list[Callable[[], None]]:
    setups = list(rig.test_conditions(rng))
    if not setups:
        raise ValueError("expected the rig to yield at least one test condition, got none")
    if max_conditions is not None and max_conditions < len(setups):
        if max_conditions < 1:
            raise ValueError(f"expected max_conditions >= 1 or None, got {max_conditions}")
        pick = np.linspace(0, len(setups) - 1, max_conditions).round().astype(int)
        setups = [setups[i] for i in pick]
    return setups


def main(argv: list[str] | None = None) -> int:
    """``python -m aec_nodes.vergence_eval AGENT.npz [--env head] [--eval-seeds S ...]``.

    Scores one saved agent (``aec_nodes.state.save_state`` of ``AecAgent.state_dict()``, as
    ``bench_learning`` writes it) on the Fig. 5 test under several evaluation seeds and prints
    ``rmse_eval_seed_<S>`` per seed, their median and ``rmse_eval_seed_spread`` (max - min):
    how much of a checkpoint's score is the draw of the test textures.
    """
    import argparse

    p = argparse.ArgumentParser(description=main.__doc__.split("\n\n")[0])
    p.add_argument("agent", help="a saved agent (.npz)")
    p.add_argument("--env", choices=("head", "pairs", "synthetic"), default="head")
    p.add_argument("--world", help="the named world the agent trained in (sim_head.worlds; "
                   "default: the rig's defaults)")
    p.add_argument("--eval-seeds", type=int, nargs="+", default=[EVAL_SEED, 0, 1, 2, 3])
    p.add_argument("--draws", type=int, default=1, help="test-set draws per evaluation")
    p.add_argument("--conditions", type=int, default=0,
                   help="evenly spaced test conditions per draw (0 = the full protocol)")
    a = p.parse_args(argv)
    if a.draws < 1 or a.conditions < 0:
        p.error(f"expected --draws >= 1 and --conditions >= 0, got {a.draws} and {a.conditions}")
    if len(set(a.eval_seeds)) != len(a.eval_seeds):
        p.error(f"expected distinct --eval-seeds, got {a.eval_seeds}")
    from aec_nodes.agent import AecAgent
    from aec_nodes.state import StateFormatError, load_state
    from aec_nodes.rigs import make_rig

    try:
        agent = AecAgent.from_state(load_state(a.agent))
    except (OSError, ValueError, KeyError, StateFormatError) as exc:
        p.error(f"cannot load the agent {a.agent}: {exc}")
    try:
        rig = make_rig(a.env, seed=0, world=a.world)
    except ValueError as exc:
        p.error(str(exc))
    if agent.config.nac.n_actions != len(rig.vergence_actions):
        p.error(f"expected an agent for {len(rig.vergence_actions)} vergence actions (--env "
                f"{a.env}), got one with {agent.config.nac.n_actions}")
    scores = []
    for seed in a.eval_seeds:
        ev = evaluate_vergence(agent, rig, np.random.default_rng(seed),
                               max_conditions=a.conditions or None, draws=a.draws)
        scores.append(ev.rmse)
        print(f"rmse_eval_seed_{seed}: {ev.rmse:.4f}", flush=True)
    print(f"rmse_eval_seed_median: {np.median(scores):.4f}")
    print(f"rmse_eval_seed_spread: {max(scores) - min(scores):.4f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
