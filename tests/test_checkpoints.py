"""Checkpoint files: one naming rule, found the same way by the launcher, the main job and the
offline evaluation; half-written ``*.npz.tmp.npz`` leftovers are never taken for checkpoints."""

from __future__ import annotations

import numpy as np
import pytest

from aec_nodes.checkpoints import (
    checkpoint_name,
    find_checkpoints,
    newest_checkpoint,
    parse_checkpoint_name,
)
from aec_nodes.graph_spec import GraphError, GraphSpec, NodeSpec, apply_initial_state
from aec_nodes.state import save_state


def _touch(folder, *names):
    for name in names:
        save_state(folder / name, {"x": np.zeros(1)})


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
