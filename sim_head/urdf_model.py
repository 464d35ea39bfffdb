"""The head's URDF as data: where it is, its joints, and their transforms (numpy, no ROS).

What ``robot_state_publisher`` computes from a URDF and joint states, for installs without it
(and without ``tf2_msgs``): :meth:`UrdfModel.static_transforms` are the fixed joints (what goes
on ``/tf_static``), :meth:`UrdfModel.transforms` the moving ones at given positions (``/tf``),
each as parent-from-child; :meth:`UrdfModel.link_pose` chains them to the root link. URDF
semantics: a joint's ``origin`` is a translation then fixed-axis roll, pitch, yaw
(``R = Rz(yaw) Ry(pitch) Rx(roll)``); a revolute or continuous joint then turns about its unit
``axis`` (in the joint frame), a prismatic one slides along it.

The packaged file is found through the ament index (``share/sim_head/urdf``, a colcon install),
else next to this module (a venv install): :func:`urdf_path`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import numpy as np

__all__ = [
    "URDF_FILE",
    "Transform",
    "UrdfError",
    "UrdfJoint",
    "UrdfModel",
    "quaternion_from_matrix",
    "urdf_path",
]

URDF_FILE = "icub_head.urdf"
_PACKAGE = "sim_head"
_MOVING = ("revolute", "continuous", "prismatic")


class UrdfError(ValueError):
    """A URDF this module cannot use (malformed XML, a joint type it does not know, no tree)."""


class Transform(NamedTuple):
    """A parent-from-child transform: ``p_parent = R(rotation) @ p_child + translation``.

    ``rotation`` is a unit quaternion ``(x, y, z, w)`` (geometry_msgs order), ``translation``
    metres; both tuples of floats.
    """

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]

    def matrix(self) -> np.ndarray:
        """The rotation as a (3, 3) matrix."""
        x, y, z, w = self.rotation
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])  # fmt: skip


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>``: its origin (parent-from-joint frame) and, if it moves, its axis."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float]

    def origin(self) -> tuple[np.ndarray, np.ndarray]:
        """``(R (3, 3), t (3,))`` of the joint frame in the parent link at position 0."""
        x, y, z = np.eye(3)
        roll, pitch, yaw = self.rpy
        rot = _axis_angle(z, yaw) @ _axis_angle(y, pitch) @ _axis_angle(x, roll)
        return rot, np.array(self.xyz, dtype=np.float64)

    def transform(self, position: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """``(R, t)``: the child link in the parent link with the joint at ``position``
        (radians or metres; ignored for a fixed joint)."""
        rot, trans = self.origin()
        if self.type in ("revolute", "continuous"):
            rot = rot @ _axis_angle(np.array(self.axis), position)
        elif self.type == "prismatic":
            trans = trans + rot @ (np.array(self.axis) * position)
        return rot, trans


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation about the unit ``axis`` by ``angle``, (3, 3)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def quaternion_from_matrix(rot: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of a rotation matrix, ``w >= 0`` (Shepperd's method)."""
    m = np.asarray(rot, dtype=np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        v = [0.0, 0.0, 0.0]
        v[i], v[j], v[k] = 0.25 * s, (m[j, i] + m[i, j]) / s, (m[k, i] + m[i, k]) / s
        q = (v[0], v[1], v[2], (m[k, j] - m[j, k]) / s)
    arr = np.array(q) / np.linalg.norm(q)
    if arr[3] < 0:
        arr = -arr
    return (float(arr[0]), float(arr[1]), float(arr[2]), float(arr[3]))


def _floats(text: str | None, default: tuple[float, float, float], what: str) -> tuple[float, float, float]:
    if text is None:
        return default
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        values = ()
    if len(values) != 3 or not all(map(math.isfinite, values)):
        msg = f"expected three finite numbers for {what}, got {text!r}"
        raise UrdfError(msg)
    return values  # type: ignore[return-value]


def _parse_joint(element: ET.Element) -> UrdfJoint:
    name = element.get("name", "")
    kind = element.get("type", "")
    if kind not in (*_MOVING, "fixed"):
        msg = f"joint {name!r}: expected type revolute, continuous, prismatic or fixed, got {kind!r}"
        raise UrdfError(msg)
    parent, child = element.find("parent"), element.find("child")
    if not name or parent is None or child is None or not parent.get("link") or not child.get("link"):
        msg = f"joint {name!r}: expected a name, <parent link=...> and <child link=...>"
        raise UrdfError(msg)
    origin = element.find("origin")
    xyz = _floats(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0), f"{name} origin xyz")
    rpy = _floats(None if origin is None else origin.get("rpy"), (0.0, 0.0, 0.0), f"{name} origin rpy")
    axis_el = element.find("axis")
    axis = np.array(_floats(None if axis_el is None else axis_el.get("xyz"), (1.0, 0.0, 0.0), f"{name} axis"))
    norm = float(np.linalg.norm(axis))
    if kind in _MOVING and norm == 0.0:
        msg = f"joint {name!r}: expected a non-zero axis, got {tuple(axis)}"
        raise UrdfError(msg)
    unit = tuple(float(a) for a in axis / norm) if norm else (1.0, 0.0, 0.0)
    return UrdfJoint(name, kind, parent.get("link", ""), child.get("link", ""), xyz, rpy, unit)  # type: ignore[arg-type]


class UrdfModel:
    """The kinematic tree of a URDF: links, joints, transforms.

    Parameters
    ----------
    text : str
        The URDF XML (a ``robot_description``).

    Raises
    ------
    UrdfError
        Malformed XML, an unsupported joint type, a link with two parents, or no single root.
    """

    def __init__(self, text: str) -> None:
        try:
            robot = ET.fromstring(text)
        except ET.ParseError as err:
            msg = f"expected URDF XML, got text that does not parse: {err}"
            raise UrdfError(msg) from None
        if robot.tag != "robot":
            msg = f"expected a <robot> root element, got <{robot.tag}>"
            raise UrdfError(msg)
        self.name = robot.get("name", "")
        self.links = tuple(link.get("name", "") for link in robot.findall("link"))
        self.joints = tuple(_parse_joint(j) for j in robot.findall("joint"))
        self._by_child: dict[str, UrdfJoint] = {}
        for joint in self.joints:
            if joint.child in self._by_child:
                msg = f"link {joint.child!r} has two parent joints"
                raise UrdfError(msg)
            self._by_child[joint.child] = joint
        roots = [link for link in self.links if link not in self._by_child]
        if len(roots) != 1:
            msg = f"expected one root link, got {roots}"
            raise UrdfError(msg)
        self.root = roots[0]

    @classmethod
    def from_file(cls, path: Path | str | None = None) -> UrdfModel:
        """The model of a URDF file (default: the packaged head, :func:`urdf_path`)."""
        return cls(Path(path if path is not None else urdf_path()).read_text())

    @property
    def moving_joints(self) -> tuple[str, ...]:
        """Names of the joints that move (what joint states name), in file order."""
        return tuple(j.name for j in self.joints if j.type in _MOVING)

    def static_transforms(self) -> list[Transform]:
        """Parent-from-child transforms of the fixed joints (``/tf_static``)."""
        return [_record(j, *j.transform()) for j in self.joints if j.type == "fixed"]

    def transforms(self, positions: Mapping[str, float]) -> list[Transform]:
        """Parent-from-child transforms of the moving joints named in ``positions`` (``/tf``);
        other names are ignored, as ``robot_state_publisher`` does."""
        return [
            _record(j, *j.transform(float(positions[j.name])))
            for j in self.joints if j.type in _MOVING and j.name in positions
        ]  # fmt: skip

    def link_pose(self, link: str, positions: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """``(R (3, 3), t (3,))`` of ``link`` in the root link; moving joints not in
        ``positions`` are at 0.

        Raises
        ------
        KeyError
            If the URDF has no such link.
        """
        if link not in self.links:
            msg = f"no link {link!r} in URDF {self.name!r}; links: {list(self.links)}"
            raise KeyError(msg)
        rot, trans = np.eye(3), np.zeros(3)
        while link != self.root:
            joint = self._by_child[link]
            r, t = joint.transform(float(positions.get(joint.name, 0.0)))
            rot, trans = r @ rot, r @ trans + t
            link = joint.parent
        return rot, trans


def _record(joint: UrdfJoint, rot: np.ndarray, trans: np.ndarray) -> Transform:
    t = (float(trans[0]), float(trans[1]), float(trans[2]))
    return Transform(joint.parent, joint.child, t, quaternion_from_matrix(rot))


def urdf_path() -> Path:
    """The head URDF: ``share/sim_head/urdf/icub_head.urdf`` of the ament index when sim_head is
    installed there (a colcon workspace), else the file inside the package."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        pass
    else:
        try:
            path = Path(get_package_share_directory(_PACKAGE)) / "urdf" / URDF_FILE
        except (PackageNotFoundError, OSError, ValueError):  # OSError: no AMENT_PREFIX_PATH
            path = None
        if path is not None and path.is_file():
            return path
    return Path(str(resources.files(_PACKAGE) / "urdf" / URDF_FILE))
