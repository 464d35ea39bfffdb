"""What every aec node shares: declared parameters -> frozen config, checkpoints, stamp pairing.

Parameters flow one way (STYLE 3): a node's config is a frozen dataclass whose fields carry their
description and range in ``metadata``; :func:`declare_config` declares each field as a read-only
ROS parameter with that descriptor (rclpy then rejects out-of-range values with the reason) and
returns the filled dataclass. Learners save their state through :class:`Checkpointer`.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import threading
from collections.abc import Callable, Hashable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from aec_nodes.state import load_state, save_state

__all__ = [
    "Checkpointer",
    "LearnerConfig",
    "StampJoiner",
    "declare_config",
    "init_stoppable",
    "load_initial",
    "param",
    "spin_events",
    "spin_node",
]

C = TypeVar("C")
_INT_MAX = 2**31 - 1


def param(
    default: Any,
    description: str,
    *,
    low: float | None = None,
    high: float | None = None,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """A config dataclass field that is also a ROS parameter with a descriptor."""
    meta = {"description": description, "low": low, "high": high, "choices": choices}
    if isinstance(default, list | tuple):
        return dataclasses.field(default_factory=lambda: tuple(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _descriptor(name: str, default: Any, meta: Mapping[str, Any]) -> ParameterDescriptor:
    desc = ParameterDescriptor(name=name, description=meta["description"], read_only=True)
    low, high = meta["low"], meta["high"]
    if low is not None or high is not None:
        if isinstance(default, bool) or not isinstance(default, int | float):
            msg = f"parameter {name!r}: a range needs an int or float default, got {default!r}"
            raise TypeError(msg)
        if isinstance(default, int):
            lo = int(low) if low is not None else -_INT_MAX
            hi = int(high) if high is not None else _INT_MAX
            desc.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
        else:
            lo = float(low) if low is not None else -1e300
            hi = float(high) if high is not None else 1e300
            desc.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    if meta["choices"]:
        desc.additional_constraints = f"one of {', '.join(meta['choices'])}"
    return desc


def declare_config(node: Node, cls: type[C]) -> C:
    """Declare every field of the frozen dataclass ``cls`` as a parameter; return the config.

    Raises
    ------
    ValueError
        A string parameter is not one of its field's ``choices`` (rclpy itself enforces ranges
        and types when the value is set).
    """
    values = {}
    for f in dataclasses.fields(cls):
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        ros_default = list(default) if isinstance(default, tuple) else default
        value = node.declare_parameter(
            f.name, ros_default, _descriptor(f.name, default, f.metadata)
        ).value
        choices = f.metadata.get("choices")
        if choices and value not in choices:
            msg = f"parameter {f.name!r} of {node.get_name()} must be one of {choices}, got {value!r}"
            raise ValueError(msg)
        values[f.name] = tuple(value) if isinstance(default, tuple) else value
    return cls(**values)


@dataclasses.dataclass(frozen=True)
class LearnerConfig:
    """Parameters every learning node has: seed and checkpointing."""

    seed: int = param(0, "seed of this node's random generator (same seed, same run)", low=0)
    checkpoint_dir: str = param("", "folder for <node>_<frame:08d>.npz checkpoints ('' = none)")
    checkpoint_every_frames: int = param(
        0, "write a checkpoint after every N frames processed (0 = only on ~/save_state)", low=0
    )
    initial_state: str = param("", "checkpoint .npz to start from ('' = learn from nothing)")


class Checkpointer:
    """The ``~/save_state`` service and periodic ``<dir>/<node>_<frames:08d>.npz`` checkpoints.

    ``frames`` in the file name is the number of frames the node has processed (the index of the
    last one + 1), so checkpoints of different learners taken at the same frame share a name
    suffix and can be evaluated together.
    """

    def __init__(self, node: Node, cfg: LearnerConfig, parts: Callable[[], dict[str, Any]]):
        self._node = node
        self._parts = parts
        self._every = cfg.checkpoint_every_frames
        self._dir = Path(cfg.checkpoint_dir) if cfg.checkpoint_dir else None
        self.frames = 0
        if self._every and self._dir is None:
            msg = "checkpoint_every_frames > 0 needs a checkpoint_dir, got ''"
            raise ValueError(msg)
        node.create_service(Trigger, "~/save_state", self._on_save)

    def path(self, frames: int) -> Path:
        assert self._dir is not None
        return self._dir / f"{self._node.get_name()}_{frames:08d}.npz"

    def save(self) -> Path:
        """Write the current state now; returns the file written."""
        if self._dir is None:
            msg = f"{self._node.get_name()}: expected a checkpoint_dir to save into, got ''"
            raise RuntimeError(msg)
        os.makedirs(self._dir, exist_ok=True)
        path = self.path(self.frames)
        save_state(path, self._parts())
        return path

    def start(self) -> None:
        """Save the starting state (frames 0, or the loaded one's) when saving periodically,
        so a learning curve starts from the untrained point."""
        if self._every and self.frames % self._every == 0:
            self.save()

    def frame_done(self, frame: int) -> None:
        """Call after frame ``frame`` was processed; saves when the schedule says so."""
        self.frames = frame + 1
        if self._every and self.frames % self._every == 0:
            self.save()

    def _on_save(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        try:
            response.message = str(self.save())
            response.success = True
        except (OSError, RuntimeError) as exc:
            response.success, response.message = False, str(exc)
        return response


def load_initial(node: Node, cfg: LearnerConfig) -> dict[str, Any] | None:
    """The parts of ``cfg.initial_state`` (None when empty), logged so runs are traceable."""
    if not cfg.initial_state:
        return None
    parts = load_state(cfg.initial_state)
    node.get_logger().info(f"starting from {cfg.initial_state}")
    return parts


class StampJoiner:
    """Pairs messages of several topics by exact stamp; emits each complete set once, in order.

    Lock-step frames arrive in order on each topic but interleaved across topics; a set is
    complete when every slot holds a message of that stamp. Sets older than a completed one can
    never complete (one topic skipped that frame) and are discarded, so memory stays bounded.
    The head re-publishes a frame unchanged when its commands do not arrive (a message lost
    before discovery finished); a complete repeat of the last frame calls ``on_repeat`` so the
    node can re-send its answer without learning from the frame twice.
    """

    def __init__(
        self,
        slots: tuple[str, ...],
        on_complete: Callable[[int, dict[str, Any]], None],
        on_repeat: Callable[[int], None] | None = None,
    ):
        self._slots = slots
        self._pending: dict[int, dict[str, Any]] = {}
        self._repeat: set[Hashable] = set()
        self._on_complete = on_complete
        self._on_repeat = on_repeat
        self.last = -1
        self.dropped = 0

    def put(self, key: int, slot: Hashable, value: Any) -> None:
        if key < self.last:
            return
        if key == self.last:
            self._repeat.add(slot)
            if len(self._repeat) == len(self._slots):
                self._repeat.clear()
                if self._on_repeat is not None:
                    self._on_repeat(key)
            return
        entry = self._pending.setdefault(key, {})
        entry[slot] = value
        if len(entry) == len(self._slots):
            stale = [k for k in self._pending if k <= key]
            for k in stale:
                del self._pending[k]
            self.dropped += len(stale) - 1
            self.last = key
            self._repeat.clear()
            self._on_complete(key, entry)


def init_stoppable(args: list[str] | None = None) -> threading.Event:
    """``rclpy.init`` for a node process whose Ctrl-C and SIGTERM set the returned event.

    rclpy's own handler raises KeyboardInterrupt inside whatever callback runs (in lock-step
    nearly always one), which the executor logs as a FATAL callback error with a traceback on
    every stop; :func:`spin_events` checks the event between callbacks instead. The first signal
    restores the default handlers, so a second Ctrl-C ends a process stuck in start-up or
    shutdown. Call it from the main thread (Python installs signal handlers only there).
    """
    stop = threading.Event()

    def on_signal(*_: Any) -> None:
        stop.set()
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, on_signal)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return stop


def spin_events(*nodes: Node, stop: threading.Event | None = None) -> None:
    """Spin ``nodes`` on one rclpy C++ ``EventsExecutor`` until their context shuts down or
    ``stop`` is set.

    The Python ``SingleThreadedExecutor`` rebuilds its wait set on every spin: measured in the
    lock-step graph, the events executor halves the policy, scheduler and saliency processes'
    CPU per frame (3.6 -> 1.7, 2.6 -> 1.2, 1.2 -> 0.7 ms). ``spin_once`` in a loop, because
    ``EventsExecutor.spin()`` of this rclpy build dispatches nothing and ignores shutdown.
    """
    context = nodes[0].context
    executor = EventsExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    try:
        while context.ok() and not (stop is not None and stop.is_set()):
            try:
                executor.spin_once(timeout_sec=0.1)
            except RuntimeError:  # rclpy's RCLError, e.g. "publisher's context is invalid"
                if context.ok():
                    raise
                # the context was shut down while a callback was publishing: a clean stop
    finally:
        for node in nodes:
            executor.remove_node(node)


def spin_node(factory: Callable[[], Node], args: list[str] | None = None) -> None:
    """The standard node ``main``: init, spin until Ctrl-C/SIGTERM, destroy, shut down."""
    stop = init_stoppable(args)
    node = None
    try:
        node = factory()
        spin_events(node, stop=stop)
    except ExternalShutdownException:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
