"""AecEncoder (aec_nodes.agent): the encoder node's split into encode_frame + learn_frame, no ROS."""

from __future__ import annotations

import numpy as np
import pytest


def _small_encoder(seed: int):
    from aec_nodes.agent import AecEncoder, AgentConfig
    from aec_nodes.gassom import GassomConfig
    from aec_nodes.nac import NacConfig

    cfg = AgentConfig(gassom=GassomConfig(n_subspaces=16, map_shape=(4, 4)), nac=NacConfig(n_features=64), vergence_code=0)
    return AecEncoder(cfg, np.random.default_rng(seed))


def _frames(n: int) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(7)
    base = rng.integers(0, 256, (240, 340), dtype=np.uint8)
    return [(base[:, k: k + 320].copy(), base[:, k + 3: k + 323].copy()) for k in range(n)]


def test_encoder_split_equals_observe_and_the_update_it_replaces() -> None:
    """encode_frame + learn_frame (the node's order) == observe == the pre-split reference."""
    frames = _frames(12)
    split, whole, ref = _small_encoder(3), _small_encoder(3), _small_encoder(3)
    for k, (left, right) in enumerate(frames):
        fix = k % 5 == 0
        a, pending = split.encode_frame(left, right)
        split.learn_frame(pending, new_fixation=fix)
        b = whole.observe(left, right, new_fixation=fix)
        # the reference: per-scale encode, reset + partial_fit, then the scaler (pre-split order)
        from aec_nodes.patches import scale_patches, vergence_patches, wide_scale_spec

        raw = []
        errs = []
        patches = {**vergence_patches(left, right),
                   "wide": scale_patches(left, right, wide_scale_spec(12))}
        for name, x in patches.items():
            g = ref.gassoms[name]
            enc = g.encode(x)
            raw.append(enc.responses.mean(axis=0))
            errs.append(float(enc.errors.mean()))
            if fix:
                g.reset_sequence()
            g.partial_fit(x, enc)
        pooled = ref.scaler(np.concatenate(raw))
        for res in (a, b):
            np.testing.assert_array_equal(res.pooled, pooled)
            # -E_avg (Eq. 10), float32 as the reward travels on the wire (/aec/reward)
            assert res.reward == float(np.float32(-np.mean(errs)))
            assert abs(res.reward + float(np.mean(errs))) <= 1e-7 * abs(float(np.mean(errs)))
    for name in split.gassoms:
        np.testing.assert_array_equal(split.gassoms[name].bases_, ref.gassoms[name].bases_)
        np.testing.assert_array_equal(whole.gassoms[name].bases_, ref.gassoms[name].bases_)
    assert split.n_frames_ == whole.n_frames_ == len(frames)


def test_encoder_learn_frame_rejects_a_stale_pending_frame() -> None:
    enc = _small_encoder(0)
    (l0, r0), (l1, r1) = _frames(2)
    _, old = enc.encode_frame(l0, r0)
    _, new = enc.encode_frame(l1, r1)
    enc.learn_frame(new)
    with pytest.raises(ValueError, match="expected the pending frame of update 1"):
        enc.learn_frame(old)
