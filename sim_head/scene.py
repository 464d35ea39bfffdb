"""Scenes of textured rectangles: the paper's iCub world and the frontoparallel test plane.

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from sim_head.camera import CameraModel
from sim_head.textures import TextureBank

__all__ = [
    "TexturedPlane",
    "Scene",
    "SceneConfig",
    "frontoparallel_plane",
    "random_scene",
    "scene_textures",
    "frontoparallel_scene",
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
    ``background_texel`` (m) sets how finely the background texture is tiled (about one texel
    per pixel at 2 m); ``test_plane_texel_px`` does the same for the test plane, in pixels.
    """

    background_depth: float = 2.0
    background_size: tuple[float, float] = (10.0, 8.0)
    background_texel: float = 0.0078
    n_planes: int = 5
    plane_size: float = 0.6
    depth_range: tuple[float, float] = (0.5, 2.0)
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
    """The paper's iCub world: a background plane and ``n_planes`` square planes in front of it.

    Depths are uniform in ``depth_range`` (capped ``background_gap`` in front of the
    background), centres uniform within ``offset_fraction`` of the straight-ahead field of view
    at that depth; textures drawn from ``split`` (distinct while the split allows it).
    """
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
    :meth:`TextureBank.get`, the background first (at its tiled size), the planes' at the bank's."""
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
