"""Message <-> ndarray conversions: round trips through real CDR serialisation, and rejection
of every malformed message with a reason."""

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Image, JointState

from aec_wire import messages

JOINTS = ("eyes_tilt", "eyes_version", "eyes_vergence")


def _wire(msg):
    """What a subscriber on another process receives."""
    return deserialize_message(serialize_message(msg), type(msg))


@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
def test_image_round_trip_through_cdr(dtype):
    rng = np.random.default_rng(0)
    pixels = (rng.random((24, 32)) * 255).astype(dtype)
    msg = messages.array_to_image(pixels, stamp=messages.frame_stamp(7), frame_id="left_eye")
    got = _wire(msg)
    assert got.encoding == ("mono8" if dtype == np.uint8 else "32FC1")
    assert got.step == 32 * np.dtype(dtype).itemsize
    back = messages.image_to_array(got, shape=(24, 32))
    assert back.dtype == dtype
    np.testing.assert_array_equal(back, pixels)
    assert messages.stamp_to_frame(got.header.stamp) == 7


def test_array_to_image_reuses_buffer_and_overwrites_pixels():
    first = np.zeros((4, 6), np.uint8)
    msg = messages.array_to_image(first, stamp=messages.frame_stamp(0))
    buffer = msg.data
    second = np.arange(24, dtype=np.uint8).reshape(4, 6)
    again = messages.array_to_image(second, stamp=messages.frame_stamp(1), out=msg)
    assert again is msg and again.data is buffer
    np.testing.assert_array_equal(messages.image_to_array(_wire(again)), second)
    # A different geometry cannot reuse the buffer and must not keep stale size fields.
    bigger = messages.array_to_image(np.ones((5, 6), np.float32), stamp=Time(), out=msg)
    assert (bigger.height, bigger.width, bigger.encoding, bigger.step) == (5, 6, "32FC1", 24)
    np.testing.assert_array_equal(messages.image_to_array(bigger), np.ones((5, 6), np.float32))


def test_padded_rows_and_foreign_byte_order_are_read_correctly():
    pixels = np.arange(12, dtype=np.float32).reshape(3, 4)
    padded = np.zeros((3, 5), ">f4")
    padded[:, :4] = pixels
    msg = Image(height=3, width=4, encoding="32FC1", is_bigendian=1, step=20)
    msg.data = padded.tobytes()
    back = messages.image_to_array(msg)
    assert back.dtype == np.float32
    np.testing.assert_array_equal(back, pixels)


@pytest.mark.parametrize("frame_id", ["", "a", "ab", "abc", "left_camera_optical_frame", "h\u00e9ad"])
@pytest.mark.parametrize(
    "pixels",
    [np.arange(35, dtype=np.uint8).reshape(5, 7), np.linspace(-1, 1, 12, dtype=np.float32).reshape(3, 4),
     np.asfortranarray(np.arange(6, dtype=np.float32).reshape(2, 3))],
    ids=["mono8", "32FC1", "fortran-order"],
)
def test_hand_serialized_images_match_rclpy(pixels, frame_id):
    """``image_cdr`` / ``parse_image`` (the nodes' fast path) against rclpy's own serializer:
    every string length changes the padding the fields after it need."""
    stamp = messages.frame_stamp(123)
    expected = messages.array_to_image(pixels, stamp=stamp, frame_id=frame_id)
    assert deserialize_message(messages.image_cdr(pixels, stamp=stamp, frame_id=frame_id), Image) == expected
    raw = messages.parse_image(serialize_message(expected))
    assert raw.header == (stamp, frame_id)
    assert (raw.height, raw.width, raw.encoding, raw.step) == (
        expected.height, expected.width, expected.encoding, expected.step)
    np.testing.assert_array_equal(messages.image_to_array(raw), pixels)


def test_truncated_serialized_images_are_rejected_and_end_padding_ignored():
    pixels = np.arange(24, dtype=np.uint8).reshape(4, 6)
    data = messages.image_cdr(pixels, stamp=messages.frame_stamp(1), frame_id="eye")
    n = len(data)
    for bad, reason in [(data[:30], "do not parse"), (data[:-1], f"of {n} bytes, got {n - 1}"),
                        (b"", "got 0 bytes")]:
        with pytest.raises(messages.MessageFormatError, match=reason):
            messages.parse_image(bad)
    np.testing.assert_array_equal(messages.image_to_array(messages.parse_image(data + bytes(3))), pixels)


@pytest.mark.parametrize("frame_id", ["", "head", "abcde"])
@pytest.mark.parametrize("names", [[], ["eyes_vergence"], ["eyes_tilt", "eyes_version"], ["a", "bb", "ccc", "dddd"]])
@pytest.mark.parametrize("with_velocity", [False, True])
def test_serialized_joint_states_parse_like_rclpy(frame_id, names, with_velocity):
    msg = messages.joint_state_msg({n: 0.25 + i for i, n in enumerate(names)},
                                 stamp=messages.frame_stamp(77), frame_id=frame_id)  # fmt: skip
    msg.velocity = [1.5] * len(names) if with_velocity else []
    msg.effort = [-2.0] * len(names)
    raw = messages.parse_joint_state(serialize_message(msg))
    assert raw.header == (msg.header.stamp, frame_id) and raw.name == names
    assert (list(raw.position), list(raw.velocity), list(raw.effort)) == (
        list(msg.position), list(msg.velocity), list(msg.effort))
    if names:
        assert messages.parse_joint_command(raw, names) == messages.parse_joint_command(msg, names)


def test_truncated_serialized_joint_states_are_rejected():
    msg = messages.joint_state_msg({"eyes_tilt": 0.1}, stamp=messages.frame_stamp(3))
    data = serialize_message(msg)
    for cut in (0, 10, 30, 40):
        with pytest.raises(messages.MessageFormatError, match="JointState"):
            messages.parse_joint_state(data[:cut])


def _image(**fields):
    base = dict(height=2, width=3, encoding="mono8", step=3)
    base.update(fields)
    data = base.pop("data", bytes(base["step"] * base["height"]))
    msg = Image(**base)
    msg.data = data
    return msg


@pytest.mark.parametrize(
    ("fields", "kwargs", "reason"),
    [
        (dict(encoding="rgb8", step=9), {}, "encoding in"),
        ({}, dict(encoding="32FC1"), "expected encoding '32FC1'"),
        ({}, dict(shape=(240, 320)), "expected image shape (240, 320)"),
        (dict(step=2), {}, "step >= 3"),
        (dict(data=bytes(5)), {}, "expected 6 data bytes"),
        (dict(height=0, data=b""), {}, "non-empty"),
        (dict(encoding="32FC1", step=8, data=bytes(16)), {}, "step >= 12"),
    ],
)
def test_malformed_images_are_rejected_with_reason(fields, kwargs, reason):
    with pytest.raises(messages.MessageFormatError) as err:
        messages.image_to_array(_image(**fields), **kwargs)
    assert reason in str(err.value)


@pytest.mark.parametrize(
    ("pixels", "reason"),
    [(np.zeros((2, 2, 3), np.uint8), "2-D"), (np.zeros((2, 2), np.float64), "dtype uint8")],
)
def test_unsupported_arrays_are_rejected(pixels, reason):
    with pytest.raises(ValueError, match=reason):
        messages.array_to_image(pixels, stamp=Time())


@pytest.mark.parametrize("frame", [0, 1, 24, 25, 26, 123_456_789])
def test_frame_stamps_are_exact(frame):
    stamp = messages.frame_stamp(frame)
    assert stamp.nanosec < 1_000_000_000
    assert messages.stamp_to_ns(stamp) == frame * 40_000_000
    assert messages.stamp_to_frame(stamp) == frame


def test_off_grid_and_negative_frames_are_rejected():
    with pytest.raises(messages.MessageFormatError, match="40 ms frame grid"):
        messages.stamp_to_frame(Time(sec=0, nanosec=40_000_001))
    with pytest.raises(ValueError, match=">= 0"):
        messages.frame_stamp(-1)


def _command(names, positions):
    return JointState(name=list(names), position=list(positions))


def test_joint_command_parses_subsets():
    got = messages.parse_joint_command(_command(["eyes_vergence"], [0.1]), JOINTS)
    assert got == {"eyes_vergence": pytest.approx(0.1)}
    full = messages.parse_joint_command(_command(JOINTS[::-1], [3.0, 2.0, 1.0]), JOINTS)
    assert full == {"eyes_vergence": 3.0, "eyes_version": 2.0, "eyes_tilt": 1.0}


@pytest.mark.parametrize(
    ("names", "positions", "reason"),
    [
        ([], [], "empty command"),
        (["eyes_tilt", "eyes_version"], [0.0], "2 names and 1 positions"),
        (["eyes_tilt"], [0.0, 1.0], "1 names and 2 positions"),
        (["eyes_tilt", "eyes_tilt"], [0.0, 1.0], "each joint once"),
        (["neck_pan"], [0.0], "unknown ['neck_pan']"),
        (["eyes_vergence"], [math.nan], "finite"),
        (["eyes_version", "eyes_tilt"], [0.0, -math.inf], "finite"),
    ],
)
def test_bad_joint_commands_are_rejected_with_reason(names, positions, reason):
    with pytest.raises(messages.JointCommandError) as err:
        messages.parse_joint_command(_command(names, positions), JOINTS)
    assert reason in str(err.value)


def test_joint_state_msg_round_trip():
    out = JointState()
    msg = messages.joint_state_msg(
        {"eyes_tilt": 0.1, "eyes_vergence": -0.2}, stamp=messages.frame_stamp(3), out=out
    )
    assert msg is out
    got = _wire(msg)
    assert list(got.name) == ["eyes_tilt", "eyes_vergence"]
    np.testing.assert_allclose(got.position, [0.1, -0.2])
    assert messages.stamp_to_frame(got.header.stamp) == 3


def test_camera_info_projects_like_k():
    K = np.array([[250.0, 0, 159.5], [0, 257.0, 119.5], [0, 0, 1]])
    info = _wire(messages.camera_info_msg(K, width=320, height=240, frame_id="left_eye"))
    P = np.asarray(info.p).reshape(3, 4)
    point = np.array([0.1, -0.05, 1.5])
    expected = K @ point
    projected = P @ np.append(point, 1.0)
    np.testing.assert_allclose(projected[:2] / projected[2], expected[:2] / expected[2])
    assert (info.width, info.height, info.header.frame_id) == (320, 240, "left_eye")
    with pytest.raises(ValueError, match="3x3"):
        messages.camera_info_msg(np.eye(4), width=1, height=1, frame_id="")


def test_header_stamp_reads_any_stamped_message():
    from geometry_msgs.msg import PointStamped

    stamp = messages.frame_stamp(4321)
    point = PointStamped()
    point.header.stamp, point.header.frame_id = stamp, "left_eye"
    joints = messages.joint_state_msg({"eyes_tilt": 0.5}, stamp=stamp)
    image = messages.image_cdr(np.zeros((2, 2), np.uint8), stamp=stamp)
    for data in (serialize_message(point), serialize_message(joints), image):
        assert messages.header_stamp(data) == stamp
    with pytest.raises(messages.MessageFormatError, match="with a header"):
        messages.header_stamp(image[:9])
