"""Eye kinematics of the iCub-like head: joint names, coupling, limits, camera poses.

Frames and signs
----------------
The ``head`` frame follows REP 103: x forward, y left, z up, origin at the midpoint of the
baseline. The eyes sit on the y axis at ``(0, +b/2, 0)`` (left) and ``(0, -b/2, 0)`` (right);
each eye's rotation centre is its camera's optical centre (a deliberate simplification: eye
rotations change no camera position, so the geometry is exact and the ground truth analytic).

The chain is iCub's: ``eyes_tilt`` rotates a platform carrying both eyes about the baseline
(the y axis); each eye then pans about the platform's z axis. Joint signs (also the URDF axes):

* ``eyes_tilt`` > 0 looks up (URDF axis ``0 -1 0``),
* eye pan > 0 turns the eye to the right (URDF axis ``0 0 -1``), hence
* ``eyes_version`` > 0 looks right and ``eyes_vergence`` > 0 converges, with iCub's coupling
  ``left_pan = Vs + Vg / 2`` and ``right_pan = Vs - Vg / 2``.

Two name sets, one conversion (:func:`eye_yaws`, :func:`version_vergence`): commands, limits
and the learners speak the iCub degrees of freedom ``JOINT_NAMES`` (tilt, version, vergence);
joint *states* speak the URDF's joints ``URDF_JOINT_NAMES`` (tilt and the two eye pans), so
``robot_state_publisher`` can place the eyes. :func:`dofs_from_joint_state` reads either.

Camera optical frames follow the ROS convention: x right, y down, z forward.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim_head.camera import CameraPose

__all__ = [
    "JOINT_NAMES",
    "URDF_JOINT_NAMES",
    "BASELINE_M",
    "HeadPose",
    "JointLimits",
    "DEFAULT_LIMITS",
    "HEAD_VERGENCE_LIMITS_DEG",
    "VERGENCE_ACTIONS_DEG",
    "eye_yaws",
    "version_vergence",
    "urdf_joint_positions",
    "dofs_from_joint_state",
    "clamp_pose",
    "eye_rotation",
    "camera_poses",
    "pans_to_fixate",
    "ideal_vergence_for_point",
    "R_LINK_TO_OPTICAL",
]

JOINT_NAMES: tuple[str, str, str] = ("eyes_tilt", "eyes_version", "eyes_vergence")
# The URDF's moving joints (sim_head/urdf/icub_head.urdf), in the order joint states list them.
URDF_JOINT_NAMES: tuple[str, str, str] = ("eyes_tilt", "left_eye_pan", "right_eye_pan")
BASELINE_M = 0.068

# Columns: the optical frame's x (right), y (down), z (forward) axes in an eye link frame
# (x forward, y left, z up).
R_LINK_TO_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class HeadPose:
    """The three commanded degrees of freedom, radians (REP 103 units).

    Parameters
    ----------
    tilt : float
        ``eyes_tilt``, common pitch, > 0 looks up.
    version : float
        ``eyes_version``, common pan, > 0 looks right.
    vergence : float
        ``eyes_vergence``, left pan minus right pan, > 0 converges.
    """

    tilt: float
    version: float
    vergence: float

    def __post_init__(self) -> None:
        for name in ("tilt", "version", "vergence"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                msg = f"HeadPose.{name} must be a real number, got {value!r}"
                raise TypeError(msg) from None
            if not math.isfinite(value):
                msg = f"HeadPose.{name} must be finite, got {value!r}"
                raise ValueError(msg)
            object.__setattr__(self, name, value)

    def as_array(self) -> np.ndarray:
        """``[tilt, version, vergence]`` as float64, in ``JOINT_NAMES`` order."""
        return np.array([self.tilt, self.version, self.vergence], dtype=np.float64)

    @classmethod
    def from_array(cls, values) -> HeadPose:
        """Build from a length-3 sequence in ``JOINT_NAMES`` order."""
        arr = np.asarray(values, dtype=np.float64).reshape(-1)
        if arr.shape != (3,):
            msg = f"expected 3 values (tilt, version, vergence), got shape {arr.shape}"
            raise ValueError(msg)
        return cls(float(arr[0]), float(arr[1]), float(arr[2]))

    def replace(self, **changes: float) -> HeadPose:
        """A copy with some joints changed (``tilt=``, ``version=``, ``vergence=``)."""
        values = {"tilt": self.tilt, "version": self.version, "vergence": self.vergence}
        unknown = set(changes) - set(values)
        if unknown:
            msg = f"unknown HeadPose fields {sorted(unknown)}; expected tilt, version, vergence"
            raise ValueError(msg)
        values.update(changes)
        return HeadPose(**values)


@dataclass(frozen=True)
class JointLimits:
    """Closed intervals ``(low, high)`` per commanded joint, radians."""

    tilt: tuple[float, float] = (math.radians(-30.0), math.radians(30.0))
    version: tuple[float, float] = (math.radians(-30.0), math.radians(30.0))
    vergence: tuple[float, float] = (0.0, math.radians(50.0))

    def __post_init__(self) -> None:
        for name in ("tilt", "version", "vergence"):
            low, high = getattr(self, name)
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                msg = f"JointLimits.{name} must be finite (low, high) with low <= high, got {(low, high)}"
                raise ValueError(msg)

    def low(self) -> np.ndarray:
        return np.array([self.tilt[0], self.version[0], self.vergence[0]])

    def high(self) -> np.ndarray:
        return np.array([self.tilt[1], self.version[1], self.vergence[1]])


DEFAULT_LIMITS = JointLimits()
# The scenes' depths (0.4-2 m) need 1.95-9.7 deg of vergence and the Fig. 5 test starts at
# 0-10 deg. The iCub joint allows 0-50 deg, but an untrained policy random-walks ~1.6 deg per
# frame and within 1000 frames spent 85 % of them beyond 8 deg of error, past the coarse
# scale's capture range (~6 deg), where no input carries a disparity signal (measured). The
# learning rigs (aec_nodes.rigs, the vergence policy node) therefore verge within this range
# (an eye "near point" of 0.24 m).
HEAD_VERGENCE_LIMITS_DEG = (0.0, 16.0)
# The vergence changes the policy's 11 actions stand for (the head rig and the vergence node).
VERGENCE_ACTIONS_DEG: tuple[float, ...] = (-3.2, -1.6, -0.8, -0.4, -0.2, 0.0, 0.2, 0.4, 0.8, 1.6, 3.2)


def eye_yaws(version: float, vergence: float) -> tuple[float, float]:
    """iCub coupling: ``(left_pan, right_pan) = (Vs + Vg/2, Vs - Vg/2)``, radians, > 0 right."""
    return version + 0.5 * vergence, version - 0.5 * vergence


def version_vergence(left_pan: float, right_pan: float) -> tuple[float, float]:
    """The inverse of :func:`eye_yaws`: ``(Vs, Vg) = ((left + right) / 2, left - right)``."""
    return 0.5 * (left_pan + right_pan), left_pan - right_pan


def urdf_joint_positions(pose: HeadPose) -> dict[str, float]:
    """``{URDF joint name: position}`` of a pose, in ``URDF_JOINT_NAMES`` order (radians)."""
    left, right = eye_yaws(pose.version, pose.vergence)
    return dict(zip(URDF_JOINT_NAMES, (pose.tilt, left, right)))


def dofs_from_joint_state(names: Sequence[str], positions: Sequence[float]) -> dict[str, float]:
    """The degrees of freedom (``JOINT_NAMES`` keys) that a joint state's positions determine.

    ``eyes_tilt`` is read as is; ``eyes_version`` and ``eyes_vergence`` come from both eye pans
    (``URDF_JOINT_NAMES``). A state without both pans may name them directly: bags recorded
    before joint states used the URDF's names, and the ground truth (``eyes_vergence`` only).
    Missing degrees of freedom are missing keys; values are not checked for finiteness.

    Raises
    ------
    ValueError
        If ``names`` and ``positions`` differ in length.
    """
    if len(names) != len(positions):
        msg = f"expected as many positions as names, got {len(names)} names and {len(positions)} positions"
        raise ValueError(msg)
    state = {str(n): float(p) for n, p in zip(names, positions)}
    version, vergence = JOINT_NAMES[1:]
    left, right = URDF_JOINT_NAMES[1:]
    out = {n: state[n] for n in JOINT_NAMES if n in state}  # tilt; version/vergence if named
    if left in state and right in state:
        out[version], out[vergence] = version_vergence(state[left], state[right])
    return out


def clamp_pose(pose: HeadPose, limits: JointLimits = DEFAULT_LIMITS) -> tuple[HeadPose, tuple[str, ...]]:
    """Clamp each joint into ``limits``.

    Returns
    -------
    (HeadPose, tuple of str)
        The clamped pose and the names (from ``JOINT_NAMES``) of the joints that were clamped.
    """
    values = pose.as_array()
    clipped = np.clip(values, limits.low(), limits.high())
    names = tuple(n for n, a, b in zip(JOINT_NAMES, values, clipped) if a != b)
    return HeadPose.from_array(clipped), names


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def tilt_rotation(tilt: float) -> np.ndarray:
    """Head-from-platform rotation for ``eyes_tilt`` (> 0 up), (3, 3)."""
    return _rot_y(-tilt)


def eye_rotation(tilt: float, pan: float) -> np.ndarray:
    """Head-from-eye-link rotation (eye link: x forward, y left, z up), (3, 3)."""
    return tilt_rotation(tilt) @ _rot_z(-pan)


def camera_poses(pose: HeadPose, baseline: float = BASELINE_M) -> tuple[CameraPose, CameraPose]:
    """Optical-frame poses of the left and right cameras in the head frame."""
    left_pan, right_pan = eye_yaws(pose.version, pose.vergence)
    out = []
    for pan, y in ((left_pan, 0.5 * baseline), (right_pan, -0.5 * baseline)):
        rot = eye_rotation(pose.tilt, pan) @ R_LINK_TO_OPTICAL
        out.append(CameraPose(rotation=rot, position=np.array([0.0, y, 0.0])))
    return out[0], out[1]


def gimbal_angles(direction: np.ndarray) -> tuple[float, float]:
    """``(pan, tilt)`` that point an eye's optical axis along ``direction`` (head frame)."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    tilt = math.atan2(d[2], d[0])
    pan = math.atan2(-d[1], math.hypot(d[0], d[2]))
    return pan, tilt


def pans_to_fixate(point: np.ndarray, tilt: float, baseline: float = BASELINE_M) -> tuple[float, float]:
    """Pans ``(left, right)`` that make both eyes look at ``point`` (head frame) at this tilt.

    The point's component out of the tilted platform's plane is ignored (for a point on the
    left optical axis it is zero).
    """
    p = tilt_rotation(tilt).T @ np.asarray(point, dtype=np.float64)
    half = 0.5 * baseline
    return math.atan2(half - p[1], p[0]), math.atan2(-half - p[1], p[0])


def ideal_vergence_for_point(point: np.ndarray | None, tilt: float, baseline: float = BASELINE_M) -> float:
    """Vergence (rad) with which both eyes fixate ``point``; 0 for ``None`` (infinity)."""
    if point is None:
        return 0.0
    left, right = pans_to_fixate(point, tilt, baseline)
    return left - right
