"""The speed work on a training frame changes no number: 2 000 frames of the in-process driver on
the head rig learn bit-identical weights to the code before it, and the per-stage profile
(``python -m aec_nodes.bench --profile``) times the driver without changing what it computes.

``EXPECTED`` was computed by ``_digests(2000)`` of this file run against commit 540a398 (before
the speed changes; its cores are those of 7252795) in a separate git worktree, and the same
digests come out of c17ada8, the last commit before the speed changes:

    git worktree add /tmp/aec-old 540a398
    cd /tmp/aec-old && OPENBLAS_NUM_THREADS=1 /work/main/.venv/bin/python -c \\
        "import sys; sys.path[:0] = ['.', '/work/main/tests']; \\
         import test_frame_speed as t; print(t._digests(2000))"

The configuration is spelled out (four scales, a 9-curve vergence code, no averaged weights,
lbaim saccades) so a
later change of a default does not silently change what is compared; a deliberate change of
the learner's numbers must re-record ``EXPECTED`` from the commit before that change.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from helpers import hash_tree

FRAMES = 2000

# sha256 of the state after FRAMES frames at commit 540a398 (see the module docstring)
EXPECTED = {
    "encoder": "e47b4011c83ba95b60bf1f0b7ed6441b745bd416b66788b3bd36e8ace1cf0cf7",
    "policy": "786a18530bc13dc8c90dce36eebf4431636f4714f45af3f7795b2bca0b50824e",
    "trajectory": "8241fd04e006d8f02ee8baba60bf3bf25073bdbc2e9f5af13d8f219aa85ca975",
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
    chooser = SaccadeChooser("lbaim", np.random.default_rng([seed, 1]), rig=rig)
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
def test_2000_head_frames_learn_the_old_commits_weights() -> None:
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
    assert set(STAGES) <= set(prof) and all(prof[s] >= 0 for s in STAGES[:-1])
    assert abs(sum(prof.shares().values()) - 1.0) < 1e-9
    assert profiled.frame_ == plain.frame_ == 150
    assert _digests(0, plain) == _digests(0, profiled)
    # the wrappers are gone afterwards
    assert "render" not in vars(profiled.rig)
