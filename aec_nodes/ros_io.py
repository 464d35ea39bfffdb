"""Message <-> ndarray conversions and QoS profiles shared by every node of the graph.

Nodes never share memory, so every array crosses the graph as a standard message; this module
is the one place that knows how (SPEC 8, README topic table). Conversions validate what they
receive (encoding, size, row step, joint names, finite values) and raise ``ValueError``
subclasses with "expected ..., got ..." messages, so a callback can log the reason and drop the
message instead of crashing. Received images are returned as zero-copy views of the message
buffer; outgoing images can reuse a previous message's buffer, so a node publishing every frame
allocates nothing per frame.
"""

from __future__ import annotations

import array
import math
import sys
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, Image, JointState

__all__ = [
    "CLOCK_QOS",
    "COMMAND_QOS",
    "FRAME_PERIOD_NS",
    "FRAME_QOS",
    "LATCHED_QOS",
    "JointCommandError",
    "MessageFormatError",
    "array_to_image",
    "camera_info_msg",
    "frame_stamp",
    "image_to_array",
    "joint_state_msg",
    "parse_joint_command",
    "stamp_to_frame",
    "stamp_to_ns",
]

FRAME_PERIOD_NS = 40_000_000
"""One frame of simulated time (40 ms, 25 fps) in integer nanoseconds, so stamps are exact."""


def _reliable(depth: int, durability: DurabilityPolicy = DurabilityPolicy.VOLATILE) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=durability,
    )


# Per-frame data (images, joint states, ground truth, derived arrays): reliable, because a lost
# frame stalls lock-step training; keep-last 5 so that in real-time mode a briefly slow
# subscriber lags a few frames instead of blocking the publisher (lock-step has one in flight).
FRAME_QOS = _reliable(5)
# Commands: reliable with room for every commander's answer to a few frames, so none is lost.
COMMAND_QOS = _reliable(10)
# /clock: reliable publisher (compatible with rclpy's best-effort time-source subscription and
# with reliable recorders).
CLOCK_QOS = _reliable(10)
# State that changes rarely (/head/scene): late joiners get the current value.
LATCHED_QOS = _reliable(1, DurabilityPolicy.TRANSIENT_LOCAL)

_ENCODINGS: dict[str, np.dtype] = {"mono8": np.dtype(np.uint8), "32FC1": np.dtype(np.float32)}
_HOST_BIG_ENDIAN = sys.byteorder == "big"


class MessageFormatError(ValueError):
    """A message whose layout does not match what its topic carries."""


class JointCommandError(ValueError):
    """A joint command that cannot be applied (unknown names, bad lengths, non-finite values)."""


def stamp_to_ns(stamp: Time) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def frame_stamp(frame: int, *, period_ns: int = FRAME_PERIOD_NS) -> Time:
    """The stamp of frame ``frame`` (``frame * period``), exact in integer nanoseconds."""
    if frame < 0:
        msg = f"expected a frame index >= 0, got {frame}"
        raise ValueError(msg)
    sec, nanosec = divmod(int(frame) * period_ns, 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def stamp_to_frame(stamp: Time, *, period_ns: int = FRAME_PERIOD_NS) -> int:
    """The frame index a stamp names; stamps off the frame grid are rejected.

    Raises
    ------
    MessageFormatError
        If the stamp is not a whole multiple of the frame period.
    """
    frame, rest = divmod(stamp_to_ns(stamp), period_ns)
    if rest:
        msg = (
            f"expected a stamp on the {period_ns / 1e6:g} ms frame grid, got "
            f"{stamp.sec}.{stamp.nanosec:09d} s"
        )
        raise MessageFormatError(msg)
    return frame


def image_to_array(
    msg: Image,
    *,
    encoding: str | None = None,
    shape: tuple[int, int] | None = None,
) -> np.ndarray:
    """View an Image's pixels as an ``(height, width)`` array without copying.

    Parameters
    ----------
    msg
        ``mono8`` (-> uint8) or ``32FC1`` (-> float32) image; rows may be padded (``step``).
    encoding, shape
        What the topic must carry; ``None`` accepts any supported encoding / size.

    Returns
    -------
    np.ndarray
        ``(height, width)`` view of ``msg.data`` (a copy only for foreign byte order).
    """
    if msg.encoding not in _ENCODINGS:
        msg_ = f"expected encoding in {sorted(_ENCODINGS)}, got {msg.encoding!r}"
        raise MessageFormatError(msg_)
    if encoding is not None and msg.encoding != encoding:
        msg_ = f"expected encoding {encoding!r}, got {msg.encoding!r}"
        raise MessageFormatError(msg_)
    height, width = int(msg.height), int(msg.width)
    if shape is not None and (height, width) != tuple(shape):
        msg_ = f"expected image shape {tuple(shape)} (height, width), got {(height, width)}"
        raise MessageFormatError(msg_)
    if height == 0 or width == 0:
        msg_ = f"expected a non-empty image, got {height}x{width}"
        raise MessageFormatError(msg_)
    dtype = _ENCODINGS[msg.encoding]
    row_bytes = width * dtype.itemsize
    if msg.step < row_bytes:
        msg_ = f"expected step >= {row_bytes} (width x {dtype.itemsize} bytes), got {msg.step}"
        raise MessageFormatError(msg_)
    if len(msg.data) != msg.step * height:
        msg_ = f"expected {msg.step * height} data bytes (step x height), got {len(msg.data)}"
        raise MessageFormatError(msg_)
    rows = np.frombuffer(msg.data, dtype=np.uint8).reshape(height, msg.step)[:, :row_bytes]
    if dtype.itemsize == 1:
        return rows
    foreign = bool(msg.is_bigendian) != _HOST_BIG_ENDIAN
    pixels = rows.view(dtype.newbyteorder() if foreign else dtype)
    return pixels.astype(dtype) if foreign else pixels


def array_to_image(
    pixels: np.ndarray,
    *,
    stamp: Time,
    frame_id: str = "",
    out: Image | None = None,
) -> Image:
    """Put an ``(H, W)`` uint8 (``mono8``) or float32 (``32FC1``) array into an Image.

    Passing the previous frame's message as ``out`` copies the pixels into its existing buffer
    (one copy, no allocation); rclpy converts the message synchronously on ``publish``, so
    reusing it for the next frame is safe.
    """
    if pixels.ndim != 2:
        msg = f"expected a 2-D (height, width) array, got shape {pixels.shape}"
        raise ValueError(msg)
    if pixels.dtype == np.uint8:
        encoding = "mono8"
    elif pixels.dtype == np.float32:
        encoding = "32FC1"
    else:
        msg = f"expected dtype uint8 (mono8) or float32 (32FC1), got {pixels.dtype}"
        raise ValueError(msg)
    height, width = pixels.shape
    step = width * pixels.dtype.itemsize
    image = out if out is not None else Image()
    reuse = (
        out is not None
        and out.encoding == encoding
        and (out.height, out.width) == (height, width)
        and len(out.data) == step * height
    )
    if not reuse:
        image.height, image.width, image.encoding, image.step = height, width, encoding, step
        image.is_bigendian = int(_HOST_BIG_ENDIAN)
        image.data = array.array("B", bytes(step * height))
    np.copyto(np.frombuffer(image.data, dtype=pixels.dtype).reshape(height, width), pixels)
    image.header.stamp = stamp
    image.header.frame_id = frame_id
    return image


def parse_joint_command(msg: JointState, known: Iterable[str]) -> dict[str, float]:
    """Validated ``{joint name: position}`` of a command (positions are absolute targets).

    Velocities and efforts are ignored: the head is position-controlled.

    Raises
    ------
    JointCommandError
        Empty command, ``name``/``position`` lengths differ, duplicate or unknown names, or a
        non-finite position.
    """
    names, positions = list(msg.name), list(msg.position)
    known = tuple(known)
    if not names:
        msg_ = "expected at least one joint name, got an empty command"
        raise JointCommandError(msg_)
    if len(names) != len(positions):
        msg_ = (
            f"expected as many positions as names, got {len(names)} names and "
            f"{len(positions)} positions"
        )
        raise JointCommandError(msg_)
    if len(set(names)) != len(names):
        msg_ = f"expected each joint once, got {names}"
        raise JointCommandError(msg_)
    unknown = [n for n in names if n not in known]
    if unknown:
        msg_ = f"expected joint names from {list(known)}, got unknown {unknown}"
        raise JointCommandError(msg_)
    bad = {n: p for n, p in zip(names, positions) if not math.isfinite(p)}
    if bad:
        msg_ = f"expected finite positions, got {bad}"
        raise JointCommandError(msg_)
    return {n: float(p) for n, p in zip(names, positions)}


def joint_state_msg(
    positions: Mapping[str, float],
    *,
    stamp: Time,
    frame_id: str = "",
    out: JointState | None = None,
) -> JointState:
    """A JointState with the given names -> positions (reusing ``out`` if given)."""
    state = out if out is not None else JointState()
    state.header.stamp = stamp
    state.header.frame_id = frame_id
    state.name = list(positions)
    state.position = [float(p) for p in positions.values()]
    return state


def camera_info_msg(
    K: np.ndarray,
    *,
    width: int,
    height: int,
    frame_id: str,
    stamp: Time | None = None,
) -> CameraInfo:
    """CameraInfo of an undistorted pinhole camera with intrinsics ``K`` (3x3).

    The rectified projection is ``P = [K | 0]``: each eye is its own camera (the eyes rotate,
    so there is no fixed stereo rectification to report).
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        msg = f"expected a 3x3 intrinsic matrix, got shape {K.shape}"
        raise ValueError(msg)
    info = CameraInfo()
    if stamp is not None:
        info.header.stamp = stamp
    info.header.frame_id = frame_id
    info.width, info.height = int(width), int(height)
    info.distortion_model = "plumb_bob"
    info.d = [0.0] * 5
    info.k = K.ravel().tolist()
    info.r = np.eye(3).ravel().tolist()
    info.p = np.hstack([K, np.zeros((3, 1))]).ravel().tolist()
    return info

