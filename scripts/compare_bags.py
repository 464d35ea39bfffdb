"""Where do two graph runs' bags part? The first differing frame per topic, bit for bit.

``python scripts/compare_bags.py BAG_A BAG_B [--topics T ...]`` reads both bags (bag folders,
``.mcap`` files or run folders with a ``bag/``) through :mod:`aec_nodes.bagio` and compares,
topic by topic, the messages whose first field is a ``std_msgs/Header`` (images, joint states,
commands, features, reward, fixations, ...) by frame: the stamp's frame index. A frame's
messages are compared as a set of payloads, decoded and encoded again (rosbags' CDR, zero
padding: the padding bytes on the wire are whatever the publisher's buffer held, which differs
from run to run with equal values), so a frame the head re-sent after a stall
(the same message twice) equals one it sent once; a frame one bag has and the other lacks (a
bag that starts later, a decimated topic) is skipped. Prints, per topic, the frames compared
and the first that differs (with both payloads' floats where they are 32FC1 images or joint
states), the frames one bag has and the other lacks within its span (a scene change only one
run made, or for a decimated topic the frames the other bag kept instead), and exits 1 if a
frame both bags hold differs, 2 (one ``compare_bags: error:`` line) if a bag cannot be read.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from aec_nodes.bagio import BagError, BagReader
from aec_wire import topics as graph_topics
from aec_wire.messages import (
    FRAME_PERIOD_NS,
    MessageFormatError,
    header_stamp,
    image_to_array,
    parse_image,
    parse_joint_state,
    stamp_to_ns,
)

DEFAULT_TOPICS = tuple(graph_topics.resolve(name) for name in (
    graph_topics.JOINT_STATES, graph_topics.HEAD_COMMAND, graph_topics.REWARD,
    graph_topics.VERGENCE_FEATURES, graph_topics.VERGENCE_POLICY, graph_topics.FIXATION,
    graph_topics.SALIENCY_MAP, graph_topics.SALIENCY_RESPONSES, graph_topics.image_raw("left"),
    graph_topics.image_raw("right"), graph_topics.SCENE))  # fmt: skip
WITH_HEADER = ("sensor_msgs/msg/Image", "sensor_msgs/msg/JointState", "sensor_msgs/msg/CameraInfo",
               "geometry_msgs/msg/PointStamped", "std_msgs/msg/Header")  # fmt: skip


def _bag_path(path: Path) -> Path:
    return path / "bag" if (path / "bag" / "metadata.yaml").exists() else path


def read_frames(path: Path, topics: tuple[str, ...] | None) -> dict[str, dict[int, set[bytes]]]:
    """topic -> frame -> the distinct payloads of that frame (stamped topics only)."""
    out: dict[str, dict[int, set[bytes]]] = defaultdict(lambda: defaultdict(set))
    with BagReader(_bag_path(path)) as reader:
        names = [t.name for t in reader.topics if t.msgtype in WITH_HEADER
                 and (topics is None or t.name in topics)]  # fmt: skip
        for msg in reader.messages(names):
            try:
                ns = stamp_to_ns(header_stamp(msg.data))
            except MessageFormatError:
                continue
            canonical = reader.typestore.serialize_cdr(reader.deserialize(msg), msg.msgtype)
            out[msg.topic][ns // FRAME_PERIOD_NS].add(bytes(canonical))
    return out


def describe(payload: bytes) -> str:
    """A short readable form of a payload: the joints of a joint state, the first floats of a
    32FC1 image, the size of another image."""
    try:
        if len(payload) < 64:  # a header alone (/head/scene: the scene label) or a point
            return repr(bytes(payload[16:]).rstrip(b"\0").decode(errors="replace"))
        if payload[4:].find(b"eyes_") >= 0:  # the head's joint names
            js = parse_joint_state(payload)
            return str(dict(zip(js.name, js.position)))
        image = parse_image(payload)
        if image.encoding == "32FC1":
            values = image_to_array(image).ravel()
            return np.array2string(values[:6], precision=9) + (" ..." if values.size > 6 else "")
        return f"{image.encoding} {image.width}x{image.height}, {len(image.data)} bytes"
    except MessageFormatError:
        return f"{len(payload)} bytes"


def compare(a: dict, b: dict) -> dict[str, tuple[int, int | None]]:
    """topic -> (frames compared, first differing frame or None)."""
    result = {}
    for topic in sorted(set(a) | set(b)):
        frames = sorted(set(a.get(topic, {})) & set(b.get(topic, {})))
        first = next((f for f in frames if a[topic][f] != b[topic][f]), None)
        result[topic] = (len(frames), first)
    return result


def one_sided(a: dict, b: dict, topic: str) -> list[int]:
    """Frames of ``topic`` in ``a`` but not in ``b`` within the frames ``b`` spans (a scene
    change only one run made; for decimated topics, the frames the other bag kept instead)."""
    fa, fb = set(a.get(topic, {})), set(b.get(topic, {}))
    if not fb:
        return []
    return sorted(f for f in fa - fb if min(fb) <= f <= max(fb))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("bag_a", type=Path)
    parser.add_argument("bag_b", type=Path)
    parser.add_argument("--topics", nargs="*", default=list(DEFAULT_TOPICS),
                        help="topics to compare (none given: every stamped topic)")  # fmt: skip
    args = parser.parse_args(argv)
    wanted = tuple(args.topics) if args.topics else None
    try:
        a, b = read_frames(args.bag_a, wanted), read_frames(args.bag_b, wanted)
    except (BagError, OSError) as err:  # BagError messages start with the bag's path
        print(f"compare_bags: error: {' '.join(str(err).split())}", file=sys.stderr)
        return 2
    differs = False
    for topic, (n, first) in compare(a, b).items():
        if first is None:
            print(f"{topic}: identical over {n} frames")
        else:
            differs = True
            print(f"{topic}: first difference at frame {first} (of {n} frames compared)")
            for label, side in (("A", a), ("B", b)):
                for payload in sorted(side[topic][first]):
                    print(f"  {label}: {describe(payload)}")
        for label, x, y in (("A", a, b), ("B", b, a)):
            only = one_sided(x, y, topic)
            if only:
                print(f"  frames only {label} has: {len(only)}, the first {only[0]}: "
                      f"{describe(min(x[topic][only[0]]))}")
    return 1 if differs else 0


if __name__ == "__main__":
    sys.exit(main())
