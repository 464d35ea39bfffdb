"""Natural actor-critic: solves a contextual bandit, greedy vs sampling, input validation."""

import numpy as np
import pytest

from aec_nodes.nac import NacConfig, NaturalActorCritic, softmax

BEST = (2, 0, 4)  # best action per context


def _bandit(seed):
    cfg = NacConfig(n_features=3, n_actions=5)
    pi = NaturalActorCritic(cfg, np.random.default_rng(seed))
    env = np.random.default_rng(seed + 100)
    ctx = int(env.integers(3))
    for _ in range(3000):
        s = np.eye(3)[ctx]
        a, _ = pi.act(s)
        reward = 1.0 if a == BEST[ctx] else 0.0
        ctx = int(env.integers(3))
        pi.update(s, a, reward, np.eye(3)[ctx])
    return pi


@pytest.mark.parametrize("seed", [0, 1])
def test_solves_contextual_bandit(seed):
    pi = _bandit(seed)
    for ctx, best in enumerate(BEST):
        a, p = pi.act(np.eye(3)[ctx], greedy=True)
        assert a == best
        assert p[best] > 0.8


def test_untrained_policy_is_near_uniform_and_sampling_explores():
    cfg = NacConfig(n_features=4, n_actions=11)
    pi = NaturalActorCritic(cfg, np.random.default_rng(0))
    s = np.full(4, 0.5)
    p = pi.probabilities(s)
    np.testing.assert_allclose(p, 1 / 11, atol=0.01)
    draws = {pi.act(s)[0] for _ in range(200)}
    assert len(draws) > 5
    assert pi.act(s, greedy=True)[0] == int(np.argmax(p))


def test_validation_and_softmax_stability():
    pi = NaturalActorCritic(NacConfig(n_features=4, n_actions=3), np.random.default_rng(0))
    with pytest.raises(ValueError, match="shape"):
        pi.act(np.zeros(5))
    with pytest.raises(ValueError, match="action"):
        pi.update(np.zeros(4), 3, 0.0, np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        pi.update(np.zeros(4), 0, float("nan"), np.zeros(4))
    with pytest.raises(ValueError, match="critic_rate"):
        NacConfig(critic_rate=-1.0)
    assert np.isfinite(softmax(np.array([1e4, 0.0, -1e4]))).all()
