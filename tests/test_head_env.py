"""Gymnasium wrapper sim_head/Head-v0: env checker, spaces, determinism, truncation, bad input."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim_head  # noqa: F401 - registers the ids
from sim_head.head import HeadConfig
from sim_head.head_env import HeadEnv

CFG = HeadConfig(texture_sources=("procedural",), n_procedural=(8, 4), texture_size=256)


def test_passes_the_gymnasium_env_checker():
    env = gym.make("sim_head/Head-v0", config=CFG, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker's warnings count as failures
        check_env(env.unwrapped, skip_render_check=False)
    frame = env.unwrapped.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    env.close()


def test_registered_id_and_spaces():
    env = gym.make("sim_head/Head-v0", config=CFG, max_episode_steps=5)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"left", "right"}
    for im in obs.values():
        assert im.shape == (240, 320) and im.dtype == np.uint8
    space = env.unwrapped.action_space
    assert space.shape == (3,)
    assert space.low == pytest.approx([-math.radians(30), -math.radians(30), 0.0])
    assert space.high == pytest.approx([math.radians(30), math.radians(30), math.radians(50)])
    assert {"ideal_vergence", "vergence_error", "fixation_depth", "fixation_point"} <= set(info)
    env.close()


def test_same_seed_same_rollout():
    a, b = HeadEnv(CFG), HeadEnv(CFG)
    oa, _ = a.reset(seed=123)
    ob, _ = b.reset(seed=123)
    assert all(np.array_equal(oa[k], ob[k]) for k in oa)
    rng = np.random.default_rng(0)
    for _ in range(4):
        action = rng.uniform(a.action_space.low, a.action_space.high).astype(np.float32)
        sa, ra, ta, tra, ia = a.step(action)
        sb, rb, tb, trb, ib = b.step(action)
        assert all(np.array_equal(sa[k], sb[k]) for k in sa)
        assert (ra, ta, tra) == (rb, tb, trb) == (0.0, False, False)
        assert ia["ideal_vergence"] == ib["ideal_vergence"]
    oc, _ = a.reset(seed=124)
    assert not np.array_equal(oc["left"], oa["left"])


def test_step_moves_the_eyes_and_truncates():
    env = HeadEnv(CFG, max_episode_steps=3)
    env.reset(seed=1)
    depth = 1.0
    ideal = 2 * math.atan(0.034 / depth)
    obs, reward, terminated, truncated, info = env.step(np.array([0.0, 0.0, ideal], np.float32))
    assert env.sim.pose.vergence == pytest.approx(ideal, abs=1e-6)
    assert info["vergence_error"] == pytest.approx(env.sim.pose.vergence - info["ideal_vergence"])
    assert info["frame_index"] == 1 and not truncated
    env.step(np.zeros(3, np.float32))
    *_, truncated, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))  # tilt beyond the limit
    assert truncated
    assert info["clamped"] == ("eyes_tilt",)
    assert env.sim.pose.tilt == pytest.approx(math.radians(30))


def test_rejects_malformed_actions_and_parameters():
    env = HeadEnv(CFG)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="max_episode_steps"):
        HeadEnv(CFG, max_episode_steps=0)
    with pytest.raises(ValueError, match="split"):
        HeadEnv(CFG, split="val")


def test_test_split_env_uses_held_out_textures():
    env = HeadEnv(CFG, split="test")
    env.reset(seed=0)
    assert env.sim.scene.split == "test"
    assert {env.sim.bank.split_of(n) for n in env.sim.scene.texture_names} == {"test"}
