"""Discrete natural actor-critic (Bhatnagar et al. 2009, Algorithm 3) for the vergence policy.

Linear softmax policy over ``n_actions`` (paper Eqs. 7-9), linear critic on the same features,
TD error with an average-reward baseline, natural gradient estimated with compatible features
``psi = grad log pi(a|s) = (e_a - pi) (x) s``, and actor weight decay. Defaults are a public
AEC implementation's rates (the paper gives none; see docs/deviations.md).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from aec_nodes.state import rng_state, set_rng_state

__all__ = ["NacConfig", "NaturalActorCritic", "softmax"]


@dataclass(frozen=True)
class NacConfig:
    """Hyper-parameters of the natural actor-critic.

    Attributes
    ----------
    n_features, n_actions : the policy's input (1 305 for the default ``AgentConfig``: four
        scales of 324 pooled responses and a 9-curve vergence code; 972 for the paper's three
        scales alone), 11 vergence actions.
    critic_rate : step of the critic weights ``v``.
    natural_rate : step of the advantage (natural-gradient) weights ``w``.
    actor_rate : step of the policy weights along ``w``.
    discount : gamma of the TD error.
    weight_decay : actor weight decay (fraction of ``actor_rate``).
    reward_rate : EMA rate of the average-reward baseline.
    temperature : softmax temperature beta (Eq. 8).
    init_std : std of the random initial policy weights.
    greedy_average : rate of an exponential moving average of the policy weights (Polyak
        averaging), per update; greedy actions (evaluation) use the average, sampled actions
        (training) the current weights, so training is unchanged.
    greedy_average_share : a growing average instead of a fixed rate: update ``n`` (1, 2, ...)
        moves the average by ``1 / (1 + share * (n - 1))``, an EMA whose time constant grows
        as ``share * n``. After ``n`` updates the weights after update ``k`` carry a weight
        proportional to about ``k ** (1 / share - 1)``: share 1 is the plain mean of every
        update's weights, share 0.5 a mean weighted linearly in ``k`` (the first half of
        training holds a quarter of it). The larger of the two rates applies. Both 0 = greedy
        actions use the current weights (the paper).
    """

    n_features: int = 1305
    n_actions: int = 11
    critic_rate: float = 0.75
    natural_rate: float = 0.025
    actor_rate: float = 0.5
    discount: float = 0.3
    weight_decay: float = 0.01
    reward_rate: float = 0.01
    temperature: float = 1.0
    init_std: float = 0.01
    greedy_average: float = 0.0
    greedy_average_share: float = 0.5

    @property
    def averages(self) -> bool:
        """Whether the policy keeps averaged weights (``greedy_average`` or its share > 0)."""
        return self.greedy_average > 0 or self.greedy_average_share > 0

    def __post_init__(self) -> None:
        for name in ("n_features", "n_actions"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"The {name!r} parameter of NacConfig must be an int >= 1. Got {v}.")
        for name in ("critic_rate", "natural_rate", "actor_rate", "discount", "weight_decay",
                     "reward_rate", "init_std"):
            v = getattr(self, name)
            if not v >= 0:
                raise ValueError(f"The {name!r} parameter of NacConfig must be >= 0. Got {v}.")
        if not 0.0 <= self.greedy_average <= 1.0:
            msg = ("The 'greedy_average' parameter of NacConfig must be in [0, 1]. "
                   f"Got {self.greedy_average}.")
            raise ValueError(msg)
        if not 0.0 <= self.greedy_average_share <= 1.0:
            msg = ("The 'greedy_average_share' parameter of NacConfig must be in [0, 1]. "
                   f"Got {self.greedy_average_share}.")
            raise ValueError(msg)
        if not self.temperature > 0:
            raise ValueError(f"The 'temperature' parameter of NacConfig must be > 0. Got {self.temperature}.")


def softmax(z: np.ndarray) -> np.ndarray:
    """Numerically stable softmax over the last axis."""
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


class NaturalActorCritic:
    """Linear softmax policy with a natural-gradient actor and a TD(0) critic.

    Parameters
    ----------
    config : NacConfig
    rng : np.random.Generator for the initial weights and action sampling.

    Attributes
    ----------
    theta_ : (n_actions, n_features) float64 policy weights (Eq. 7: z = theta s).
    theta_avg_ : (n_actions, n_features) float64 average of ``theta_``
        (``config.greedy_average`` / ``greedy_average_share``; equal to ``theta_`` when both
        are 0), used by greedy actions.
    w_ : (n_actions, n_features) float64 natural-gradient (advantage) weights.
    v_ : (n_features,) float64 critic weights.
    avg_reward_ : float, average-reward baseline J.
    n_updates_ : number of :meth:`update` calls.
    rng : the generator (its state is part of the saved state).
    """

    def __init__(self, config: NacConfig | None = None, rng: np.random.Generator | None = None):
        self.config = config or NacConfig()
        if rng is None:
            raise ValueError("expected an explicit np.random.Generator")
        self.rng = rng
        c = self.config
        self.theta_ = c.init_std * rng.standard_normal((c.n_actions, c.n_features))
        self.theta_avg_ = self.theta_.copy()
        self.w_ = np.zeros((c.n_actions, c.n_features))
        self.v_ = np.zeros(c.n_features)
        self.avg_reward_ = 0.0
        self.n_updates_ = 0
        self._greedy_current = False

    def _check(self, s: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=np.float64)
        if s.shape != (self.config.n_features,):
            raise ValueError(f"expected features of shape ({self.config.n_features},), got {s.shape}")
        return s

    def probabilities(self, features: np.ndarray, *, averaged: bool = False) -> np.ndarray:
        """Action probabilities pi(.|s), (n_actions,) float64 (Eqs. 7-9).

        ``averaged``: under the averaged weights ``theta_avg_`` instead of ``theta_``.
        """
        s = self._check(features)
        theta = self.theta_avg_ if averaged else self.theta_
        return softmax((theta @ s) / self.config.temperature)

    def act(self, features: np.ndarray, greedy: bool = False) -> tuple[int, np.ndarray]:
        """Choose an action: sampled from pi (training) or its argmax (evaluation).

        Greedy actions take the argmax under the averaged weights when averaging is on
        (:attr:`averaging`).
        """
        if greedy:
            p = self.probabilities(features, averaged=self.averaging)
            return int(np.argmax(p)), p
        p = self.probabilities(features)
        return int(self.rng.choice(p.shape[0], p=p)), p

    @property
    def averaging(self) -> bool:
        """Whether greedy actions use averaged weights (``greedy_average`` or its share > 0)."""
        return self.config.averages and not self._greedy_current

    @contextlib.contextmanager
    def current_weights(self) -> Iterator[None]:
        """Within the block greedy actions use the current weights (to score the policy as
        trained beside its average); the average itself goes on being updated."""
        before, self._greedy_current = self._greedy_current, True
        try:
            yield
        finally:
            self._greedy_current = before

    def average_rate(self, n: int) -> float:
        """The step of the averaged weights at update ``n`` (1, 2, ...)."""
        c = self.config
        tail = 1.0 / (1.0 + c.greedy_average_share * (n - 1)) if c.greedy_average_share > 0 else 0.0
        return max(c.greedy_average, tail)

    def value(self, features: np.ndarray) -> float:
        """Critic estimate V(s)."""
        return float(self.v_ @ self._check(features))

    def update(
        self, features: np.ndarray, action: int, reward: float, next_features: np.ndarray
    ) -> float:
        """One NAC step for the transition (s, a) -> r, s'; returns the TD error.

        Only call it for transitions within a fixation: across a saccade s' does not follow from
        (s, a).
        """
        c = self.config
        s = self._check(features)
        s2 = self._check(next_features)
        if not 0 <= action < c.n_actions:
            raise ValueError(f"expected action in [0, {c.n_actions}), got {action}")
        r = float(reward)
        if not np.isfinite(r):
            raise ValueError(f"expected a finite reward, got {reward}")
        self.avg_reward_ += c.reward_rate * (r - self.avg_reward_)
        delta = r - self.avg_reward_ + c.discount * (self.v_ @ s2) - self.v_ @ s
        self.v_ += c.critic_rate * delta * s
        # psi = (e_a - pi) outer s; w <- w + a_w (delta - psi.w) psi
        pi = softmax((self.theta_ @ s) / c.temperature)
        g = -pi
        g[action] += 1.0
        psi_w = float(g @ (self.w_ @ s))
        # the weight steps in place, one scratch array, each product and difference taken as
        # the plain expressions take them (scalar x array is commutative), so no bit changes:
        # w += a_w (delta - psi.w) (g outer s); theta += a (w - decay theta)
        step = np.outer(g, s)
        step *= c.natural_rate * (delta - psi_w)
        self.w_ += step
        np.multiply(self.theta_, c.weight_decay, out=step)
        np.subtract(self.w_, step, out=step)
        step *= c.actor_rate
        self.theta_ += step
        self.n_updates_ += 1
        if c.averages:
            np.subtract(self.theta_, self.theta_avg_, out=step)
            step *= self.average_rate(self.n_updates_)
            self.theta_avg_ += step
        else:
            self.theta_avg_ = self.theta_
        return float(delta)

    def state_dict(self) -> dict[str, np.ndarray]:
        """Weights, baseline, counter and RNG state."""
        return {
            "theta": self.theta_.copy(),
            "theta_avg": self.theta_avg_.copy(),
            "w": self.w_.copy(),
            "v": self.v_.copy(),
            "avg_reward": np.float64(self.avg_reward_),
            "n_updates": np.int64(self.n_updates_),
            "rng": rng_state(self.rng),
        }

    def load_state_dict(self, state: dict[str, np.ndarray]) -> NaturalActorCritic:
        """Restore :meth:`state_dict` output (shapes must match this config)."""
        theta = np.asarray(state["theta"], dtype=np.float64)
        if theta.shape != self.theta_.shape:
            raise ValueError(f"expected policy weights of shape {self.theta_.shape}, got {theta.shape}")
        self.theta_ = theta.copy()
        # files from before the averaging option: the average starts at the weights
        self.theta_avg_ = np.asarray(state.get("theta_avg", theta), dtype=np.float64).copy()
        if self.theta_avg_.shape != theta.shape:
            msg = f"expected averaged weights of shape {theta.shape}, got {self.theta_avg_.shape}"
            raise ValueError(msg)
        self.w_ = np.asarray(state["w"], dtype=np.float64).copy()
        self.v_ = np.asarray(state["v"], dtype=np.float64).copy()
        self.avg_reward_ = float(state["avg_reward"])
        self.n_updates_ = int(state["n_updates"])
        set_rng_state(self.rng, state["rng"])
        return self

