"""The speed work on a training frame changes no number: 2 000 frames of the in-process driver on
the head rig learn bit-identical weights to the code before it, and the per-stage profile
(``python -m aec_nodes.bench --profile``) times the driver without changing what it computes.

``EXPECTED`` was computed by ``_digests(2000)`` of this file at the commit where a fixation's
vergence error came to be noted before its saccade (2026-12-18; the weights are those since the
driver took the ROS graph's saccade order, and before it those of 540a398, which the speed
changes up to then left untouched):

    OPENBLAS_NUM_THREADS=1 .venv/bin/python -c "import sys; sys.path[:0] = ['.', 'tests']; \\
        import test_frame_speed as t; print(t._digests(2000))"

The configuration is spelled out (four scales, a 9-curve vergence code, no averaged weights,
lbaim saccades) so a
later change of a default does not silently change what is compared; a deliberate change of
the learner's numbers re-records ``EXPECTED`` in the commit that makes it.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from helpers import hash_tree

FRAMES = 2000

# sha256 of the state after FRAMES frames (see the module docstring)
EXPECTED = {
    "encoder": "8928aff7f6bfceadde38a21c29a3b41c91a521069e16d29e24bd8e0740bca44c",
    "policy": "4951c206880b7dc06e15ded3539e18cffac7278acc09a00788e8661dcf08b8f7",
    "trajectory": "86da2609fdf070c2052cf8ea9710460391dd1f515d80c191b2d6aa8bf984f499",
}


def _trainer(seed: int = 0, threads: int | None = None):
    from aec_nodes.agent import AecAgent, AgentConfig
    from aec_nodes.nac import NacConfig
    from aec_nodes.rigs import make_rig
    from aec_nodes.saccade_policy import SaccadeChooser
    from aec_nodes.training import Trainer, TrainingConfig

    # greedy_average_share=0: the commit had no averaged weights (training is the same either
    # way, but the average is part of the policy's state)
    cfg = AgentConfig.with_policy(NacConfig(greedy_average_share=0.0), wide_scale=12,
                                  vergence_code=9, vergence_code_range=(0.0, 16.0))
    rig = make_rig("head", seed=seed)
    chooser = SaccadeChooser.for_seed("lbaim", seed, rig=rig)
    kwargs = {}
    if threads is not None:  # the pipelined driver (not at 540a398)
        from aec_nodes.pipelined import PipelinedTrainer as Trainer

        kwargs["threads"] = threads
    return Trainer(rig, AecAgent(cfg, seed=seed), TrainingConfig(frames=FRAMES, progress_every=0),
                   saccades=chooser, seed=seed, log=None, **kwargs)


def _digests(frames: int, trainer=None) -> dict[str, str]:
    trainer = trainer or _trainer()
    traj = []
    for _ in range(frames):
        rec = trainer.frame_step()
        traj.append((rec.reward, rec.action))
    if hasattr(trainer, "wait_learning"):
        trainer.wait_learning()
    state = trainer.agent.state_dict()
    out = {}
    for part in ("encoder", "policy"):
        h = hashlib.sha256()
        hash_tree(h, state[part])
        out[part] = h.hexdigest()
    h = hashlib.sha256()
    hash_tree(h, {"traj": np.array(traj, dtype=np.float64),
                   "pose": np.array([getattr(trainer.rig.pose, k) for k in ("tilt", "version", "vergence")]),
                   "fixation_errors": np.array(trainer.fixation_errors_, dtype=np.float64)})
    out["trajectory"] = h.hexdigest()
    return out


@pytest.mark.slow
def test_2000_head_frames_learn_the_recorded_weights() -> None:
    assert _digests(FRAMES) == EXPECTED


@pytest.mark.slow
def test_pipelined_driver_learns_the_same_weights() -> None:
    trainer = _trainer(threads=2)
    try:
        assert _digests(FRAMES, trainer) == EXPECTED
    finally:
        trainer.close()


@pytest.mark.slow
def test_profiled_run_computes_the_same_numbers() -> None:
    from aec_nodes.frame_profile import STAGES, profile_frames

    plain, profiled = _trainer(), _trainer()
    for _ in range(150):
        plain.frame_step()
    prof = profile_frames(profiled, n_frames=50, warmup=100)
    # every timed stage ran (lbaim: a saliency map per fixation) and took time
    assert set(STAGES) <= set(prof) and all(prof[s] > 0 for s in STAGES[:-1]), prof
    assert abs(sum(prof.shares().values()) - 1.0) < 1e-9
    assert profiled.frame_ == plain.frame_ == 150
    assert _digests(0, plain) == _digests(0, profiled)
    # the wrappers are gone afterwards
    assert "render" not in vars(profiled.rig)
