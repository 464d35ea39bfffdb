"""``aec-topic``: look at the live ROS graph of this domain, like ``ros2 topic``.

``list [-t]``, ``info <topic> [-v]``, ``echo <topic> [type] [--once] [--field a.b]`` and
``hz <topic>``. Types are found on the graph or given by name (``sensor_msgs/msg/Image``) and
loaded from the installed rosidl message modules. Long arrays are summarised (shape, min, max,
mean) instead of flooding the terminal, and image data is shown as an array of its encoding.
Bad input (unknown topic or type) gives one ``aec-topic: error: ...`` line and exit code 1.
"""

from __future__ import annotations

import argparse
import array
import math
import os
import sys
import time
from collections import deque
from typing import Any

import numpy as np

__all__ = ["format_message", "main", "pick_field"]

# numpy dtype and channel count of sensor_msgs/Image encodings, to summarise image data.
_ENCODINGS: dict[str, tuple[str, int]] = {
    "mono8": ("u1", 1), "8UC1": ("u1", 1), "rgb8": ("u1", 3), "bgr8": ("u1", 3),
    "rgba8": ("u1", 4), "bgra8": ("u1", 4), "mono16": ("u2", 1), "16UC1": ("u2", 1),
    "32FC1": ("f4", 1), "32FC3": ("f4", 3), "64FC1": ("f8", 1),
}


class TopicError(Exception):
    """Bad topic, type or field; the message is one line for the user."""


def _summary(values: np.ndarray, label: str) -> str:
    if values.size == 0:
        return f"<{label}: empty>"
    if values.dtype.kind in "fiub":
        v = values.astype(np.float64)
        finite = v[np.isfinite(v)]
        stats = (
            f"min {finite.min():.6g}, max {finite.max():.6g}, mean {finite.mean():.6g}"
            if finite.size
            else "no finite values"
        )
        if finite.size != v.size:
            stats += f", {v.size - finite.size} non-finite"
        return f"<{label}: {stats}>"
    return f"<{label}>"


def _image_data(msg: Any) -> str | None:
    """Image payload as '<shape dtype: stats>' if the encoding is known and the size fits."""
    enc = _ENCODINGS.get(msg.encoding)
    data = bytes(msg.data)
    if enc is None:
        return None
    dtype, channels = enc
    dt = np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<")
    shape = (msg.height, msg.width) + ((channels,) if channels > 1 else ())
    if msg.height * msg.width * channels * dt.itemsize != len(data) or msg.step != (
        msg.width * channels * dt.itemsize
    ):
        return f"<{len(data)} bytes, does not match {msg.height}x{msg.width} {msg.encoding}>"
    arr = np.frombuffer(data, dtype=dt).reshape(shape)
    return _summary(arr, f"{'x'.join(map(str, shape))} {msg.encoding}")


def _is_message(value: Any) -> bool:
    return hasattr(value, "get_fields_and_field_types")


def _format_value(value: Any, indent: int, max_array: int) -> list[str] | str:
    """A scalar as a string, or a message/sequence as indented lines."""
    pad = "  " * indent
    if _is_message(value):
        return _format_fields(value, indent, max_array)
    if isinstance(value, (bytes, bytearray, array.array, np.ndarray, list, tuple)):
        seq = value
        if len(seq) and _is_message(seq[0]):
            out: list[str] = []
            for item in seq[:max_array]:
                lines = _format_fields(item, indent + 1, max_array)
                out.append(f"{pad}- " + lines[0].lstrip())
                out.extend(lines[1:])
            if len(seq) > max_array:
                out.append(f"{pad}- ... ({len(seq) - max_array} more)")
            return out if out else "[]"
        if isinstance(seq, (list, tuple)) and seq and isinstance(seq[0], str):
            shown = ", ".join(repr(s) for s in seq[:max_array])
            return f"[{shown}{', ...' if len(seq) > max_array else ''}]"
        arr = np.frombuffer(bytes(seq), np.uint8) if isinstance(seq, (bytes, bytearray)) else (
            np.asarray(seq)
        )
        if arr.size > max_array:
            return _summary(arr, f"{arr.size} x {arr.dtype}")
        return "[" + ", ".join(_scalar(x) for x in arr.tolist()) + "]"
    return _scalar(value)


def _scalar(value: Any) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, str):
        return repr(value) if value == "" or value.strip() != value else value
    return str(value)


def _format_fields(msg: Any, indent: int, max_array: int) -> list[str]:
    pad = "  " * indent
    lines: list[str] = []
    image = type(msg).__name__ == "Image" and type(msg).__module__.startswith("sensor_msgs")
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if image and name == "data":
            shown = _image_data(msg)
            if shown is not None:
                lines.append(f"{pad}{name}: {shown}")
                continue
        formatted = _format_value(value, indent + 1, max_array)
        if isinstance(formatted, list):
            lines.append(f"{pad}{name}:")
            lines.extend(formatted)
        else:
            lines.append(f"{pad}{name}: {formatted}")
    return lines


def format_message(value: Any, max_array: int = 16) -> str:
    """A message (or field value) as YAML-like text, arrays longer than max_array summarised."""
    formatted = _format_value(value, 0, max_array)
    return "\n".join(formatted) if isinstance(formatted, list) else formatted


def pick_field(msg: Any, path: str) -> Any:
    """``a.b.0.c`` -> msg.a.b[0].c; raises TopicError naming the missing part."""
    value = msg
    for part in path.split("."):
        if part.isdigit() and not _is_message(value):
            try:
                value = value[int(part)]
            except (IndexError, TypeError):
                raise TopicError(f"field {path!r}: index {part} out of range") from None
        elif _is_message(value) and part in value.get_fields_and_field_types():
            value = getattr(value, part)
        else:
            fields = list(value.get_fields_and_field_types()) if _is_message(value) else []
            raise TopicError(
                f"field {path!r}: no field {part!r} (has: {', '.join(fields) or 'none'})"
            )
    return value


# --- ROS side --------------------------------------------------------------------------


def _domain() -> str:
    return os.environ.get("ROS_DOMAIN_ID", "0")


def _full_name(node: Any, topic: str) -> str:
    """The topic as the graph lists it: a relative name (``aec/reward``) resolved like a node's
    (``--ros-args -r __ns:=/a`` gives ``/a/aec/reward``)."""
    from aec_wire.topics import resolve_for

    try:
        return resolve_for(node, topic)
    except ValueError as err:
        raise TopicError(str(err)) from None


def _topics(node: Any, rclpy: Any, spin_time: float, wanted: str | None = None) -> dict:
    """Topic name -> types after discovery; returns early once ``wanted`` has appeared."""
    deadline = time.monotonic() + spin_time
    while True:
        rclpy.spin_once(node, timeout_sec=0.05)
        found = dict(node.get_topic_names_and_types())
        if (wanted is not None and wanted in found) or time.monotonic() >= deadline:
            return found


def _resolve(node: Any, rclpy: Any, ns: argparse.Namespace) -> tuple[str, Any]:
    from aec_nodes.tools.recorder import message_class

    msgtype = getattr(ns, "type", None)
    if not msgtype:
        found = _topics(node, rclpy, ns.spin_time, ns.topic)
        if ns.topic not in found:
            raise TopicError(
                f"topic {ns.topic} not found on ROS_DOMAIN_ID {_domain()} "
                f"(waited {ns.spin_time} s); give its type to wait for it"
            )
        msgtype = found[ns.topic][0]
    try:
        return msgtype, message_class(msgtype)
    except ValueError as err:
        raise TopicError(str(err)) from None


def _sub_qos(node: Any, topic: str) -> Any:
    from aec_nodes.tools.recorder import subscription_qos

    offered = [i.qos_profile for i in node.get_publishers_info_by_topic(topic)]
    return subscription_qos(offered, depth=10)


def _cmd_list(node: Any, rclpy: Any, ns: argparse.Namespace) -> int:
    for name, types in sorted(_topics(node, rclpy, ns.spin_time).items()):
        print(f"{name} [{', '.join(types)}]" if ns.show_types else name)
    return 0


def _qos_text(q: Any) -> list[str]:
    def ns_text(d: Any) -> str:
        n = d.nanoseconds
        return "Infinite" if n >= 9223372036854775807 else f"{n} nanoseconds"

    return [
        f"  Reliability: {q.reliability.name}",
        f"  History (Depth): {q.history.name} ({q.depth})",
        f"  Durability: {q.durability.name}",
        f"  Lifespan: {ns_text(q.lifespan)}",
        f"  Deadline: {ns_text(q.deadline)}",
        f"  Liveliness: {q.liveliness.name}",
        f"  Liveliness lease duration: {ns_text(q.liveliness_lease_duration)}",
    ]


def _cmd_info(node: Any, rclpy: Any, ns: argparse.Namespace) -> int:
    found = _topics(node, rclpy, ns.spin_time, ns.topic)
    if ns.topic not in found:
        raise TopicError(f"topic {ns.topic} not found on ROS_DOMAIN_ID {_domain()}")
    pubs, subs = _named_endpoints(node, rclpy, ns.topic, ns.spin_time)
    print(f"Type: {', '.join(found[ns.topic])}")
    print(f"Publisher count: {len(pubs)}")
    if ns.verbose:
        _endpoints(pubs, "PUBLISHER")
    print(f"Subscription count: {len(subs)}")
    if ns.verbose:
        _endpoints(subs, "SUBSCRIPTION")
    return 0


_UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"


def _named_endpoints(node: Any, rclpy: Any, topic: str, spin_time: float) -> tuple[list, list]:
    """Publishers and subscriptions of ``topic``, waiting (up to ``spin_time``) until each
    endpoint's node name is known: DDS reports an endpoint before the ROS graph information
    that names its node, so a fresh process can otherwise print ``_NODE_NAME_UNKNOWN_``."""
    deadline = time.monotonic() + spin_time
    while True:
        rclpy.spin_once(node, timeout_sec=0.05)
        pubs = node.get_publishers_info_by_topic(topic)
        subs = node.get_subscriptions_info_by_topic(topic)
        named = all(i.node_name != _UNKNOWN_NODE for i in [*pubs, *subs])
        if ((pubs or subs) and named) or time.monotonic() >= deadline:
            return pubs, subs


def _endpoints(infos: list[Any], kind: str) -> None:
    for info in infos:
        print()
        print(f"Node name: {info.node_name}")
        print(f"Node namespace: {info.node_namespace}")
        print(f"Topic type: {info.topic_type}")
        print(f"Endpoint type: {kind}")
        print("QoS profile:")
        print("\n".join(_qos_text(info.qos_profile)))


def _cmd_echo(node: Any, rclpy: Any, ns: argparse.Namespace) -> int:
    _msgtype, cls = _resolve(node, rclpy, ns)
    seen = [0]

    def on_message(msg: Any) -> None:
        value = pick_field(msg, ns.field) if ns.field else msg
        print(format_message(value, ns.max_array))
        print("---", flush=True)
        seen[0] += 1

    node.create_subscription(cls, ns.topic, on_message, _sub_qos(node, ns.topic))
    limit = 1 if ns.once else ns.count
    return _spin_until(node, rclpy, lambda: bool(limit) and seen[0] >= limit, ns.timeout, seen)


def _spin_until(node: Any, rclpy: Any, done: Any, timeout: float, seen: list[int]) -> int:
    deadline = time.monotonic() + timeout if timeout > 0 else math.inf
    while not done():
        if time.monotonic() >= deadline:
            if not seen[0]:
                raise TopicError(f"no message received within {timeout} s")
            return 0
        rclpy.spin_once(node, timeout_sec=0.1)
    return 0


def _cmd_hz(node: Any, rclpy: Any, ns: argparse.Namespace) -> int:
    _msgtype, cls = _resolve(node, rclpy, ns)
    stamps: deque[float] = deque(maxlen=ns.window + 1)
    seen = [0]
    reports = [0]

    def on_message(_data: bytes) -> None:
        stamps.append(time.monotonic())
        seen[0] += 1

    def report() -> None:
        if len(stamps) < 2:
            return
        gaps = np.diff(np.asarray(stamps))
        print(
            f"average rate: {1.0 / gaps.mean():.3f}\n"
            f"\tmin: {gaps.min():.3f}s max: {gaps.max():.3f}s std dev: {gaps.std():.5f}s "
            f"window: {len(gaps)}",
            flush=True,
        )
        reports[0] += 1

    node.create_subscription(cls, ns.topic, on_message, _sub_qos(node, ns.topic), raw=True)
    node.create_timer(1.0, report)
    return _spin_until(
        node, rclpy, lambda: bool(ns.count) and reports[0] >= ns.count, ns.timeout, seen
    )


def build_parser() -> argparse.ArgumentParser:
    """The ``aec-topic`` argument parser."""
    parser = argparse.ArgumentParser(
        prog="aec-topic",
        description="Inspect topics of the live ROS graph on this ROS_DOMAIN_ID (like ros2 topic).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def common(p: argparse.ArgumentParser, wait: float = 5.0) -> None:
        p.add_argument("--spin-time", type=float, default=wait, metavar="SEC",
                       help=f"how long to wait for graph discovery (default {wait} s; a named "
                            "topic ends the wait as soon as it appears)")

    p = sub.add_parser("list", help="list the topics of the graph")
    p.add_argument("-t", "--show-types", action="store_true", help="also print each type")
    common(p, wait=4.0)
    p.set_defaults(func=_cmd_list)

    p = sub.add_parser("info", help="type, publisher and subscription counts of a topic")
    p.add_argument("topic")
    p.add_argument("-v", "--verbose", action="store_true", help="list endpoints with their QoS")
    common(p)
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("echo", help="print the messages of a topic")
    p.add_argument("topic")
    p.add_argument("type", nargs="?", help="message type, e.g. sensor_msgs/msg/Image "
                                           "(default: found on the graph)")
    p.add_argument("--once", action="store_true", help="exit after the first message")
    p.add_argument("--count", type=int, default=0, metavar="N", help="exit after N messages")
    p.add_argument("--field", metavar="A.B", help="print only this field, e.g. header.stamp")
    p.add_argument("--max-array", type=int, default=16, metavar="N",
                   help="summarise arrays longer than N (shape, min, max, mean)")
    p.add_argument("--timeout", type=float, default=0.0, metavar="SEC",
                   help="give up after SEC seconds (error if nothing arrived; 0: never)")
    common(p)
    p.set_defaults(func=_cmd_echo)

    p = sub.add_parser("hz", help="print the receive rate of a topic every second")
    p.add_argument("topic")
    p.add_argument("type", nargs="?", help="message type (default: found on the graph)")
    p.add_argument("-w", "--window", type=int, default=100, metavar="N",
                   help="rate over the last N messages")
    p.add_argument("--count", type=int, default=0, metavar="N", help="exit after N reports")
    p.add_argument("--timeout", type=float, default=0.0, metavar="SEC",
                   help="give up after SEC seconds (error if nothing arrived; 0: never)")
    common(p)
    p.set_defaults(func=_cmd_hz)
    return parser


def main(argv: list[str] | None = None) -> None:
    """Entry point ``aec-topic``."""
    ns = build_parser().parse_args(argv)
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init()
    code = 0
    try:
        node = rclpy.create_node(f"aec_topic_{os.getpid()}")
        if getattr(ns, "topic", None) is not None:
            ns.topic = _full_name(node, ns.topic)
        code = ns.func(node, rclpy, ns)
    except TopicError as err:
        print(f"aec-topic: error: {err}", file=sys.stderr)
        code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
    raise SystemExit(code)


if __name__ == "__main__":
    main()
