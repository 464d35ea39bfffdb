"""The ``recorder`` node: records chosen topics of the live graph into a rosbag2 MCAP bag.

It behaves like ``ros2 bag record``: topics are chosen by ``all`` / a list / a regex, minus an
exclude regex, and are discovered periodically, so nodes started later are recorded too.
Messages are taken as raw CDR (no decode, so recording is cheap) with a subscription QoS adapted
to the publishers' (reliable only if all publishers are, transient local if all are, as rosbag2
does; a topic is subscribed once it has a publisher, so a latched topic's value is not missed),
and stamped with the receive time of the node clock: sim time under ``use_sim_time`` (the
``/clock`` of the head), wall time otherwise. Camera images can be decimated for long runs; the 32FC1 arrays of
``/aec/*`` are not camera images and stay complete unless ``decimate_topics`` says otherwise.

Namespaces: ``topics`` and ``tf_joint_states`` may be relative and are resolved in the
recorder's namespace (``aec-launch --namespace /a``: ``/a/head/joint_states``); ``all`` in a
namespace records that graph's topics (under the namespace, plus ``/clock`` and ``/tf``), so two
graphs on one domain each get their own bag.

TF (``derive_tf``): where nobody can publish ``/tf`` (no ``tf2_msgs``: a pip-only ROS; the
``auto`` default), the recorder writes ``/tf`` and ``/tf_static`` itself, from the recorded
``tf_joint_states`` and the URDF on ``robot_description``, as robot_state_publisher would have
published them (:mod:`aec_nodes.tools.tf_recording`); each only if selected, like any topic.
With ``on`` a live ``/tf`` or ``/tf_static`` is not recorded, so a bag has one source of each.

SIGINT/SIGTERM (or ``destroy_node``, e.g. in a composed graph) close the bag cleanly (index +
metadata.yaml). After SIGKILL, everything flushed (every ``flush_interval`` seconds) is
recovered by ``aec-bag reindex <bag>``. When the disk is full the writer finishes the bag up to
its last flush (:class:`~aec_nodes.bagio.BagStorageError`) and the recorder stops with one
``recorder: error:`` line and exit status 3 (:data:`aec_wire.exit_status.DISK_FULL`; another
refused write: 1), which ``aec-launch`` passes on.
"""

from __future__ import annotations

import importlib
import importlib.util
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
)
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from std_msgs.msg import String

from aec_nodes.bagio import DERIVE_TF, BagError, BagStorageError, BagWriter
from aec_nodes.tools.tf_recording import TfRecording
from aec_wire import topics as graph_topics
from aec_wire.exit_status import BAD_PARAMETERS, DISK_FULL, NODE_DIED
from aec_wire.params import check_overrides
from aec_wire.qos import LATCHED_QOS, TF_QOS, subscription_qos
from aec_wire.spin import init_stoppable, spin_events

__all__ = [
    "Recorder",
    "RecorderConfig",
    "default_output",
    "main",
    "message_class",
    "qos_from_bag",
    "qos_to_bag",
]

IMAGE_TYPE = "sensor_msgs/msg/Image"


def message_class(msgtype: str) -> Any:
    """The rosidl Python class of a type name such as ``sensor_msgs/msg/Image``.

    Raises ``ValueError`` with a one-line reason if the name is malformed or not installed.
    """
    parts = msgtype.split("/")
    if len(parts) == 2:  # ROS 1 style "pkg/Type" is accepted, as ros2cli does
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"expected a message type like sensor_msgs/msg/Image, got {msgtype!r}")
    pkg, kind, name = parts
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise ValueError(f"unknown message type {msgtype!r}: not installed") from None


def _duration_to_time(duration: Any) -> QosTime:
    ns = int(duration.nanoseconds)
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def qos_to_bag(profile: QoSProfile) -> Qos:
    """rclpy QoS profile -> the rosbags record of it (the enums share rmw's values)."""
    return Qos(
        QosHistory(int(profile.history)),
        int(profile.depth),
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        _duration_to_time(profile.deadline),
        _duration_to_time(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        _duration_to_time(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


def qos_from_bag(offered: list[Qos], default_depth: int = 10) -> QoSProfile:
    """The publisher QoS to replay a topic with, from its recorded offered profiles.

    As rosbag2's player: the recorded reliability/durability if all publishers agreed, else
    the defaults (reliable, volatile); history keep-last ``default_depth`` unless recorded.
    """
    profile = QoSProfile(depth=default_depth)
    if not offered or any(q != offered[0] for q in offered):
        return profile
    q = offered[0]
    if q.reliability in (QosReliability.RELIABLE, QosReliability.BEST_EFFORT):
        profile.reliability = ReliabilityPolicy(q.reliability.value)
    if q.durability in (QosDurability.TRANSIENT_LOCAL, QosDurability.VOLATILE):
        profile.durability = DurabilityPolicy(q.durability.value)
    if q.history == QosHistory.KEEP_ALL:
        profile.history = HistoryPolicy.KEEP_ALL
    elif q.history == QosHistory.KEEP_LAST and q.depth > 0:
        profile.depth = q.depth
    if q.liveliness in (QosLiveliness.AUTOMATIC, QosLiveliness.MANUAL_BY_TOPIC):
        profile.liveliness = LivelinessPolicy(q.liveliness.value)
    return profile


def default_output(prefix: str = "rosbag2", folder: str | Path = "bags",
                   now: float | None = None) -> str:
    """``<folder>/<prefix>_<date>-<time>`` (rosbag2's default name, ``rosbag2_%Y_%m_%d-%H_%M_%S``,
    with the project's bag folder and the graph's prefix). The recorder writes it with
    ``BagWriter(unique=True)``, which appends ``_2``, ``_3``, ... when the name is taken at the
    moment the folder is made (a second run in the same second)."""
    stamp = time.strftime("%Y_%m_%d-%H_%M_%S", time.localtime(now))
    return str(Path(folder) / f"{prefix}_{stamp}")


@dataclass(frozen=True)
class RecorderConfig:
    """What to record and how; filled from the node's parameters."""

    output: str
    all_topics: bool
    topics: tuple[str, ...]
    regex: str
    exclude: str
    image_decimation: int
    decimate_topics: str
    max_bag_size: int
    max_bag_duration: float
    discovery_period: float
    flush_interval: float
    queue_depth: int
    derive_tf: str = "auto"
    tf_joint_states: str = graph_topics.resolve(graph_topics.JOINT_STATES)
    namespace: str = "/"
    output_is_default: bool = False
    """``output`` is :func:`default_output`'s name: taken, it gets a suffix (not an error)."""


    def derives_tf(self) -> bool:
        """Whether /tf and /tf_static come from the joint states (``auto``: without tf2_msgs)."""
        if self.derive_tf == "auto":
            return importlib.util.find_spec("tf2_msgs") is None
        return self.derive_tf == "on"

    def selects(self, topic: str) -> bool:
        """Whether ``topic`` (a fully qualified name) is to be recorded. ``all`` means the
        topics of the recorder's graph: in a namespace, those under it and the shared absolute
        ones (``/clock``, ``/tf``), not another graph's of the same domain."""
        chosen = (
            (self.all_topics and graph_topics.in_namespace(topic, self.namespace))
            or topic in self.topics
            or bool(self.regex and re.search(self.regex, topic))
        )
        return chosen and not (self.exclude and re.search(self.exclude, topic))

    def decimation(self, topic: str, msgtype: str) -> int:
        """Keep every n-th message of this topic (1 = all)."""
        if msgtype == IMAGE_TYPE and re.search(self.decimate_topics, topic):
            return self.image_decimation
        return 1


class Recorder(Node):
    """Records the selected topics as raw CDR into one rosbag2 MCAP bag."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        self.config = self._read_parameters()
        self._validate(self.config)
        cfg = self.config
        self.writer = BagWriter(
            cfg.output,
            max_bag_size=cfg.max_bag_size,
            max_bag_duration=int(cfg.max_bag_duration * 1e9),
            flush_interval=cfg.flush_interval,
            unique=cfg.output_is_default,
        )
        self.writer.open()
        self.counts: dict[str, int] = {}
        self.storage_error: BagStorageError | None = None  # why recording stopped, if it did
        self._received: dict[str, int] = {}
        self._subs: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self.tf: TfRecording | None = None
        if cfg.derives_tf() and (cfg.selects(graph_topics.TF) or cfg.selects(graph_topics.TF_STATIC)):
            self.tf = TfRecording(
                self.writer, tf=cfg.selects(graph_topics.TF),
                tf_static=cfg.selects(graph_topics.TF_STATIC), tf_qos=[qos_to_bag(TF_QOS)],
                static_qos=[qos_to_bag(LATCHED_QOS)], warn=self.get_logger().warning,
            )  # fmt: skip
            self.create_subscription(String, graph_topics.ROBOT_DESCRIPTION, self._on_description,
                                     LATCHED_QOS)  # fmt: skip
        try:
            self._discover()
        except BaseException:
            self.writer.close()
            raise
        # Steady time, not the node clock: under use_sim_time the clock only moves with the
        # head's frames, so discovery would wait for frames (missing the first ones) and a
        # stalled graph would never flush.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(cfg.discovery_period, self._discover, clock=steady)
        if cfg.flush_interval > 0:
            self.create_timer(cfg.flush_interval, self._flush, clock=steady)
        self.get_logger().info(f"recording to {self.writer.path}")

    def _read_parameters(self) -> RecorderConfig:
        def desc(text: str, **ranges: Any) -> ParameterDescriptor:
            return ParameterDescriptor(description=text, **ranges)

        def value(name: str, default: Any, text: str, **ranges: Any) -> Any:
            return self.declare_parameter(name, default, desc(text, **ranges)).value

        positive = [FloatingPointRange(from_value=0.0, to_value=1e9)]
        topics = self.declare_parameter(
            "topics", Parameter.Type.STRING_ARRAY,
            desc("topic names to record (relative ones in the recorder's namespace)"),
        ).value

        def resolve(name: str) -> str:
            # as rosbag2 does: relative names are expanded in the node's namespace, remaps applied
            return graph_topics.resolve_for(self, name)

        output = value("output", "", "bag directory to create; '' = bags/<output_prefix>_<time>")
        prefix = value("output_prefix", "rosbag2", "name of the default bag folder before its time")
        return RecorderConfig(
            namespace=self.get_namespace(),
            output=output or default_output(prefix),
            output_is_default=not output,
            all_topics=value("all", False, "record every topic of the graph (in a namespace: the "
                                               "topics under it, /clock and /tf)"),
            topics=tuple(resolve(t) for t in topics or ()),
            regex=value("regex", "", "also record topics matching this regular expression"),
            exclude=value("exclude", "", "never record topics matching this regular expression"),
            image_decimation=value(
                "image_decimation",
                1,
                "keep every n-th message of decimated sensor_msgs/Image topics (long runs)",
                integer_range=[IntegerRange(from_value=1, to_value=1000, step=1)],
            ),
            decimate_topics=value(
                "decimate_topics",
                "image_raw$",
                "regex of the Image topics image_decimation applies to (camera images)",
            ),
            max_bag_size=value(
                "max_bag_size",
                0,
                "start a new split file after this many bytes (0 = no split)",
                integer_range=[IntegerRange(from_value=0, to_value=2**62, step=1)],
            ),
            max_bag_duration=value(
                "max_bag_duration",
                0.0,
                "start a new split file after this many seconds of bag time (0 = no split)",
                floating_point_range=positive,
            ),
            discovery_period=value(
                "discovery_period",
                1.0,
                "seconds between looks for new topics",
                floating_point_range=[FloatingPointRange(from_value=0.05, to_value=3600.0)],
            ),
            flush_interval=value(
                "flush_interval",
                1.0,
                "seconds between flushes to disk: at most this much is lost on SIGKILL",
                floating_point_range=positive,
            ),
            queue_depth=value(
                "queue_depth",
                100,
                "subscription keep-last depth; deep so a busy recorder does not drop frames",
                integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)],
            ),
            derive_tf=value(
                "derive_tf",
                "auto",
                "write /tf and /tf_static derived from tf_joint_states and robot_description: "
                "'auto' (when tf2_msgs is not installed, so no live /tf exists), 'on' (live ones "
                "are then not recorded), 'off'",
            ),
            tf_joint_states=resolve(value(
                "tf_joint_states",
                graph_topics.JOINT_STATES,
                "the recorded sensor_msgs/JointState topic that derived /tf comes from",
            )),
        )

    @staticmethod
    def _validate(cfg: RecorderConfig) -> None:
        if not (cfg.all_topics or cfg.topics or cfg.regex):
            raise ValueError("nothing to record: set 'all', 'topics' or 'regex'")
        if cfg.derive_tf not in DERIVE_TF:
            raise ValueError(f"expected derive_tf in {list(DERIVE_TF)}, got {cfg.derive_tf!r}")
        for name in ("regex", "exclude", "decimate_topics"):
            try:
                re.compile(getattr(cfg, name))
            except re.error as err:
                raise ValueError(
                    f"expected a regular expression for {name!r}, got "
                    f"{getattr(cfg, name)!r} ({err})"
                ) from None

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped:
                continue
            if not self.config.selects(topic):
                continue
            if self.tf is not None and topic in (graph_topics.TF, graph_topics.TF_STATIC):
                self.get_logger().info(f"not recording the live {topic}: derived (derive_tf)")
                self._skipped.add(topic)
                continue
            self._subscribe(topic, types)

    def _subscribe(self, topic: str, types: list[str]) -> None:
        log = self.get_logger()
        msgtype = types[0]
        if len(types) > 1:
            log.warning(f"{topic} has several types {types}; recording {msgtype}")
        try:
            cls = message_class(msgtype)
        except ValueError as err:
            log.warning(f"not recording {topic}: {err}")
            self._skipped.add(topic)
            return
        infos = self.get_publishers_info_by_topic(topic)
        offered = [i.qos_profile for i in infos if i.topic_type == msgtype]
        if not offered:
            # Known only from a subscriber so far: wait for a publisher, whose offered QoS the
            # subscription must match (a latched topic needs transient local to get its value).
            return
        try:
            conn = self.writer.add_topic(topic, msgtype, qos=[qos_to_bag(q) for q in offered])
        except BagError as err:
            log.warning(f"not recording {topic}: {err}")
            self._skipped.add(topic)
            return
        every = self.config.decimation(topic, msgtype)
        self.counts[topic] = 0
        self._received[topic] = 0
        derive = self.tf if topic == self.config.tf_joint_states else None

        def on_message(data: bytes) -> None:
            seen = self._received[topic]
            self._received[topic] = seen + 1
            if seen % every or self.storage_error is not None:
                return
            now = self.get_clock().now().nanoseconds
            try:
                self.writer.write(conn, now, data)
                self.counts[topic] += 1
                if derive is not None:
                    derive.joint_state(data, now)
            except BagStorageError as err:
                self._stop_recording(err)

        self._subs[topic] = self.create_subscription(
            cls,
            topic,
            on_message,
            subscription_qos(offered, self.config.queue_depth),
            raw=True,
        )
        note = f", keeping 1 in {every}" if every > 1 else ""
        log.info(f"subscribed to {topic} [{msgtype}]{note}")

    def _on_description(self, msg: String) -> None:
        assert self.tf is not None
        if self.storage_error is None:
            try:
                self.tf.description(msg.data, self.get_clock().now().nanoseconds)
            except BagStorageError as err:
                self._stop_recording(err)

    def _flush(self) -> None:
        if self.storage_error is None:
            try:
                self.writer.flush()
            except BagStorageError as err:
                self._stop_recording(err)

    def _stop_recording(self, err: BagStorageError) -> None:
        """The bag is finished up to its last flush (the writer did it): end the process's
        spinning, whose caller reports ``storage_error`` (:func:`run`, the composed graph)."""
        self.storage_error = err
        self.context.try_shutdown()

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node (whoever spins it, the bag is finished)."""
        self.close()
        super().destroy_node()

    def close(self) -> None:
        """Finish the bag (index and metadata.yaml); safe to call twice."""
        if self.writer.storage is None:
            return
        self.writer.close()
        counts = {**self.counts, **({t: n for t, n in self.tf.counts.items() if n} if self.tf else {})}
        total = sum(counts.values())
        print(
            f"[recorder] wrote {total} messages on {len(counts)} topics to {self.writer.path}",
            flush=True,
        )


def run(parameter_overrides: list[Parameter] | None = None, args: list[str] | None = None) -> int:
    """Init rclpy, record until SIGINT/SIGTERM, close the bag; returns the exit code."""
    stop = init_stoppable(args)
    node: Recorder | None = None
    try:
        node = Recorder(parameter_overrides=parameter_overrides or [])
        check_overrides(node)
        spin_events(node, stop=stop)
    except ExternalShutdownException:
        pass
    except BagStorageError as err:  # a full disk as the bag was started
        print(f"recorder: error: {err}", file=sys.stderr, flush=True)
        return DISK_FULL if err.disk_full else NODE_DIED
    except (ValueError, BagError, ParameterException) as err:
        print(f"recorder: error: {err}", file=sys.stderr, flush=True)
        return BAD_PARAMETERS
    finally:
        if node is not None:
            node.destroy_node()  # closes the bag
        rclpy.try_shutdown()
    if node is not None and node.storage_error is not None:
        print(f"recorder: error: {node.storage_error}", file=sys.stderr, flush=True)
        return DISK_FULL if node.storage_error.disk_full else NODE_DIED
    return 0


def main(args: list[str] | None = None) -> None:
    """Entry point ``aec-recorder``: parameters via ``--ros-args -p all:=true`` etc."""
    raise SystemExit(run(args=args))


if __name__ == "__main__":
    main()
