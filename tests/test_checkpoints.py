"""Checkpoint files: one naming rule, found the same way by the launcher, the main job and the
offline evaluation; half-written ``*.npz.tmp.npz`` leftovers are never taken for checkpoints;
a resumed graph starts from a complete set only (every saving node's file of one frame)."""

from __future__ import annotations

import numpy as np
import pytest

from aec_nodes.checkpoints import (
    checkpoint_frames,
    checkpoint_name,
    complete_sets,
    find_checkpoints,
    newest_checkpoint,
    newest_complete_set,
    parse_checkpoint_name,
)
from aec_nodes.graph_spec import GraphError, GraphSpec, NodeSpec, apply_initial_state
from aec_nodes.state import save_state


def _touch(folder, *names):
    for name in names:
        save_state(folder / name, {"encoder": {"x": np.zeros(1)}})  # a learned part


def test_names_round_trip_and_leftovers_do_not_parse():
    assert checkpoint_name("vergence_policy", 1000) == "vergence_policy_00001000.npz"
    assert parse_checkpoint_name("vergence_policy_00001000.npz") == ("vergence_policy", 1000)
    assert parse_checkpoint_name("encoder_00001000.npz.tmp.npz") is None
    assert parse_checkpoint_name("encoder.npz") is None
    with pytest.raises(ValueError, match="frames >= 0"):
        checkpoint_name("encoder", -1)


def test_find_groups_by_frames_and_skips_leftovers(tmp_path):
    (tmp_path / "sub").mkdir()
    _touch(tmp_path, "encoder_00000010.npz", "vergence_policy_00000010.npz",
           "encoder_00000020.npz.tmp.npz")
    _touch(tmp_path / "sub", "encoder_00000020.npz")
    found = find_checkpoints([tmp_path])
    assert [c.frames for c in found] == [10, 20]
    assert {p.name for p in found[0].files} == {"encoder_00000010.npz",
                                                "vergence_policy_00000010.npz"}
    assert [c.frames for c in find_checkpoints([tmp_path], recursive=False)] == [10]


def test_newest_is_by_frames_per_node_and_the_launcher_uses_it(tmp_path):
    _touch(tmp_path, "encoder_00000010.npz", "encoder_00000900.npz",
           "encoder_00001000.npz.tmp.npz", "encoder_extra_00005000.npz")
    assert newest_checkpoint(tmp_path, "encoder") == tmp_path / "encoder_00000900.npz"
    assert newest_checkpoint(tmp_path, "vergence_policy") is None
    graph = GraphSpec("g", (NodeSpec("encoder", "m"), NodeSpec("vergence_policy", "m")))
    started = apply_initial_state(graph, tmp_path)
    assert started.node("encoder").params["initial_state"] == str(
        (tmp_path / "encoder_00000900.npz").resolve())
    assert "initial_state" not in started.node("vergence_policy").params
    (tmp_path / "empty").mkdir()
    _touch(tmp_path / "empty", "encoder_00000010.npz.tmp.npz")
    with pytest.raises(GraphError, match="no <node>_<frame>.npz"):
        apply_initial_state(graph, tmp_path / "empty")


SET = ("sim_head", "encoder", "vergence_policy", "saccade_scheduler")


def _save_set(folder, frames, nodes=SET, *, said=None):
    """Every node's checkpoint file of ``frames`` (the head's JSON, the others' state files),
    each saying ``said`` (default ``frames``) inside."""
    from aec_wire.checkpoint_files import write_json_atomically

    said = frames if said is None else said
    for node in nodes:
        if node == "sim_head":
            write_json_atomically(folder / checkpoint_name(node, frames, ".json"),
                                  {"format": "sim_head-state", "version": 1, "frames": said})
        else:
            save_state(folder / checkpoint_name(node, frames), {"node": {"frames": said}})


def test_a_set_missing_one_learners_file_is_not_chosen(tmp_path):
    """A run killed between two nodes' files of frame 1 500 (the encoder's written, the
    policy's not): the newest complete set is frame 1 000's, whatever the file times."""
    _save_set(tmp_path, 1000)
    _save_set(tmp_path, 1500, [n for n in SET if n != "vergence_policy"])
    save_state(tmp_path / "vergence_policy_00001500.npz.tmp.npz", {"node": {"frames": 1500}})
    found = newest_complete_set(tmp_path, SET)
    assert found is not None and found.frames == 1000
    assert [p.name for p in found.files] == [
        "sim_head_00001000.json", "encoder_00001000.npz", "vergence_policy_00001000.npz",
        "saccade_scheduler_00001000.npz"]
    assert [c.frames for c in complete_sets(tmp_path, SET)] == [1000]
    # the learners alone (a graph without the head and the scheduler) have both frames
    assert newest_complete_set(tmp_path, ("encoder", "saccade_scheduler")).frames == 1500
    _save_set(tmp_path, 1500, ["vergence_policy"])
    assert newest_complete_set(tmp_path, SET).frames == 1500


def test_a_file_that_says_another_frame_is_not_paired(tmp_path):
    _save_set(tmp_path, 500)
    _save_set(tmp_path, 1000)
    _save_set(tmp_path, 1000, ["saccade_scheduler"], said=900)  # a copied-in foreign file
    assert newest_complete_set(tmp_path, SET).frames == 500
    assert checkpoint_frames(tmp_path / "sim_head_00001000.json") == 1000
    assert newest_complete_set(tmp_path / "nothing", SET) is None


def test_resume_graph_starts_every_saving_node_from_the_newest_set(tmp_path):
    from aec_nodes.graph_spec import (
        append_resume_log,
        read_resume_log,
        resume_graph,
        saving_nodes,
    )

    ckpt = tmp_path / "checkpoints"
    ckpt.mkdir()
    _save_set(ckpt, 0)
    _save_set(ckpt, 500)
    _save_set(ckpt, 1000, SET[:2])
    saver = {"checkpoint_dir": str(ckpt), "checkpoint_every_frames": 500}
    graph = GraphSpec("g", (
        NodeSpec("recorder", "aec_nodes.tools.recorder", params={"output": str(tmp_path / "bag")}),
        *(NodeSpec(n, "m", params=dict(saver)) for n in SET), NodeSpec("saliency", "m"),
    ))  # fmt: skip
    assert saving_nodes(graph) == SET
    resume = resume_graph(graph)
    assert resume.checkpoint.frames == 500
    assert resume.graph.node("sim_head").params["initial_state"] == str(
        (ckpt / "sim_head_00000500.json").resolve())
    assert resume.graph.node("saccade_scheduler").params["initial_state"].endswith(
        "saccade_scheduler_00000500.npz")
    assert "initial_state" not in resume.graph.node("saliency").params
    assert resume.bag == f"{tmp_path / 'bag'}-resume1"
    assert resume.graph.node("recorder").params["output"] == resume.bag
    append_resume_log(ckpt, resume, "--resume")
    (tmp_path / "bag-resume1").mkdir()
    assert resume_graph(graph).bag == f"{tmp_path / 'bag'}-resume2"
    assert [(e["frames"], e["reason"]) for e in read_resume_log(ckpt)] == [(500, "--resume")]
    off = apply_overrides_(graph, "saccade_scheduler.checkpoint_every_frames=0")
    with pytest.raises(GraphError, match="saccade_scheduler save no checkpoints"):
        resume_graph(off)
    with pytest.raises(GraphError, match="no complete checkpoint set"):
        resume_graph(apply_overrides_(graph, *(f"{n}.checkpoint_dir={tmp_path}" for n in SET)))


def apply_overrides_(graph, *items):
    from aec_nodes.graph_spec import apply_overrides

    return apply_overrides(graph, list(items))


def test_the_launcher_refuses_a_resume_without_a_complete_set(tmp_path):
    """One line, exit 2, nothing started."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    (tmp_path / "checkpoints").mkdir()
    _save_set(tmp_path / "checkpoints", 500, SET[:3])
    sets = [f"--set={n}.checkpoint_every_frames=500" for n in SET]
    result = subprocess.run(
        [sys.executable, "-m", "aec_nodes.tools.launch", "aec_nodes", "train_head.launch.yaml",
         *sets, "--resume", str(tmp_path)], capture_output=True, text=True, cwd=root, timeout=60,
        check=False)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.splitlines() == [
        ("aec-launch: error: --resume: no complete checkpoint set of encoder, vergence_policy, "
         f"saccade_scheduler, sim_head in {tmp_path / 'checkpoints'}")]
    assert result.stdout == ""


def test_initial_state_starts_the_learners_only(tmp_path):
    """``--initial-state`` is a new run from learned weights: the head's JSON and the
    scheduler's state are not taken, even when they are newer than the learners' files."""
    from aec_nodes.state import save_state

    save_state(tmp_path / "encoder_00001000.npz", {"encoder": {"x": np.zeros(2)}})
    save_state(tmp_path / "vergence_policy_00001000.npz", {"policy": {"x": np.zeros(2)}})
    save_state(tmp_path / "saccade_scheduler_00002000.npz", {"scheduler": {"x": np.zeros(2)}})
    (tmp_path / "sim_head_00002000.json").write_text('{"frames": 2000}')
    graph = GraphSpec("g", tuple(NodeSpec(n, "m") for n in
                                 ("encoder", "vergence_policy", "saccade_scheduler", "sim_head")))
    started = apply_initial_state(graph, tmp_path)
    assert started.node("encoder").params["initial_state"].endswith("encoder_00001000.npz")
    assert started.node("vergence_policy").params["initial_state"].endswith(
        "vergence_policy_00001000.npz")
    assert "initial_state" not in started.node("saccade_scheduler").params
    assert "initial_state" not in started.node("sim_head").params
