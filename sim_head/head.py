"""The simulated iCub-like stereo head: scenes, eye movements, rendering and ground truth.

:class:`HeadSimulator` is usable without ROS (the head node and the Gymnasium env wrap it) and
implements the ``StereoRig`` protocol of ``docs/architecture.md`` in degrees. Geometry and
signs are those of :mod:`sim_head.kinematics` (head frame x forward, y left, z up; tilt > 0
up, version > 0 right, vergence > 0 converging; each eye rotates about its optical centre).

Ground truth (evaluation only; learners never read it): the left optical axis is cast into
the scene (analytically with the fast renderer, with PyBullet's ``rayTest`` against the
planes' collision boxes with the reference renderer; the two agree, see the tests); the ideal
vergence is the one with which both eyes fixate the hit point, ``left_pan(P) - right_pan(P)``
in the tilted eye platform. With nothing hit it is 0 (fixation at infinity).
"""

from __future__ import annotations

import copy
import math
import weakref
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim_head.camera import CameraModel, CameraPose
from sim_head.kinematics import (
    VERGENCE_ACTIONS_DEG,
    BASELINE_M,
    HeadPose,
    JointLimits,
    camera_poses,
    clamp_pose,
    eye_yaws,
    gimbal_angles,
    ideal_vergence_for_point,
    version_vergence,
)
from sim_head.render_fast import RenderResult, render_view
from sim_head.scene import Scene, SceneConfig, frontoparallel_scene, random_scene, scene_textures
from sim_head.textures import SPLITS, TextureBank

__all__ = ["HeadConfig", "HeadSimulator", "VERGENCE_ACTIONS_DEG", "RENDERERS", "anaglyph"]

RENDERERS = ("fast", "bullet")


def anaglyph(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Red-cyan anaglyph, RGB uint8 (H, W, 3): red = left eye, green and blue = right eye."""
    return np.dstack([left, right, right])


def _default_pose() -> HeadPose:
    # straight ahead, fixating 1 m
    return HeadPose(0.0, 0.0, 2.0 * math.atan(0.5 * BASELINE_M / 1.0))


@dataclass(frozen=True)
class HeadConfig:
    """Hyper-parameters of :class:`HeadSimulator` (validated on construction).

    Attributes
    ----------
    renderer : "fast" (per-plane homographies, the default) or "bullet" (PyBullet
        ``ER_TINY_RENDERER`` reference; ray tests and camera poses through PyBullet too).
    camera : intrinsics of both eyes (320x240, 64x50 deg).
    baseline : eye separation, m.
    limits : joint limits (rad).
    default_pose : pose after ``reset`` (straight ahead, fixating 1 m).
    scene : geometry of the random scenes and of the frontoparallel test plane.
    texture_sources, texture_folder, n_procedural, texture_size, texture_seed : the
        :class:`~sim_head.textures.TextureBank`.
    mipmap : fast renderer anti-aliasing of minified planes.
    frame_period : simulated seconds per frame.
    test_depths : depths (m) of the Fig. 5 test planes.
    test_initial_vergences_deg : initial vergences (deg) of the Fig. 5 protocol.
    test_textures_per_condition : held-out textures shown at each (depth, initial vergence) of
        the Fig. 5 test: None (default) = every test texture, so the test draws nothing and
        its score has no draw noise; k = k distinct textures drawn per condition (1 = one
        texture per condition, the protocol before 2026-12-18).
    test_texture_sources : texture sources the Fig. 5 test planes draw from (None = every
        source of the bank). A natural world keeps its low-texture walls out of the test: a
        plane with no texture carries no disparity to verge on (the paper's test planes show
        natural images).
    """

    renderer: str = "fast"
    camera: CameraModel = field(default_factory=CameraModel)
    baseline: float = BASELINE_M
    limits: JointLimits = field(default_factory=JointLimits)
    default_pose: HeadPose = field(default_factory=_default_pose)
    scene: SceneConfig = field(default_factory=SceneConfig)
    texture_sources: tuple[str, ...] = ("procedural", "skimage")
    texture_folder: str | None = None
    n_procedural: tuple[int, int] = (64, 16)
    texture_size: int = 512
    texture_seed: int = 2017
    mipmap: bool = True
    frame_period: float = 0.04
    test_depths: tuple[float, ...] = (0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0)
    test_initial_vergences_deg: tuple[float, ...] = (0.0, 2.0, 4.0, 6.0, 8.0, 10.0)
    test_texture_sources: tuple[str, ...] | None = None
    test_textures_per_condition: int | None = None

    def __post_init__(self) -> None:
        def bad(name: str, rule: str) -> None:
            msg = f"The '{name}' parameter of HeadConfig must be {rule}. Got {getattr(self, name)!r}."
            raise ValueError(msg)

        if self.renderer not in RENDERERS:
            bad("renderer", f"one of {RENDERERS}")
        if not isinstance(self.camera, CameraModel):
            bad("camera", "a CameraModel")
        if not (isinstance(self.baseline, (int, float)) and 0 < self.baseline < 1):
            bad("baseline", "a float in (0, 1) m")
        if not isinstance(self.limits, JointLimits):
            bad("limits", "a JointLimits")
        if not isinstance(self.default_pose, HeadPose):
            bad("default_pose", "a HeadPose")
        if not isinstance(self.scene, SceneConfig):
            bad("scene", "a SceneConfig")
        object.__setattr__(self, "texture_sources", tuple(self.texture_sources))
        if not (isinstance(self.frame_period, (int, float)) and 0 < self.frame_period < math.inf):
            bad("frame_period", "a float > 0")
        depths = tuple(float(d) for d in self.test_depths)
        if not depths or not all(math.isfinite(d) and d > 0 for d in depths):
            bad("test_depths", "a non-empty sequence of floats > 0")
        object.__setattr__(self, "test_depths", depths)
        verg = tuple(float(v) for v in self.test_initial_vergences_deg)
        if not verg or not all(math.isfinite(v) for v in verg):
            bad("test_initial_vergences_deg", "a non-empty sequence of finite floats")
        object.__setattr__(self, "test_initial_vergences_deg", verg)
        if self.test_texture_sources is not None:
            srcs = tuple(self.test_texture_sources)
            if not srcs or not set(srcs) <= set(self.texture_sources):
                bad("test_texture_sources", f"None or a non-empty subset of {self.texture_sources}")
            object.__setattr__(self, "test_texture_sources", srcs)
        k = self.test_textures_per_condition
        if k is not None and not (isinstance(k, int) and not isinstance(k, bool) and k >= 1):
            bad("test_textures_per_condition", "None or an int >= 1")
        object.__setattr__(self, "n_procedural", tuple(int(n) for n in self.n_procedural))
        if self.texture_folder is not None:
            object.__setattr__(self, "texture_folder", str(Path(self.texture_folder)))


class HeadSimulator:
    """Two verging cameras in a scene of textured planes.

    Parameters
    ----------
    config : HeadConfig, optional
    seed : int, optional
        Seeds the scene generator (``None``: fresh entropy). Same seed, same scenes, same
        images.

    Notes
    -----
    ``render()`` renders frame ``frame_index`` (simulated time ``frame_index * frame_period``)
    and then advances ``frame_index``; ``reset`` sets it to 0. Rendering the same pose and scene
    twice reuses the images.
    """

    vergence_actions: tuple[float, ...] = VERGENCE_ACTIONS_DEG
    vergence_unit: str = "deg"

    def __init__(self, config: HeadConfig | None = None, seed: int | None = None) -> None:
        self.config = config if config is not None else HeadConfig()
        if not isinstance(self.config, HeadConfig):
            msg = f"config must be a HeadConfig, got {type(self.config).__name__}"
            raise TypeError(msg)
        cfg = self.config
        self.camera: CameraModel = cfg.camera
        self.frame_period: float = float(cfg.frame_period)
        self.bank = TextureBank(
            cfg.texture_sources,
            folder=cfg.texture_folder,
            n_procedural=cfg.n_procedural,
            size=cfg.texture_size,
            seed=cfg.texture_seed,
        )
        self.bank.max_large_cached = max(self.bank.max_large_cached, len(self.bank.names("test")) + 8)
        self._bullet = None
        if cfg.renderer == "bullet":
            from sim_head.render_bullet import BulletRenderer

            self._bullet = BulletRenderer(cfg.camera, baseline=cfg.baseline)
        self._rng = np.random.default_rng(seed)
        self._preloader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="texture-preload")
        weakref.finalize(self, self._preloader.shutdown, wait=False)  # no idle thread per dropped sim
        self._preload: Future | None = None
        self._pose = cfg.default_pose
        self._scene: Scene | None = None
        self._scene_recipe: dict[str, Any] | None = None  # how to make the scene again (get_state)
        self._scene_count = {s: 0 for s in SPLITS}
        self._cache: dict[str, Any] = {}
        self.frame_index = 0
        self.reset(seed=None)

    # -- state ---------------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> None:
        """New random training scene, default pose, ``frame_index = 0``.

        With ``seed`` the scene generator is re-seeded first (same seed, same scenes).
        """
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            self._scene_count = {s: 0 for s in SPLITS}
        self.set_pose(self.config.default_pose)
        self.randomize_scene("train")
        self.frame_index = 0

    @property
    def pose(self) -> HeadPose:
        """The current (clamped) pose."""
        return self._pose

    @property
    def scene(self) -> Scene:
        return self._scene

    @property
    def time(self) -> float:
        """Simulated time of the next frame, s."""
        return self.frame_index * self.frame_period

    def set_pose(self, pose: HeadPose) -> tuple[str, ...]:
        """Move to ``pose`` clamped to the limits; returns the names of the clamped joints."""
        if not isinstance(pose, HeadPose):
            msg = f"set_pose expects a HeadPose, got {type(pose).__name__}"
            raise TypeError(msg)
        clamped_pose, names = clamp_pose(pose, self.config.limits)
        if clamped_pose != self._pose:
            self._pose = clamped_pose
            self._cache.clear()
        return names

    def set_scene(self, scene: Scene) -> None:
        """Show an arbitrary :class:`~sim_head.scene.Scene`."""
        if not isinstance(scene, Scene):
            msg = f"set_scene expects a Scene, got {type(scene).__name__}"
            raise TypeError(msg)
        self._scene = scene
        self._scene_recipe = None  # an arbitrary scene: get_state cannot make it again
        self._cache.clear()
        if self._bullet is not None:
            self._bullet.set_scene(scene)

    def randomize_scene(self, split: str = "train") -> None:
        """A new random scene (textures, depths, offsets) with textures from ``split`` only."""
        if split not in SPLITS:
            msg = f"split must be one of {SPLITS}, got {split!r}"
            raise ValueError(msg)
        index = self._scene_count[split]
        self._scene_count[split] += 1
        recipe = {"kind": "random", "split": split, "index": index,
                  "rng": self._rng.bit_generator.state}
        self._show_random_scene(split, index, self._rng)
        self._scene_recipe = recipe

    def _show_random_scene(self, split: str, index: int, rng: np.random.Generator) -> None:
        """Draw scene ``index`` of ``split`` from ``rng``, show it, and preload the textures
        of the scene ``rng`` draws next."""
        self._wait_for_preload()
        self.set_scene(random_scene(self.bank, split, rng, self.camera, self.config.scene, index))
        # The next scene's textures (1/f noise, tens of ms each) are made now on a thread, from
        # a copy of the generator, so a scene change costs the frame loop almost nothing; the
        # scenes themselves are drawn as before.
        textures = scene_textures(self.bank, split, copy.deepcopy(rng), self.config.scene)
        self._preload = self._preloader.submit(self.bank.preload, textures)

    def _wait_for_preload(self) -> None:
        """Let the pending preload finish (its errors surface here, where the load would be)."""
        if self._preload is not None:
            preload, self._preload = self._preload, None
            preload.result()

    def set_frontoparallel_scene(self, depth_m: float, texture_index: int, split: str = "test") -> None:
        """One large frontoparallel plane at ``depth_m`` straight ahead filling the view,
        textured with texture ``texture_index`` of ``split``."""
        if split not in SPLITS:
            msg = f"split must be one of {SPLITS}, got {split!r}"
            raise ValueError(msg)
        names = self.bank.names(split)
        if not (isinstance(texture_index, (int, np.integer)) and 0 <= texture_index < len(names)):
            msg = f"texture_index must be an int in [0, {len(names)}) for split {split!r}, got {texture_index!r}"
            raise ValueError(msg)
        depth = float(depth_m)
        if not (math.isfinite(depth) and depth > 0):
            msg = f"depth_m must be a finite float > 0, got {depth_m!r}"
            raise ValueError(msg)
        label = f"{split}/fp_{depth:.3f}m_{int(texture_index)}"
        self.set_scene(
            frontoparallel_scene(self.bank, depth, names[int(texture_index)], self.camera, self.config.scene, label)
        )
        self._scene_recipe = {"kind": "frontoparallel", "split": split, "depth": depth,
                              "texture_index": int(texture_index)}

    def get_state(self) -> dict[str, Any]:
        """Everything the next frames depend on, as plain JSON-able values: the scene
        generator, how the current scene was made (the generator's state before it was drawn,
        or the frontoparallel plane's depth and texture), the pose, the scene counters and
        ``frame_index``. Images, textures and caches are not kept: they follow from these.

        Raises ValueError if the scene was set with :meth:`set_scene` (an arbitrary scene).
        """
        if self._scene_recipe is None:
            msg = "expected a scene made by randomize_scene or set_frontoparallel_scene, got one set with set_scene"
            raise ValueError(msg)
        p = self._pose
        return {
            "rng": self._rng.bit_generator.state,
            "scene": copy.deepcopy(self._scene_recipe),
            "pose": [float(p.tilt), float(p.version), float(p.vergence)],
            "scene_count": dict(self._scene_count),
            "frame_index": int(self.frame_index),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output into a simulator of the same configuration: the
        scene is drawn again from the saved generator state (the same planes and textures)."""
        recipe = state["scene"]
        if recipe["kind"] == "random":
            rng = np.random.default_rng()
            rng.bit_generator.state = recipe["rng"]
            self._show_random_scene(recipe["split"], int(recipe["index"]), rng)
        elif recipe["kind"] == "frontoparallel":
            self.set_frontoparallel_scene(recipe["depth"], recipe["texture_index"], recipe["split"])
        else:
            msg = f"expected a scene kind 'random' or 'frontoparallel', got {recipe['kind']!r}"
            raise ValueError(msg)
        self._scene_recipe = copy.deepcopy(recipe)
        self._rng.bit_generator.state = state["rng"]
        self._scene_count = {s: int(state["scene_count"][s]) for s in SPLITS}
        self._pose = HeadPose(*(float(v) for v in state["pose"]))
        self._cache.clear()
        self.frame_index = int(state["frame_index"])

    # -- cameras and rendering -------------------------------------------------------------------

    def camera_poses(self) -> tuple[CameraPose, CameraPose]:
        """Left and right optical frames (head frame) at the current pose."""
        poses = self._cache.get("poses")
        if poses is None:
            poses = camera_poses(self._pose, self.config.baseline)
            self._cache["poses"] = poses
        return poses

    def _views(self) -> tuple[RenderResult, RenderResult]:
        views = self._cache.get("views")
        if views is None:
            if self.config.renderer == "bullet" and self._bullet is None:
                msg = "HeadSimulator with the bullet renderer was closed"
                raise RuntimeError(msg)
            if self._bullet is not None:
                tilt = self._pose.tilt
                self._bullet.set_joints(tilt, *eye_yaws(self._pose.version, self._pose.vergence))
                views = tuple(self._bullet.render_view(p, with_depth=False) for p in self._bullet.camera_poses())
            else:
                views = tuple(
                    render_view(self._scene, p, self.camera, mipmap=self.config.mipmap, with_depth=False)
                    for p in self.camera_poses()
                )
            self._cache["views"] = views
        return views

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """The two eye images, ``uint8`` (H, W) each, optical axes through the image centres.

        Renders frame ``frame_index`` and advances it. The arrays are read-only views of
        the cache; copy them to modify.
        """
        left, right = self._views()
        self.frame_index += 1
        for im in (left.image, right.image):
            im.setflags(write=False)
        return left.image, right.image

    def images(self) -> tuple[np.ndarray, np.ndarray]:
        """The current views, like :meth:`render` but without advancing ``frame_index``."""
        left, right = self._views()
        for im in (left.image, right.image):
            im.setflags(write=False)
        return left.image, right.image

    def depth_images(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-pixel z-depth (along each optical axis) of both eyes, float32 m, ``inf`` if empty."""
        depths = self._cache.get("depths")
        if depths is None:
            with np.errstate(divide="ignore"):
                depths = tuple(np.float32(1.0) / v.inv_depth for v in self._views())
            self._cache["depths"] = depths
        return depths

    def disparity_image(self) -> np.ndarray:
        """Horizontal retinal disparity of the left image, float32 (H, W) px, NaN where empty.

        For each left pixel, the column of the same scene point in the right image minus its
        column in the left image (0 on the fixated surface at zero vergence error).
        """
        cached = self._cache.get("disparity")
        if cached is not None:
            return cached
        left_depth = self.depth_images()[0]
        cam = self.camera
        lp, rp = self.camera_poses()
        h, w = cam.shape
        u = (np.arange(w, dtype=np.float64) - cam.cx) / cam.fx
        v = (np.arange(h, dtype=np.float64) - cam.cy) / cam.fy
        z = left_depth.astype(np.float64)
        finite = np.isfinite(z)
        z = np.where(finite, z, 1.0)
        pts = np.stack([u[None, :] * z, v[:, None] * z, z], axis=-1).reshape(-1, 3)
        rel = rp.rotation.T @ lp.rotation  # right-from-left rotation
        off = rp.rotation.T @ (lp.position - rp.position)
        pr = pts @ rel.T + off
        ur = cam.fx * pr[:, 0] / pr[:, 2] + cam.cx
        disp = (ur.reshape(h, w) - np.arange(w)[None, :]).astype(np.float32)
        disp[~finite] = np.nan
        disp.setflags(write=False)
        self._cache["disparity"] = disp
        return disp

    # -- ground truth ----------------------------------------------------------------------------

    def fixation(self) -> tuple[np.ndarray | None, int]:
        """Scene point (head frame) hit by the left optical axis and its plane index (-1: none)."""
        cached = self._cache.get("fixation")
        if cached is not None:
            return cached
        left, _ = self.camera_poses()
        origin, axis = left.position, left.optical_axis
        if self.config.renderer == "bullet":
            if self._bullet is None:
                msg = "HeadSimulator with the bullet renderer was closed"
                raise RuntimeError(msg)
            _, point = self._bullet.ray_test(origin, axis)
            index = -1 if point is None else self._scene.ray_cast(origin, axis)[1]
        else:
            t, index = self._scene.ray_cast(origin, axis)
            point = None if index < 0 else origin + t * axis
        self._cache["fixation"] = (point, index)
        return point, index

    def ideal_vergence(self) -> float:
        """Vergence (rad) that fixates the point hit by the left optical axis (0 if none)."""
        point, _ = self.fixation()
        return ideal_vergence_for_point(point, self._pose.tilt, self.config.baseline)

    def ground_truth(self) -> dict[str, Any]:
        """Evaluation-only truth at the current pose.

        Returns
        -------
        dict
            ``ideal_vergence`` (rad), ``vergence_error`` (rad, current - ideal),
            ``fixation_depth`` (m, distance from the left eye along its axis; inf if nothing
            is hit), ``fixation_point`` (3,) float64 head frame (NaN if none),
            ``fixation_plane`` (plane index, -1 if none), ``scene`` (label).
        """
        point, index = self.fixation()
        ideal = ideal_vergence_for_point(point, self._pose.tilt, self.config.baseline)
        left, _ = self.camera_poses()
        if point is None:
            depth = math.inf
            fix = np.full(3, np.nan)
        else:
            depth = float(np.linalg.norm(point - left.position))
            fix = np.asarray(point, dtype=np.float64).copy()
        return {
            "ideal_vergence": float(ideal),
            "vergence_error": float(self._pose.vergence - ideal),
            "fixation_depth": depth,
            "fixation_point": fix,
            "fixation_plane": int(index),
            "scene": self._scene.label,
        }

    # -- eye movements (StereoRig) ---------------------------------------------------------------

    def saccade_to_pixel(self, u: float, v: float) -> None:
        """Turn version and tilt so the left eye looks through pixel (u, v) of its current image.

        Vergence is unchanged; the target is clamped to the limits (version and tilt, after
        which the left eye may fall short of the pixel).
        """
        u, v = float(u), float(v)
        if not (math.isfinite(u) and math.isfinite(v)):
            msg = f"saccade_to_pixel needs finite pixel coordinates, got ({u}, {v})"
            raise ValueError(msg)
        left, _ = self.camera_poses()
        direction = left.rotation @ self.camera.ray(u, v)
        pan, tilt = gimbal_angles(direction)
        vergence = self._pose.vergence
        self.set_pose(HeadPose(tilt, pan - 0.5 * vergence, vergence))

    def set_gaze(self, tilt: float, version: float) -> tuple[str, ...]:
        """Turn tilt and version to these angles (radians), vergence kept, clamped to the limits
        (what a saccade command of the ROS graph does); returns the clamped joints' names."""
        t, v = float(tilt), float(version)
        if not (math.isfinite(t) and math.isfinite(v)):
            raise ValueError(f"set_gaze needs finite angles in radians, got ({tilt!r}, {version!r})")
        return self.set_pose(self._pose.replace(tilt=t, version=v))

    def joint_state_pose(self) -> HeadPose:
        """The pose as the head's joint state reports it: the URDF's eye pans read back into
        version and vergence (``sim_head.kinematics.version_vergence``), which can differ from
        the pose in the last bit. The motor state every node of the ROS graph sees, and the one
        the in-process driver acts from, so that both learn the same numbers."""
        p = self._pose
        version, vergence = version_vergence(*eye_yaws(p.version, p.vergence))
        return HeadPose(p.tilt, version, vergence)

    def apply_vergence_delta(self, delta: float) -> None:
        """Change the vergence by ``delta`` degrees from the reported one
        (:meth:`joint_state_pose`, as the vergence policy node commands it), clamped to the
        limits; tilt and version stay."""
        d = float(delta)
        if not math.isfinite(d):
            msg = f"apply_vergence_delta needs a finite delta in degrees, got {delta!r}"
            raise ValueError(msg)
        target = self.joint_state_pose().vergence + math.radians(d)
        self.set_pose(self._pose.replace(vergence=target))

    def vergence(self) -> float:
        """The current vergence joint angle as reported (:meth:`joint_state_pose`), degrees:
        the eyes' motor state, not ground truth."""
        return math.degrees(self.joint_state_pose().vergence)

    def vergence_error(self) -> float:
        """Current minus ideal vergence, degrees (ground truth, evaluation only)."""
        return math.degrees(self._pose.vergence - self.ideal_vergence())

    def test_conditions(
        self,
        rng: np.random.Generator,
        depths: tuple[float, ...] | None = None,
        initial_vergences_deg: tuple[float, ...] | None = None,
    ) -> Iterator[Callable[[], None]]:
        """The Fig. 5 head protocol: one set-up per (depth, initial vergence).

        Each set-up shows a frontoparallel plane at the depth (``config.test_depths``,
        0.5..2.0 m) textured with a held-out texture (test split), and puts the eyes straight
        ahead (tilt 0, version 0) at the initial vergence (``config.test_initial_vergences_deg``,
        0..10 deg). Every condition is shown with every test texture
        (``config.test_textures_per_condition`` None, the default: ``rng`` is not used), or
        with that many distinct textures drawn from ``rng`` when the iterator is built (so the
        set-ups do not depend on when they are run). Set-ups come condition by condition; each
        carries ``condition``: ``depth_m``, ``initial_vergence_deg``, ``texture`` (its index in
        ``bank.names("test")``) and ``texture_name``.
        """
        depths = self.config.test_depths if depths is None else tuple(float(d) for d in depths)
        verg = (
            self.config.test_initial_vergences_deg
            if initial_vergences_deg is None
            else tuple(float(v) for v in initial_vergences_deg)
        )
        names = self.bank.names("test")
        allowed = list(range(len(names)))
        if self.config.test_texture_sources is not None:
            keep = {n for src in self.config.test_texture_sources
                    for n in self.bank.names("test", src)}
            allowed = [i for i, n in enumerate(names) if n in keep]
        if not allowed:
            msg = f"expected test textures from {self.config.test_texture_sources}, got none"
            raise ValueError(msg)
        k = self.config.test_textures_per_condition
        plan = []
        for d in depths:
            for v in verg:
                if k is None or k >= len(allowed):
                    picks = allowed
                elif k == 1:  # the draw of the one-texture protocol, bit for bit
                    picks = [allowed[int(rng.integers(len(allowed)))]]
                else:
                    picks = [allowed[int(i)] for i in rng.choice(len(allowed), k, replace=False)]
                plan += [(d, v, tex) for tex in picks]

        def make(depth: float, vergence_deg: float, texture: int) -> Callable[[], None]:
            def setup() -> None:
                self.set_frontoparallel_scene(depth, texture, split="test")
                self.set_pose(HeadPose(0.0, 0.0, math.radians(vergence_deg)))

            setup.condition = {"depth_m": depth, "initial_vergence_deg": vergence_deg,
                               "texture": texture, "texture_name": names[texture]}
            return setup

        return iter([make(*p) for p in plan])

    # -- housekeeping ----------------------------------------------------------------------------

    def close(self) -> None:
        """Stop the texture preloading; release the PyBullet client (bullet renderer). Idempotent."""
        self._preloader.shutdown(wait=True, cancel_futures=True)
        self._preload = None
        if self._bullet is not None:
            self._bullet.close()
            self._bullet = None

    def __enter__(self) -> HeadSimulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
