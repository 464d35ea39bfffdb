"""The visualizer node on its own domain: anaglyph and saliency pictures on the viz topics
(the pictures themselves: test_visual.py)."""

from __future__ import annotations

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PointStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402

from aec_nodes.nodes.visualizer_node import VisualizerNode  # noqa: E402
from aec_wire.messages import array_to_image, frame_stamp, stamp_to_frame  # noqa: E402
from aec_wire.qos import FRAME_QOS  # noqa: E402

pytestmark = pytest.mark.ros


def _check_saliency_picture(pic: np.ndarray, sal: np.ndarray, *, current: tuple[int, int],
                            target: tuple[int, int], radius: int) -> None:
    """The picture of a 0/1 map, from the colour map and the geometry of the two markers:
    matplotlib's jet (not the OpenCV map the node draws with) gives the two map colours; the
    white cross (``current``, arms ``radius`` long) and the green ring (``radius`` around
    ``target``) are located by their distances to the (row, col) points. OpenCV draws a line of
    thickness 2 three pixels wide with round caps: one pixel beyond each side of the ideal
    line, and up to a pixel's half diagonal more across a circle."""
    from matplotlib import colormaps

    low, high = (tuple(np.round(np.array(colormaps["jet"](x)[:3]) * 255).astype(int))
                 for x in (0.0, 1.0))  # fmt: skip
    white, green = (255, 255, 255), (0, 255, 0)
    rows, cols = np.indices(sal.shape)
    colours = {tuple(int(c) for c in px) for px in pic.reshape(-1, 3)}
    assert colours <= {low, high, white, green}, colours
    is_white = (pic == white).all(axis=-1)
    is_green = (pic == green).all(axis=-1)
    plain = ~is_white & ~is_green
    expected = np.where(sal[..., None] > 0, high, low)
    np.testing.assert_array_equal(pic[plain], expected[plain])
    assert plain[sal > 0].sum() >= 20 and plain[sal == 0].sum() >= 400  # mostly unmarked
    dr, dc = np.abs(rows - current[0]), np.abs(cols - current[1])
    on_cross = ((dr <= 1) & (dc <= radius + 1)) | ((dc <= 1) & (dr <= radius + 1))
    assert on_cross[is_white].all(), "white outside the cross at the current fixation"
    r0, c0 = current
    for r, c in [(r0, c0), (r0, c0 - radius), (r0, c0 + radius), (r0 - radius, c0),
                 (r0 + radius, c0)]:  # fmt: skip
        assert is_white[r, c] or is_green[r, c], (r, c)  # the ring may cross an arm
    dist = np.hypot(rows - target[0], cols - target[1])
    assert (np.abs(dist[is_green] - radius) <= 1.0 + 0.75).all(), "green off the ring around the target"
    r1, c1 = target
    for r, c in [(r1, c1 - radius), (r1, c1 + radius), (r1 + radius, c1)]:
        assert is_green[r, c], (r, c)


def _visualizer(executor, **params) -> VisualizerNode:
    node = VisualizerNode(context=executor.context,
                          parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    executor.add_node(node)
    return node


def test_node_publishes_rgb8_anaglyph_and_marked_saliency(ros, spin_until) -> None:
    viz = _visualizer(ros, anaglyph_every=2)
    probe = rclpy.node.Node("probe", context=ros.context)
    ros.add_node(probe)
    anaglyphs: list[Image] = []
    pictures: list[Image] = []
    pubs = {t: probe.create_publisher(Image, t, FRAME_QOS)
            for t in ("/head/left/image_raw", "/head/right/image_raw", "/aec/saliency_map")}
    fix_pub = probe.create_publisher(PointStamped, "/aec/fixation", FRAME_QOS)
    subs = [probe.create_subscription(Image, "/aec/viz/anaglyph", anaglyphs.append, FRAME_QOS),
            probe.create_subscription(Image, "/aec/viz/saliency", pictures.append, FRAME_QOS)]
    spin_until(ros, lambda: all(p.get_subscription_count() for p in [*pubs.values(), fix_pub])
                and all(s.get_publisher_count() for s in subs))
    rng = np.random.default_rng(1)
    eyes = {}
    for frame in (0, 1, 2):
        left = rng.integers(0, 256, (24, 32), dtype=np.uint8)
        right = rng.integers(0, 256, (24, 32), dtype=np.uint8)
        eyes[frame] = (left, right)
        pubs["/head/left/image_raw"].publish(array_to_image(left, stamp=frame_stamp(frame)))
        pubs["/head/right/image_raw"].publish(array_to_image(right, stamp=frame_stamp(frame)))
    sal = np.zeros((24, 32), np.float32)
    sal[2:6, 2:10] = 1.0  # not square: a transposed map would show
    pubs["/aec/saliency_map"].publish(array_to_image(sal, stamp=frame_stamp(9)))
    point = PointStamped()
    point.header.stamp = frame_stamp(9)
    point.point.x, point.point.y, point.point.z = 20.0, 6.0, 1.0  # column 20, row 6
    fix_pub.publish(point)
    spin_until(ros, lambda: len(anaglyphs) >= 2 and len(pictures) >= 1)
    assert [stamp_to_frame(m.header.stamp) for m in anaglyphs] == [0, 2]  # every 2nd frame
    for msg in anaglyphs:
        assert (msg.encoding, msg.height, msg.width, msg.step) == ("rgb8", 24, 32, 96)
        rgb = np.frombuffer(bytes(msg.data), np.uint8).reshape(24, 32, 3)
        left, right = eyes[stamp_to_frame(msg.header.stamp)]
        np.testing.assert_array_equal(rgb[..., 0], left)
        np.testing.assert_array_equal(rgb[..., 2], right)
    pic = pictures[0]
    assert pic.encoding == "rgb8" and stamp_to_frame(pic.header.stamp) == 9
    _check_saliency_picture(np.frombuffer(bytes(pic.data), np.uint8).reshape(24, 32, 3), sal,
                            current=(12, 16), target=(6, 20), radius=8)
    assert viz.published == {"anaglyph": 2, "saliency": 1}


@pytest.mark.parametrize(
    ("params", "topics"),
    [({"enabled": False}, set()),
     ({"anaglyph": False}, {"/aec/saliency_map", "/aec/fixation"}),
     ({"saliency": False}, {"/head/left/image_raw", "/head/right/image_raw"})],
)  # fmt: skip
def test_switches_remove_the_subscriptions(ros, params, topics) -> None:
    viz = _visualizer(ros, **params)
    assert {s.topic_name for s in viz.subscriptions} - {"/parameter_events"} == topics
