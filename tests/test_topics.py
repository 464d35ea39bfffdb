"""Topic names are defined once, in aec_wire.topics: no node, tool or the head node spells one;
they are relative (a node's namespace moves the graph) but for the conventional absolute ones."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from aec_wire import topics

ROOT = Path(__file__).resolve().parents[1]
# spelled names, absolute or relative, whole or as the start of an f-string (f"/head/{eye}/...")
SPELLED = re.compile(r"^/(clock|tf|tf_static)$|^/?(head|aec)/[\w/]*$")
RELATIVE = re.compile(r"^(head|aec)/\w+(/\w+)*$|^robot_description$")
ABSOLUTE = {"/clock", "/tf", "/tf_static"}  # by ROS convention one per domain
USERS = sorted([*(ROOT / "aec_nodes/nodes").glob("*.py"), *(ROOT / "aec_nodes/tools").glob("*.py"),
                ROOT / "sim_head/head_node.py", ROOT / "sim_head/head_tf.py", ROOT / "aec_nodes/experiment.py",
                ROOT / "aec_nodes/evaluation/streams.py"])


@pytest.mark.parametrize("path", USERS, ids=lambda p: p.name)
def test_no_topic_name_is_spelled_outside_the_topics_module(path):
    tree = ast.parse(path.read_text())
    docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                  if isinstance(n, ast.Module | ast.ClassDef | ast.FunctionDef)
                  and n.body and isinstance(n.body[0], ast.Expr)}
    spelled = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)
               and isinstance(n.value, str) and id(n) not in docstrings and SPELLED.match(n.value)]
    assert spelled == [], f"{path.name} spells {spelled}; use aec_wire.topics"


def test_the_spelled_name_check_sees_absolute_relative_and_f_string_names():
    assert all(SPELLED.match(n) for n in ("/head/command", "aec/reward", "/head/", "/clock"))
    assert not any(SPELLED.match(n) for n in ("head", "dropping /aec/reward: ", "/headless"))


def test_eye_topics_and_their_errors():
    assert [topics.image_raw(e) for e in topics.EYES] == ["head/left/image_raw",
                                                          "head/right/image_raw"]
    assert topics.camera_info("right") == "head/right/camera_info"
    assert topics.depth("left") == "head/left/depth"
    with pytest.raises(ValueError, match="expected an eye in"):
        topics.image_raw("middle")


def test_names_are_distinct_and_relative_but_clock_and_tf():
    names = [getattr(topics, n) for n in topics.__all__ if n.isupper() and n != "EYES"]
    assert len(set(names)) == len(names)
    assert {n for n in names if n.startswith("/")} == ABSOLUTE
    assert all(RELATIVE.match(n) for n in names if n not in ABSOLUTE), names


def test_root_namespace_resolves_to_the_names_bags_were_recorded_with():
    """Existing bags name /head/... and /aec/...: the root namespace must give the same."""
    assert topics.resolve(topics.JOINT_STATES) == "/head/joint_states"
    assert topics.resolve(topics.image_raw("left")) == "/head/left/image_raw"
    assert topics.resolve(topics.REWARD) == "/aec/reward"
    assert topics.resolve(topics.CLOCK) == "/clock"


@pytest.mark.parametrize(("name", "namespace", "want"), [
    ("aec/reward", "/a", "/a/aec/reward"),
    ("head/left/image_raw", "/a/b", "/a/b/head/left/image_raw"),
    ("/clock", "/a", "/clock"),
    ("/tf", "/", "/tf"),
    ("robot_description", "/r1", "/r1/robot_description"),
])  # fmt: skip
def test_resolve_puts_relative_names_under_the_namespace(name, namespace, want):
    assert topics.resolve(name, namespace) == want


@pytest.mark.parametrize("name", ["", "~/private", "a//b", "1abc", "a/", "a b", None])
def test_resolve_refuses_what_rcl_refuses(name):
    with pytest.raises(ValueError, match="expected a ROS topic name"):
        topics.resolve(name)


@pytest.mark.parametrize("namespace", ["", "a", "/a/", "//a", "/1a", None])
def test_namespaces_must_be_absolute_ros_names(namespace):
    with pytest.raises(ValueError, match="expected an absolute ROS namespace"):
        topics.resolve("aec/reward", namespace)


def test_in_namespace_keeps_other_graphs_out_but_shares_clock_and_tf():
    assert topics.in_namespace("/a/head/joint_states", "/a")
    assert topics.in_namespace("/clock", "/a") and topics.in_namespace("/tf", "/a")
    assert not topics.in_namespace("/b/head/joint_states", "/a")
    assert not topics.in_namespace("/ab/head/joint_states", "/a")  # a prefix is not a namespace
    assert topics.in_namespace("/b/head/joint_states", "/")
