"""PyBullet reference renderer (``ER_TINY_RENDERER``) of the same :class:`~sim_head.scene.Scene`.

One :class:`BulletRenderer` owns one ``BulletClient`` in DIRECT mode, so several simulators
live in one process. It holds

* the head URDF (``sim_head/urdf/icub_head.urdf``, baseline substituted), whose optical-frame
  links give the camera poses (:meth:`BulletRenderer.camera_poses`),
* the scene: each plane a static body with a textured, double-sided mesh quad (texture rows
  top to bottom, as in the fast renderer) and a thin collision box whose front face lies
  exactly in the plane, for :meth:`BulletRenderer.ray_test`.

Lighting is off (ambient 1, diffuse 0, specular 0, no shadows), so pixels are texture values,
sampled nearest-neighbour by TinyRenderer. The projection is the exact asymmetric-free frustum
of the :class:`~sim_head.camera.CameraModel` (``fx`` from the horizontal, ``fy`` from the
vertical field of view).
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient
from scipy.spatial.transform import Rotation

from sim_head.camera import CameraModel, CameraPose
from sim_head.kinematics import BASELINE_M, URDF_JOINT_NAMES
from sim_head.render_fast import RenderResult
from sim_head.scene import Scene
from sim_head.urdf_model import urdf_path

__all__ = ["BulletRenderer"]

_COLLISION_HALF_THICKNESS = 0.005  # Bullet pads thinner boxes to its 1 mm margin
_LINKS = ("left_camera_optical_frame", "right_camera_optical_frame")
_JOINTS = URDF_JOINT_NAMES


class BulletRenderer:
    """Reference renderer, URDF head and ray tests in one private PyBullet client.

    Parameters
    ----------
    camera : CameraModel
    baseline : float
        Eye separation (m) written into the URDF.
    near, far : float
        Clipping planes (m); pixels at the far plane count as empty.
    """

    def __init__(
        self, camera: CameraModel, *, baseline: float = BASELINE_M, near: float = 0.01, far: float = 100.0
    ) -> None:
        if not 0 < near < far:
            msg = f"BulletRenderer needs 0 < near < far, got near={near}, far={far}"
            raise ValueError(msg)
        self.camera = camera
        self.baseline = float(baseline)
        self.near, self.far = float(near), float(far)
        self._client = BulletClient(connection_mode=pybullet.DIRECT)
        self._tmp = tempfile.TemporaryDirectory(prefix="sim_head_bullet_")
        self._scene: Scene | None = None
        self._bodies: list[int] = []
        self._n_textures = 0
        tx = math.tan(math.radians(camera.hfov_deg) / 2.0)
        ty = math.tan(math.radians(camera.vfov_deg) / 2.0)
        # TinyRenderer samples each pixel at its corner, not its centre (measured: its image is
        # the exact one shifted by +1/2 px in u and -1/2 px in v); shifting the frustum by half
        # a pixel puts its samples on the pixel centres of the CameraModel convention.
        px_x, px_y = 2.0 * near * tx / camera.width, 2.0 * near * ty / camera.height
        self._projection = self._client.computeProjectionMatrix(
            -near * tx + 0.5 * px_x, near * tx + 0.5 * px_x, -near * ty + 0.5 * px_y, near * ty + 0.5 * px_y, near, far
        )
        self._load_head()

    # -- head ----------------------------------------------------------------------------------

    def _load_head(self) -> None:
        text = urdf_path().read_text()
        half = f"{0.5 * self.baseline:.9f}"
        text = text.replace('xyz="0 0.034 0"', f'xyz="0 {half} 0"').replace(
            'xyz="0 -0.034 0"', f'xyz="0 -{half} 0"'
        )
        path = Path(self._tmp.name) / "head.urdf"
        path.write_text(text)
        c = self._client
        self._head = c.loadURDF(str(path), useFixedBase=True)
        joints, links = {}, {}
        for j in range(c.getNumJoints(self._head)):
            info = c.getJointInfo(self._head, j)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
        self._joint_index = tuple(joints[name] for name in _JOINTS)
        self._link_index = tuple(links[name] for name in _LINKS)

    def set_joints(self, tilt: float, left_pan: float, right_pan: float) -> None:
        """Set the URDF joints (radians; signs as in :mod:`sim_head.kinematics`)."""
        for index, value in zip(self._joint_index, (tilt, left_pan, right_pan)):
            self._client.resetJointState(self._head, index, float(value))

    def camera_poses(self) -> tuple[CameraPose, CameraPose]:
        """Left and right optical frames from the URDF's forward kinematics."""
        out = []
        for link in self._link_index:
            state = self._client.getLinkState(self._head, link, computeForwardKinematics=True)
            rot = np.array(self._client.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            out.append(CameraPose(rotation=rot, position=np.array(state[4])))
        return out[0], out[1]

    # -- scene ---------------------------------------------------------------------------------

    def set_scene(self, scene: Scene) -> None:
        """Build ``scene`` in the client (no-op if it is already the current one)."""
        if scene is self._scene:
            return
        c = self._client
        for body in self._bodies:
            c.removeBody(body)
        self._bodies = []
        for plane in scene.planes:
            self._bodies.append(self._add_plane(plane))
        self._scene = scene

    def _add_plane(self, plane) -> int:
        c = self._client
        w2, h2 = 0.5 * plane.width, 0.5 * plane.height
        # local frame: x = u_axis, y = v_axis, z = normal (away from the viewer)
        vertices = [[-w2, -h2, 0.0], [w2, -h2, 0.0], [w2, h2, 0.0], [-w2, h2, 0.0]]
        uvs = [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0], [0.0, 0.0]]  # TinyRenderer: v = 1 is the top row
        indices = [0, 2, 1, 0, 3, 2, 0, 1, 2, 0, 2, 3]  # both windings: double-sided
        visual = c.createVisualShape(
            pybullet.GEOM_MESH, vertices=vertices, indices=indices, uvs=uvs, normals=[[0.0, 0.0, -1.0]] * 4
        )
        collision = c.createCollisionShape(
            pybullet.GEOM_BOX,
            halfExtents=[w2, h2, _COLLISION_HALF_THICKNESS],
            collisionFramePosition=[0.0, 0.0, _COLLISION_HALF_THICKNESS],
        )
        rot = np.stack([plane.u_axis, plane.v_axis, plane.normal], axis=1)
        quat = Rotation.from_matrix(rot).as_quat()  # x, y, z, w like PyBullet
        body = c.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=plane.center.tolist(),
            baseOrientation=quat.tolist(),
        )
        self._n_textures += 1
        path = Path(self._tmp.name) / f"tex_{self._n_textures}.png"
        cv2.imwrite(str(path), plane.texture)
        texture = c.loadTexture(str(path))
        path.unlink(missing_ok=True)
        c.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=[1.0, 1.0, 1.0, 1.0])
        return body

    # -- rendering and rays ----------------------------------------------------------------------

    def render_view(self, pose: CameraPose, *, with_depth: bool = True) -> RenderResult:
        """Render the current scene from ``pose``: grey uint8 image and z-depth (inf if empty)."""
        if self._scene is None:
            msg = "BulletRenderer.render_view: no scene set"
            raise RuntimeError(msg)
        c = self._client
        eye = pose.position
        view = c.computeViewMatrix(
            eye.tolist(), (eye + pose.rotation[:, 2]).tolist(), (-pose.rotation[:, 1]).tolist()
        )
        w, h = self.camera.width, self.camera.height
        _, _, rgba, zbuf, _ = c.getCameraImage(
            w,
            h,
            view,
            self._projection,
            renderer=pybullet.ER_TINY_RENDERER,
            lightAmbientCoeff=1.0,
            lightDiffuseCoeff=0.0,
            lightSpecularCoeff=0.0,
            shadow=0,
            flags=pybullet.ER_NO_SEGMENTATION_MASK,
        )
        image = np.ascontiguousarray(np.reshape(rgba, (h, w, 4))[..., 0], dtype=np.uint8)
        zbuf = np.reshape(zbuf, (h, w)).astype(np.float64)
        empty = zbuf >= 1.0 - 1e-7
        image[empty] = self._scene.fill_value
        z = self.far * self.near / (self.far - (self.far - self.near) * zbuf)
        inv = np.where(empty, 0.0, 1.0 / z).astype(np.float32)
        depth = np.where(empty, np.inf, z).astype(np.float32) if with_depth else None
        return RenderResult(image, depth, inv)

    def ray_test(self, origin, direction, max_distance: float = 100.0) -> tuple[float, np.ndarray | None]:
        """PyBullet ``rayTest`` against the scene planes: ``(distance, hit point)`` or ``(inf, None)``.

        ``direction`` is normalised; the distance is along it from ``origin``.
        """
        o = np.asarray(origin, dtype=np.float64)
        d = np.asarray(direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        hit = self._client.rayTest(o.tolist(), (o + max_distance * d).tolist())[0]
        if hit[0] < 0 or hit[0] == self._head:
            return math.inf, None
        return float(hit[2]) * max_distance, np.array(hit[3], dtype=np.float64)

    def close(self) -> None:
        """Disconnect the client and delete the temporary files."""
        if self._client is not None:
            try:
                self._client.disconnect()
            except pybullet.error:
                pass
            self._client = None
        self._tmp.cleanup()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass
