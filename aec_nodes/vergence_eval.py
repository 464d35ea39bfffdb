"""The paper's vergence test (Fig. 5): greedy policy from fixed initial conditions, RMSE.

Every set-up of ``rig.test_conditions(rng)`` (head: frontoparallel test plane at 0.5-2 m with a
held-out texture and an initial vergence error; pairs: a test fixation at an initial retinal
disparity) is followed by ``iterations`` greedy vergence steps; the RMSE of the remaining
vergence errors (rig units: deg or px) is the score. The agent runs in evaluation mode
(``learn=False``): bases, scaler, policy weights, counters and generators stay untouched, so
evaluating during training does not change the training run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

__all__ = ["VergenceEvaluation", "evaluate_vergence", "EvalAgent"]


class EvalAgent(Protocol):
    """What the evaluation needs from an agent (``AecAgent`` has it)."""

    def step(self, left: np.ndarray, right: np.ndarray, *, new_fixation: bool, learn: bool = True,
             greedy: bool = False) -> tuple[int, Any]: ...


@dataclass(frozen=True)
class VergenceEvaluation:
    """Result of one Fig. 5 test.

    rmse : RMSE of the final vergence errors, rig units.
    initial_errors, final_errors : (n_conditions,) vergence errors before / after the steps.
    unit : "deg" | "px".
    """

    rmse: float
    initial_errors: np.ndarray
    final_errors: np.ndarray
    unit: str


def evaluate_vergence(
    agent: EvalAgent,
    rig: Any,
    rng: np.random.Generator,
    *,
    iterations: int = 10,
    max_conditions: int | None = None,
    on_step: Callable[[int], None] | None = None,
    greedy: bool = True,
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
    """
    if iterations < 1:
        raise ValueError(f"expected iterations >= 1, got {iterations}")
    setups = list(rig.test_conditions(rng))
    if not setups:
        raise ValueError("expected the rig to yield at least one test condition, got none")
    if max_conditions is not None and max_conditions < len(setups):
        if max_conditions < 1:
            raise ValueError(f"expected max_conditions >= 1 or None, got {max_conditions}")
        pick = np.linspace(0, len(setups) - 1, max_conditions).round().astype(int)
        setups = [setups[i] for i in pick]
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
            a, _ = agent.step(left, right, new_fixation=it == 0, learn=False, greedy=greedy)
            rig.apply_vergence_delta(float(actions[a]))
            if on_step is not None:
                on_step(i)
        final[i] = rig.vergence_error()
    rmse = float(np.sqrt(np.mean(final * final)))
    return VergenceEvaluation(rmse, initial, final, str(rig.vergence_unit))
