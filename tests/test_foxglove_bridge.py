"""Foxglove bridge: a raw WebSocket client (subprotocol foxglove.sdk.v1) sees channels and data."""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time
from collections.abc import Callable

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from aec_wire.messages import array_to_image, frame_stamp, joint_state_msg  # noqa: E402
from aec_wire.qos import FRAME_QOS  # noqa: E402
from aec_nodes.tools.foxglove_bridge import FoxgloveBridge, FoxgloveBridgeNode  # noqa: E402
from aec_wire.qos import LATCHED_QOS  # noqa: E402
from sim_head.urdf_model import Transform, urdf_path  # noqa: E402


class WsClient:
    """The smallest WebSocket client the test needs (RFC 6455: handshake, unfragmented frames).

    The ``websockets`` package does not come with foxglove-sdk, and the handshake is short.
    """

    def __init__(self, port: int, protocol: str = "foxglove.sdk.v1") -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
             f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
             f"Sec-WebSocket-Protocol: {protocol}\r\n\r\n").encode()
        )  # fmt: skip
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            chunk = self.sock.recv(4096)
            assert chunk, "server closed the connection during the handshake"
            self.buf += chunk
        head, self.buf = self.buf.split(b"\r\n\r\n", 1)
        self.response = head.decode()

    def _read(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            assert chunk, "server closed the connection"
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def recv(self) -> tuple[int, bytes]:
        """(opcode, payload) of the next frame (server frames are unmasked)."""
        b0, b1 = self._read(2)
        n = b1 & 0x7F
        if n == 126:
            (n,) = struct.unpack(">H", self._read(2))
        elif n == 127:
            (n,) = struct.unpack(">Q", self._read(8))
        assert b0 & 0x80, "fragmented frames are not expected here"
        return b0 & 0x0F, self._read(n)

    def send_json(self, obj: dict) -> None:
        data = json.dumps(obj).encode()
        mask = os.urandom(4)
        assert len(data) < 65536
        if len(data) < 126:
            size = bytes([0x80 | len(data)])
        else:
            size = bytes([0x80 | 126]) + struct.pack(">H", len(data))
        masked = bytes(c ^ mask[i % 4] for i, c in enumerate(data))
        self.sock.sendall(b"\x81" + size + mask + masked)

    def until(self, want: Callable[[int, bytes], bool], poke: Callable[[], None] = lambda: None,
              timeout: float = 10.0) -> tuple[int, bytes]:  # fmt: skip
        """Frames until ``want`` accepts one; ``poke`` runs between reads (e.g. log again)."""
        self.sock.settimeout(0.1)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            poke()
            try:
                op, payload = self.recv()
            except TimeoutError:
                continue
            if want(op, payload):
                return op, payload
        raise AssertionError("timed out waiting for a frame from the Foxglove server")

    def channels(self, topics: set[str], poke: Callable[[], None] = lambda: None) -> dict[str, dict]:
        """Read advertisements until all ``topics`` were advertised; topic -> channel."""
        seen: dict[str, dict] = {}

        def want(op: int, payload: bytes) -> bool:
            if op == 1:
                msg = json.loads(payload)
                if msg.get("op") == "advertise":
                    seen.update({c["topic"]: c for c in msg["channels"]})
            return topics <= set(seen)

        self.until(want, poke)
        return seen

    def close(self) -> None:
        self.sock.close()


def _data(sub_id: int) -> Callable[[int, bytes], bool]:
    """A binary message-data frame (opcode byte 1) of subscription ``sub_id``."""
    return lambda op, p: op == 2 and p[0] == 1 and struct.unpack_from("<I", p, 1)[0] == sub_id


def test_server_advertises_channels_and_sends_images_and_scalars() -> None:
    bridge = FoxgloveBridge(port=0, image_topics=("/aec/viz/anaglyph",))
    client = WsClient(bridge.port)
    try:
        assert client.response.startswith("HTTP/1.1 101")
        assert "foxglove.sdk.v1" in client.response
        chans = client.channels({"/aec/viz/anaglyph", "/aec/scalars/reward",
                                 "/aec/scalars/vergence_error", "/aec/scalars/fps", "/tf"})  # fmt: skip
        assert chans["/aec/viz/anaglyph"]["schemaName"] == "foxglove.RawImage"
        assert chans["/aec/scalars/reward"]["encoding"] == "json"
        client.send_json({"op": "subscribe", "subscriptions": [
            {"id": 7, "channelId": chans["/aec/scalars/reward"]["id"]},
            {"id": 8, "channelId": chans["/aec/viz/anaglyph"]["id"]}]})  # fmt: skip
        stamp = 1_234_000_000
        values = {"reward": -0.5, "e_avg": 0.5, "e_coarse": 0.4, "e_medium": 0.5, "e_fine": 0.6}
        _, payload = client.until(_data(7), lambda: bridge.log_scalars("/aec/scalars/reward",
                                                                       values, stamp))  # fmt: skip
        assert struct.unpack_from("<Q", payload, 5)[0] == stamp
        assert json.loads(payload[13:]) == pytest.approx(values)
        rgb = np.random.default_rng(0).integers(0, 256, (6, 8, 3), dtype=np.uint8).tobytes()
        _, payload = client.until(_data(8), lambda: bridge.log_image(
            "/aec/viz/anaglyph", width=8, height=6, encoding="rgb8", step=24, data=rgb,
            stamp_ns=stamp))  # fmt: skip
        assert rgb in payload[13:]  # protobuf carries the pixel bytes verbatim
        # /tf as foxglove.FrameTransforms (protobuf: strings and doubles verbatim)
        tf = chans["/tf"]
        assert tf["schemaName"] == "foxglove.FrameTransforms" and tf["encoding"] == "protobuf"
        client.send_json({"op": "subscribe", "subscriptions": [{"id": 9, "channelId": tf["id"]}]})
        record = Transform("eyes_tilt_link", "left_eye", (0.0, 0.034, 0.0), (0.0, 0.0, -0.0998, 0.995))
        _, payload = client.until(_data(9), lambda: bridge.log_transforms([record], stamp))
        assert struct.unpack_from("<Q", payload, 5)[0] == stamp
        for piece in (b"eyes_tilt_link", b"left_eye", struct.pack("<d", 0.034), struct.pack("<d", 0.995)):
            assert piece in payload[13:], piece
        with pytest.raises(ValueError, match="image topics"):
            bridge.log_image("/nope", width=1, height=1, encoding="mono8", step=1, data=b"x",
                             stamp_ns=0)  # fmt: skip
        with pytest.raises(ValueError, match="fields"):
            bridge.log_scalars("/aec/scalars/fps", {"bogus": 1.0}, 0)
    finally:
        client.close()
        bridge.close()


@pytest.mark.ros
def test_node_forwards_graph_topics_to_a_websocket_client(ros) -> None:
    node = FoxgloveBridgeNode(context=ros.context, parameter_overrides=[
        Parameter("port", value=0), Parameter("fps_period", value=0.1)])  # fmt: skip
    ros.add_node(node)
    probe = rclpy.node.Node("probe", context=ros.context)
    ros.add_node(probe)
    pubs = {t: probe.create_publisher(Image, t, FRAME_QOS)
            for t in ("/aec/reward", "/head/left/image_raw")}  # fmt: skip
    joints = probe.create_publisher(JointState, "/head/joint_states", FRAME_QOS)
    truth = probe.create_publisher(JointState, "/head/ground_truth/joint_states", FRAME_QOS)
    probe.create_publisher(String, "/robot_description", LATCHED_QOS).publish(
        String(data=urdf_path().read_text()))  # before the bridge subscribes: latched
    client = WsClient(node.bridge.port)
    try:
        chans = client.channels({"/head/left/image_raw", "/aec/scalars/reward",
                                 "/aec/scalars/vergence_error", "/aec/scalars/fps", "/tf"},
                                lambda: ros.spin_once(timeout_sec=0.01))  # fmt: skip
        client.send_json({"op": "subscribe", "subscriptions": [
            {"id": 1, "channelId": chans["/aec/scalars/reward"]["id"]},
            {"id": 2, "channelId": chans["/aec/scalars/vergence_error"]["id"]},
            {"id": 3, "channelId": chans["/head/left/image_raw"]["id"]},
            {"id": 4, "channelId": chans["/aec/scalars/fps"]["id"]},
            {"id": 5, "channelId": chans["/tf"]["id"]}]})  # fmt: skip
        eye = np.arange(12, dtype=np.uint8).reshape(3, 4) * 20
        frame = [0]

        def publish_frame() -> None:
            k = frame[0] = frame[0] + 1
            stamp = frame_stamp(k)
            pubs["/aec/reward"].publish(array_to_image(
                np.array([[-0.25, 0.2, 0.25, 0.3]], np.float32), stamp=stamp))  # fmt: skip
            pubs["/head/left/image_raw"].publish(array_to_image(eye, stamp=stamp))
            joints.publish(joint_state_msg({"left_eye_pan": 0.07, "right_eye_pan": -0.05}, stamp=stamp))
            truth.publish(joint_state_msg({"eyes_vergence": 0.1}, stamp=stamp))
            ros.spin_once(timeout_sec=0.02)

        got: dict[int, bytes] = {}

        def want(op: int, p: bytes) -> bool:
            if op == 2 and p[0] == 1:
                got.setdefault(struct.unpack_from("<I", p, 1)[0], p[13:])
            return set(got) >= {1, 2, 3, 4, 5}

        client.until(want, publish_frame, timeout=20.0)
        assert json.loads(got[1]) == pytest.approx(
            {"reward": -0.25, "e_avg": 0.25, "e_coarse": 0.2, "e_medium": 0.25, "e_fine": 0.3})
        assert json.loads(got[2])["vergence_error_deg"] == pytest.approx(np.degrees(0.02), rel=1e-6)
        assert eye.tobytes() in got[3]
        fps = json.loads(got[4])
        assert fps["frames_per_s"] > 0 and fps["frame"] >= 1
        # the moving and the fixed joints of the URDF, the eyes 34 mm either side of the head
        for piece in (b"eyes_tilt_link", b"left_eye", b"right_camera_optical_frame",
                      struct.pack("<d", 0.034), struct.pack("<d", -0.034)):  # fmt: skip
            assert piece in got[5], piece
    finally:
        client.close()
