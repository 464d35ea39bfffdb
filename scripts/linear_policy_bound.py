"""Can a linear policy on the pooled features verge on the stereo pairs at all?

    .venv/bin/python scripts/linear_policy_bound.py runs/learn100k/agent_pairs_lbaim_zscore_seed0.npz

The paper's vergence policy is a linear softmax on the 972 pooled responses (Eqs. 5-9). This
script separates what that architecture can represent from what reinforcement learning finds:
with the saved agent's bases and feature scaler frozen, it fits the same linear softmax by
supervised learning (multinomial logistic regression, L2) to the ground-truth best action (the
one that leaves the smallest |retinal disparity|) at random training fixations and initial
disparities in -20..20 px, then runs the Fig. 5 test with that policy, greedily, on all test
fixations and on those whose fine window is one surface. Prints ``name: value`` lines; the
learned policy's own figures come from ``scripts/diagnose_pairs_policy.py``.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from aec_nodes.agent import AecAgent  # noqa: E402
from aec_nodes.bench_learning import pairs_rig_kwargs  # noqa: E402
from aec_nodes.nac import softmax  # noqa: E402
from aec_nodes.state import load_state  # noqa: E402
from aec_nodes.training import make_rig  # noqa: E402
from aec_nodes.vergence_eval import evaluate_vergence  # noqa: E402

MAX_INITIAL_DISPARITY = 20  # px, the Fig. 5 test's range
SAMPLES_PER_PAIR = 50  # fixations on a training pair before the next (pairs render slowly)


class SupervisedLinearPolicy:
    """The frozen agent's features, a fitted linear softmax on them (``EvalAgent``)."""

    def __init__(self, agent: AecAgent, weights: np.ndarray) -> None:
        self.agent, self.weights = agent, weights

    def features(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        result, _ = self.agent.encoder.encode_frame(left, right, learn=False)
        return np.append(result.pooled.astype(np.float64), 1.0)  # with a bias input

    def step(self, left, right, *, new_fixation, learn=True, greedy=False):  # noqa: ANN001, ANN201, ARG002
        return int(np.argmax(self.weights @ self.features(left, right))), None


def _samples(policy: SupervisedLinearPolicy, rig, n: int, rng: np.random.Generator):  # noqa: ANN001
    """Features and best-action labels at ``n`` random training fixations and disparities."""
    actions = np.asarray(rig.vergence_actions, dtype=np.float64)
    x, y = [], []
    for i in range(n):
        if i % SAMPLES_PER_PAIR == 0:
            rig.randomize_scene("train")
        rows, cols = rig.pair.shape
        rig.set_fixation(rng.integers(cols), rng.integers(rows), rig.shift)  # clamped to fit
        r = int(rng.integers(-MAX_INITIAL_DISPARITY, MAX_INITIAL_DISPARITY + 1))
        rig.set_fixation(*rig.fixation, round(rig.true_disparity()) + r)
        x.append(policy.features(*rig.render()))
        y.append(int(np.argmin(np.abs(rig.vergence_error() + actions))))
    return np.asarray(x), np.asarray(y)


def _fit(x: np.ndarray, y: np.ndarray, n_actions: int, l2: float) -> np.ndarray:
    """Multinomial logistic regression, (n_actions, n_features) weights."""
    onehot = np.eye(n_actions)[y]

    def loss_and_grad(flat: np.ndarray) -> tuple[float, np.ndarray]:
        w = flat.reshape(n_actions, x.shape[1])
        p = softmax(x @ w.T)
        loss = -np.mean(np.log(p[np.arange(y.size), y] + 1e-12)) + 0.5 * l2 * np.sum(w * w)
        grad = (p - onehot).T @ x / y.size + l2 * w
        return float(loss), grad.ravel()

    res = minimize(loss_and_grad, np.zeros(n_actions * x.shape[1]), jac=True, method="L-BFGS-B",
                   options={"maxiter": 500})
    return res.x.reshape(n_actions, x.shape[1])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("agent", help="saved agent state (.npz)")
    p.add_argument("--samples", type=int, default=20000, help="training fixations for the fit")
    p.add_argument("--l2", type=float, default=1e-5, help="L2 penalty of the fit")
    p.add_argument("--conditions", type=int, default=420, help="pairs test conditions used")
    p.add_argument("--seed", type=int, default=0, help="rig seed (the training run's)")
    p.add_argument("--pairs-planes", type=int, metavar="N",
                   help="the training run's bench_learning --pairs-planes (default: the set's)")
    args = p.parse_args(argv)
    agent = AecAgent.from_state(load_state(args.agent))
    kwargs = pairs_rig_kwargs(args.pairs_planes)
    rig = make_rig("pairs", seed=args.seed, **kwargs)
    policy = SupervisedLinearPolicy(agent, np.zeros(0))
    x, y = _samples(policy, rig, args.samples, np.random.default_rng([args.seed, 7]))
    policy.weights = _fit(x, y, len(rig.vergence_actions), args.l2)
    print(f"supervised_train_accuracy: {np.mean(np.argmax(x @ policy.weights.T, axis=1) == y):.3f}")
    for name, spread in (("all", None), ("one_surface", 1.0)):
        test_rig = make_rig("pairs", seed=args.seed, test_max_disparity_spread=spread, **kwargs)
        ev = evaluate_vergence(policy, test_rig, np.random.default_rng(12345),
                               max_conditions=args.conditions)
        e = np.abs(ev.final_errors)
        print(f"supervised_{name}_rmse: {ev.rmse:.3f}")
        print(f"supervised_{name}_abs_error_median: {np.median(e):.3f}")
        print(f"supervised_{name}_fraction_over_3: {np.mean(e > 3):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
