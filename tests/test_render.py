"""Fast renderer: exact geometry, occlusion, texture orientation; agreement with PyBullet."""

import math

import numpy as np
import pytest

from sim_head.camera import CameraModel, CameraPose
from sim_head.head import HeadConfig, HeadSimulator
from sim_head.kinematics import HeadPose, camera_poses, eye_yaws
from sim_head.render_bullet import BulletRenderer
from sim_head.render_fast import render_view
from sim_head.scene import Scene, frontoparallel_plane, random_scene, tile_texture
from sim_head.textures import TextureBank

CAM = CameraModel()
AHEAD = CameraPose.look_at([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])


def _quadrant_texture(n: int = 64) -> np.ndarray:
    tex = np.zeros((n, n), np.uint8)
    tex[: n // 2, : n // 2] = 50  # top-left
    tex[: n // 2, n // 2 :] = 100  # top-right
    tex[n // 2 :, : n // 2] = 150  # bottom-left
    tex[n // 2 :, n // 2 :] = 200  # bottom-right
    return tex


@pytest.fixture(scope="module")
def bank():
    return TextureBank(("procedural",), n_procedural=(12, 4), size=256)


@pytest.fixture(scope="module")
def bullet():
    renderer = BulletRenderer(CAM)
    yield renderer
    renderer.close()


def test_plane_lands_where_the_pinhole_model_puts_it():
    plane = frontoparallel_plane(1.0, (0.0, 0.0), (0.5, 0.4), _quadrant_texture())
    res = render_view([plane], AHEAD, CAM, fill_value=0)
    cols = np.flatnonzero(res.image[120] > 0)
    rows = np.flatnonzero(res.image[:, 160] > 0)
    # edges at cx -+ 0.25 fx and cy -+ 0.2 fy; pixel centres inside
    assert cols[0] == math.ceil(CAM.cx - 0.25 * CAM.fx)
    assert cols[-1] == math.floor(CAM.cx + 0.25 * CAM.fx)
    assert rows[0] == math.ceil(CAM.cy - 0.2 * CAM.fy)
    assert rows[-1] == math.floor(CAM.cy + 0.2 * CAM.fy)
    # texture unmirrored: its top-left quadrant shows top-left
    assert res.image[100, 130] == 50 and res.image[100, 190] == 100
    assert res.image[140, 130] == 150 and res.image[140, 190] == 200
    inside = res.image > 0
    assert np.allclose(res.depth[inside], 1.0, atol=1e-5)
    assert np.all(np.isinf(res.depth[~inside]))


def test_nearer_plane_occludes_in_any_drawing_order():
    far = frontoparallel_plane(2.0, (0.0, 0.0), (3.0, 3.0), np.full((8, 8), 60, np.uint8))
    near = frontoparallel_plane(0.8, (0.0, 0.0), (0.2, 0.2), np.full((8, 8), 220, np.uint8))
    for planes in ([far, near], [near, far]):
        res = render_view(planes, AHEAD, CAM)
        assert res.image[120, 160] == 220 and res.depth[120, 160] == pytest.approx(0.8)
        assert res.image[10, 10] == 60 and res.depth[10, 10] == pytest.approx(2.0, rel=1e-5)


def test_plane_behind_the_camera_and_crossing_it():
    behind = frontoparallel_plane(-1.0, (0.0, 0.0), (2.0, 2.0), np.full((4, 4), 200, np.uint8))
    assert np.all(render_view([behind], AHEAD, CAM, fill_value=7).image == 7)
    # a floor plane running from behind the camera to far ahead (near-clipped)
    tex = tile_texture(np.arange(64, dtype=np.uint8).reshape(8, 8) * 3 + 10, (64, 64))
    from sim_head.scene import TexturedPlane

    floor = TexturedPlane(
        center=np.array([2.0, 0.0, -0.3]), u_axis=np.array([0.0, -1.0, 0.0]), v_axis=np.array([-1.0, 0.0, 0.0]),
        width=4.0, height=6.0, texture=tex,
    )
    res = render_view([floor], AHEAD, CAM, fill_value=0)
    assert res.image[-1].min() > 0  # the bottom row sees the floor
    assert res.image[0].max() == 0  # the top row sees the sky
    column = res.depth[120:, 160]
    column = column[np.isfinite(column)]  # the floor ends 5 m ahead: sky above that
    assert len(column) > 50 and np.all(np.diff(column) <= 1e-6)  # farther towards the horizon
    # its z-depth: the floor is 0.3 m below the eye, so z = 0.3 fy / (v - cy)
    v = 239
    assert res.depth[v, 160] == pytest.approx(0.3 * CAM.fy / (v - CAM.cy), rel=1e-4)


def test_renderer_takes_arbitrary_camera_poses(bank):
    scene = random_scene(bank, "train", np.random.default_rng(3), CAM)
    # a parallel stereo rig 10 cm apart looking along +x: the right view is the left one
    # shifted by f b / z; check it at the centre of the background-only region
    left = CameraPose.look_at([0.0, 0.05, 0.0], [1.0, 0.05, 0.0])
    right = CameraPose.look_at([0.0, -0.05, 0.0], [1.0, -0.05, 0.0])
    lv, rv = render_view(scene, left, CAM), render_view(scene, right, CAM)
    assert lv.image.shape == (240, 320) and lv.image.dtype == np.uint8
    assert lv.depth.dtype == np.float32
    ys, xs = np.nonzero(np.isfinite(lv.depth))
    z = float(lv.depth[120, 160])
    shift = CAM.fx * 0.1 / z
    # the scene point at the left centre reappears shift px to the left in the right view
    assert rv.depth[120, round(160 - shift)] == pytest.approx(z, rel=0.05)


def test_mipmap_only_changes_minified_planes(bank):
    scene = random_scene(bank, "train", np.random.default_rng(1), CAM)
    pose = camera_poses(HeadPose(0.0, 0.0, 0.05))[0]
    a = render_view(scene, pose, CAM, mipmap=True)
    b = render_view(scene, pose, CAM, mipmap=False)
    assert np.array_equal(a.depth, b.depth)
    assert np.corrcoef(a.image.ravel(), b.image.ravel())[0, 1] > 0.9


def test_fast_matches_the_pybullet_reference(bank, bullet):
    scene = random_scene(bank, "train", np.random.default_rng(0), CAM)
    bullet.set_scene(scene)
    xs, ys = [], []
    for pose in (HeadPose(0.0, 0.0, 0.07), HeadPose(0.2, -0.25, 0.1), HeadPose(-0.15, 0.2, 0.03)):
        bullet.set_joints(pose.tilt, *eye_yaws(pose.version, pose.vergence))
        for fast_pose, ref_pose in zip(camera_poses(pose), bullet.camera_poses()):
            fast = render_view(scene, fast_pose, CAM)
            ref = bullet.render_view(ref_pose)
            xs.append(fast.image.ravel())
            ys.append(ref.image.ravel())
            both = np.isfinite(fast.depth) & np.isfinite(ref.depth)
            assert np.array_equal(np.isfinite(fast.depth), np.isfinite(ref.depth))
            # identical geometry: depth agrees everywhere but on a few silhouette pixels
            assert np.mean(np.abs(fast.depth[both] - ref.depth[both]) > 1e-3) < 0.002
    corr = np.corrcoef(np.concatenate(xs).astype(float), np.concatenate(ys).astype(float))[0, 1]
    assert corr >= 0.9


def test_reference_pixel_convention_matches_the_camera_model(bullet):
    # a sharp-edged plane: both renderers cover exactly the same pixels
    plane = frontoparallel_plane(1.0, (0.013, -0.021), (0.37, 0.29), _quadrant_texture())
    scene = Scene((plane,), fill_value=0)
    bullet.set_scene(scene)
    fast = render_view(scene, AHEAD, CAM)
    ref = bullet.render_view(AHEAD)
    assert np.array_equal(np.isfinite(fast.depth), np.isfinite(ref.depth))
    assert np.mean(fast.image == ref.image) > 0.995


def test_ray_cast_agrees_with_pybullet_ray_test(bank, bullet):
    scene = random_scene(bank, "train", np.random.default_rng(5), CAM)
    bullet.set_scene(scene)
    rng = np.random.default_rng(0)
    for _ in range(20):
        d = np.array([1.0, rng.uniform(-0.6, 0.6), rng.uniform(-0.4, 0.4)])
        d /= np.linalg.norm(d)
        o = np.array([0.0, 0.034, 0.0])
        t, index = scene.ray_cast(o, d)
        dist, point = bullet.ray_test(o, d)
        assert index >= 0 and point is not None
        assert dist == pytest.approx(t, abs=1e-5)
        assert point == pytest.approx(o + t * d, abs=1e-5)


def test_simulator_renderers_share_the_scene_object():
    fast = HeadSimulator(HeadConfig(texture_sources=("procedural",)), seed=4)
    ref = HeadSimulator(HeadConfig(renderer="bullet", texture_sources=("procedural",)), seed=4)
    try:
        ref.set_scene(fast.scene)
        assert ref.scene is fast.scene
        a = np.concatenate([im.ravel() for im in fast.render()]).astype(float)
        b = np.concatenate([im.ravel() for im in ref.render()]).astype(float)
        assert np.corrcoef(a, b)[0, 1] >= 0.9
        assert ref.ground_truth()["ideal_vergence"] == pytest.approx(fast.ground_truth()["ideal_vergence"], abs=1e-6)
    finally:
        ref.close()
