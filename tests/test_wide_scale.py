"""The optional fourth, wide vergence scale (AgentConfig.wide_scale): off = the paper's agent;
on = a 20 x 20 input whose patches still match at disparities the coarse scale has lost."""

import json

import numpy as np
import pytest

from aec_nodes.agent import AecAgent, AgentConfig
from aec_nodes.nac import NacConfig
from aec_nodes.patches import downsample, scale_patches, vergence_patches, wide_scale_spec
from aec_nodes.state import load_state, save_state


def _smooth_texture(rng, shape=(240, 400)):
    """Low-pass noise (natural-image-like: most power at low frequencies)."""
    f = np.fft.rfft2(rng.standard_normal(shape))
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.rfftfreq(shape[1])[None, :]
    img = np.fft.irfft2(f / np.maximum(np.hypot(fx, fy), 1.0 / 64) ** 1.5, s=shape)
    img = (img - img.min()) / np.ptp(img) * 255
    return img.astype(np.uint8)


def _shifted_pair(shift, seed=0):
    tex = _smooth_texture(np.random.default_rng(seed))
    return tex[:, 40:360], tex[:, 40 + shift:360 + shift]


def _overlap_correlation(x, lag):
    """Mean correlation, over patches, of the right half's columns 0..9-lag with the left
    half's columns lag..9: how well a patch pair still shares content at a disparity of
    ``lag`` pixels of its scale (None when fewer than 3 columns are shared)."""
    if 10 - lag < 3:
        return None
    left = x[:, :100].reshape(-1, 10, 10)[:, :, lag:].reshape(len(x), -1)
    right = x[:, 100:].reshape(-1, 10, 10)[:, :, :10 - lag].reshape(len(x), -1)
    left = left - left.mean(axis=1, keepdims=True)
    right = right - right.mean(axis=1, keepdims=True)
    return float(np.mean(np.sum(left * right, axis=1) / np.sqrt(
        np.sum(left**2, axis=1) * np.sum(right**2, axis=1))))


def test_bad_factors_are_rejected():
    for bad in (0, 3, -4, 2.0):
        with pytest.raises(ValueError, match="wide-scale factor"):
            wide_scale_spec(bad)
    with pytest.raises(ValueError, match="wide-scale factor"):
        AgentConfig.with_policy(NacConfig(), wide_scale=5)


def test_wide_patches_are_the_down_sampled_window_at_the_vergence_stride():
    left, right = _shifted_pair(4)
    x = scale_patches(left, right, wide_scale_spec(12))
    assert x.shape == (9, 200) and x.dtype == np.float32
    # patch (row 1, col 2) of the 20 x 20 input of the centred 240 px window
    small = downsample(left[:, 40:280], 12)
    raw = small[5:15, 10:20].astype(np.float64).ravel()
    want = (raw - raw.mean()) / raw.std() / np.sqrt(200)
    np.testing.assert_allclose(x[5, :100], want, atol=1e-5)


def test_wide_patches_still_share_content_where_the_coarse_patches_do_not():
    # 36 px is about the head's largest test error (8 deg at 256 px focal length): 9 px of the
    # coarse scale (1 of a patch's 10 columns left in common), 3 px of the wide scale's
    left, right = _shifted_pair(36)
    wide = scale_patches(left, right, wide_scale_spec(12))
    assert _overlap_correlation(wide, 3) > 0.95
    assert _overlap_correlation(wide, 0) < 0.9  # the shift is there, and visible
    assert _overlap_correlation(vergence_patches(left, right)["coarse"], 9) is None


def test_files_from_before_the_option_load_as_three_scale_agents():
    paper = AgentConfig.with_policy(NacConfig(), wide_scale=0)
    old = json.loads(paper.to_json())
    del old["wide_scale"]
    assert AgentConfig.from_json(json.dumps(old)) == paper


def test_off_is_the_papers_agent_and_on_adds_a_scale_after_the_others():
    left, right = _shifted_pair(8)
    paper = AecAgent(AgentConfig.with_policy(NacConfig(), wide_scale=0), seed=3)
    wide = AecAgent(AgentConfig(), seed=3)  # the default
    assert AgentConfig().wide_scale == 12 and AgentConfig().n_pooled == 1296
    assert AgentConfig.with_policy(NacConfig()) == AgentConfig()
    a = paper.encoder.observe(left, right, learn=False)
    b = wide.encoder.observe(left, right, learn=False)
    assert a.raw.shape == (972,) and b.raw.shape == (1296,)
    assert list(b.errors) == ["coarse", "medium", "fine", "wide"]
    np.testing.assert_array_equal(b.raw[:972], a.raw)  # same bases for the paper's scales
    assert b.reward == pytest.approx(-np.mean(list(b.errors.values())))
    assert b.reward != pytest.approx(a.reward)


def test_a_wide_agent_saves_and_loads_and_refuses_a_three_scale_file(tmp_path):
    left, right = _shifted_pair(8)
    cfg = AgentConfig.with_policy(NacConfig(), wide_scale=12)
    agent = AecAgent(cfg, seed=1)
    for i in range(3):
        agent.step(left, right, new_fixation=i == 0, vergence=2.0)
    save_state(tmp_path / "w.npz", agent.state_dict())
    back = AecAgent.from_state(load_state(tmp_path / "w.npz"))
    assert back.config == cfg
    np.testing.assert_array_equal(back.encoder.gassoms["wide"].bases_,
                                  agent.encoder.gassoms["wide"].bases_)
    with pytest.raises(Exception, match="another configuration"):
        paper = AgentConfig.with_policy(NacConfig(), wide_scale=0)
        AecAgent(paper, seed=1).load_state_dict(load_state(tmp_path / "w.npz"))


def test_the_wide_scale_can_feed_the_policy_without_joining_the_reward():
    left, right = _shifted_pair(8)
    both = AecAgent(AgentConfig(), seed=3).encoder.observe(left, right, learn=False)
    cfg = AgentConfig.with_policy(NacConfig(), wide_in_reward=False)
    features_only = AecAgent(cfg, seed=3).encoder.observe(left, right, learn=False)
    np.testing.assert_array_equal(features_only.raw, both.raw)
    paper_three = [features_only.errors[k] for k in ("coarse", "medium", "fine")]
    # the reward is -E_avg rounded to float32 (its precision on the wire, /aec/reward)
    assert features_only.reward == pytest.approx(-sum(paper_three) / 3, rel=1e-7)
    assert both.reward == pytest.approx(-sum(both.errors.values()) / 4, rel=1e-7)
    assert both.reward != pytest.approx(features_only.reward, rel=1e-4)  # the wide error counts
    for r in (both.reward, features_only.reward):
        assert r == float(np.float32(r))


def _wide_error_after_learning(gain, frames=300):
    """The wide scale's mean reconstruction error after ``frames`` GASSOM updates on views of
    one smooth texture at zero disparity (fast rates, no decay, so the test is short)."""
    from aec_nodes.gassom import GassomConfig

    cfg = AgentConfig.with_policy(NacConfig(), gassom=GassomConfig(lr_start=0.008, lr_tau=1e9),
                                  wide_rate_gain=gain)
    enc = AecAgent(cfg, seed=0).encoder
    rng = np.random.default_rng(1)
    tex = _smooth_texture(rng, (480, 800))

    def view():
        r, c = rng.integers(0, 240), rng.integers(0, 480)
        return tex[r:r + 240, c:c + 320], tex[r:r + 240, c:c + 320]

    def error():
        return float(np.mean([enc.encode_frame(*view(), learn=False)[0].errors["wide"]
                              for _ in range(10)]))

    before = error()
    for i in range(frames):
        _, pending = enc.encode_frame(*view())
        enc.learn_frame(pending, new_fixation=i % 10 == 0)
    return before, error()


def test_the_wide_scale_learns_per_frame_like_the_others():
    """A GASSOM update sums over the frame's patches: the wide scale's 9 against the paper's
    scales' 100. The default gain (100 / 9) makes its bases learn; at gain 1 they barely move."""
    cfg = AgentConfig()
    assert cfg.wide_gassom.lr_start == pytest.approx(cfg.gassom.lr_start * 100 / 9)
    start, equalised = _wide_error_after_learning(None)
    _, ungained = _wide_error_after_learning(1.0)
    assert start - equalised > 0.05
    assert start - equalised > 4 * (start - ungained)


def test_old_state_files_keep_the_wide_scale_learning_rate_they_trained_with(tmp_path):
    d = json.loads(AgentConfig().to_json())
    del d["wide_rate_gain"]
    assert AgentConfig.from_json(json.dumps(d)).wide_rate_gain == 1.0
    # a three-scale file from before the gain still loads into a fresh three-scale agent
    paper = AgentConfig.with_policy(NacConfig(), wide_scale=0)
    state = AecAgent(paper, seed=0).state_dict()
    old = json.loads(str(state["encoder"]["config"]))
    del old["wide_rate_gain"]
    state["encoder"]["config"] = np.array(json.dumps(old))
    save_state(tmp_path / "old.npz", state)
    AecAgent(paper, seed=1).load_state_dict(load_state(tmp_path / "old.npz"))
    with pytest.raises(ValueError, match="wide_rate_gain"):
        AgentConfig(wide_rate_gain=0.0)
