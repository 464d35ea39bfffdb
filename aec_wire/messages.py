"""Message <-> ndarray conversions shared by every node of the graph (no rclpy: only the message
types; the QoS profiles are in :mod:`aec_wire.qos`).

Nodes never share memory, so every array crosses the graph as a standard message; this module
is the one place that knows how (see the README topic table). Conversions validate what they
receive (encoding, size, row step, joint names, finite values) and raise ``ValueError``
subclasses with "expected ..., got ..." messages, so a callback can log the reason and drop the
message instead of crashing. Received images are returned as zero-copy views of the message
buffer; outgoing images can reuse a previous message's buffer, so a node publishing every frame
allocates nothing per frame.

The graph's own nodes move ``sensor_msgs/Image`` as serialized CDR (``image_cdr`` to publish,
a ``raw=True`` subscription + ``parse_image`` to receive) and read ``JointState`` the same way
(``parse_joint_state``): the same messages on the wire, without rclpy's conversion between
Python messages and C structs, which lock-step pays on the critical path for every message of
every frame (docs/performance.md, "What sets the speed").
"""

from __future__ import annotations

import array
import math
import struct
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import NamedTuple

import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import CameraInfo, Image, JointState

__all__ = [
    "FRAME_PERIOD_NS",
    "JointCommandError",
    "MessageFormatError",
    "RawImage",
    "RawJointState",
    "array_to_image",
    "camera_info_msg",
    "frame_stamp",
    "header_stamp",
    "image_cdr",
    "image_to_array",
    "joint_state_msg",
    "parse_image",
    "parse_joint_state",
    "parse_joint_command",
    "stamp_to_frame",
    "stamp_to_ns",
]

FRAME_PERIOD_NS = 40_000_000
"""One frame of simulated time (40 ms, 25 fps) in integer nanoseconds, so stamps are exact."""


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
    msg: Image | RawImage,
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
    encoding = _encoding_of(pixels)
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


def _encoding_of(pixels: np.ndarray) -> str:
    """The Image encoding of a 2-D uint8 / float32 array (ValueError for anything else)."""
    if pixels.ndim != 2:
        msg = f"expected a 2-D (height, width) array, got shape {pixels.shape}"
        raise ValueError(msg)
    for encoding, dtype in _ENCODINGS.items():
        if pixels.dtype == dtype:
            return encoding
    msg = f"expected dtype uint8 (mono8) or float32 (32FC1), got {pixels.dtype}"
    raise ValueError(msg)


# XCDR1 as rmw_fastrtps writes it: a 4-byte encapsulation header (0x0001 = little endian), then
# the fields, each aligned to its size counted from the end of that header.
_CDR_LE = b"\x00\x01\x00\x00"


class RawHeader(NamedTuple):
    stamp: Time
    frame_id: str


class RawImage(NamedTuple):
    """A serialized ``sensor_msgs/Image`` read in place (``parse_image``): the Image fields the
    nodes use, ``data`` a view of the received buffer; :func:`image_to_array` takes it as it
    takes an ``Image``."""

    header: RawHeader
    height: int
    width: int
    encoding: str
    is_bigendian: int
    step: int
    data: memoryview


def _cdr_order(data: bytes | memoryview) -> str:
    """The struct byte order of a serialized message (encapsulation 0x0001: little endian)."""
    return "<" if data[1] & 1 else ">"


@contextmanager
def _parsing(what: str, data: bytes | memoryview) -> Iterator[None]:
    """Turn what running off or misreading ``data`` raises into a MessageFormatError."""
    try:
        yield
    except (IndexError, struct.error, UnicodeDecodeError) as exc:
        msg = f"expected a serialized {what}, got {len(data)} bytes that do not parse: {exc}"
        raise MessageFormatError(msg) from None


def header_stamp(data: bytes) -> Time:
    """The stamp of a serialized message whose first field is a ``std_msgs/Header`` (Image,
    JointState, PointStamped, ...), without parsing the rest.

    Raises
    ------
    MessageFormatError
        If the bytes are too short to hold a header.
    """
    view = memoryview(data)
    with _parsing("message with a header", view):
        return _read_header(view, _cdr_order(view))[0].stamp


def _read_header(view: memoryview, order: str) -> tuple[RawHeader, int]:
    """The ``std_msgs/Header`` a serialized message starts with, and the offset after it
    (aligned to 4, where the next field of these messages starts)."""
    sec, nanosec, n = struct.unpack_from(order + "iII", view, 4)
    frame_id = bytes(view[16 : 16 + n - 1]).decode()
    return RawHeader(Time(sec=sec, nanosec=nanosec), frame_id), 16 + n + (-n % 4)


def image_cdr(pixels: np.ndarray, *, stamp: Time, frame_id: str = "") -> bytes:
    """The serialized ``sensor_msgs/Image`` of :func:`array_to_image`'s message, for
    ``Publisher.publish(bytes)``; one copy of the pixels."""
    encoding = _encoding_of(pixels)
    height, width = pixels.shape
    step = width * pixels.dtype.itemsize
    fid, enc = frame_id.encode() + b"\0", encoding.encode() + b"\0"
    # stamp, frame_id (uint32 length counting the NUL, then the bytes); aligned to 4: height,
    # width, encoding; is_bigendian (one byte); aligned to 4: step, data (uint32 length, bytes).
    return b"".join((
        _CDR_LE, struct.pack("<iII", stamp.sec, stamp.nanosec, len(fid)), fid, bytes(-len(fid) % 4),
        struct.pack("<III", height, width, len(enc)), enc, bytes((_HOST_BIG_ENDIAN,)),
        bytes(-(len(enc) + 1) % 4), struct.pack("<II", step, step * height),
        np.ascontiguousarray(pixels).data,
    ))  # fmt: skip


def parse_image(data: bytes) -> RawImage:
    """Read a serialized ``sensor_msgs/Image`` (a ``raw=True`` subscription's message).

    Raises
    ------
    MessageFormatError
        If the bytes are not a complete CDR-encoded Image.
    """
    view = memoryview(data)
    with _parsing("sensor_msgs/Image", view):
        order = _cdr_order(view)
        header, at = _read_header(view, order)
        height, width, n = struct.unpack_from(order + "III", view, at)
        encoding = bytes(view[at + 12 : at + 11 + n]).decode()
        at += 12 + n
        is_bigendian = view[at]
        at += 1 + (-(n + 1) % 4)
        step, size = struct.unpack_from(order + "II", view, at)
        at += 8
    if at + size > len(view):  # serializers may pad the end, never cut it
        msg = f"expected a serialized sensor_msgs/Image of {at + size} bytes, got {len(view)}"
        raise MessageFormatError(msg)
    return RawImage(header, height, width, encoding, is_bigendian, step, view[at : at + size])


class RawJointState(NamedTuple):
    """A serialized ``sensor_msgs/JointState`` read by :func:`parse_joint_state`."""

    header: RawHeader
    name: list[str]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


def parse_joint_state(data: bytes) -> RawJointState:
    """Read a serialized ``sensor_msgs/JointState`` (a ``raw=True`` subscription's message);
    :func:`parse_joint_command` takes the result as it takes a ``JointState``.

    Raises
    ------
    MessageFormatError
        If the bytes are not a complete CDR-encoded JointState.
    """
    view = memoryview(data)
    with _parsing("sensor_msgs/JointState", view):
        order = _cdr_order(view)
        header, at = _read_header(view, order)
        (count,) = struct.unpack_from(order + "I", view, at)
        at += 4
        names = []
        for _ in range(count):  # each a uint32 length (aligned to 4) and the bytes with a NUL
            at += -at % 4
            (n,) = struct.unpack_from(order + "I", view, at)
            names.append(bytes(view[at + 4 : at + 3 + n]).decode())
            at += 4 + n
        arrays = []
        for _ in range(3):  # position, velocity, effort: uint32 count, doubles aligned to 8
            at += -at % 4
            (n,) = struct.unpack_from(order + "I", view, at)
            at += 4
            at += -(at - 4) % 8 if n else 0
            arrays.append(struct.unpack_from(f"{order}{n}d", view, at))
            at += 8 * n
    return RawJointState(header, names, *arrays)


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

