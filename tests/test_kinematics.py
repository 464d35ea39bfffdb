"""Eye kinematics: iCub coupling, limits and clamping, camera poses, intrinsics, URDF."""

import math

import numpy as np
import pytest

from sim_head.camera import CameraModel, CameraPose
from sim_head.kinematics import (
    BASELINE_M,
    DEFAULT_LIMITS,
    JOINT_NAMES,
    HeadPose,
    JointLimits,
    camera_poses,
    clamp_pose,
    eye_yaws,
    gimbal_angles,
    ideal_vergence_for_point,
)

DEG = math.pi / 180.0


def test_joint_names_and_default_limits():
    assert JOINT_NAMES == ("eyes_tilt", "eyes_version", "eyes_vergence")
    assert DEFAULT_LIMITS.tilt == pytest.approx((-30 * DEG, 30 * DEG))
    assert DEFAULT_LIMITS.version == pytest.approx((-30 * DEG, 30 * DEG))
    assert DEFAULT_LIMITS.vergence == pytest.approx((0.0, 50 * DEG))
    assert BASELINE_M == pytest.approx(0.068)


@pytest.mark.parametrize("version, vergence", [(0.0, 0.0), (0.1, 0.2), (-0.3, 0.05), (0.2, 0.8)])
def test_icub_coupling(version, vergence):
    left, right = eye_yaws(version, vergence)
    assert left == pytest.approx(version + vergence / 2)
    assert right == pytest.approx(version - vergence / 2)
    assert left - right == pytest.approx(vergence)
    assert (left + right) / 2 == pytest.approx(version)


def test_clamp_pose_reports_clamped_joints():
    pose, names = clamp_pose(HeadPose(0.1, -0.2, 0.3))
    assert names == ()
    assert pose == HeadPose(0.1, -0.2, 0.3)
    pose, names = clamp_pose(HeadPose(1.0, -1.0, -0.1))
    assert names == ("eyes_tilt", "eyes_version", "eyes_vergence")
    assert pose == HeadPose(30 * DEG, -30 * DEG, 0.0)
    pose, names = clamp_pose(HeadPose(0.0, 0.0, 2.0))
    assert names == ("eyes_vergence",)
    assert pose.vergence == pytest.approx(50 * DEG)


def test_clamp_pose_with_custom_limits():
    limits = JointLimits(tilt=(-0.1, 0.1), version=(-0.2, 0.2), vergence=(0.0, 0.3))
    pose, names = clamp_pose(HeadPose(0.5, 0.1, 0.5), limits)
    assert pose == HeadPose(0.1, 0.1, 0.3)
    assert names == ("eyes_tilt", "eyes_vergence")


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_head_pose_rejects_non_finite(bad):
    with pytest.raises(ValueError, match="finite"):
        HeadPose(0.0, bad, 0.0)


def test_head_pose_rejects_non_numbers_and_bad_limits():
    with pytest.raises(TypeError):
        HeadPose("a", 0.0, 0.0)
    with pytest.raises(ValueError, match="low <= high"):
        JointLimits(tilt=(0.5, -0.5))
    with pytest.raises(ValueError, match="shape"):
        HeadPose.from_array([1.0, 2.0])
    with pytest.raises(ValueError, match="unknown"):
        HeadPose(0, 0, 0).replace(pan=1.0)


def test_camera_poses_geometry():
    left, right = camera_poses(HeadPose(0.0, 0.0, 0.0))
    assert left.position == pytest.approx([0.0, BASELINE_M / 2, 0.0])
    assert right.position == pytest.approx([0.0, -BASELINE_M / 2, 0.0])
    # optical frame: x right (-y head), y down (-z head), z forward (+x head)
    assert left.rotation[:, 0] == pytest.approx([0, -1, 0])
    assert left.rotation[:, 1] == pytest.approx([0, 0, -1])
    assert left.rotation[:, 2] == pytest.approx([1, 0, 0])
    # positive vergence converges: left eye turns right (towards -y), right eye turns left
    left, right = camera_poses(HeadPose(0.0, 0.0, 0.2))
    assert left.optical_axis[1] < 0 < right.optical_axis[1]
    # positive version looks right, positive tilt looks up
    left, _ = camera_poses(HeadPose(0.0, 0.3, 0.0))
    assert left.optical_axis[1] < 0
    left, _ = camera_poses(HeadPose(0.3, 0.0, 0.0))
    assert left.optical_axis[2] > 0
    for pose in camera_poses(HeadPose(0.2, -0.1, 0.3)):
        r = pose.rotation
        assert r @ r.T == pytest.approx(np.eye(3))
        assert np.linalg.det(r) == pytest.approx(1.0)


def test_gimbal_angles_invert_the_chain():
    for tilt, pan in [(0.0, 0.0), (0.3, -0.2), (-0.4, 0.5)]:
        pose = HeadPose(tilt, pan, 0.0)
        left, _ = camera_poses(pose)
        assert gimbal_angles(left.optical_axis) == pytest.approx((pan, tilt))


def test_ideal_vergence_for_midline_point():
    for z in (0.5, 1.0, 2.0):
        assert ideal_vergence_for_point(np.array([z, 0.0, 0.0]), 0.0) == pytest.approx(2 * math.atan(0.034 / z))
    assert ideal_vergence_for_point(None, 0.0) == 0.0


def test_camera_model_intrinsics():
    cam = CameraModel()
    assert (cam.width, cam.height) == (320, 240)
    assert cam.fx == pytest.approx(160 / math.tan(32 * DEG))
    assert cam.fy == pytest.approx(120 / math.tan(25 * DEG))
    assert (cam.cx, cam.cy) == (159.5, 119.5)
    assert cam.K[0, 0] == cam.fx and cam.K[1, 1] == cam.fy
    assert cam.pixel_to_angles(cam.cx, cam.cy) == pytest.approx((0.0, 0.0))
    # the image edges are at half the field of view
    yaw, pitch = cam.pixel_to_angles(-0.5, cam.cy)
    assert yaw == pytest.approx(-32 * DEG)
    yaw, pitch = cam.pixel_to_angles(cam.cx, -0.5)
    assert pitch == pytest.approx(25 * DEG)
    with pytest.raises(ValueError, match="hfov_deg"):
        CameraModel(hfov_deg=190.0)
    with pytest.raises(ValueError, match="width"):
        CameraModel(width=0)


def test_camera_pose_look_at_and_validation():
    pose = CameraPose.look_at([0, 0, 0], [1, 0, 0])
    assert pose.rotation[:, 2] == pytest.approx([1, 0, 0])
    assert pose.rotation[:, 0] == pytest.approx([0, -1, 0])
    with pytest.raises(ValueError):
        CameraPose(rotation=np.eye(2))


def test_urdf_forward_kinematics_matches_the_analytic_chain():
    from sim_head.render_bullet import BulletRenderer

    renderer = BulletRenderer(CameraModel())
    try:
        for pose in (HeadPose(0.0, 0.0, 0.0), HeadPose(0.3, -0.2, 0.4), HeadPose(-0.5, 0.5, 0.87)):
            renderer.set_joints(pose.tilt, *eye_yaws(pose.version, pose.vergence))
            for urdf, analytic in zip(renderer.camera_poses(), camera_poses(pose)):
                assert urdf.position == pytest.approx(analytic.position, abs=1e-7)
                assert urdf.rotation == pytest.approx(analytic.rotation, abs=1e-6)
    finally:
        renderer.close()
