"""Speed work changes no number: 2 000 frames of the in-process driver on the head rig and on
the pairs rig, set up as ``aec_nodes.inprocess_run`` sets them up (the default agent: four
scales, a 9-curve vergence code over the rig's range, the policy's averaged weights; lbaim
saccades; the tests on a rig of their own), learn bit-identical weights and take bit-identical
rewards and actions to commit 84a8869, and a Fig. 5 test of the result gives bit-identical
errors.

``EXPECTED`` holds sha256 digests that ``_digests(env, FRAMES)`` of this file printed when run
against 84a8869 in a separate git worktree (its packages imported first, this file's helpers
only use names that commit has):

    git worktree add /tmp/aec-84a8869 84a8869
    cd /tmp/aec-84a8869 && OPENBLAS_NUM_THREADS=1 /work/main/.venv/bin/python -c \\
        "import sys; sys.path[:0] = ['.', '/work/main/tests']; \\
         import test_bit_identical as t; print({e: t._digests(e) for e in t.ENVS})"

A deliberate change of the learner's numbers must re-record ``EXPECTED`` from the commit
before that change (and say so in its message); a speed change must leave them as they are.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from helpers import hash_tree  # keys, dtypes, shapes and bytes of a state tree

FRAMES = 2000
EVAL_CONDITIONS = 6  # an evenly spaced subset of the Fig. 5 test conditions
ENVS = ("head", "pairs")

# sha256 of each part after FRAMES frames at commit 84a8869 (see the module docstring)
EXPECTED: dict[str, dict[str, str]] = {
    "head": {
        "encoder": "e47b4011c83ba95b60bf1f0b7ed6441b745bd416b66788b3bd36e8ace1cf0cf7",
        "policy": "c978526d790b77e29d85ac37a11f0e57aaef7433e2115fe0eeed92b5d57aff4f",
        "trajectory": "b5a38f6d9c901a59ca9bb99063a2f98a9dbbea99c82a42b2383da637a5a8da4e",
        "evaluation": "83e6351bcf8ab4b4a47c7056292e1435f35bc23e4e32c462e371ce76def8686e",
    },
    "pairs": {
        "encoder": "faaffca812f6fe7cdb251fa64e6d95fd063bd7e5e53347b9a030922faf98e8ef",
        "policy": "ee1dd1c30536f7a7186dd56bc5953fe23b579622e0ec0b5c63c4fb0ed9f09cb6",
        "trajectory": "25724eb7bc789413b694e9b4b02c3afd72d2614bf1b94369723b6a6c88608abc",
        "evaluation": "e3ab922ff4da933cc3b3667b8f5316aa231e5b89cc084737179bb91f07fb1705",
    },
}


def _digest(tree: object) -> str:
    h = hashlib.sha256()
    hash_tree(h, tree)
    return h.hexdigest()


def _trainer(env: str, seed: int = 0):
    """The driver as ``inprocess_run`` builds it with its defaults and lbaim saccades."""
    from aec_nodes.agent import AecAgent, AgentConfig
    from aec_nodes.nac import NacConfig
    from aec_nodes.rigs import make_rig, vergence_range
    from aec_nodes.saccade_policy import SaccadeChooser
    from aec_nodes.training import Trainer, TrainingConfig

    cfg = AgentConfig.with_policy(NacConfig(), vergence_code_range=vergence_range(env))
    rig = make_rig(env, seed=seed)
    chooser = SaccadeChooser("lbaim", np.random.default_rng([seed, 1]), rig=rig)
    return Trainer(rig, AecAgent(cfg, seed=seed), TrainingConfig(frames=FRAMES, progress_every=0),
                   saccades=chooser, seed=seed, log=None, eval_rig=make_rig(env, seed=seed))


def _digests(env: str, frames: int = FRAMES) -> dict[str, str]:
    """Digests of the learned state, the frames' rewards and actions, and a Fig. 5 test."""
    from aec_nodes.vergence_eval import EVAL_SEED, evaluate_vergence

    trainer = _trainer(env)
    traj = []
    for _ in range(frames):
        rec = trainer.frame_step()
        traj.append((rec.reward, rec.action))
    state = trainer.agent.state_dict()
    ev = evaluate_vergence(trainer.agent, trainer.eval_rig, np.random.default_rng(EVAL_SEED),
                           max_conditions=EVAL_CONDITIONS)
    return {
        "encoder": _digest(state["encoder"]),
        "policy": _digest(state["policy"]),
        "trajectory": _digest({"traj": np.array(traj, dtype=np.float64),
                               "fixation_errors": np.array(trainer.fixation_errors_,
                                                           dtype=np.float64)}),
        "evaluation": _digest({"rmse": np.float64(ev.rmse), "initial": ev.initial_errors,
                               "final": ev.final_errors}),
    }


def test_digests_see_a_changed_bit() -> None:
    """The digest is not blind: one float32 bit flipped in a basis changes it."""
    a = {"bases": np.linspace(0, 1, 12, dtype=np.float32).reshape(3, 4)}
    b = {"bases": a["bases"].copy()}
    b["bases"].view(np.uint32)[1, 2] ^= 1
    assert _digest(a) != _digest(b)
    assert _digest(a) == _digest({"bases": a["bases"].copy()})


@pytest.mark.slow
@pytest.mark.parametrize("env", ENVS)
def test_2000_frames_are_bit_identical_to_84a8869(env: str) -> None:
    assert _digests(env) == EXPECTED[env]
