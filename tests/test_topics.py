"""Topic names are defined once, in aec_wire.topics: no node, tool or the head node spells one."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from aec_wire import topics

ROOT = Path(__file__).resolve().parents[1]
TOPIC = re.compile(r"^/(clock|tf|tf_static|head/[\w/]+|aec/[\w/]+)$")
RELATIVE = {"robot_description"}  # robot_state_publisher's name: follows the node's namespace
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
               and isinstance(n.value, str) and id(n) not in docstrings and TOPIC.match(n.value)]
    assert spelled == [], f"{path.name} spells {spelled}; use aec_wire.topics"


def test_eye_topics_and_their_errors():
    assert [topics.image_raw(e) for e in topics.EYES] == ["/head/left/image_raw",
                                                          "/head/right/image_raw"]
    assert topics.camera_info("right") == "/head/right/camera_info"
    assert topics.depth("left") == "/head/left/depth"
    with pytest.raises(ValueError, match="expected an eye in"):
        topics.image_raw("middle")


def test_names_are_distinct_and_absolute_but_robot_description():
    names = [getattr(topics, n) for n in topics.__all__ if n.isupper() and n != "EYES"]
    assert len(set(names)) == len(names)
    assert all(TOPIC.match(n) or n in RELATIVE for n in names), names
    assert topics.ROBOT_DESCRIPTION in RELATIVE and {topics.TF, topics.TF_STATIC} == {"/tf", "/tf_static"}
