"""Fast exact renderer of textured-plane scenes: per-plane homographies and a z-buffer.

``render_view(planes, pose, camera)`` is a pure function of the scene planes, one camera pose
and the intrinsics, so it serves any camera: the verging head, a parallel stereo rig, a
dataset generator.

For a plane with unit normal ``n`` at signed distance ``dist`` from the optical centre (camera
frame), the ray through pixel ``(u, v)``, ``r = K^-1 (u, v, 1)`` (so ``r_z = 1``), hits it at
z-depth ``z = dist / (n . r)``: the inverse depth is affine in ``(u, v)``, and the hit's plane
coordinates ``(X - corner) . e = ((dist e - (corner . e) n) . r) / (n . r)`` are a homography
of ``(u, v)``. Over the bounding box of the plane's (near-clipped) projection the renderer

1. samples the texture bilinearly with ``cv2.warpPerspective`` through that homography, from a
   mip level chosen so a pixel covers fewer than two texels (anti-aliasing minified planes;
   PyBullet's TinyRenderer samples nearest-neighbour without mip-maps),
2. in one compiled loop (numba), tests "inside the rectangle" exactly (the projected,
   near-clipped rectangle is a convex polygon, which covers one interval of columns per row,
   bounded by its edges), evaluates ``1/z`` and z-tests it against the buffer, and copies the
   pixels that pass,

far to near (painter's order) with the z-test, which is exact for any set of
planes. Pixel ``(u, v)`` is sampled at its centre; texel ``j`` of a plane spans
``[j, j + 1) * width / texture_width`` from the texture's top-left corner.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import NamedTuple

import cv2
import numpy as np
from numba import njit

from sim_head.camera import CameraModel, CameraPose
from sim_head.scene import Scene, TexturedPlane

__all__ = ["RenderResult", "render_view", "render_stereo"]

_NEAR = 1e-3
_SAMPLE_FLAGS = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
# Compiled as the GASSOM's loops are (see aec_nodes.gassom): numpy's error model, and the GIL
# released, so other threads of a node run alongside.
_jit = njit(cache=True, nogil=True, error_model="numpy")


class RenderResult(NamedTuple):
    """``image`` uint8 (H, W); ``depth`` float32 (H, W) z-depth in metres (``inf`` where
    empty), or ``None`` when not asked for; ``inv_depth`` float32 (H, W), 0 where empty."""

    image: np.ndarray
    depth: np.ndarray | None
    inv_depth: np.ndarray


def _clip_near(points: np.ndarray, near: float) -> np.ndarray:
    """Sutherland-Hodgman clip of a polygon (N, 3) in the camera frame against z >= near."""
    if points[:, 2].min() >= near:
        return points
    out = []
    n = len(points)
    for i in range(n):
        a, b = points[i], points[(i + 1) % n]
        ina, inb = a[2] >= near, b[2] >= near
        if ina:
            out.append(a)
        if ina != inb:
            t = (near - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out).reshape(-1, 3)


@_jit
def _merge_plane(image, inv_depth, sampled, pu, pv,  # noqa: ANN001, ANN202
                 x0, x1, y0, y1, du, cx, dv, cy, d0):
    """Copy ``sampled`` (the plane's texture over the box ``x0..x1, y0..y1``) into ``image``
    where a pixel is inside the plane and nearer than the buffer, and update ``inv_depth``.

    Pixel ``(u, v)`` (integer coordinates = pixel centres) is inside when it lies in the convex
    polygon ``(pu, pv)``, the exact projection of the near-clipped rectangle; its inverse depth
    is ``float32(du (u - cx)) + float32(dv (v - cy) + d0)``. Scalars, not small arrays: a
    plane's call then builds no array.
    A convex polygon covers one interval of columns per row:
    each edge ``a u + b v + c >= 0`` bounds it from the left (a > 0) or the right (a < 0), or
    removes whole rows (a = 0), so the inside test costs a few operations per row.
    """
    n = pu.shape[0]
    area = 0.0
    for i in range(n):
        j = (i + 1) % n
        area += pu[i] * pv[j] - pu[j] * pv[i]
    sign = 1.0 if area >= 0.0 else -1.0
    column_term = np.empty(x1 - x0 + 1, np.float32)
    for u in range(x0, x1 + 1):
        column_term[u - x0] = du * (u - cx)
    for v in range(y0, y1 + 1):
        lo, hi = -np.inf, np.inf
        for i in range(n):
            j = (i + 1) % n
            # e(u, v) = sign * ((b - a) x (p - a)) >= 0 inside
            a = -sign * (pv[j] - pv[i])
            b = sign * (pu[j] - pu[i])
            if a == 0.0 and b == 0.0:
                continue
            c = -(a * pu[i] + b * pv[i])
            if abs(a) < 1e-12:
                if b * v + c < 0.0:
                    hi = -np.inf
            elif a > 0.0:
                lo = max(lo, -(b * v + c) / a)
            else:
                hi = min(hi, -(b * v + c) / a)
        if hi < lo or hi < x0 or lo > x1:
            continue  # the row misses the polygon
        u_lo = x0 if lo <= x0 else int(np.ceil(lo))
        u_hi = x1 if hi >= x1 else int(np.floor(hi))
        row_term = np.float32(dv * (v - cy) + d0)
        image_row, inv_depth_row, sampled_row = image[v], inv_depth[v], sampled[v - y0]
        for u in range(u_lo, u_hi + 1):  # branch-free, so that it vectorises
            z_inv = column_term[u - x0] + row_term
            nearer = z_inv > inv_depth_row[u]
            image_row[u] = sampled_row[u - x0] if nearer else image_row[u]
            inv_depth_row[u] = z_inv if nearer else inv_depth_row[u]


def render_view(
    planes: Scene | Iterable[TexturedPlane],
    pose: CameraPose,
    camera: CameraModel,
    *,
    fill_value: int | None = None,
    mipmap: bool = True,
    with_depth: bool = True,
) -> RenderResult:
    """Render one grey view of textured planes.

    Parameters
    ----------
    planes : Scene or iterable of TexturedPlane
        World-frame rectangles; a Scene also supplies ``fill_value``.
    pose : CameraPose
        World-from-optical rotation (x right, y down, z forward) and optical centre.
    camera : CameraModel
        Intrinsics; the image is ``(camera.height, camera.width)``.
    fill_value : int, optional
        Grey level where no plane is hit (default: the scene's, else 128).
    mipmap : bool
        Sample from a mip level matched to the pixel footprint (True) or always level 0.
    with_depth : bool
        Also return the z-depth image (costs a division over the image).

    Returns
    -------
    RenderResult
        ``image`` uint8 (H, W), ``depth`` float32 (H, W) (z along the optical axis, ``inf``
        where empty; ``None`` unless ``with_depth``) and ``inv_depth`` float32 (H, W).
    """
    scene = planes if isinstance(planes, Scene) else Scene(tuple(planes))  # Scene's default: 128
    if fill_value is None:
        fill_value = scene.fill_value
    h, w = camera.height, camera.width
    fx, fy, cx, cy = camera.fx, camera.fy, camera.cx, camera.cy
    f_min = min(fx, fy)
    rot, pos = pose.rotation, pose.position
    image = np.full((h, w), fill_value, np.uint8)
    inv_depth = np.zeros((h, w), np.float32)
    kinv = np.array([[1.0 / fx, 0.0, -cx / fx], [0.0, 1.0 / fy, -cy / fy], [0.0, 0.0, 1.0]])

    # every plane at once in the camera frame: corners, then normal, u and v axes
    geometry = scene.geometry
    corners = (geometry[:, :4] - pos) @ rot
    normals, u_axes, v_axes = (geometry[:, k] @ rot for k in (4, 5, 6))
    top_left = corners[:, 0]
    dists = np.einsum("pi,pi->p", normals, top_left)
    ks = np.einsum("pi,pi->p", top_left, u_axes)
    kt = np.einsum("pi,pi->p", top_left, v_axes)
    # plane coordinates (unnormalised) of the ray K^-1 (u, v, 1), per plane
    metrics = np.stack([dists[:, None] * u_axes - ks[:, None] * normals,
                        dists[:, None] * v_axes - kt[:, None] * normals, normals], axis=1) @ kinv
    z = corners[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        pus = fx * corners[..., 0] / z + cx
        pvs = fy * corners[..., 1] / z + cy

    # the per-plane extremes in a few array calls (a numpy reduction per plane and corner
    # axis costs more than the arithmetic); min and max are exact, so nothing changes
    z_min = z.min(axis=1).tolist()
    with np.errstate(invalid="ignore"):
        bounds = np.stack([pus.min(axis=1), pus.max(axis=1), pvs.min(axis=1),
                           pvs.max(axis=1)], axis=1).tolist()
    items = []
    for i, plane in enumerate(scene.planes):
        dist = float(dists[i])
        if abs(dist) < 1e-9:
            continue  # seen edge-on
        if z_min[i] >= _NEAR:
            pu, pv = pus[i], pvs[i]
            pu_lo, pu_hi, pv_lo, pv_hi = bounds[i]
        else:
            poly = _clip_near(corners[i], _NEAR)
            if len(poly) < 3:
                continue
            pu = fx * poly[:, 0] / poly[:, 2] + cx
            pv = fy * poly[:, 1] / poly[:, 2] + cy
            pu_lo, pu_hi, pv_lo, pv_hi = pu.min(), pu.max(), pv.min(), pv.max()
        x0, x1 = max(0, math.floor(pu_lo)), min(w - 1, math.ceil(pu_hi))
        y0, y1 = max(0, math.floor(pv_lo)), min(h - 1, math.ceil(pv_hi))
        if x0 > x1 or y0 > y1:
            continue
        z_near = max(z_min[i], _NEAR)
        items.append((abs(dist), i, plane, z_near, pu, pv, (x0, x1, y0, y1)))
    items.sort(key=lambda it: -it[0])

    for _, i, plane, z_near, pu, pv, (x0, x1, y0, y1) in items:
        level = 0
        if mipmap:
            footprint = z_near * plane.texture.shape[1] / (f_min * plane.width)
            if footprint >= 2.0:
                level = int(math.log2(footprint))
        tex = plane.mip(level)
        th, tw = tex.shape
        to_texel = np.array([[tw / plane.width, 0.0, -0.5], [0.0, th / plane.height, -0.5], [0.0, 0.0, 1.0]])
        shift = np.array([[1.0, 0.0, x0], [0.0, 1.0, y0], [0.0, 0.0, 1.0]])
        sampled = cv2.warpPerspective(
            tex, to_texel @ metrics[i] @ shift, (x1 - x0 + 1, y1 - y0 + 1), flags=_SAMPLE_FLAGS,
            borderMode=cv2.BORDER_REPLICATE,
        )
        ndist = normals[i] / dists[i]  # 1/z = ndist . K^-1 (u, v, 1)
        _merge_plane(image, inv_depth, sampled, pu, pv, x0, x1, y0, y1,
                     float(ndist[0] / fx), float(cx), float(ndist[1] / fy), float(cy),
                     float(ndist[2]))

    depth = None
    if with_depth:
        with np.errstate(divide="ignore"):
            depth = np.float32(1.0) / inv_depth
    return RenderResult(image, depth, inv_depth)


def render_stereo(
    scene: Scene,
    left: CameraPose,
    right: CameraPose,
    camera: CameraModel,
    *,
    mipmap: bool = True,
    with_depth: bool = True,
) -> tuple[RenderResult, RenderResult]:
    """``(left, right)`` views of ``scene`` (two :func:`render_view` calls)."""
    return (
        render_view(scene, left, camera, mipmap=mipmap, with_depth=with_depth),
        render_view(scene, right, camera, mipmap=mipmap, with_depth=with_depth),
    )
