"""The graph's topic and service names, defined once (the README's topic table lists them).

The head node publishes the ``/head/...`` topics and the ``/clock``; the learning nodes publish
the ``/aec/...`` ones. A real head that speaks the same names can replace the simulated one.
"""

from __future__ import annotations

__all__ = [
    "ANAGLYPH", "CLOCK", "EYES", "FIXATION", "GROUND_TRUTH_FIXATION_POINT",
    "GROUND_TRUTH_JOINT_STATES", "HEAD_COMMAND", "JOINT_STATES", "RANDOMIZE_SCENE", "REWARD",
    "ROBOT_DESCRIPTION", "SALIENCY_IMAGE", "SALIENCY_MAP", "SALIENCY_RESPONSES", "SCALAR_FPS",
    "SCALAR_REWARD", "SCALAR_VERGENCE_ERROR", "SCENE", "TF", "TF_STATIC", "VERGENCE_FEATURES",
    "VERGENCE_POLICY", "camera_info", "depth", "image_raw",
]

EYES = ("left", "right")

# --- the head (simulated or real)
CLOCK = "/clock"
JOINT_STATES = "/head/joint_states"
HEAD_COMMAND = "/head/command"
SCENE = "/head/scene"
RANDOMIZE_SCENE = "/head/randomize_scene"  # std_srvs/Trigger service
GROUND_TRUTH_JOINT_STATES = "/head/ground_truth/joint_states"
GROUND_TRUTH_FIXATION_POINT = "/head/ground_truth/fixation_point"
# The robot model, as robot_state_publisher names it: the URDF (std_msgs/String) under a
# relative name (it follows the node's namespace); the transforms absolute, by tf2's convention.
ROBOT_DESCRIPTION = "robot_description"
TF = "/tf"
TF_STATIC = "/tf_static"


def _eye(eye: str, what: str) -> str:
    if eye not in EYES:
        msg = f"expected an eye in {EYES}, got {eye!r}"
        raise ValueError(msg)
    return f"/head/{eye}/{what}"


def image_raw(eye: str) -> str:
    """``/head/<eye>/image_raw`` (mono8)."""
    return _eye(eye, "image_raw")


def camera_info(eye: str) -> str:
    """``/head/<eye>/camera_info``."""
    return _eye(eye, "camera_info")


def depth(eye: str) -> str:
    """``/head/<eye>/depth`` (32FC1, metres; ground truth, optional)."""
    return _eye(eye, "depth")


# --- the learning nodes
VERGENCE_FEATURES = "/aec/vergence_features"
SALIENCY_RESPONSES = "/aec/saliency_responses"
REWARD = "/aec/reward"
VERGENCE_POLICY = "/aec/vergence_policy"
SALIENCY_MAP = "/aec/saliency_map"
FIXATION = "/aec/fixation"

# --- pictures and scalars for people (visualizer node, Foxglove bridge)
ANAGLYPH = "/aec/viz/anaglyph"
SALIENCY_IMAGE = "/aec/viz/saliency"
SCALAR_FPS = "/aec/scalars/fps"
SCALAR_REWARD = "/aec/scalars/reward"
SCALAR_VERGENCE_ERROR = "/aec/scalars/vergence_error"
