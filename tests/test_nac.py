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


def _transitions(n, n_features, seed):
    rng = np.random.default_rng(seed)
    return [(rng.standard_normal(n_features), int(rng.integers(3)), float(rng.standard_normal()),
             rng.standard_normal(n_features)) for _ in range(n)]


def test_greedy_average_leaves_training_unchanged_and_averages_the_weights():
    """The averaged weights follow theta_avg <- theta_avg + r (theta - theta_avg) after each
    update, written out here from the plain learner's weights; the learner itself (theta, w, v)
    is the same with and without the average."""
    rate = 0.1
    plain = NaturalActorCritic(NacConfig(n_features=4, n_actions=3, greedy_average_share=0.0),
                               np.random.default_rng(5))
    avg = NaturalActorCritic(NacConfig(n_features=4, n_actions=3, greedy_average=rate,
                                       greedy_average_share=0.0),
                             np.random.default_rng(5))
    expected = plain.theta_.copy()
    for s, a, r, s2 in _transitions(50, 4, 0):
        plain.update(s, a, r, s2)
        avg.update(s, a, r, s2)
        expected = expected + rate * (plain.theta_ - expected)
    np.testing.assert_array_equal(avg.theta_, plain.theta_)
    np.testing.assert_array_equal(avg.w_, plain.w_)
    np.testing.assert_allclose(avg.theta_avg_, expected, rtol=1e-12, atol=1e-15)
    assert not np.allclose(avg.theta_avg_, avg.theta_)
    # without the option the "average" is the weights themselves
    np.testing.assert_array_equal(plain.theta_avg_, plain.theta_)


def test_tail_average_with_share_1_is_the_plain_mean_of_the_weights():
    """greedy_average_share = 1: after n updates the average is the mean of the n weight
    vectors the plain learner had after each update (written out here); share 0.5 their mean
    weighted linearly in the update's index."""
    cfg = {"n_features": 4, "n_actions": 3, "greedy_average": 0.0}
    plain = NaturalActorCritic(NacConfig(greedy_average_share=0.0, **cfg), np.random.default_rng(5))
    mean1 = NaturalActorCritic(NacConfig(greedy_average_share=1.0, **cfg), np.random.default_rng(5))
    half = NaturalActorCritic(NacConfig(greedy_average_share=0.5, **cfg), np.random.default_rng(5))
    seen = []
    for s, a, r, s2 in _transitions(40, 4, 2):
        for pi in (plain, mean1, half):
            pi.update(s, a, r, s2)
        seen.append(plain.theta_.copy())
    np.testing.assert_array_equal(mean1.theta_, plain.theta_)  # training unchanged
    np.testing.assert_allclose(mean1.theta_avg_, np.mean(seen, axis=0), rtol=1e-10, atol=1e-13)
    # share 0.5: the weights after update k weigh 2k / (n (n + 1)), written out here
    n = len(seen)
    ramp = np.arange(1, n + 1) * 2.0 / (n * (n + 1))
    np.testing.assert_allclose(half.theta_avg_, np.tensordot(ramp, np.array(seen), axes=1),
                               rtol=1e-10, atol=1e-13)
    assert mean1.averaging and half.averaging and not plain.averaging
    np.testing.assert_array_equal(plain.theta_avg_, plain.theta_)
    with pytest.raises(ValueError, match="greedy_average_share"):
        NacConfig(greedy_average_share=-0.1)


def test_greedy_actions_use_the_average_and_sampling_the_current_weights():
    pi = NaturalActorCritic(NacConfig(n_features=2, n_actions=3, greedy_average=0.01,
                                      greedy_average_share=0.0), np.random.default_rng(0))
    s = np.array([1.0, 0.0])
    pi.theta_ = np.array([[0.0, 0.0], [50.0, 0.0], [0.0, 0.0]])  # current: action 1
    pi.theta_avg_ = np.array([[0.0, 0.0], [0.0, 0.0], [50.0, 0.0]])  # average: action 2
    assert pi.act(s, greedy=True)[0] == 2
    assert {pi.act(s)[0] for _ in range(20)} == {1}
    with pi.current_weights():  # the policy as trained, beside its average
        assert pi.act(s, greedy=True)[0] == 1
    assert pi.act(s, greedy=True)[0] == 2
    plain = NaturalActorCritic(NacConfig(n_features=2, n_actions=3, greedy_average_share=0.0),
                               np.random.default_rng(0))
    plain.theta_ = pi.theta_.copy()
    plain.theta_avg_ = pi.theta_avg_.copy()
    assert plain.act(s, greedy=True)[0] == 1


def test_averaged_weights_round_trip_and_old_states_start_from_the_weights():
    cfg = NacConfig(n_features=4, n_actions=3, greedy_average=0.2)
    pi = NaturalActorCritic(cfg, np.random.default_rng(1))
    for s, a, r, s2 in _transitions(10, 4, 1):
        pi.update(s, a, r, s2)
    state = pi.state_dict()
    back = NaturalActorCritic(cfg, np.random.default_rng(9)).load_state_dict(state)
    np.testing.assert_array_equal(back.theta_avg_, pi.theta_avg_)
    old = {k: v for k, v in state.items() if k != "theta_avg"}
    back = NaturalActorCritic(cfg, np.random.default_rng(9)).load_state_dict(old)
    np.testing.assert_array_equal(back.theta_avg_, pi.theta_)
    with pytest.raises(ValueError, match="greedy_average"):
        NacConfig(greedy_average=1.5)
