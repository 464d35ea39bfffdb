"""``python -m aec_nodes.tools.fuzz_topics``: publish bad messages on every topic the training
graph's nodes subscribe to, and check that the graph survives them.

The campaign starts the training graph (``aec-launch aec_nodes train_head.launch.yaml
record:=false``, processes or ``--composed``) on a ROS domain it claims (held while it runs,
:func:`aec_nodes.tools.ros_domain.claim_domain`) unless ``ROS_DOMAIN_ID`` is set, waits until lock-step runs, then for ``--seconds`` publishes on each
subscribed topic, at ``--rate`` per topic (default 250 Hz: ten times the 25 Hz frames), one
bad message after another, of these kinds in turn (rclpy publishes the bytes as they are):

- ``random``: random bytes (1-507) after a CDR encapsulation header. Without one they never
  reach a node: Fast DDS drops a payload whose encapsulation is not a known one (measured:
  ``01 02 03 04 05 06`` is not delivered), and an empty payload stalls the sending writer's
  reliable stream for good (no later message of it was delivered to another process), so
  neither can test a node;
- ``truncated``: a real message of the topic cut short (by more than the up to 7 bytes of
  padding a CDR serializer may end a message with: cutting those loses nothing), its
  encapsulation header kept;
- ``wrong_size``: an Image whose data is one row short of ``step x height``, a JointState with
  one position fewer than names;
- ``nonfinite``: NaN and inf values (32FC1 pixels, joint positions, the camera's K; a mono8
  topic gets a 32FC1 image of NaN);
- ``stale``: a real message re-stamped 20-29 frames back (out of order; more than the 10
  frames of a fixation, so never the frame a node answered last, which it would take for the
  head's re-send);
- ``offgrid``: a real message re-stamped 1 ms off the 40 ms frame grid.

CameraInfo gets no stamp kinds (its subscriber reads only K, which does not change). A
well-formed message stamped with a frame still to come is not a fault a node can see (nodes
pair by stamp, by design) and is not sent. Afterwards it checks that every node is alive, that
each node's ``~/drop_counts`` (:mod:`aec_wire.drops`) grew by exactly what was sent on each of
its topics, and that lock-step goes on (``--resume-frames`` more frames). It prints
``name: value`` lines and exits 0 if all hold, 1 if not, 2 on bad options.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aec_wire import topics
from aec_wire.drops import DROP_COUNTS_SERVICE, parse_drop_counts
from aec_wire.messages import FRAME_PERIOD_NS

__all__ = ["GRAPH_NODES", "KINDS", "FuzzResult", "bad_message", "main", "restamp", "run_campaign"]

GRAPH_NODES = ("sim_head", "encoder", "saliency", "vergence_policy", "saccade_scheduler")
KINDS = ("random", "truncated", "wrong_size", "nonfinite", "stale", "offgrid")
# what each node of the training graph subscribes to (the campaign itself finds them on the
# graph; this is only for --depth, which must be set before the nodes start)
SUBSCRIBED = {
    "sim_head": (topics.HEAD_COMMAND,),
    "encoder": (topics.image_raw("left"), topics.image_raw("right")),
    "saliency": (topics.SALIENCY_RESPONSES,),
    "vergence_policy": (topics.VERGENCE_FEATURES, topics.REWARD, topics.JOINT_STATES),
    "saccade_scheduler": (topics.JOINT_STATES, topics.camera_info("left"), topics.SALIENCY_MAP),
}
_ROOT = Path(__file__).resolve().parents[2]
_CDR_LE = b"\x00\x01\x00\x00"  # the encapsulation header of little-endian CDR


class FuzzError(Exception):
    """A campaign that cannot run (bad options, a graph that does not start)."""


# --- the bad messages (pure: bytes in, bytes out; a test checks each is refused)


def restamp(data: bytes, stamp_ns: int) -> bytes:
    """``data`` (a serialized message starting with a std_msgs/Header, little endian) with its
    stamp replaced."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return data[:4] + struct.pack("<iI", sec, nanosec) + data[12:]


def _deserialize(data: bytes, msg_type: Any) -> Any:
    from rclpy.serialization import deserialize_message

    return deserialize_message(data, msg_type)


def _serialize(msg: Any) -> bytes:
    from rclpy.serialization import serialize_message

    return serialize_message(msg)


def bad_message(kind: str, type_name: str, template: bytes, frame: int,
                rng: np.random.Generator) -> bytes:  # fmt: skip
    """One bad message of ``kind`` for a topic of ``type_name`` (``sensor_msgs/msg/Image``,
    ``.../JointState``, ``.../CameraInfo``, else only random bytes and truncation), built from
    ``template`` (a real message of the topic) with the current ``frame``'s stamp unless the
    kind is about stamps."""
    now_ns = frame * FRAME_PERIOD_NS
    if kind == "random":  # after a valid encapsulation header: see the module docstring
        return _CDR_LE + rng.bytes(int(rng.integers(1, 508)))
    if kind == "truncated":  # by more than the <= 7 bytes a serializer may pad the end with
        # and keeping the encapsulation header (an empty payload stalls the writer)
        return restamp(template, now_ns)[: int(rng.integers(4, max(5, len(template) - 8)))]
    if kind == "stale":
        back = int(rng.integers(20, 30))
        return restamp(template, max(0, frame - back) * FRAME_PERIOD_NS)
    if kind == "offgrid":
        return restamp(template, now_ns + 1_000_000)
    from sensor_msgs.msg import CameraInfo, Image, JointState

    poison = [math.nan, math.inf, -math.inf][int(rng.integers(0, 3))]
    if type_name == "sensor_msgs/msg/Image":
        msg = _deserialize(restamp(template, now_ns), Image)
        if kind == "wrong_size":
            msg.data = bytes(msg.data)[: max(0, len(msg.data) - max(1, msg.step))]
        elif kind == "nonfinite":
            pixels = np.full((msg.height, msg.width), poison, np.float32)
            if msg.encoding == "32FC1":  # keep most values real: one bad pixel is enough
                pixels = np.frombuffer(bytes(msg.data), np.float32).reshape(msg.height, -1).copy()
                pixels.flat[int(rng.integers(0, pixels.size))] = poison
            msg.encoding, msg.step = "32FC1", 4 * msg.width
            msg.data = pixels.tobytes()
        return _serialize(msg)
    if type_name == "sensor_msgs/msg/JointState":
        msg = _deserialize(restamp(template, now_ns), JointState)
        if kind == "wrong_size":
            msg.position = list(msg.position)[:-1]
        elif kind == "nonfinite":
            positions = list(msg.position)
            positions[int(rng.integers(0, len(positions)))] = poison
            msg.position = positions
        return _serialize(msg)
    if type_name == "sensor_msgs/msg/CameraInfo" and kind == "nonfinite":
        msg = _deserialize(template, CameraInfo)
        k = list(msg.k)
        k[int(rng.integers(0, 9))] = poison
        msg.k = k
        return _serialize(msg)
    msg = f"no {kind!r} message for {type_name}"
    raise ValueError(msg)


def kinds_for(type_name: str) -> tuple[str, ...]:
    """The kinds :func:`bad_message` makes for a type."""
    if type_name in ("sensor_msgs/msg/Image", "sensor_msgs/msg/JointState"):
        return KINDS
    if type_name == "sensor_msgs/msg/CameraInfo":
        return ("random", "truncated", "nonfinite")
    return ("random", "truncated")


# --- the campaign


class FuzzResult:
    """What a campaign measured: per topic the messages sent and the subscribers, per node and
    topic the drops counted during it, the nodes that died, the frames before and after."""

    def __init__(self) -> None:
        self.sent: dict[str, int] = {}
        self.by_kind: dict[str, dict[str, int]] = {}
        self.subscribers: dict[str, list[str]] = {}
        self.counted: dict[str, dict[str, int]] = {}  # node -> topic -> drops during the run
        self.deaths: list[str] = []
        self.frames: dict[str, int] = {}
        self.resumed = False

    @property
    def ok(self) -> bool:
        """Every node alive, every bad message counted by each subscriber, lock-step going on."""
        counted = all(
            self.counted.get(node, {}).get(topic, 0) == n
            for topic, n in self.sent.items() for node in self.subscribers[topic]
        )  # fmt: skip
        return counted and not self.deaths and self.resumed

    def lines(self) -> list[str]:
        out = []
        for topic in sorted(self.sent):
            out.append(f"{topic} sent: {self.sent[topic]}")
            kinds = ", ".join(f"{k} {n}" for k, n in self.by_kind[topic].items())
            out.append(f"{topic} kinds: {kinds}")
            for node in self.subscribers[topic]:
                out.append(f"{topic} counted by {node}: {self.counted.get(node, {}).get(topic, 0)}")
        out.append(f"node deaths: {len(self.deaths)}" + (f" ({', '.join(self.deaths)})"
                                                         if self.deaths else ""))  # fmt: skip
        for name, frame in self.frames.items():
            out.append(f"frame {name}: {frame}")
        out.append(f"lock-step resumed: {'yes' if self.resumed else 'no'}")
        return out


class _Probe:
    """The campaign's own node: the frame from /clock, templates, publishers, drop counts."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        self.rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("fuzz_topics", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.frame = -1
        self.node.create_subscription(Clock, topics.CLOCK, self._on_clock, 10)

    def _on_clock(self, msg: Any) -> None:
        ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        self.frame = max(self.frame, ns // FRAME_PERIOD_NS)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.05, end - time.monotonic())))
            if time.monotonic() >= end:
                return

    def wait(self, done: Callable[[], bool], timeout: float, what: str,
             alive: Callable[[], bool]) -> None:  # fmt: skip
        deadline = time.monotonic() + timeout
        while not done():
            if not alive():
                raise FuzzError(f"the graph ended while waiting for {what}")
            if time.monotonic() > deadline:
                raise FuzzError(f"timed out after {timeout:.0f} s waiting for {what}")
            self.spin_for(0.05)

    def subscriptions(self, nodes: Sequence[str]) -> dict[str, tuple[str, list[str]]]:
        """topic -> (type, subscribing nodes) of ``nodes`` (root namespace)."""
        found: dict[str, tuple[str, list[str]]] = {}
        for name in nodes:
            for topic, types in self.node.get_subscriber_names_and_types_by_node(name, "/"):
                if topic == "/parameter_events":
                    continue
                found.setdefault(topic, (types[0], []))[1].append(name)
        return found

    def drop_counts(self, node: str, timeout: float = 10.0) -> dict[str, int]:
        from std_srvs.srv import Trigger

        client = self.node.create_client(Trigger, f"/{node}/{DROP_COUNTS_SERVICE[2:]}")
        try:
            deadline = time.monotonic() + timeout
            while not client.service_is_ready():
                if time.monotonic() > deadline:
                    raise FuzzError(f"/{node}/drop_counts is not there")
                self.spin_for(0.05)
            future = client.call_async(Trigger.Request())
            while not future.done():
                if time.monotonic() > deadline:
                    raise FuzzError(f"/{node}/drop_counts did not answer")
                self.spin_for(0.02)
            return parse_drop_counts(future.result().message)
        finally:
            self.node.destroy_client(client)

    def node_names(self) -> set[str]:
        return {name for name, ns in self.node.get_node_names_and_namespaces() if ns == "/"}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


def _templates(probe: _Probe, subs: dict[str, tuple[str, list[str]]], timeout: float,
               alive: Callable[[], bool]) -> dict[str, bytes]:  # fmt: skip
    """One real message of every topic, taken raw before any fuzzing."""
    from aec_nodes.tools.recorder import message_class
    from aec_wire.qos import subscription_qos

    got: dict[str, bytes] = {}
    made = []
    for topic, (type_name, _) in subs.items():
        offered = [i.qos_profile for i in probe.node.get_publishers_info_by_topic(topic)]
        made.append(probe.node.create_subscription(
            message_class(type_name), topic, lambda data, t=topic: got.setdefault(t, data),
            subscription_qos(offered, 10), raw=True))  # fmt: skip
    try:
        probe.wait(lambda: len(got) == len(subs), timeout,
                   f"a message on each of {sorted(set(subs) - set(got))}", alive)  # fmt: skip
    finally:
        for sub in made:
            probe.node.destroy_subscription(sub)
    return got


def _ros_env() -> None:
    """Unless the caller set it, a ROS_DOMAIN_ID this process claims (held while it lives, so no
    main job, sweep or test session shares it: aec_nodes.tools.ros_domain); localhost discovery."""
    if "ROS_DOMAIN_ID" not in os.environ:
        from aec_nodes.tools.ros_domain import claim_domain

        os.environ["ROS_DOMAIN_ID"] = str(claim_domain(120, 220, random.Random(os.getpid())))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def run_campaign(*, seconds: float, rate: float, seed: int, composed: bool = False,
                 resume_frames: int = 20, start_timeout: float = 180.0,
                 graph_log: Path | None = None, depth: int | None = None,
                 settle: float = 20.0,
                 log: Callable[[str], None] = print) -> FuzzResult:  # fmt: skip
    """Start the training graph, fuzz every subscribed topic, check, stop; see the module
    docstring."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from aec_nodes.tools.launch import die_with_parent
    from aec_nodes.tools.recorder import message_class

    _ros_env()
    result = FuzzResult()
    rng = np.random.default_rng(seed)
    with tempfile.TemporaryDirectory(prefix="aec-fuzz-") as tmp:
        launch_log = graph_log if graph_log is not None else Path(tmp) / "launch.log"
        argv = [sys.executable, "-m", "aec_nodes.tools.launch", "aec_nodes",
                "train_head.launch.yaml", "record:=false", "--set", "sim_head.stall_timeout=1.0",
                *(["--composed"] if composed else [])]  # fmt: skip
        if depth is not None:  # deeper subscription queues than the graph's 5 (COMMAND_QOS: 10)
            for node, names in SUBSCRIBED.items():
                for name in names:
                    item = f"{node}.qos_overrides.{topics.resolve(name)}.subscription.depth"
                    argv += ["--set", f"{item}={depth}"]
        with launch_log.open("w") as out:
            launcher = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, cwd=_ROOT,
                                        preexec_fn=die_with_parent)  # fmt: skip
        probe = _Probe()

        def alive() -> bool:
            return launcher.poll() is None

        try:
            log(f"fuzz: ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, graph log {launch_log}")
            probe.wait(lambda: probe.frame >= 40, start_timeout, "lock-step frame 40", alive)
            # frames flow before this process has discovered every node (asking for the
            # subscriptions of one it has not seen yet raises)
            probe.wait(lambda: set(GRAPH_NODES) <= probe.node_names(), 60.0,
                       f"the nodes {', '.join(GRAPH_NODES)} on the graph", alive)  # fmt: skip
            subs = probe.subscriptions(GRAPH_NODES)
            if not subs:
                raise FuzzError("the graph's nodes subscribe to nothing")
            templates = _templates(probe, subs, 30.0, alive)
            before = {node: probe.drop_counts(node) for node in GRAPH_NODES}
            # Reliable as the graph's subscriptions, and deep: a keep-last 5 writer overwrote
            # messages not yet acknowledged, which then never reached the nodes to be counted.
            qos = QoSProfile(depth=10_000, reliability=ReliabilityPolicy.RELIABLE)
            pubs = {topic: probe.node.create_publisher(message_class(t), topic, qos)
                    for topic, (t, _) in subs.items()}  # fmt: skip
            for topic, (_, nodes) in subs.items():
                result.sent[topic] = 0
                result.by_kind[topic] = {}
                result.subscribers[topic] = sorted(nodes)
            probe.wait(lambda: all(p.get_subscription_count() >= len(subs[t][1])
                                   for t, p in pubs.items()), 30.0, "the fuzz publishers to match",
                       alive)  # fmt: skip
            result.frames["at fuzz start"] = probe.frame
            period = 1.0 / rate
            start = time.monotonic()
            tick = 0
            while time.monotonic() - start < seconds:
                for topic, pub in pubs.items():
                    type_name = subs[topic][0]
                    kinds = kinds_for(type_name)
                    kind = kinds[tick % len(kinds)]
                    pub.publish(bad_message(kind, type_name, templates[topic], max(probe.frame, 0),
                                            rng))  # fmt: skip
                    result.sent[topic] += 1
                    result.by_kind[topic][kind] = result.by_kind[topic].get(kind, 0) + 1
                tick += 1
                probe.executor.spin_once(timeout_sec=0.0)
                sleep = start + tick * period - time.monotonic()
                if sleep > 0:
                    probe.spin_for(sleep)
            result.frames["at fuzz end"] = probe.frame
            log(f"fuzz: sent {sum(result.sent.values())} messages on {len(pubs)} topics in "
                f"{time.monotonic() - start:.1f} s")  # fmt: skip
            target = probe.frame + resume_frames
            try:
                probe.wait(lambda: probe.frame >= target, 60.0, f"frame {target}", alive)
                result.resumed = True
            except FuzzError as err:
                log(f"fuzz: {err}")
            result.frames["after"] = probe.frame

            def counted() -> dict[str, dict[str, int]]:
                now = {node: probe.drop_counts(node) for node in GRAPH_NODES if alive()}
                return {node: {t: n - before[node].get(t, 0) for t, n in c.items()}
                        for node, c in now.items()}  # fmt: skip

            # the last bad messages may still be queued in a busy node: wait for the counts
            deadline = time.monotonic() + settle
            result.counted = counted()
            while not result.ok and alive() and result.resumed and time.monotonic() < deadline:
                probe.spin_for(1.0)
                result.counted = counted()
                got = sum(sum(c.values()) for c in result.counted.values())
                want = sum(n * len(result.subscribers[t]) for t, n in result.sent.items())
                log(f"fuzz: {got} of {want} bad messages counted so far")
            names = probe.node_names()
            result.deaths = [n for n in GRAPH_NODES if n not in names]
            if not alive() and not result.deaths:
                result.deaths = ["the launcher"]
        finally:
            probe.close()
            if launcher.poll() is None:
                launcher.send_signal(2)
                try:
                    launcher.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    launcher.kill()
                    launcher.wait()
            elif launcher.returncode:
                tail = "\n".join(launch_log.read_text().splitlines()[-20:])
                log(f"fuzz: the graph ended (status {launcher.returncode}):\n{tail}")
    return result


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: ``python -m aec_nodes.tools.fuzz_topics --seconds N``."""
    parser = argparse.ArgumentParser(prog="fuzz_topics", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="fuzzing time (default 10)")
    parser.add_argument("--rate", type=float, default=250.0,
                        help="bad messages per second per topic (default 250: 10x the frames)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the bad messages")
    parser.add_argument("--composed", action="store_true", help="the graph in one process")
    parser.add_argument("--depth", type=int, default=None,
                        help="subscription queue depth of the nodes (default: the graph's)")
    parser.add_argument("--graph-log", type=Path, help="keep the graph's output in this file")
    parser.add_argument("--resume-frames", type=int, default=20,
                        help="frames lock-step must advance after the fuzzing (default 20)")
    args = parser.parse_args(argv)
    try:
        if not (math.isfinite(args.seconds) and args.seconds > 0):
            raise FuzzError(f"expected --seconds > 0, got {args.seconds}")
        if not (math.isfinite(args.rate) and 0 < args.rate <= 5000):
            raise FuzzError(f"expected --rate in (0, 5000], got {args.rate}")
        if args.resume_frames < 1:
            raise FuzzError(f"expected --resume-frames >= 1, got {args.resume_frames}")
        if args.depth is not None and args.depth < 1:
            raise FuzzError(f"expected --depth >= 1, got {args.depth}")
        if args.seed < 0:  # numpy's generators take no negative seed
            raise FuzzError(f"expected --seed >= 0, got {args.seed}")
    except FuzzError as err:
        print(f"fuzz_topics: error: {err}", file=sys.stderr)
        return 2
    try:
        result = run_campaign(seconds=args.seconds, rate=args.rate, seed=args.seed,
                              composed=args.composed, resume_frames=args.resume_frames,
                              graph_log=args.graph_log, depth=args.depth,
                              log=lambda text: print(text, file=sys.stderr, flush=True))  # fmt: skip
    except FuzzError as err:
        print(f"fuzz_topics: error: {err}", file=sys.stderr)
        return 1
    for line in result.lines():
        print(line)
    return 0 if result.ok else 1


if __name__ == "__main__":
    sys.exit(main())
