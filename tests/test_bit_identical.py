"""Speed work changes no number: 2 000 frames of the in-process driver on the head rig and on
the pairs rig, set up as ``aec_nodes.inprocess_run`` sets them up (the default agent: four
scales, a 9-curve vergence code over the rig's range, the policy's averaged weights; lbaim
saccades; the tests on a rig of their own), learn bit-identical weights and take bit-identical
rewards and actions to the recorded ones, and a Fig. 5 test of the result gives bit-identical
errors.

``EXPECTED`` holds sha256 digests that ``_digests(env, FRAMES)`` of this file printed at the
commit where the pairs rig came to draw its saccade target after the vergence action and a
fixation's error came to be noted before its saccade (2026-12-18; before it they were those of
84a8869, which the speed changes up to then left untouched):

    OPENBLAS_NUM_THREADS=1 .venv/bin/python -c "import sys; sys.path[:0] = ['.', 'tests']; \\
        import test_bit_identical as t; print({e: t._digests(e) for e in t.ENVS})"

(for an older commit: run that in a ``git worktree`` of it with this file's directory on the
path). A deliberate change of the learner's numbers re-records ``EXPECTED`` in the commit that
makes it (and says so in its message); a speed change must leave them as they are.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from helpers import hash_tree  # keys, dtypes, shapes and bytes of a state tree

FRAMES = 2000
EVAL_CONDITIONS = 6  # an evenly spaced subset of the Fig. 5 test conditions
ENVS = ("head", "pairs")

# sha256 of each part after FRAMES frames (see the module docstring)
EXPECTED: dict[str, dict[str, str]] = {
    "head": {
        "encoder": "8928aff7f6bfceadde38a21c29a3b41c91a521069e16d29e24bd8e0740bca44c",
        "policy": "1f489adee13d475f68a6635f5cff59ba0bcc90c9dfea3d8430d5402ce5cc7290",
        "trajectory": "73dc8a648e705d0d9225892030004e48cbf49d65340a4f991d37419bc44d91aa",
        "evaluation": "d8ac4fcf540da0245c7982fba9089e2618be36b9b9b736ce2dae6b074c72796d",
    },
    "pairs": {
        "encoder": "5dd63cc616811301205259dcc0cfc60ce24a806e8fe72a037eaa203bc4d2cb41",
        "policy": "ee3c794aa48eb4354377759405c4d9cc8155a0a75f5b9f1e6ed271445cdd8586",
        "trajectory": "b180bc47938c0c7d16bbc22ad08d3b825bac23ae6573725a6f14145772b7e5b5",
        "evaluation": "6dd4dcf175326ad847dc30c1af727847fc51cc3947fa851acfc2d5cb1696fc8f",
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
    chooser = SaccadeChooser.for_seed("lbaim", seed, rig=rig)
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
def test_2000_frames_are_bit_identical_to_the_recorded_run(env: str) -> None:
    assert _digests(env) == EXPECTED[env]
