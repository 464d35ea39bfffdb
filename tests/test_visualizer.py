"""Visual topics: anaglyph and saliency pictures, and the visualizer node on its own domain."""

from __future__ import annotations

import numpy as np
import pytest

from aec_nodes.visual import anaglyph, saliency_image


def test_anaglyph_puts_left_in_red_and_right_in_cyan() -> None:
    rng = np.random.default_rng(0)
    left = rng.integers(0, 256, (24, 32), dtype=np.uint8)
    right = rng.integers(0, 256, (24, 32), dtype=np.uint8)
    rgb = anaglyph(left, right)
    assert rgb.shape == (24, 32, 3) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb[..., 0], left)
    np.testing.assert_array_equal(rgb[..., 1], right)
    np.testing.assert_array_equal(rgb[..., 2], right)
    same = anaglyph(left, left)
    assert (same[..., 0] == same[..., 1]).all()  # verged: grey
    with pytest.raises(ValueError, match="equal shape"):
        anaglyph(left, right[:, :-1])
    with pytest.raises(ValueError, match="uint8"):
        anaglyph(left.astype(np.float32), right)


def test_saliency_image_marks_the_fixations_on_a_colour_map() -> None:
    sal = np.zeros((60, 80), np.float32)
    sal[10:20, 60:70] = 5.0
    plain = saliency_image(sal)
    assert plain.shape == (60, 80, 3) and plain.dtype == np.uint8
    hot, cold = plain[15, 65], plain[50, 10]
    assert hot[0] > hot[2] and cold[2] > cold[0]  # jet: high = red, low = blue
    marked = saliency_image(sal, current=(30, 40), next_target=(15, 65), radius=5)
    assert (marked[30, 40] == 255).all()  # white cross at the current fixation
    ring = marked[15, 60]  # on the circle of radius 5 around the target
    assert tuple(ring) == (0, 255, 0)
    with pytest.raises(ValueError, match="finite"):
        saliency_image(np.full((4, 4), np.nan, np.float32))


# ----------------------------------------------------------------------------- the node

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PointStamped  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402

from aec_nodes.nodes.visualizer_node import VisualizerNode  # noqa: E402
from aec_wire.messages import array_to_image, frame_stamp, stamp_to_frame  # noqa: E402
from aec_wire.qos import FRAME_QOS  # noqa: E402


def _visualizer(executor, **params) -> VisualizerNode:
    node = VisualizerNode(context=executor.context,
                          parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    executor.add_node(node)
    return node


@pytest.mark.ros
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
    sal[2:6, 2:6] = 1.0
    pubs["/aec/saliency_map"].publish(array_to_image(sal, stamp=frame_stamp(9)))
    point = PointStamped()
    point.header.stamp = frame_stamp(9)
    point.point.x, point.point.y, point.point.z = 4.0, 4.0, 1.0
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
    expected = saliency_image(sal, current=(12.0, 16.0), next_target=(4.0, 4.0), radius=8)
    np.testing.assert_array_equal(np.frombuffer(bytes(pic.data), np.uint8).reshape(24, 32, 3),
                                  expected)
    assert viz.published == {"anaglyph": 2, "saliency": 1}


@pytest.mark.ros
@pytest.mark.parametrize(
    ("params", "topics"),
    [({"enabled": False}, set()),
     ({"anaglyph": False}, {"/aec/saliency_map", "/aec/fixation"}),
     ({"saliency": False}, {"/head/left/image_raw", "/head/right/image_raw"})],
)  # fmt: skip
def test_switches_remove_the_subscriptions(ros, params, topics) -> None:
    viz = _visualizer(ros, **params)
    assert {s.topic_name for s in viz.subscriptions} - {"/parameter_events"} == topics
