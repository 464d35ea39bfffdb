"""The in-process driver learns what the ROS graph learns: the same seed gives the same numbers.

A lock-step graph run (the launcher, its nodes each with their own generators, every number
on the wire) and :class:`aec_nodes.training.Trainer` with the same seed and schedule end with
the same encoder and policy state, array for array and bit for bit, after saccades and scene
changes. This holds because the driver takes the graph's order and streams: the saccade is
chosen at a fixation's last frame from its images and the bases before its update, converted
at that frame's pose and applied with its vergence action; the BAIM feature subsets and the
targets come from the encoder's and the scheduler's streams; the reward is float32, as on the
wire. ``scripts/compare_runners.py`` finds the first frame at which two such runs part.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import FPF, PER_SCENE, GraphRun

FRAMES = 200  # 15 saccades and 5 scene changes (a scene every PER_SCENE fixations)


def _assert_same_tree(graph: object, driver: object, path: str = "") -> None:
    """Every entry of the driver's state tree is in the graph's file, equal to the last bit."""
    if isinstance(driver, dict):
        assert isinstance(graph, dict), path
        for key, value in driver.items():
            assert key in graph, f"{path}/{key} missing from the graph's checkpoint"
            _assert_same_tree(graph[key], value, f"{path}/{key}")
        return
    a, b = np.asarray(graph), np.asarray(driver)
    assert a.dtype == b.dtype and a.shape == b.shape, (path, a.dtype, b.dtype, a.shape, b.shape)
    if a.dtype.kind in "fc":
        assert np.array_equal(a, b, equal_nan=True), f"{path}: up to {np.nanmax(np.abs(a - b))} apart"
    else:
        assert np.array_equal(a, b), path


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("policy", ["random", "lbaim"])
def test_graph_and_driver_learn_the_same_state(tmp_path, ros_domain_id, policy) -> None:
    from aec_nodes.agent import AecAgent, AgentConfig
    from aec_nodes.rigs import make_rig
    from aec_nodes.saccade_policy import SaccadeChooser
    from aec_nodes.state import load_state
    from aec_nodes.training import Trainer, TrainingConfig

    run = GraphRun(tmp_path, 0, f"saliency.kind={policy}",
                   *(f"{n}.checkpoint_every_frames={FRAMES}" for n in ("encoder", "vergence_policy")),
                   composed=True)  # fmt: skip
    try:
        run.wait_checkpoints(FRAMES, timeout=600)
    finally:
        assert run.stop(timeout=90) == 0, run.output()[-5000:]
    encoder = load_state(run.ckpt / f"encoder_{FRAMES:08d}.npz")["encoder"]
    policy_state = load_state(run.ckpt / f"vergence_policy_{FRAMES:08d}.npz")["policy"]

    rig = make_rig("head", seed=0)
    agent = AecAgent(AgentConfig.from_json(str(np.asarray(encoder["config"]))), seed=0)
    trainer = Trainer(rig, agent, TrainingConfig(frames=FRAMES, frames_per_fixation=FPF,
                                                 fixations_per_scene=PER_SCENE, progress_every=0),
                      saccades=SaccadeChooser.for_seed(policy, 0, rig=rig), seed=0, log=None)
    for _ in range(FRAMES):
        trainer.frame_step()
    assert trainer.saccades.saccades_ == FRAMES // FPF - FRAMES // (FPF * PER_SCENE)
    state = agent.state_dict()
    _assert_same_tree(encoder, state["encoder"], "encoder")
    _assert_same_tree(policy_state, state["policy"], "policy")
