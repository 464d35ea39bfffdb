"""Process start-up and spinning for every node process: signals, rclpy init, the events executor."""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.experimental.events_executor import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from aec_wire.exit_status import BAD_PARAMETERS
from aec_wire.params import check_overrides

__all__ = ["START_ERRORS", "init_stoppable", "node_name_of", "refuse_start", "spin_events",
           "spin_node"]  # fmt: skip

START_ERRORS = (ValueError, ParameterException)
"""What a node's constructor raises for parameters it refuses (rclpy's ranges and types, the
config dataclasses' own rules, :func:`~aec_wire.params.check_overrides`)."""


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

    The Python ``SingleThreadedExecutor`` rebuilds its wait set on every spin, which costs the
    light nodes of the lock-step graph much of their CPU per frame (docs/performance.md, "What
    sets the speed"). ``spin_once`` in a loop, because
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


def node_name_of(args: Sequence[str] | None, default: str) -> str:
    """The node name a command line gives (``-r __node:=NAME``, as aec-launch starts nodes),
    else ``default``; for messages printed before the node exists."""
    for arg in sys.argv if args is None else args:
        if arg.startswith(("__node:=", "__name:=")):
            return arg.split(":=", 1)[1]
    return default


def refuse_start(name: str, err: BaseException) -> SystemExit:
    """Print the one line saying why node ``name`` does not start; the exit to raise
    (:data:`~aec_wire.exit_status.BAD_PARAMETERS`)."""
    reason = " ".join(str(err).split())  # one line, whatever rclpy put in its message
    print(f"{name}: invalid parameters, not starting: {reason}", file=sys.stderr, flush=True)
    return SystemExit(BAD_PARAMETERS)


def spin_node(factory: Callable[[], Node], args: list[str] | None = None) -> None:
    """The standard node ``main``: init, spin until Ctrl-C/SIGTERM, destroy, shut down.

    A node that refuses its parameters (:data:`START_ERRORS`, or parameters it never declared)
    prints one line on stderr and the process exits with status 2.
    """
    stop = init_stoppable(args)
    node = None
    try:
        try:
            node = factory()
            check_overrides(node)
        except START_ERRORS as err:
            raise refuse_start(node_name_of(args, getattr(factory, "__name__", "node")), err) from None
        spin_events(node, stop=stop)
    except ExternalShutdownException:
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
