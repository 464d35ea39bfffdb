"""Scenes of textured rectangles: the paper's iCub world, a furnished room, the test plane.

A :class:`Scene` is renderer-independent: the fast renderer (``sim_head.render_fast``) and the
PyBullet reference (``sim_head.render_bullet``) draw the same object. Coordinates are in the
``head`` frame (x forward, y left, z up, metres).

A :class:`TexturedPlane` is a rectangle with centre ``center`` and orthonormal in-plane axes
``u_axis`` (texture columns grow along it) and ``v_axis`` (texture rows grow along it); its
``texture`` covers it exactly once: texel column ``j`` spans
``[j, j + 1) * width / texture.shape[1]`` along ``u_axis`` from the corner
``center - width/2 u_axis - height/2 v_axis`` (the texture's top-left). A frontoparallel plane
facing the head has ``u_axis = (0, -1, 0)`` (image right) and ``v_axis = (0, 0, -1)`` (down), so
it looks like its texture, unmirrored.

Two layouts: :class:`SceneConfig` is the paper's iCub world (a background plane and five
frontoparallel squares); :class:`RoomConfig` (a ``SceneConfig``, so the head and the stereo pairs
take it where they take one) is a room with a back wall, a floor, a side wall, a table and 3-6
objects on them, textured per surface so that weakly textured walls sit beside textured
objects. :func:`random_scene` and :func:`scene_textures` build either, by the config's type.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import cv2
import numpy as np

from sim_head.camera import CameraModel
from sim_head.textures import TextureBank

__all__ = [
    "RoomConfig",
    "Scene",
    "SceneConfig",
    "TexturedPlane",
    "frontoparallel_plane",
    "frontoparallel_scene",
    "random_scene",
    "room_scene",
    "scene_textures",
    "tile_texture",
]

RIGHT = np.array([0.0, -1.0, 0.0])
DOWN = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True, eq=False)
class TexturedPlane:
    """A textured rectangle (see the module docstring for the texture mapping)."""

    center: np.ndarray
    u_axis: np.ndarray
    v_axis: np.ndarray
    width: float
    height: float
    texture: np.ndarray
    name: str = ""
    _mips: list = field(default_factory=list, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        vecs = {}
        for key in ("center", "u_axis", "v_axis"):
            v = np.asarray(getattr(self, key), dtype=np.float64).reshape(-1)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                msg = f"TexturedPlane.{key} must be 3 finite numbers, got {getattr(self, key)!r}"
                raise ValueError(msg)
            v.setflags(write=False)
            vecs[key] = v
        for key in ("u_axis", "v_axis"):
            if abs(np.linalg.norm(vecs[key]) - 1.0) > 1e-6:
                msg = f"TexturedPlane.{key} must be a unit vector, got {vecs[key]}"
                raise ValueError(msg)
        if abs(float(vecs["u_axis"] @ vecs["v_axis"])) > 1e-6:
            msg = "TexturedPlane.u_axis and v_axis must be orthogonal"
            raise ValueError(msg)
        if not (self.width > 0 and self.height > 0 and math.isfinite(self.width) and math.isfinite(self.height)):
            msg = f"TexturedPlane width and height must be finite and > 0, got {self.width}, {self.height}"
            raise ValueError(msg)
        tex = np.asarray(self.texture)
        if tex.dtype != np.uint8 or tex.ndim != 2 or min(tex.shape) < 1:
            msg = f"TexturedPlane.texture must be a 2-D uint8 array, got {tex.dtype} {tex.shape}"
            raise ValueError(msg)
        tex = np.ascontiguousarray(tex)
        if tex.flags.writeable:
            tex = tex.copy()
            tex.setflags(write=False)
        for key, v in vecs.items():
            object.__setattr__(self, key, v)
        object.__setattr__(self, "texture", tex)
        object.__setattr__(self, "width", float(self.width))
        object.__setattr__(self, "height", float(self.height))
        # derived geometry, computed once (the renderer reads it every frame)
        normal = np.cross(vecs["u_axis"], vecs["v_axis"])
        corner = vecs["center"] - 0.5 * self.width * vecs["u_axis"] - 0.5 * self.height * vecs["v_axis"]
        du, dv = self.width * vecs["u_axis"], self.height * vecs["v_axis"]
        corners = np.array([corner, corner + du, corner + du + dv, corner + dv])
        for key, v in (("_normal", normal), ("_corner", corner), ("_corners", corners)):
            v.setflags(write=False)
            object.__setattr__(self, key, v)

    @property
    def normal(self) -> np.ndarray:
        """``u_axis x v_axis``: points away from a viewer who sees the texture unmirrored."""
        return self._normal

    @property
    def corner(self) -> np.ndarray:
        """The texture's top-left corner (world)."""
        return self._corner

    def corners(self) -> np.ndarray:
        """``(4, 3)`` corners: top-left, top-right, bottom-right, bottom-left (texture sense)."""
        return self._corners

    def mip(self, level: int) -> np.ndarray:
        """The texture down-sampled ``2**level`` times (Gaussian pyramid; level 0 = texture)."""
        if not self._mips:
            self._mips.append(self.texture)
        while len(self._mips) <= level:
            prev = self._mips[-1]
            if min(prev.shape) < 2:
                return prev
            self._mips.append(cv2.pyrDown(prev))
        return self._mips[level]

    def intersect(self, origin: np.ndarray, direction: np.ndarray) -> float:
        """Ray parameter ``t`` (in units of ``|direction|``) of the first hit, or ``inf``."""
        n = self.normal
        denom = float(n @ direction)
        if abs(denom) < 1e-12:
            return math.inf
        t = float(n @ (self.center - origin)) / denom
        if t <= 0.0:
            return math.inf
        rel = origin + t * np.asarray(direction) - self.corner
        s, r = float(rel @ self.u_axis), float(rel @ self.v_axis)
        if 0.0 <= s <= self.width and 0.0 <= r <= self.height:
            return t
        return math.inf


@dataclass(frozen=True, eq=False)
class Scene:
    """An immutable set of textured planes plus the grey level of empty space.

    ``label`` is ``"<split>/<index>"`` for generated scenes (the head node's ``/head/scene``
    ``frame_id``); ``texture_names`` lists the textures used, plane by plane.
    """

    planes: tuple[TexturedPlane, ...]
    fill_value: int = 128
    label: str = ""
    split: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "planes", tuple(self.planes))
        if not all(isinstance(p, TexturedPlane) for p in self.planes):
            msg = "Scene.planes must be TexturedPlane objects"
            raise TypeError(msg)
        if not 0 <= int(self.fill_value) <= 255:
            msg = f"Scene.fill_value must be in 0..255, got {self.fill_value}"
            raise ValueError(msg)
        geometry = np.array(
            [(*p.corners(), p.normal, p.u_axis, p.v_axis) for p in self.planes], np.float64
        ).reshape(-1, 7, 3)
        geometry.setflags(write=False)
        object.__setattr__(self, "_geometry", geometry)

    @property
    def geometry(self) -> np.ndarray:
        """``(P, 7, 3)`` world vectors per plane, stacked so the renderer transforms all planes
        in one product: the four :meth:`TexturedPlane.corners`, the normal, ``u_axis``, ``v_axis``."""
        return self._geometry

    @property
    def texture_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.planes)

    def ray_cast(self, origin, direction) -> tuple[float, int]:
        """First hit of the ray ``origin + t * direction``: ``(t, plane index)`` or ``(inf, -1)``."""
        o = np.asarray(origin, dtype=np.float64)
        d = np.asarray(direction, dtype=np.float64)
        best, index = math.inf, -1
        for i, plane in enumerate(self.planes):
            t = plane.intersect(o, d)
            if t < best:
                best, index = t, i
        return best, index


@dataclass(frozen=True)
class SceneConfig:
    """Geometry of the paper's iCub world (all lengths in metres).

    ``offset_fraction`` bounds a small plane's centre to that fraction of the default-pose
    field of view at its depth, so every plane starts out visible in the cameras.
    ``depth_range`` of the small planes starts at 0.4 m (the paper: "between the iCub and the
    background plane"): a saccade between a 0.4 m plane and the background leaves up to
    7.8 deg of vergence error, the range the Fig. 5 test starts from (-7.8..+8.1 deg); with
    planes from 0.5 m training never saw errors beyond 5.9 deg, and the greedy policy's
    choice at the test's largest errors flipped from one checkpoint to the next.
    ``background_texel`` (m) sets how finely the background texture is tiled (about one texel
    per pixel at 2 m); ``test_plane_texel_px`` does the same for the test plane, in pixels.
    """

    background_depth: float = 2.0
    background_size: tuple[float, float] = (10.0, 8.0)
    background_texel: float = 0.0078
    n_planes: int = 5
    plane_size: float = 0.6
    depth_range: tuple[float, float] = (0.4, 2.0)
    background_gap: float = 0.05
    offset_fraction: float = 0.8
    test_plane_half_angle_deg: float = 60.0
    test_plane_texel_px: float = 1.0
    fill_value: int = 128

    def __post_init__(self) -> None:
        def bad(name: str, rule: str) -> None:
            msg = f"The '{name}' parameter of SceneConfig must be {rule}. Got {getattr(self, name)!r}."
            raise ValueError(msg)

        if not self.background_depth > 0:
            bad("background_depth", "a float > 0")
        if len(self.background_size) != 2 or min(self.background_size) <= 0:
            bad("background_size", "two floats > 0")
        if not self.background_texel > 0:
            bad("background_texel", "a float > 0")
        if not (isinstance(self.n_planes, int) and self.n_planes >= 0):
            bad("n_planes", "an int >= 0")
        if not self.plane_size > 0:
            bad("plane_size", "a float > 0")
        lo, hi = self.depth_range
        if not 0 < lo <= hi:
            bad("depth_range", "(low, high) with 0 < low <= high")
        if not 0 <= self.offset_fraction <= 1:
            bad("offset_fraction", "a float in [0, 1]")
        if not 0 < self.test_plane_half_angle_deg < 89:
            bad("test_plane_half_angle_deg", "a float in (0, 89)")
        if not self.test_plane_texel_px > 0:
            bad("test_plane_texel_px", "a float > 0")
        if not 0 <= self.fill_value <= 255:
            bad("fill_value", "an int in [0, 255]")


_SURFACE_KINDS = ("wall", "floor", "table", "object", "poster")
# About a third of a random view is low texture with these (measured with
# ``python -m sim_head.world_stats``: the ``low_texture_share`` line).
# Photographs go on the smaller surfaces: on a wall a 192 px crop would be mirror-tiled many
# times (posters carry them there).
_ROOM_TEXTURES = (
    ("wall", (("low_texture", 0.5), ("dead_leaves", 0.5))),
    ("floor", (("low_texture", 0.45), ("dead_leaves", 0.35), ("photo_crops", 0.2))),
    ("table", (("low_texture", 0.35), ("photo_crops", 0.35), ("dead_leaves", 0.3))),
    ("object", (("low_texture", 0.1), ("photo_crops", 0.6), ("dead_leaves", 0.3))),
    ("poster", (("photo_crops", 0.8), ("dead_leaves", 0.2))),
)


@dataclass(frozen=True)
class RoomConfig(SceneConfig):
    """Geometry and textures of a furnished room (the natural worlds; lengths in metres).

    Room frame: the head frame (x forward, y left, z up, origin between the eyes) turned about
    the y axis so that the viewer looks down into the room by ``pitch_deg``.

    - back wall: frontoparallel at ``background_depth`` +- ``wall_jitter``, ``background_size``
      (width, height) from the floor up;
    - floor: ``eye_height`` below the eyes, from ``floor_near`` to the back wall;
    - one side wall, left or right at random, ``side_wall_offset`` from the midline, from
      ``floor_near`` to the back wall (the back wall and the floor end at it);
    - a table: top ``table_height`` above the floor, near edge at ``table_near``,
      ``table_width`` x ``table_depth``, centred within +-``table_offset`` of the midline;
    - ``n_objects`` objects (a box with its faces towards the viewer, with probability
      ``box_share``, else an upright panel), sides in ``object_size``, yawed by up to
      ``object_yaw_deg``, nearest point at a depth in ``depth_range`` and ``background_gap``
      in front of the back wall. With probability ``table_share`` an object stands on the
      table (uniform on its top), else it stands within +-``object_azimuth_deg`` of straight
      ahead: on the table if it is over it, else on the floor with probability
      ``floor_share``, else on a shelf (its bottom at ``shelf_height`` from the eyes);
    - ``n_posters`` frontoparallel pictures on the back wall, sides in ``poster_size``, their
      centres within +-``object_azimuth_deg`` and ``poster_height`` (from the eyes).

    Every surface carries its own texture (an object one for all its faces), its source drawn
    with the weights of its kind in ``texture_weights`` (``wall`` for both walls), at about
    one texel per pixel of a camera of ``focal_texels`` pixels focal length where the surface
    is nearest to the eyes (at most ``max_texels`` a side; farther parts are mip-mapped); a
    photograph crop smaller than the surface is mirror-tiled, a larger one cropped, so it
    keeps its scale. Of the inherited fields ``background_depth``, ``background_size``,
    ``depth_range``, ``background_gap``, ``fill_value`` and the test-plane fields (the Fig. 5
    frontoparallel planes) apply; ``background_texel``, ``n_planes``, ``plane_size`` and
    ``offset_fraction`` do not.
    """

    background_depth: float = 2.5
    background_size: tuple[float, float] = (12.0, 5.0)
    depth_range: tuple[float, float] = (0.5, 2.3)
    wall_jitter: float = 0.1
    eye_height: float = 1.2
    floor_near: float = 0.3
    side_wall_offset: tuple[float, float] = (0.9, 1.5)
    table_height: float = 0.75
    table_near: tuple[float, float] = (0.55, 0.8)
    table_width: tuple[float, float] = (0.9, 1.6)
    table_depth: tuple[float, float] = (0.5, 0.8)
    table_offset: float = 0.3
    n_objects: tuple[int, int] = (3, 6)
    object_size: tuple[float, float] = (0.1, 0.6)
    object_azimuth_deg: float = 26.0
    object_yaw_deg: float = 40.0
    box_share: float = 0.5
    table_share: float = 0.4
    floor_share: float = 0.4
    shelf_height: tuple[float, float] = (-0.6, 0.3)
    n_posters: tuple[int, int] = (0, 2)
    poster_size: tuple[float, float] = (0.3, 1.2)
    poster_height: tuple[float, float] = (-0.4, 0.8)
    pitch_deg: float = 0.0
    focal_texels: float = 256.0
    max_texels: int = 2048
    texture_weights: tuple[tuple[str, tuple[tuple[str, float], ...]], ...] = _ROOM_TEXTURES

    def __post_init__(self) -> None:
        super().__post_init__()

        def bad(name: str, rule: str) -> None:
            value = getattr(self, name)
            msg = f"The '{name}' parameter of RoomConfig must be {rule}. Got {value!r}."
            raise ValueError(msg)

        signed = ("shelf_height", "poster_height")
        for name in ("side_wall_offset", "table_near", "table_width", "table_depth",
                     "object_size", "poster_size", *signed):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and lo <= hi) or (name not in signed and lo <= 0):
                rule = "(low, high) with low <= high"
                bad(name, rule if name in signed else f"{rule}, low > 0")
        for name in ("eye_height", "table_height", "focal_texels", "floor_near"):
            if not getattr(self, name) > 0:
                bad(name, "a float > 0")
        if not self.table_height < self.eye_height:
            bad("table_height", "below eye_height")
        if not 0 <= self.wall_jitter < self.background_depth - self.depth_range[1]:
            bad("wall_jitter", "in [0, background_depth - depth_range[1])")
        for name in ("n_objects", "n_posters"):
            lo, hi = getattr(self, name)
            if not (isinstance(lo, int) and isinstance(hi, int) and 0 <= lo <= hi):
                bad(name, "(low, high) ints with 0 <= low <= high")
        for name in ("box_share", "table_share", "floor_share"):
            if not 0 <= getattr(self, name) <= 1:
                bad(name, "a float in [0, 1]")
        for name in ("object_azimuth_deg", "object_yaw_deg", "pitch_deg"):
            if not -89 < getattr(self, name) < 89:
                bad(name, "a float in (-89, 89) deg")
        if not (isinstance(self.max_texels, int) and self.max_texels >= 2):
            bad("max_texels", "an int >= 2")
        weights = dict(self.texture_weights)
        if sorted(weights) != sorted(_SURFACE_KINDS) or len(weights) != len(self.texture_weights):
            bad("texture_weights", f"one entry per surface kind {_SURFACE_KINDS}")
        for kind, pairs in weights.items():
            values = [w for _, w in pairs]
            if not values or min(values) < 0 or sum(values) <= 0:
                bad("texture_weights", f"weights >= 0 with a positive sum for {kind!r}")

    def weights(self, kind: str) -> tuple[tuple[str, ...], np.ndarray]:
        """The texture sources of surface ``kind`` and their probabilities."""
        pairs = dict(self.texture_weights)[kind]
        p = np.array([w for _, w in pairs], np.float64)
        return tuple(src for src, _ in pairs), p / p.sum()


class _Surface(NamedTuple):
    """One planned rectangle of a room: room-frame geometry and its texture."""

    kind: str
    center: np.ndarray
    u_axis: np.ndarray
    v_axis: np.ndarray
    width: float
    height: float
    texture: str
    shape: tuple[int, int]
    offset: tuple[float, float]  # where a texture of another size is cropped/tiled (0..1)


def _face(
    center: np.ndarray, outward: np.ndarray, v_axis: np.ndarray, width: float, height: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float]:
    """``(center, outward normal, u, v, width, height)`` of a face seen from the side its
    ``outward`` normal points to: ``u = outward x v``, so ``u x v = -outward`` (the
    :class:`TexturedPlane` normal) and the texture is seen unmirrored from there."""
    return center, outward, np.cross(outward, v_axis), v_axis, width, height


def _object_faces(
    size: tuple[float, float, float], bottom: float, yaw: float, box: bool
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float]]:
    """The faces (:func:`_face`) of an object whose base is centred at x = y = 0, ``bottom``
    high: an upright panel (its front only, facing -x at ``yaw`` 0), or all six of a box."""
    w, h, d = size
    a = np.array([math.cos(yaw), math.sin(yaw), 0.0])  # forward, away from the viewer
    b = np.array([-math.sin(yaw), math.cos(yaw), 0.0])  # left
    up = np.array([0.0, 0.0, 1.0])
    mid = np.array([0.0, 0.0, bottom + 0.5 * h])
    if not box:
        return [_face(mid, -a, -up, w, h)]  # a panel: the viewer looks at its front
    return [
        _face(mid - 0.5 * d * a, -a, -up, w, h),  # front
        _face(mid + 0.5 * d * a, a, -up, w, h),  # back
        _face(mid + 0.5 * w * b, b, -up, d, h),  # left
        _face(mid - 0.5 * w * b, -b, -up, d, h),  # right
        _face(mid + 0.5 * h * up, up, -a, w, d),  # top
        _face(mid - 0.5 * h * up, -up, a, w, d),  # bottom
    ]


def _face_corners(face) -> np.ndarray:
    center, _, u, v, w, h = face
    signs = ((-1, -1), (-1, 1), (1, 1), (1, -1))
    return np.array([center + su * 0.5 * w * u + sv * 0.5 * h * v for su, sv in signs])


def _nearest_distance(
    center: np.ndarray, u: np.ndarray, v: np.ndarray, width: float, height: float
) -> float:
    """Distance from the origin (the eyes) to the nearest point of a rectangle."""
    s = float(np.clip(-center @ u, -0.5 * width, 0.5 * width))
    r = float(np.clip(-center @ v, -0.5 * height, 0.5 * height))
    return float(np.linalg.norm(center + s * u + r * v))


def _pick_texture(
    bank: TextureBank, split: str, rng: np.random.Generator, config: RoomConfig, kind: str
) -> str:
    sources, p = config.weights(kind)
    source = sources[int(rng.choice(len(sources), p=p))]
    if source not in bank.sources:
        msg = (
            f"expected the texture bank to hold source {source!r} (RoomConfig.texture_weights "
            f"for {kind!r}), got sources {bank.sources}"
        )
        raise ValueError(msg)
    names = bank.names(split, source)
    if not names:
        msg = f"expected {split} textures of source {source!r} in the bank, got none"
        raise ValueError(msg)
    return names[int(rng.integers(len(names)))]


def _room_plan(
    bank: TextureBank, split: str, rng: np.random.Generator, config: RoomConfig
) -> list[_Surface]:
    """Every surface of a random room (room frame), all drawn from ``rng`` in a fixed order."""
    cfg = config
    groups: list[tuple[str, list[tuple]]] = []  # (kind, faces sharing one texture), room frame
    wall_x = cfg.background_depth + float(rng.uniform(-cfg.wall_jitter, cfg.wall_jitter))
    floor_z = -cfg.eye_height
    width, height = cfg.background_size
    side = 1.0 if rng.random() < 0.5 else -1.0
    side_y = side * float(rng.uniform(*cfg.side_wall_offset))
    # the back wall and the floor span the room's width and end at the side wall
    y_lo, y_hi = (-0.5 * width, side_y) if side > 0 else (side_y, 0.5 * width)
    y_mid, span = 0.5 * (y_lo + y_hi), y_hi - y_lo
    x_mid, depth = 0.5 * (cfg.floor_near + wall_x), wall_x - cfg.floor_near
    ex, ey, ez = np.eye(3)
    wall_z = floor_z + 0.5 * height
    groups.append(("wall", [_face(np.array([wall_x, y_mid, wall_z]), -ex, -ez, span, height)]))
    groups.append(("floor", [_face(np.array([x_mid, y_mid, floor_z]), ez, -ex, span, depth)]))
    side_wall = _face(np.array([x_mid, side_y, wall_z]), -side * ey, -ez, depth, height)
    groups.append(("wall", [side_wall]))
    t_near = float(rng.uniform(*cfg.table_near))
    t_w, t_d = float(rng.uniform(*cfg.table_width)), float(rng.uniform(*cfg.table_depth))
    t_y = float(rng.uniform(-cfg.table_offset, cfg.table_offset))
    t_z = floor_z + cfg.table_height
    groups.append(("table", [_face(np.array([t_near + 0.5 * t_d, t_y, t_z]), ez, -ex, t_w, t_d)]))

    tan_az = math.tan(math.radians(cfg.object_azimuth_deg))
    n_posters = int(rng.integers(cfg.n_posters[0], cfg.n_posters[1] + 1))
    for _ in range(n_posters):
        w, h = (float(v) for v in rng.uniform(*cfg.poster_size, size=2))
        y = float(rng.uniform(-1.0, 1.0)) * wall_x * tan_az
        z = float(rng.uniform(*cfg.poster_height))
        groups.append(("poster", [_face(np.array([wall_x - 0.005, y, z]), -ex, -ez, w, h)]))

    n_objects = int(rng.integers(cfg.n_objects[0], cfg.n_objects[1] + 1))
    d_lo, d_hi = cfg.depth_range
    x_max = wall_x - cfg.background_gap
    for _ in range(n_objects):
        box = bool(rng.random() < cfg.box_share)
        size = tuple(float(v) for v in rng.uniform(*cfg.object_size, size=3))
        yaw = math.radians(float(rng.uniform(-cfg.object_yaw_deg, cfg.object_yaw_deg)))
        if rng.random() < cfg.table_share:
            near = float(rng.uniform(t_near, t_near + t_d))
            y = t_y + float(rng.uniform(-0.5, 0.5)) * t_w
        else:
            near = float(rng.uniform(d_lo, d_hi))
            y = near * tan_az * float(rng.uniform(-1.0, 1.0))
        support = rng.random()  # drawn for every object, so the draws stay in step
        if t_near <= near <= t_near + t_d and abs(y - t_y) <= 0.5 * t_w:
            bottom = t_z
        elif support < cfg.floor_share:
            bottom = floor_z
        else:
            bottom = float(rng.uniform(*cfg.shelf_height))
        faces = _object_faces(size, bottom, yaw, box)
        corners = np.concatenate([_face_corners(f) for f in faces])
        # nearest point at depth `near`, inside the room (in front of the back wall, off the
        # side wall): the object keeps its size and is moved
        shift = np.array([near - corners[:, 0].min(), y, 0.0])
        shift[0] -= max(0.0, corners[:, 0].max() + shift[0] - x_max)
        beyond = (corners[:, 1] + y - side_y) * side
        shift[1] -= side * max(0.0, beyond.max() + 0.01)
        seen = [
            (center + shift, *rest)
            for center, *rest in faces
            if float(-(center + shift) @ rest[0]) > 0.0  # its outward normal faces the viewer
        ]
        groups.append(("object", seen))

    plan = []
    for kind, faces in groups:
        name = _pick_texture(bank, split, rng, cfg, kind)
        for center, _, u, v, w, h in faces:
            texel = _nearest_distance(center, u, v, w, h) / cfg.focal_texels
            shape = tuple(int(min(cfg.max_texels, max(2, round(x / texel)))) for x in (h, w))
            offset = (float(rng.random()), float(rng.random()))
            plan.append(_Surface(kind, center, u, v, w, h, name, shape, offset))
    return plan


def _fit_texture(
    tex: np.ndarray, shape: tuple[int, int], offset: tuple[float, float]
) -> np.ndarray:
    """``tex`` at one texel per texel on ``shape``: cropped where larger, mirror-tiled where
    smaller, from the fractional ``offset`` (row, column)."""
    if tex.shape == tuple(shape):
        return tex
    start = tuple(
        int(f * (t - s)) if t >= s else int(f * 2 * t) for f, t, s in zip(offset, tex.shape, shape)
    )
    return tile_texture(tex, shape, start)


def room_scene(
    bank: TextureBank,
    split: str,
    rng: np.random.Generator,
    config: RoomConfig = RoomConfig(),
    index: int = 0,
) -> Scene:
    """A random furnished room (:class:`RoomConfig`) with textures of ``split`` only.

    The whole room, textures included, is drawn from ``rng`` first (what
    :func:`scene_textures` returns for a ``RoomConfig``), then the textures are fetched.
    """
    plan = _room_plan(bank, split, rng, config)
    p = math.radians(config.pitch_deg)
    # room frame -> head frame: the viewer looks down by pitch_deg (a rotation about y)
    c, s = math.cos(p), math.sin(p)
    rot = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])
    planes = []
    for surface in plan:
        tex = _fit_texture(bank.get(surface.texture, surface.shape), surface.shape, surface.offset)
        planes.append(
            TexturedPlane(
                center=rot @ surface.center, u_axis=rot @ surface.u_axis,
                v_axis=rot @ surface.v_axis, width=surface.width, height=surface.height,
                texture=tex, name=surface.texture,
            )
        )
    label = f"{split}/{index}"
    return Scene(planes=tuple(planes), fill_value=config.fill_value, label=label, split=split)


def tile_texture(texture: np.ndarray, shape: tuple[int, int], offset: tuple[int, int] = (0, 0)) -> np.ndarray:
    """Mirror-tile ``texture`` (no seams) to ``shape`` = (h, w), starting at ``offset`` (row, col)."""
    h, w = shape
    th, tw = texture.shape
    oy, ox = offset[0] % (2 * th), offset[1] % (2 * tw)
    reps_y = -(-(h + oy) // th) + 1
    reps_x = -(-(w + ox) // tw) + 1
    big = np.pad(texture, ((0, (reps_y - 1) * th), (0, (reps_x - 1) * tw)), mode="symmetric")
    return np.ascontiguousarray(big[oy : oy + h, ox : ox + w])


def frontoparallel_plane(
    depth: float, center_yz: tuple[float, float], size: tuple[float, float], texture: np.ndarray, name: str = ""
) -> TexturedPlane:
    """A plane at ``x = depth`` facing the head, centred at ``(depth, y, z)``, size (width, height)."""
    y, z = center_yz
    return TexturedPlane(
        center=np.array([depth, y, z]),
        u_axis=RIGHT,
        v_axis=DOWN,
        width=size[0],
        height=size[1],
        texture=texture,
        name=name,
    )


def _square_crop(tex: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    h, w = tex.shape
    s = min(h, w)
    y = int(rng.integers(0, h - s + 1))
    x = int(rng.integers(0, w - s + 1))
    return tex[y : y + s, x : x + s]


def random_scene(
    bank: TextureBank,
    split: str,
    rng: np.random.Generator,
    camera: CameraModel,
    config: SceneConfig = SceneConfig(),
    index: int = 0,
) -> Scene:
    """A random scene of the config's layout, with textures of ``split`` only.

    A :class:`SceneConfig`: the paper's iCub world, a background plane and ``n_planes`` square
    planes in front of it. Depths are uniform in ``depth_range`` (capped ``background_gap`` in
    front of the background), centres uniform within ``offset_fraction`` of the straight-ahead
    field of view at that depth; textures drawn from ``split`` (distinct while the split
    allows it). A :class:`RoomConfig`: :func:`room_scene` (``camera`` is not used).
    """
    if isinstance(config, RoomConfig):
        return room_scene(bank, split, rng, config, index)
    textures = scene_textures(bank, split, rng, config)
    names = [name for name, _ in textures]
    bw, bh = config.background_size
    shape = textures[0][1]
    bg_tex = bank.get(names[0], shape)
    offset = (int(rng.integers(0, 2 * bg_tex.shape[0])), int(rng.integers(0, 2 * bg_tex.shape[1])))
    if bg_tex.shape == shape:
        offset = (0, 0)
    planes = [
        frontoparallel_plane(
            config.background_depth, (0.0, 0.0), (bw, bh), tile_texture(bg_tex, shape, offset), names[0]
        )
    ]
    tan_h = math.tan(math.radians(camera.hfov_deg) / 2.0)
    tan_v = math.tan(math.radians(camera.vfov_deg) / 2.0)
    lo, hi = config.depth_range
    hi = min(hi, config.background_depth - config.background_gap)
    lo = min(lo, hi)
    for name in names[1:]:
        depth = float(rng.uniform(lo, hi))
        y = float(rng.uniform(-1.0, 1.0)) * config.offset_fraction * depth * tan_h
        z = float(rng.uniform(-1.0, 1.0)) * config.offset_fraction * depth * tan_v
        tex = _square_crop(bank.get(name), rng)
        planes.append(frontoparallel_plane(depth, (y, z), (config.plane_size, config.plane_size), tex, name))
    return Scene(planes=tuple(planes), fill_value=config.fill_value, label=f"{split}/{index}", split=split)


def scene_textures(
    bank: TextureBank, split: str, rng: np.random.Generator, config: SceneConfig = SceneConfig()
) -> list[tuple[str, tuple[int, int] | None]]:
    """The textures :func:`random_scene` draws first from ``rng``: ``(name, shape)`` pairs for
    :meth:`TextureBank.get`, the background first (at its tiled size), the planes' at the bank's;
    for a :class:`RoomConfig`, every surface's, at its size."""
    if isinstance(config, RoomConfig):
        return [(s.texture, s.shape) for s in _room_plan(bank, split, rng, config)]
    names = bank.sample(split, config.n_planes + 1, rng)
    bw, bh = config.background_size
    shape = (max(1, round(bh / config.background_texel)), max(1, round(bw / config.background_texel)))
    return [(names[0], shape)] + [(name, None) for name in names[1:]]


def frontoparallel_scene(
    bank: TextureBank,
    depth: float,
    texture_name: str,
    camera: CameraModel,
    config: SceneConfig = SceneConfig(),
    label: str = "",
) -> Scene:
    """One large frontoparallel plane at ``depth`` straight ahead, filling the view.

    The plane spans ``+-1.1 depth tan(test_plane_half_angle_deg)`` m both ways (the view stays
    filled for eye pans up to about the half angle minus half the field of view) and carries
    about ``test_plane_texel_px`` texels per pixel at that depth: a texture of the same size
    at every depth (procedural textures are generated at that size, photographs mirror-tiled).
    """
    if not (math.isfinite(depth) and depth > 0):
        msg = f"depth must be a finite float > 0, got {depth!r}"
        raise ValueError(msg)
    half = 1.1 * depth * math.tan(math.radians(config.test_plane_half_angle_deg))
    texel = config.test_plane_texel_px * depth / camera.fx
    n = max(1, round(2 * half / texel))
    base = bank.get(texture_name, (n, n))
    # centre the texture on the plane: mirror seams of a tiled photograph then lie half a
    # texture away from the fixated centre, outside the view of a 512 px texture
    offset = ((base.shape[0] - n) // 2, (base.shape[1] - n) // 2)
    tex = tile_texture(base, (n, n), offset)
    plane = frontoparallel_plane(depth, (0.0, 0.0), (2 * half, 2 * half), tex, texture_name)
    split = bank.split_of(texture_name)
    return Scene(planes=(plane,), fill_value=config.fill_value, label=label or f"{split}/fp", split=split)
