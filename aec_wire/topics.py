"""The graph's topic and service names, defined once (the README's topic table lists them).

The head node publishes the ``head/...`` topics and the ``/clock``; the learning nodes publish
the ``aec/...`` ones. A real head that speaks the same names can replace the simulated one.

Names are relative, so a node resolves them in its namespace: started with
``--ros-args -r __ns:=/robot1`` (``aec-launch --namespace /robot1``) it uses
``/robot1/head/joint_states``; in the root namespace that is ``/head/joint_states``, as recorded
in every bag so far. ``/clock``, ``/tf`` and ``/tf_static`` stay absolute, by ROS convention
(one clock and one transform tree per domain). Code that needs the name a node would use (bag
readers, tools matching names found on the graph) calls :func:`resolve`.
"""

from __future__ import annotations

import re
from typing import Any

__all__ = [
    "ANAGLYPH", "CLOCK", "EYES", "FIXATION", "GROUND_TRUTH_FIXATION_POINT",
    "GROUND_TRUTH_JOINT_STATES", "HEAD_COMMAND", "JOINT_STATES", "RANDOMIZE_SCENE", "REWARD",
    "ROBOT_DESCRIPTION", "SALIENCY_IMAGE", "SALIENCY_MAP", "SALIENCY_RESPONSES", "SCALAR_FPS",
    "SCALAR_REWARD", "SCALAR_VERGENCE_ERROR", "SCENE", "TF", "TF_STATIC", "VERGENCE_FEATURES",
    "VERGENCE_POLICY", "camera_info", "check_namespace", "depth", "image_raw", "in_namespace",
    "resolve", "resolve_for",
]

EYES = ("left", "right")

# --- the head (simulated or real)
CLOCK = "/clock"
JOINT_STATES = "head/joint_states"
HEAD_COMMAND = "head/command"
SCENE = "head/scene"
RANDOMIZE_SCENE = "head/randomize_scene"  # std_srvs/Trigger service
GROUND_TRUTH_JOINT_STATES = "head/ground_truth/joint_states"
GROUND_TRUTH_FIXATION_POINT = "head/ground_truth/fixation_point"
# The robot model, as robot_state_publisher names it: the URDF (std_msgs/String) under a
# relative name; the transforms absolute, by tf2's convention.
ROBOT_DESCRIPTION = "robot_description"
TF = "/tf"
TF_STATIC = "/tf_static"


def _eye(eye: str, what: str) -> str:
    if eye not in EYES:
        msg = f"expected an eye in {EYES}, got {eye!r}"
        raise ValueError(msg)
    return f"head/{eye}/{what}"


def image_raw(eye: str) -> str:
    """``head/<eye>/image_raw`` (mono8)."""
    return _eye(eye, "image_raw")


def camera_info(eye: str) -> str:
    """``head/<eye>/camera_info``."""
    return _eye(eye, "camera_info")


def depth(eye: str) -> str:
    """``head/<eye>/depth`` (32FC1, metres; ground truth, optional)."""
    return _eye(eye, "depth")


# --- the learning nodes
VERGENCE_FEATURES = "aec/vergence_features"
SALIENCY_RESPONSES = "aec/saliency_responses"
REWARD = "aec/reward"
VERGENCE_POLICY = "aec/vergence_policy"
SALIENCY_MAP = "aec/saliency_map"
FIXATION = "aec/fixation"

# --- pictures and scalars for people (visualizer node, Foxglove bridge)
ANAGLYPH = "aec/viz/anaglyph"
SALIENCY_IMAGE = "aec/viz/saliency"
SCALAR_FPS = "aec/scalars/fps"
SCALAR_REWARD = "aec/scalars/reward"
SCALAR_VERGENCE_ERROR = "aec/scalars/vergence_error"

# ROS 2 name rules, as rcl checks them: tokens of letters, digits and underscores that do not
# start with a digit, separated by single slashes, no trailing slash.
_TOKEN = r"[A-Za-z_][A-Za-z0-9_]*"
_NAME = re.compile(rf"/?{_TOKEN}(/{_TOKEN})*")
_NAMESPACE = re.compile(rf"/|(/{_TOKEN})+")


def check_namespace(namespace: str) -> str:
    """Return ``namespace`` if it is an absolute ROS namespace (``/``, ``/a``, ``/a/b``).

    Raises
    ------
    ValueError
        Otherwise, naming the value.
    """
    if not isinstance(namespace, str) or not _NAMESPACE.fullmatch(namespace):
        msg = f"expected an absolute ROS namespace such as '/' or '/robot1', got {namespace!r}"
        raise ValueError(msg)
    return namespace


def resolve(name: str, namespace: str = "/") -> str:
    """The fully qualified name of topic or service ``name`` for a node in ``namespace``.

    rclpy's expansion without remapping: an absolute name stays as it is, a relative one is
    put under the namespace (``resolve("aec/reward", "/a") == "/a/aec/reward"``,
    ``resolve("aec/reward") == "/aec/reward"``). Private (``~``) and substitution (``{node}``)
    names are not graph names and are refused.

    Raises
    ------
    ValueError
        For a name or namespace that breaks the ROS name rules.
    """
    check_namespace(namespace)
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        msg = f"expected a ROS topic name such as 'aec/reward' or '/clock', got {name!r}"
        raise ValueError(msg)
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def in_namespace(name: str, namespace: str) -> bool:
    """Whether the fully qualified ``name`` belongs to a graph in ``namespace``: it lies under
    the namespace, or it is one of the absolute names every graph shares (``/clock``, ``/tf``,
    ``/tf_static``). Everything is in the root namespace's graph."""
    check_namespace(namespace)
    if namespace == "/" or name in (CLOCK, TF, TF_STATIC):
        return True
    return name.startswith(namespace + "/")


def resolve_for(node: Any, name: str) -> str:
    """The name a live ``node`` (an ``rclpy.node.Node``) would use for topic ``name``: its
    namespace and the remapping rules applied (``Node.resolve_topic_name``).

    Raises
    ------
    ValueError
        For a name rcl refuses, with rcl's reason.
    """
    try:
        return node.resolve_topic_name(name)
    except (RuntimeError, TypeError) as err:  # rcl's RCLError is a RuntimeError
        msg = f"expected a ROS topic name such as 'aec/reward' or '/clock', got {name!r} ({err})"
        raise ValueError(msg) from None
