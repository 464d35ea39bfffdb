"""Where a stereo-pair vergence policy fails: the numbers behind docs/investigations.md (the pairs sections).

    .venv/bin/python scripts/diagnose_pairs_policy.py runs/learn100k/agent_pairs_lbaim_zscore_seed0.npz

Loads a saved agent (``bench_learning --out`` writes one), runs the Fig. 5 pairs protocol on an
evenly spaced subset of its test conditions and prints ``name: value`` lines: the RMSE split by
whether a coarse window ever left the image (zero padding), by the fixated surface (the 2.5 m
background or a nearer plane), and by the initial disparity; how the failures (final error over
10 px) end (a two-cycle of +-16 px steps) and how much of the coarse and medium windows the
fixated surface fills there and where the policy succeeds (final error under 1 px); the test on
fixations whose fine window is one surface; the same conditions with actions sampled from the
policy instead of its most probable one; the same greedy policy on the synthetic rig's single
1/f planes (a policy that verges there has learned vergence as such); then, with the agent's
bases, where the reward itself is best at 100 of the test inputs, all and one-surface
(``vergence_eval.reward_optimum`` over -40..40 px): the RMSE of a policy that always ended at
the reward's best point of that sweep, for E_avg and for each scale's E_s alone; the tests on
fixations with one surface in the fine window and with no depth edge there (slanted surfaces
kept: ``test_max_disparity_step``) are read both ways too.

With ``--linear-bound-samples N`` it also asks what the paper's policy architecture (a linear
softmax on the 972 pooled features, Eqs. 5-9, no bias) reaches when taught the answers rather
than a reward: with the agent's bases and feature scaler frozen, it fits that softmax by
supervised learning (multinomial logistic regression, L2) to the ground-truth best action (the
one that leaves the smallest |retinal disparity|) at N training fixations and initial
disparities in -20..20 px, and runs the same tests with it (``supervised_*`` lines). One fit
shows what such a policy can reach, not a limit of what it cannot.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from aec_nodes.agent import AecAgent  # noqa: E402
from aec_nodes.rigs import make_rig, pairs_rig_kwargs  # noqa: E402
from aec_nodes.state import load_state  # noqa: E402
from aec_nodes.vergence_eval import EVAL_SEED, evaluate_vergence, reward_optimum  # noqa: E402

COARSE_HALF = 110  # half the 220 px coarse vergence window
MEDIUM_HALF = 55  # half the 110 px medium window
BACKGROUND_DISPARITY = 14.5  # px; the generated pairs' 2.5 m background is at ~13.9 px
SAME_SURFACE_PX = 2.0  # a pixel shows the fixated surface if its disparity is this close
# 100 evenly spaced of the 21 x 100 test conditions: one per test fixation, as the initial
# disparity does not change where the reward is best
REWARD_OPTIMUM_INPUTS = 100
MAX_INITIAL_DISPARITY = 20  # px, the Fig. 5 test's range
SWEEP_PX = np.arange(-2 * MAX_INITIAL_DISPARITY, 2 * MAX_INITIAL_DISPARITY + 1)  # reward optimum
SAMPLES_PER_PAIR = 50  # fixations on a training pair before the next (pairs render slowly)
FIT_MAX_ITERATIONS = 2000  # L-BFGS; the fit reports whether it converged within them


def _coarse_window_padded(rig) -> bool:  # noqa: ANN001
    truth = rig.ground_truth()
    fx, shift = truth["fixation"][0], truth["shift"]
    cols = rig.pair.shape[1]
    return any(x - COARSE_HALF < 0 or x + COARSE_HALF > cols for x in (fx, fx - shift))


def _line(name: str, errors: np.ndarray) -> None:
    e = np.abs(errors)
    print(f"{name}_n: {e.size}")
    if e.size:
        print(f"{name}_rmse: {np.sqrt(np.mean(e * e)):.3f}")
        print(f"{name}_fraction_over_3: {np.mean(e > 3):.3f}")


def _share_at(rig, half: int, disparity: float) -> float:  # noqa: ANN001
    """Fraction of the known disparities in the left window of half-side ``half`` around the
    fixation that are within SAME_SURFACE_PX of ``disparity``."""
    fx, fy = rig.ground_truth()["fixation"]
    window = rig.pair.disparity[max(fy - half, 0) : fy + half, max(fx - half, 0) : fx + half]
    known = window[np.isfinite(window)]
    return float(np.mean(np.abs(known - disparity) <= SAME_SURFACE_PX)) if known.size else np.nan


def _ends_in_two_cycle(shifts: list[int], step: int) -> bool:
    """The last steps alternate +step, -step (or -step, +step): the policy oscillates."""
    a, b = shifts[-1] - shifts[-2], shifts[-2] - shifts[-3]
    return abs(a) == step and a == -b


def _features(agent: AecAgent, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The policy's input: the agent's scaled pooled features, nothing learned from them."""
    result, _ = agent.encoder.encode_frame(left, right, learn=False)
    return result.pooled.astype(np.float64)


class FittedLinearPolicy:
    """Greedy linear softmax ``argmax(weights @ features)`` on the frozen agent (``EvalAgent``);
    like the paper's policy (Eq. 7) it has no bias input."""

    def __init__(self, agent: AecAgent, weights: np.ndarray) -> None:
        self.agent, self.weights = agent, weights

    def step(self, left, right, **_):  # noqa: ANN001, ANN003, ANN201
        """Always greedy and never learning, whatever the evaluation asks."""
        return int(np.argmax(self.weights @ _features(self.agent, left, right))), None


def _samples(agent: AecAgent, rig, n: int, rng: np.random.Generator):  # noqa: ANN001, ANN202
    """Features and best-action labels at ``n`` training fixations drawn uniformly where the
    coarse windows fit (as the test's are) at a retinal disparity uniform in the test's range."""
    actions = np.asarray(rig.vergence_actions, dtype=np.float64)
    x, y = [], []
    while len(y) < n:
        if len(y) % SAMPLES_PER_PAIR == 0:
            rig.randomize_scene("train")
        rows, cols = rig.pair.shape
        fx, fy = int(rng.integers(cols)), int(rng.integers(rows))
        rig.set_fixation(fx, fy, rig.shift)
        shift = round(rig.true_disparity()) + int(
            rng.integers(-MAX_INITIAL_DISPARITY, MAX_INITIAL_DISPARITY + 1))
        rig.set_fixation(fx, fy, shift)
        if rig.fixation != (fx, fy) or rig.shift != shift:
            continue  # clamped: a draw outside the allowed area, not a sample of it
        x.append(_features(agent, *rig.render()))
        y.append(int(np.argmin(np.abs(rig.vergence_error() + actions))))
    return np.asarray(x), np.asarray(y)


def _fit(x: np.ndarray, y: np.ndarray, n_actions: int, l2: float) -> tuple[np.ndarray, bool]:
    """Multinomial logistic regression: (n_actions, n_features) weights, and whether L-BFGS
    converged."""
    onehot = np.eye(n_actions)[y]

    def loss_and_grad(flat: np.ndarray) -> tuple[float, np.ndarray]:
        w = flat.reshape(n_actions, x.shape[1])
        z = x @ w.T
        log_p = z - z.max(axis=1, keepdims=True)
        log_p -= np.log(np.exp(log_p).sum(axis=1, keepdims=True))
        loss = -np.mean(log_p[np.arange(y.size), y]) + 0.5 * l2 * np.sum(w * w)
        grad = (np.exp(log_p) - onehot).T @ x / y.size + l2 * w
        return float(loss), grad.ravel()

    res = minimize(loss_and_grad, np.zeros(n_actions * x.shape[1]), jac=True, method="L-BFGS-B",
                   options={"maxiter": FIT_MAX_ITERATIONS})
    return res.x.reshape(n_actions, x.shape[1]), bool(res.success)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("agent", help="saved agent state (.npz)")
    p.add_argument("--conditions", type=int, default=420, help="pairs test conditions used")
    p.add_argument("--seed", type=int, default=0, help="rig seed (the training run's)")
    p.add_argument("--pairs-planes", type=int, metavar="N",
                   help="the training run's bench_learning --pairs-planes (default: the set's)")
    p.add_argument("--world", help="the training run's named pairs world (sim_head.worlds, "
                   "e.g. pairs_natural; default: the generated set)")
    p.add_argument("--linear-bound-samples", type=int, default=0, metavar="N",
                   help="fit the linear policy to the answers at N training fixations (0: no)")
    p.add_argument("--l2", type=float, default=1e-5, help="L2 penalty of that fit")
    args = p.parse_args(argv)
    if args.world is not None and args.pairs_planes is not None:
        p.error("expected --world or --pairs-planes, not both")
    agent = AecAgent.from_state(load_state(args.agent))

    rig_kwargs = {**pairs_rig_kwargs(args.pairs_planes),
                  **({} if args.world is None else {"world": args.world})}
    rig = make_rig("pairs", seed=args.seed, **rig_kwargs)
    padded_at: dict[int, bool] = {}  # condition -> a coarse window left the image
    true_at: dict[int, float] = {}  # condition -> true disparity at the fixation
    shifts_at: dict[int, list[int]] = {}  # condition -> shift after set-up and every step
    shares_at: dict[int, tuple[float, float]] = {}  # condition -> fixated surface's window shares

    def watch(i: int) -> None:
        padded_at[i] = padded_at.get(i, False) or _coarse_window_padded(rig)
        true_at[i] = rig.true_disparity()
        shifts_at.setdefault(i, []).append(rig.ground_truth()["shift"])
        if i not in shares_at:
            shares_at[i] = (_share_at(rig, COARSE_HALF, true_at[i]),
                            _share_at(rig, MEDIUM_HALF, true_at[i]))

    ev = evaluate_vergence(agent, rig, np.random.default_rng(EVAL_SEED),
                           max_conditions=args.conditions, on_step=watch)
    initial, final = ev.initial_errors, ev.final_errors
    padded = np.array([padded_at[i] for i in range(final.size)])
    true = np.array([true_at[i] for i in range(final.size)])
    _line("pairs_all", final)
    _line("pairs_padded", final[padded])
    _line("pairs_background", final[true < BACKGROUND_DISPARITY])
    _line("pairs_planes", final[true >= BACKGROUND_DISPARITY])
    for lo, hi in ((0, 2.5), (2.5, 6.5), (6.5, 12.5), (12.5, 21)):
        near = (np.abs(initial) >= lo) & (np.abs(initial) < hi)
        _line(f"pairs_initial_{lo:g}_{hi:g}", final[near])

    failed, succeeded = np.abs(final) > 10, np.abs(final) < 1
    two_cycle = np.array([_ends_in_two_cycle(shifts_at[i], 16) for i in range(final.size)])
    shares = np.array([shares_at[i] for i in range(final.size)])
    print(f"pairs_failures_fraction: {np.mean(failed):.3f}")
    print(f"pairs_failures_ending_in_16px_two_cycle: {np.mean(two_cycle[failed]):.3f}")
    for name, rows in (("failures", failed), ("successes", succeeded)):
        coarse, medium = np.nanmedian(shares[rows], axis=0) if rows.any() else (np.nan, np.nan)
        print(f"pairs_{name}_fixated_surface_share_coarse_median: {coarse:.2f}")
        print(f"pairs_{name}_fixated_surface_share_medium_median: {medium:.2f}")

    one_surface = make_rig("pairs", seed=args.seed, test_max_disparity_spread=1.0, **rig_kwargs)
    _line("pairs_one_surface", evaluate_vergence(agent, one_surface, np.random.default_rng(EVAL_SEED),
                                                 max_conditions=args.conditions).final_errors)
    no_edge = make_rig("pairs", seed=args.seed, test_max_disparity_step=1.0, **rig_kwargs)
    _line("pairs_no_depth_edge", evaluate_vergence(agent, no_edge, np.random.default_rng(EVAL_SEED),
                                                   max_conditions=args.conditions).final_errors)

    sampled = evaluate_vergence(agent, rig, np.random.default_rng(EVAL_SEED),
                                max_conditions=args.conditions, greedy=False)
    _line("pairs_all_sampled_actions", sampled.final_errors)

    synthetic = evaluate_vergence(agent, make_rig("synthetic", seed=args.seed),
                                  np.random.default_rng(EVAL_SEED), max_conditions=210)
    _line("synthetic_planes", synthetic.final_errors)

    for prefix, test_rig in (("pairs", rig), ("pairs_one_surface", one_surface),
                             ("pairs_no_depth_edge", no_edge)):
        optimum = reward_optimum(agent.encoder, test_rig, np.random.default_rng(EVAL_SEED),
                                 SWEEP_PX, max_conditions=REWARD_OPTIMUM_INPUTS)
        _line(f"{prefix}_reward_optimum", optimum.errors)
        for name, errors in optimum.scale_errors.items():
            _line(f"{prefix}_{name}_error_optimum", errors)

    if args.linear_bound_samples > 0:
        x, y = _samples(agent, rig, args.linear_bound_samples,
                        np.random.default_rng([args.seed, 7]))
        weights, converged = _fit(x, y, len(rig.vergence_actions), args.l2)
        fitted = FittedLinearPolicy(agent, weights)
        print(f"supervised_fit_converged: {int(converged)}")
        print(f"supervised_train_accuracy: {np.mean(np.argmax(x @ weights.T, axis=1) == y):.3f}")
        for prefix, test_rig in (("supervised_all", rig), ("supervised_one_surface", one_surface)):
            _line(prefix, evaluate_vergence(fitted, test_rig, np.random.default_rng(EVAL_SEED),
                                            max_conditions=args.conditions).final_errors)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
