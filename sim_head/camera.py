"""Pinhole camera model and camera poses.

Pixel convention: pixel ``(u, v)`` (column, row) has its centre at integer coordinates, so the
optical axis of a ``W x H`` image passes through ``(cx, cy) = ((W - 1) / 2, (H - 1) / 2)``, the
exact image centre, as in OpenGL/PyBullet's symmetric frustum. ``fx`` comes from the
horizontal and ``fy`` from the vertical field of view, each spanning the image's outer edges:
``tan(hfov / 2) = (W / 2) / fx``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CameraModel", "CameraPose"]


@dataclass(frozen=True)
class CameraModel:
    """Pinhole intrinsics of one eye camera (320x240, 64x50 deg by default)."""

    width: int = 320
    height: int = 240
    hfov_deg: float = 64.0
    vfov_deg: float = 50.0

    def __post_init__(self) -> None:
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 2:
                msg = f"The '{name}' parameter of CameraModel must be an int >= 2. Got {value!r}."
                raise ValueError(msg)
        for name in ("hfov_deg", "vfov_deg"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 < float(value) < 180.0):
                msg = f"The '{name}' parameter of CameraModel must be a float in (0, 180). Got {value!r}."
                raise ValueError(msg)

    @property
    def fx(self) -> float:
        return 0.5 * self.width / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def fy(self) -> float:
        return 0.5 * self.height / math.tan(math.radians(self.vfov_deg) / 2.0)

    @property
    def cx(self) -> float:
        return 0.5 * (self.width - 1)

    @property
    def cy(self) -> float:
        return 0.5 * (self.height - 1)

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the conventional name
        """The 3x3 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``, the numpy shape of an image."""
        return self.height, self.width

    def ray(self, u: float, v: float) -> np.ndarray:
        """Direction (optical frame, not normalised, z = 1) of the ray through pixel (u, v)."""
        return np.array([(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0])

    def pixel_to_angles(self, u: float, v: float) -> tuple[float, float]:
        """``(yaw, pitch)`` radians of the ray through pixel (u, v), in the eye's gimbal.

        ``yaw`` > 0 is right and ``pitch`` > 0 is up; they are the pan and tilt that would turn
        an eye looking along its optical axis to look along this ray, with the head's order of
        rotations (tilt outer, pan inner): ``pitch = atan2(-y, z)``,
        ``yaw = atan2(x, hypot(y, z))`` for the optical-frame ray ``(x, y, z)``.
        """
        x, y, z = self.ray(u, v)
        return math.atan2(x, math.hypot(y, z)), math.atan2(-y, z)

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Pixel coordinates ``(N, 2)`` of points ``(N, 3)`` in the optical frame (z > 0)."""
        p = np.asarray(points_cam, dtype=np.float64).reshape(-1, 3)
        return np.stack([self.fx * p[:, 0] / p[:, 2] + self.cx, self.fy * p[:, 1] / p[:, 2] + self.cy], axis=1)


@dataclass(frozen=True)
class CameraPose:
    """A camera's optical frame (x right, y down, z forward) in a world frame.

    ``rotation`` is world-from-optical (its columns are the optical axes in world
    coordinates) and ``position`` the optical centre in world coordinates, metres.
    """

    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        rot = np.asarray(self.rotation, dtype=np.float64)
        pos = np.asarray(self.position, dtype=np.float64).reshape(-1)
        if rot.shape != (3, 3) or pos.shape != (3,):
            msg = f"CameraPose expects a (3, 3) rotation and a (3,) position, got {rot.shape} and {pos.shape}"
            raise ValueError(msg)
        if not (np.all(np.isfinite(rot)) and np.all(np.isfinite(pos))):
            msg = "CameraPose rotation and position must be finite"
            raise ValueError(msg)
        rot.setflags(write=False)
        pos.setflags(write=False)
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "position", pos)

    @property
    def optical_axis(self) -> np.ndarray:
        """Unit forward direction (world)."""
        return self.rotation[:, 2]

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        """Points ``(N, 3)`` in world coordinates -> optical frame."""
        return (np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.position) @ self.rotation

    @classmethod
    def look_at(cls, position, target, up=(0.0, 0.0, 1.0)) -> CameraPose:
        """A pose at ``position`` looking at ``target`` with image-up close to ``up`` (world)."""
        pos = np.asarray(position, dtype=np.float64)
        z = np.asarray(target, dtype=np.float64) - pos
        z /= np.linalg.norm(z)
        x = np.cross(z, np.asarray(up, dtype=np.float64))
        if np.linalg.norm(x) < 1e-9:
            msg = "look_at: up is parallel to the viewing direction"
            raise ValueError(msg)
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        return cls(rotation=np.stack([x, y, z], axis=1), position=pos)
