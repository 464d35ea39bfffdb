"""Fast exact renderer of textured-plane scenes: per-plane homographies and a z-buffer.

``render_view(planes, pose, camera)`` is a pure function of the scene planes, one camera pose
and the intrinsics, so it serves any camera: the verging head, a parallel stereo rig, a
dataset generator.

For a plane with unit normal ``n`` at signed distance ``dist`` from the optical centre (camera
frame), the ray through pixel ``(u, v)``, ``r = K^-1 (u, v, 1)`` (so ``r_z = 1``), hits it at
z-depth ``z = dist / (n . r)``: the inverse depth is affine in ``(u, v)``, and the hit's plane
coordinates ``(X - corner) . e = ((dist e - (corner . e) n) . r) / (n . r)`` are a homography
of ``(u, v)``. Over the bounding box of the plane's (near-clipped) projection the renderer

1. evaluates ``1/z`` (one broadcast add) and z-tests it against the buffer,
2. tests "inside the rectangle" exactly: the projected, near-clipped rectangle is a convex
   polygon, which covers one interval of columns per row, bounded by its edges (per-row work
   per edge; edges that miss the box cost nothing),
3. samples the texture bilinearly with ``cv2.warpPerspective`` through the same homography,
   from a mip level chosen so a pixel covers fewer than two texels (anti-aliasing minified
   planes; PyBullet's TinyRenderer samples nearest-neighbour without mip-maps),

and draws planes far to near (painter's order) with the z-test, which is exact for any set of
planes. Pixel ``(u, v)`` is sampled at its centre; texel ``j`` of a plane spans
``[j, j + 1) * width / texture_width`` from the texture's top-left corner.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import NamedTuple

import cv2
import numpy as np

from sim_head.camera import CameraModel, CameraPose
from sim_head.scene import Scene, TexturedPlane

__all__ = ["RenderResult", "render_view", "render_stereo"]

_NEAR = 1e-3
_SAMPLE_FLAGS = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP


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


def _inside_polygon(pu: np.ndarray, pv: np.ndarray, x0: int, y0: int, cols: int, rows: int) -> np.ndarray | None:
    """Mask (uint8 0/1, ``(rows, cols)``, top-left pixel (x0, y0)) of the pixel centres inside
    the convex polygon with vertices ``(pu, pv)`` (pixel coordinates); ``None`` if all are.

    The polygon is the exact projection of the near-clipped rectangle, so this is the exact
    "ray hits the rectangle" test. A convex polygon covers one interval of columns per row:
    each edge ``a u + b v + c >= 0`` bounds it from the left (a > 0) or the right (a < 0) at
    ``u = -(b v + c) / a``, or removes whole rows (a = 0), so the work per edge is per row.
    """
    xs, ys = pu.tolist(), pv.tolist()
    n = len(xs)
    area = sum(xs[i] * ys[(i + 1) % n] - xs[(i + 1) % n] * ys[i] for i in range(n))
    sign = 1.0 if area >= 0 else -1.0
    corners = ((x0, y0), (x0 + cols - 1, y0), (x0, y0 + rows - 1), (x0 + cols - 1, y0 + rows - 1))
    v = None
    lo = hi = None
    for i in range(n):
        ax, ay, bx, by = xs[i], ys[i], xs[(i + 1) % n], ys[(i + 1) % n]
        # e(u, v) = sign * ((b - a) x (p - a)) >= 0 inside
        a = -sign * (by - ay)
        b = sign * (bx - ax)
        c = -(a * ax + b * ay)
        if a == 0.0 and b == 0.0:
            continue
        if all(a * cu + b * cv + c >= 0.0 for cu, cv in corners):
            continue  # the edge misses the region
        if v is None:
            v = np.arange(y0, y0 + rows, dtype=np.float64)
            lo = np.full(rows, -np.inf)
            hi = np.full(rows, np.inf)
        if abs(a) < 1e-12:
            lo[b * v + c < 0.0] = np.inf
        elif a > 0:
            np.maximum(lo, -(b * v + c) / a, out=lo)
        else:
            np.minimum(hi, -(b * v + c) / a, out=hi)
    if v is None:
        return None
    u = np.arange(x0, x0 + cols, dtype=np.float64)[None, :]
    inside = (u >= lo[:, None]) & (u <= hi[:, None])
    return inside.view(np.uint8)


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
    if isinstance(planes, Scene):
        if fill_value is None:
            fill_value = planes.fill_value
        planes = planes.planes
    if fill_value is None:
        fill_value = 128
    h, w = camera.height, camera.width
    fx, fy, cx, cy = camera.fx, camera.fy, camera.cx, camera.cy
    f_min = min(fx, fy)
    rot, pos = pose.rotation, pose.position
    image = np.full((h, w), fill_value, np.uint8)
    inv_depth = np.zeros((h, w), np.float32)
    kinv = np.array([[1.0 / fx, 0.0, -cx / fx], [0.0, 1.0 / fy, -cy / fy], [0.0, 0.0, 1.0]])

    items = []
    for plane in planes:
        n = plane.normal @ rot
        corner = rot.T @ (plane.corner - pos)
        dist = float(n @ corner)
        if abs(dist) < 1e-9:
            continue  # seen edge-on
        poly = _clip_near((plane.corners() - pos) @ rot, _NEAR)
        if len(poly) < 3:
            continue
        pu = fx * poly[:, 0] / poly[:, 2] + cx
        pv = fy * poly[:, 1] / poly[:, 2] + cy
        x0, x1 = max(0, math.floor(pu.min())), min(w - 1, math.ceil(pu.max()))
        y0, y1 = max(0, math.floor(pv.min())), min(h - 1, math.ceil(pv.max()))
        if x0 > x1 or y0 > y1:
            continue
        items.append((abs(dist), plane, corner, n, dist, float(poly[:, 2].min()), pu, pv, (x0, x1, y0, y1)))
    items.sort(key=lambda it: -it[0])

    for _, plane, corner, n, dist, z_near, pu, pv, (x0, x1, y0, y1) in items:
        size = (x1 - x0 + 1, y1 - y0 + 1)
        es, et = plane.u_axis @ rot, plane.v_axis @ rot
        ndist = n / dist
        uu = ((np.arange(x0, x1 + 1, dtype=np.float64) - cx) * (ndist[0] / fx)).astype(np.float32)
        vv = ((np.arange(y0, y1 + 1, dtype=np.float64) - cy) * (ndist[1] / fy) + ndist[2]).astype(np.float32)
        inv_z = uu[None, :] + vv[:, None]
        region = inv_depth[y0 : y1 + 1, x0 : x1 + 1]
        mask = cv2.compare(inv_z, region, cv2.CMP_GT)
        inside = _inside_polygon(pu, pv, x0, y0, size[0], size[1])
        if inside is not None:
            cv2.bitwise_and(mask, inside, dst=mask)  # 255 & 1: nonzero inside
        ks, kt = float(corner @ es), float(corner @ et)
        shift = np.array([[1.0, 0.0, x0], [0.0, 1.0, y0], [0.0, 0.0, 1.0]])
        metric = np.array([dist * es - ks * n, dist * et - kt * n, n]) @ (kinv @ shift)
        level = 0
        if mipmap:
            footprint = max(z_near, _NEAR) * plane.texture.shape[1] / (f_min * plane.width)
            if footprint >= 2.0:
                level = int(math.log2(footprint))
        tex = plane.mip(level)
        th, tw = tex.shape
        to_texel = np.array([[tw / plane.width, 0.0, -0.5], [0.0, th / plane.height, -0.5], [0.0, 0.0, 1.0]])
        sampled = cv2.warpPerspective(
            tex, to_texel @ metric, size, flags=_SAMPLE_FLAGS, borderMode=cv2.BORDER_REPLICATE
        )
        cv2.copyTo(sampled, mask, image[y0 : y1 + 1, x0 : x1 + 1])
        cv2.copyTo(inv_z, mask, region)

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
