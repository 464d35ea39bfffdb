"""Agent parts and state files: exact resume, partial files, rejected files, flat images."""

import dataclasses
import json

import numpy as np
import pytest

from aec_nodes.agent import REWARDS, AecAgent, AgentConfig, VergencePolicy
from aec_nodes.rigs import SyntheticPlaneRig
from aec_nodes.gassom import GassomConfig
from aec_nodes.nac import NacConfig
from aec_nodes.state import StateFormatError, load_state, save_state

# the paper's three scales (the wide scale's state is tested in test_wide_scale.py)
SMALL = AgentConfig(gassom=GassomConfig(n_subspaces=16, map_shape=(4, 4)),
                    nac=NacConfig(n_features=48), wide_scale=0, vergence_code=0)


def _run(agent, rig, frames, start):
    actions = []
    for k in range(start, start + frames):
        left, right = rig.render()
        a, res = agent.step(left, right, new_fixation=k % 10 == 0, vergence=float(k % 16))
        rig.apply_vergence_delta(rig.vergence_actions[a])
        if k % 10 == 9:
            rig.saccade_to_pixel(160, 120)
        actions.append(a)
    return actions


def _flat(state, prefix=""):
    out = {}
    for k, v in state.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}/"))
        else:
            out[prefix + k] = np.asarray(v)
    return out


def _assert_same(a, b):
    fa, fb = _flat(a), _flat(b)
    assert fa.keys() == fb.keys()
    for k in fa:
        assert np.array_equal(fa[k], fb[k]), k


@pytest.mark.parametrize("reward", REWARDS)
def test_save_load_continue_equals_uninterrupted(tmp_path, reward):
    config = dataclasses.replace(SMALL, reward=reward)
    rig_a = SyntheticPlaneRig(seed=3, n_train=2, n_test=1)
    whole = AecAgent(config, seed=1)
    acts_whole = _run(whole, rig_a, 25, 0)

    rig_b = SyntheticPlaneRig(seed=3, n_train=2, n_test=1)
    first = AecAgent(config, seed=1)
    acts = _run(first, rig_b, 15, 0)  # saved mid-fixation: the pending transition is resumed
    path = save_state(tmp_path / "agent", first.state_dict())
    resumed = AecAgent(config, seed=99).load_state_dict(load_state(path))
    acts += _run(resumed, rig_b, 10, 15)

    assert acts == acts_whole
    _assert_same(resumed.state_dict(), whole.state_dict())


def _policy_after(config, rewards, fixation_offsets):
    """Weights of a policy fed fixed random features and ``rewards`` (+ one offset per fixation)."""
    policy = VergencePolicy(config, np.random.default_rng(5))
    features = np.random.default_rng(6).standard_normal((len(rewards), config.nac.n_features))
    for k, (s, r) in enumerate(zip(features, rewards)):
        policy.step(s, r + fixation_offsets[k // 10], new_fixation=k % 10 == 0, vergence=4.0)
    state = policy.nac.state_dict()
    return {k: state[k] for k in ("theta", "w", "v", "avg_reward")}


def _assert_close(a, b):
    assert a.keys() == b.keys()
    for k in a:  # the rewards' differences round differently with an offset added
        np.testing.assert_allclose(a[k], b[k], rtol=1e-9, atol=1e-12, err_msg=k)


def test_error_decrease_reward_ignores_each_fixations_error_level():
    """With reward "error_decrease" the policy learns the same whatever E_avg's level on a
    fixation (a texture's), and it learns from the frame-to-frame decrease of E_avg."""
    rewards = np.random.default_rng(7).uniform(-1.0, -0.5, 40)
    offsets = [0.0, 0.3, -0.2, 1.5]
    decrease = dataclasses.replace(SMALL, reward="error_decrease")
    base = _policy_after(decrease, rewards, [0.0] * 4)
    _assert_close(_policy_after(decrease, rewards, offsets), base)
    # the paper's reward fed the decreases directly learns the same (first frames: no update)
    steps = np.diff(rewards, prepend=np.nan)
    steps[::10] = 0.0
    _assert_close(_policy_after(SMALL, steps, [0.0] * 4), base)
    # and the paper's reward does see the level
    paper = _policy_after(SMALL, rewards, [0.0] * 4)["theta"]
    assert not np.allclose(_policy_after(SMALL, rewards, offsets)["theta"], paper)


def test_files_from_before_a_config_field_load_with_its_default(tmp_path):
    policy = AecAgent(SMALL, seed=0).state_dict()["policy"]  # a policy-only file
    old = json.loads(str(policy["config"]))
    del old["reward"]  # as written before AgentConfig.reward existed
    policy["config"] = np.array(json.dumps(old))
    path = save_state(tmp_path / "old.npz", {"policy": policy})
    AecAgent(SMALL, seed=1).load_state_dict(load_state(path))
    with pytest.raises(StateFormatError, match="policy state was saved with another configuration"):
        AecAgent(dataclasses.replace(SMALL, reward="error_decrease"), seed=1).load_state_dict(
            load_state(path)
        )


def test_policy_files_load_whatever_weights_the_greedy_test_uses(tmp_path):
    """A policy written before the tail average (no greedy_average_share; averaging off) loads
    into a policy that averages, and back: those fields choose the test's weights only. Other
    differences are refused with the field named."""
    plain = dataclasses.replace(SMALL, nac=dataclasses.replace(SMALL.nac, greedy_average_share=0.0))
    policy = AecAgent(plain, seed=0).state_dict()["policy"]
    old = json.loads(str(policy["config"]))
    del old["nac"]["greedy_average_share"]  # as written before the field existed
    policy["config"] = np.array(json.dumps(old))
    path = save_state(tmp_path / "old.npz", {"policy": policy})
    averaging = dataclasses.replace(SMALL, nac=dataclasses.replace(SMALL.nac, greedy_average_share=0.5,
                                                                   greedy_average=1e-3))
    loaded = AecAgent(averaging, seed=1).load_state_dict(load_state(path))
    np.testing.assert_array_equal(loaded.policy.nac.theta_, policy["nac"]["theta"])
    assert loaded.policy.nac.averaging
    other = dataclasses.replace(SMALL, nac=dataclasses.replace(SMALL.nac, discount=0.9))
    with pytest.raises(StateFormatError, match=r"nac\.discount \(saved 0\.3, here 0\.9\)"):
        AecAgent(other, seed=1).load_state_dict(load_state(path))


def test_partial_files_restore_one_part(tmp_path):
    src = AecAgent(SMALL, seed=1)
    rig = SyntheticPlaneRig(seed=0, n_train=2, n_test=1)
    _run(src, rig, 12, 0)
    enc_path = save_state(tmp_path / "enc.npz", {"encoder": src.encoder.state_dict()})
    dst = AecAgent(SMALL, seed=2)
    policy_before = dst.policy.state_dict()
    dst.load_state_dict(load_state(enc_path))
    _assert_same(dst.encoder.state_dict(), src.encoder.state_dict())
    _assert_same(dst.policy.state_dict(), policy_before)


def test_incompatible_files_are_rejected(tmp_path):
    agent = AecAgent(SMALL, seed=0)
    path = save_state(tmp_path / "a.npz", agent.state_dict())
    other = AecAgent(dataclasses.replace(SMALL, scaling="l2"), seed=0)
    with pytest.raises(StateFormatError, match="another configuration"):
        other.load_state_dict(load_state(path))
    bad = tmp_path / "old.npz"
    np.savez(bad, __format__=np.array("aec-state"), __version__=np.array(0))
    with pytest.raises(StateFormatError, match="version 0"):
        load_state(bad)
    np.savez(tmp_path / "foreign.npz", x=np.zeros(3))
    with pytest.raises(StateFormatError, match="not an"):
        load_state(tmp_path / "foreign.npz")
    (tmp_path / "junk.npz").write_text("not a zip")
    with pytest.raises(StateFormatError, match="readable"):
        load_state(tmp_path / "junk.npz")


def test_flat_and_constant_images_give_finite_outputs():
    agent = AecAgent(SMALL, seed=0)
    flat = np.full((240, 320), 77, np.uint8)
    for k in range(12):
        a, res = agent.step(flat, flat, new_fixation=k % 10 == 0, vergence=0.0)
        assert 0 <= a < 11
        assert np.isfinite(res.pooled).all() and np.isfinite(res.reward)
    assert all(np.isfinite(g.bases_).all() for g in agent.encoder.gassoms.values())


def test_evaluation_mode_changes_nothing():
    agent = AecAgent(SMALL, seed=0)
    rig = SyntheticPlaneRig(seed=0, n_train=2, n_test=1)
    _run(agent, rig, 11, 0)
    before = agent.state_dict()
    left, right = rig.render()
    for k in range(5):
        agent.step(left, right, new_fixation=k == 0, learn=False, greedy=True, vergence=3.0)
    _assert_same(agent.state_dict(), before)


def test_encoder_features_are_scaled_per_spec():
    agent = AecAgent(SMALL, seed=0)
    rig = SyntheticPlaneRig(seed=1, n_train=2, n_test=1)
    norms = []
    for k in range(30):
        left, right = rig.render()
        res = agent.observe(left, right, new_fixation=k % 10 == 0)
        norms.append(np.linalg.norm(res.pooled))
        assert res.reward == pytest.approx(-np.mean(list(res.errors.values())))
        rig.saccade_to_pixel(0, 0)
    assert max(norms) <= 1.0 + 1e-6 and max(norms) > 0.05
