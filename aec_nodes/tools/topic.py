"""``aec-topic``: look at the live ROS graph of this domain, like ``ros2 topic``.

``list [-t]``, ``info <topic> [-v]``, ``type <topic>``, ``find <type>``,
``echo <topic> [type] [--once] [--field a.b] [--qos-reliability ...]``, ``hz <topic>``,
``bw <topic>`` and ``pub <topic> <type> [YAML] [--once | --times N] [--rate HZ]``. Types are
found on the graph or given by name (``sensor_msgs/msg/Image``) and loaded from the installed
rosidl message modules. Long arrays are summarised (shape, min, max, mean) instead of flooding
the terminal, and image data is shown as an array of its encoding. ``pub`` takes the message as
YAML, like ``ros2 topic pub`` (``"{data: hello}"``). Bad input (unknown topic, type or field)
gives one ``aec-topic: error: ...`` line and exit code 2.
"""

from __future__ import annotations

import argparse
import array
import math
import os
import time
from collections import deque
from typing import Any

import numpy as np

from aec_nodes.tools.ros_cli import CliError, add_spin_time, discover, run_cli

__all__ = ["format_message", "main", "pick_field"]

# numpy dtype and channel count of sensor_msgs/Image encodings, to summarise image data.
_ENCODINGS: dict[str, tuple[str, int]] = {
    "mono8": ("u1", 1), "8UC1": ("u1", 1), "rgb8": ("u1", 3), "bgr8": ("u1", 3),
    "rgba8": ("u1", 4), "bgra8": ("u1", 4), "mono16": ("u2", 1), "16UC1": ("u2", 1),
    "32FC1": ("f4", 1), "32FC3": ("f4", 3), "64FC1": ("f8", 1),
}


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
    """``a.b.0.c`` -> msg.a.b[0].c; raises CliError naming the missing part."""
    value = msg
    for part in path.split("."):
        if part.isdigit() and not _is_message(value):
            try:
                value = value[int(part)]
            except (IndexError, TypeError):
                raise CliError(f"field {path!r}: index {part} out of range") from None
        elif _is_message(value) and part in value.get_fields_and_field_types():
            value = getattr(value, part)
        else:
            fields = list(value.get_fields_and_field_types()) if _is_message(value) else []
            raise CliError(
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
        raise CliError(str(err)) from None


def _topics(node: Any, rclpy: Any, spin_time: float, wanted: str | None = None) -> dict:
    """Topic name -> types after discovery; returns early once ``wanted`` has appeared."""
    return discover(node, rclpy, spin_time, lambda: dict(node.get_topic_names_and_types()),
                    None if wanted is None else lambda found: wanted in found)  # fmt: skip


def _resolve(node: Any, rclpy: Any, ns: argparse.Namespace) -> tuple[str, Any]:
    from aec_nodes.tools.recorder import message_class

    msgtype = getattr(ns, "type", None)
    if not msgtype:
        found = _topics(node, rclpy, ns.spin_time, ns.topic)
        if ns.topic not in found:
            raise CliError(
                f"topic {ns.topic} not found on ROS_DOMAIN_ID {_domain()} "
                f"(waited {ns.spin_time} s); give its type to wait for it"
            )
        msgtype = found[ns.topic][0]
    try:
        return msgtype, message_class(msgtype)
    except ValueError as err:
        raise CliError(str(err)) from None


def _sub_qos(node: Any, topic: str, ns: argparse.Namespace | None = None) -> Any:
    """Adapted to the publishers' QoS (as ros2 topic echo does), unless the user chose.

    With no publisher discovered yet the subscription is reliable and volatile (ros2's default
    here too): a best-effort one would lose a message sent before it has matched its writer,
    such as the only message of ``pub --once`` started after it.
    """
    from rclpy.qos import QoSProfile

    from aec_wire.qos import subscription_qos

    offered = [i.qos_profile for i in node.get_publishers_info_by_topic(topic)]
    qos = subscription_qos(offered, depth=10) if offered else QoSProfile(depth=10)
    return _override_qos(qos, ns)


def _override_qos(qos: Any, ns: argparse.Namespace | None) -> Any:
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    if ns is None:
        return qos
    if getattr(ns, "qos_reliability", None):
        qos.reliability = ReliabilityPolicy[ns.qos_reliability.upper()]
    if getattr(ns, "qos_durability", None):
        qos.durability = DurabilityPolicy[ns.qos_durability.upper()]
    if getattr(ns, "qos_depth", None) is not None:
        qos.depth = ns.qos_depth
    return qos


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
        raise CliError(f"topic {ns.topic} not found on ROS_DOMAIN_ID {_domain()}")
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

    def look() -> tuple[list, list]:
        return node.get_publishers_info_by_topic(topic), node.get_subscriptions_info_by_topic(topic)

    def done(found: tuple[list, list]) -> bool:
        endpoints = [*found[0], *found[1]]
        return bool(endpoints) and all(i.node_name != _UNKNOWN_NODE for i in endpoints)

    return discover(node, rclpy, spin_time, look, done)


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

    node.create_subscription(cls, ns.topic, on_message, _sub_qos(node, ns.topic, ns))
    limit = 1 if ns.once else ns.count
    return _spin_until(node, rclpy, lambda: bool(limit) and seen[0] >= limit, ns.timeout, seen)


def _spin_until(node: Any, rclpy: Any, done: Any, timeout: float, seen: list[int]) -> int:
    deadline = time.monotonic() + timeout if timeout > 0 else math.inf
    while not done():
        if time.monotonic() >= deadline:
            if not seen[0]:
                raise CliError(f"no message received within {timeout} s")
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


def _bytes(n: float) -> str:
    """ros2 topic bw's units: B, KB, MB (powers of 1000)."""
    for unit, scale in (("MB", 1e6), ("KB", 1e3)):
        if n >= scale:
            return f"{n / scale:.2f} {unit}"
    return f"{n:.0f} B"


def _cmd_bw(node: Any, rclpy: Any, ns: argparse.Namespace) -> int:
    _msgtype, cls = _resolve(node, rclpy, ns)
    window: deque[tuple[float, int]] = deque(maxlen=ns.window)
    seen = [0]
    reports = [0]

    def on_message(data: bytes) -> None:
        window.append((time.monotonic(), len(data)))
        seen[0] += 1

    def report() -> None:
        if len(window) < 2:
            return
        sizes = np.asarray([n for _, n in window], dtype=np.float64)
        span = time.monotonic() - window[0][0]
        print(
            f"{_bytes(sizes.sum() / span)}/s from {len(sizes)} messages\n"
            f"\tMessage size mean: {_bytes(sizes.mean())} min: {_bytes(sizes.min())} "
            f"max: {_bytes(sizes.max())}",
            flush=True,
        )
        reports[0] += 1

    print(f"Subscribed to [{ns.topic}]", flush=True)
    node.create_subscription(cls, ns.topic, on_message, _sub_qos(node, ns.topic), raw=True)
    node.create_timer(1.0, report)
    return _spin_until(
        node, rclpy, lambda: bool(ns.count) and reports[0] >= ns.count, ns.timeout, seen
    )


def _cmd_type(node: Any, rclpy: Any, ns: argparse.Namespace) -> int:
    found = _topics(node, rclpy, ns.spin_time, ns.topic)
    if ns.topic not in found:
        raise CliError(f"topic {ns.topic} not found on ROS_DOMAIN_ID {_domain()}")
    print("\n".join(found[ns.topic]))
    return 0


def _normal_type(name: str) -> str:
    parts = name.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name


def _cmd_find(node: Any, rclpy: Any, ns: argparse.Namespace) -> int:
    wanted = _normal_type(ns.msgtype)
    for name, types in sorted(_topics(node, rclpy, ns.spin_time).items()):
        if wanted in types:
            print(name)
    return 0


def _cmd_pub(node: Any, rclpy: Any, ns: argparse.Namespace) -> int:
    from rclpy.duration import Duration
    from rclpy.qos import QoSProfile

    from aec_nodes.tools.ros_cli import CliError, fill_message, parse_yaml

    if ns.rate <= 0:
        raise CliError(f"expected --rate > 0 Hz, got {ns.rate}")
    _msgtype, cls = _resolve(node, rclpy, ns)
    try:
        msg = fill_message(cls(), parse_yaml(ns.values))
    except CliError as err:
        raise CliError(str(err)) from None
    times = 1 if ns.once else ns.times
    qos = _override_qos(QoSProfile(depth=10), ns)
    pub = node.create_publisher(cls, ns.topic, qos)
    # As ros2 topic pub: --once/--times wait for one subscriber unless told otherwise, so a
    # single message is not sent into the void.
    need = ns.wait_matching_subscriptions
    if need is None:
        need = 1 if times else 0
    deadline = time.monotonic() + ns.timeout if ns.timeout > 0 else math.inf
    if need:
        print(f"Waiting for at least {need} matching subscription(s)...", flush=True)
    while pub.get_subscription_count() < need:
        if time.monotonic() >= deadline:
            raise CliError(f"fewer than {need} subscription(s) on {ns.topic} within "
                             f"{ns.timeout} s")
        rclpy.spin_once(node, timeout_sec=0.05)
    print(f"publisher: beginning loop\npublishing #1: {msg!r}\n", flush=True)
    sent = 0
    period = 1.0 / ns.rate
    next_at = time.monotonic()
    while not times or sent < times:
        if sent:
            print(f"publishing #{sent + 1}: {msg!r}\n", flush=True)
        pub.publish(msg)
        sent += 1
        if times and sent >= times:
            break
        next_at += period
        while time.monotonic() < next_at:
            rclpy.spin_once(node, timeout_sec=max(0.0, min(0.05, next_at - time.monotonic())))
    # Reliable subscribers acknowledge before the publisher goes (its last message would go
    # with it), then keep the node alive --keep-alive seconds, as ros2 does.
    pub.wait_for_all_acked(Duration(seconds=2.0))
    end = time.monotonic() + ns.keep_alive
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    return 0


def _depth(text: str) -> int:
    """``--qos-depth``: an integer >= 1 (rclpy rejects a keep-last depth of 0 or less)."""
    try:
        depth = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}") from None
    if depth < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {depth}")
    return depth


def build_parser() -> argparse.ArgumentParser:
    """The ``aec-topic`` argument parser."""
    parser = argparse.ArgumentParser(
        prog="aec-topic",
        description="Inspect topics of the live ROS graph on this ROS_DOMAIN_ID (like ros2 topic).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def common(p: argparse.ArgumentParser, wait: float = 5.0) -> None:
        add_spin_time(p, default=wait)

    def rate_options(p: argparse.ArgumentParser, what: str) -> None:
        """``hz`` and ``bw``: a topic, its type, a window and when to stop."""
        p.add_argument("topic")
        p.add_argument("type", nargs="?", help="message type (default: found on the graph)")
        p.add_argument("-w", "--window", type=int, default=100, metavar="N",
                       help=f"{what} over the last N messages")
        p.add_argument("--count", type=int, default=0, metavar="N", help="exit after N reports")
        p.add_argument("--timeout", type=float, default=0.0, metavar="SEC",
                       help="give up after SEC seconds (error if nothing arrived; 0: never)")
        common(p)

    def qos_options(p: argparse.ArgumentParser, default: str) -> None:
        p.add_argument("--qos-reliability", choices=("reliable", "best_effort"),
                       help=f"reliability of the endpoint ({default})")
        p.add_argument("--qos-durability", choices=("volatile", "transient_local"),
                       help=f"durability of the endpoint ({default})")
        p.add_argument("--qos-depth", type=_depth, metavar="N", help="history depth (default 10)")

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
    qos_options(p, "default: adapted to the publishers'")
    common(p)
    p.set_defaults(func=_cmd_echo)

    p = sub.add_parser("hz", help="print the receive rate of a topic every second")
    rate_options(p, "rate")
    p.set_defaults(func=_cmd_hz)

    p = sub.add_parser("bw", help="print the bandwidth used by a topic every second")
    rate_options(p, "bandwidth")
    p.set_defaults(func=_cmd_bw)

    p = sub.add_parser("type", help="print the type of a topic")
    p.add_argument("topic")
    common(p)
    p.set_defaults(func=_cmd_type)

    p = sub.add_parser("find", help="list the topics of a type")
    p.add_argument("msgtype", metavar="TYPE", help="message type, e.g. sensor_msgs/msg/Image")
    common(p, wait=4.0)
    p.set_defaults(func=_cmd_find)

    p = sub.add_parser("pub", help="publish a message given as YAML")
    p.add_argument("topic")
    p.add_argument("type", help="message type, e.g. std_msgs/msg/String")
    p.add_argument("values", nargs="?", default="",
                   help="the message as YAML, e.g. \"{data: hello}\" (default: all fields 0)")
    p.add_argument("-r", "--rate", type=float, default=1.0, metavar="HZ",
                   help="publishing rate (default 1 Hz)")
    p.add_argument("-1", "--once", action="store_true", help="publish one message and exit")
    p.add_argument("-t", "--times", type=int, default=0, metavar="N",
                   help="publish N messages and exit (0: until Ctrl-C)")
    p.add_argument("-w", "--wait-matching-subscriptions", type=int, metavar="N",
                   help="wait for N subscriptions before publishing (default 1 with --once "
                        "or --times, else 0)")
    p.add_argument("--keep-alive", type=float, default=0.1, metavar="SEC",
                   help="keep the publisher SEC seconds after the last message")
    p.add_argument("--timeout", type=float, default=0.0, metavar="SEC",
                   help="give up waiting for subscriptions after SEC seconds (0: never)")
    qos_options(p, "default: reliable, volatile")
    p.set_defaults(func=_cmd_pub, spin_time=0.0)
    return parser


def _run(node: Any, rclpy: Any, ns: argparse.Namespace) -> int:
    if getattr(ns, "topic", None) is not None:
        ns.topic = _full_name(node, ns.topic)
    return ns.func(node, rclpy, ns)


def main(argv: list[str] | None = None) -> None:
    """Entry point ``aec-topic``."""
    ns = build_parser().parse_args(argv)
    run_cli("aec-topic", ns, _run)


if __name__ == "__main__":
    main()
