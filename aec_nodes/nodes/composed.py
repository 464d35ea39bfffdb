"""All nodes of a graph (head included) on one single-threaded executor in one process.

Composition in Python: the node objects are created in graph order and spun together,
so messages between them still go through the middleware and each node keeps its own parameters
(``--params-file`` sections are keyed by node name). The executor is rclpy's single-threaded
C++ ``EventsExecutor`` (Jazzy, experimental), faster than the Python
``SingleThreadedExecutor``, which rebuilds its wait set over every entity on each spin (figures
in docs/performance.md). A single
thread also keeps lock-step runs deterministic. Usage (normally through ``aec-launch --composed``)::

    python -m aec_nodes.nodes.composed <graph.yaml> --ros-args --params-file <params.yaml>

Nodes are destroyed in graph order on exit (the recorder's ``destroy_node`` closes its bag). Each
graph node needs ``class`` and a key equal to the node's own name, since the class names
itself and the file's parameter section is looked up by that name.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from aec_nodes.graph_spec import GraphError, GraphSpec, load_graph
from aec_wire.exit_status import BAD_PARAMETERS, DISK_FULL, NODE_DIED
from aec_wire.params import check_overrides
from aec_wire.spin import START_ERRORS, init_stoppable, refuse_start, spin_events

__all__ = ["build_nodes", "main"]


def build_nodes(graph: GraphSpec) -> list[Node]:
    """Instantiate every node of ``graph`` (rclpy must be initialised), in graph order.

    If any node fails to build, the nodes already built are destroyed before the error goes on
    (the recorder, built first, closes its bag: no file without footer, no ``.reserve`` left).
    A node refusing its parameters (:data:`~aec_wire.spin.START_ERRORS`) raises a ValueError
    whose message starts with that node's name.
    """
    nodes: list[Node] = []
    try:
        for spec in graph.nodes:
            if not spec.cls:
                msg = f"node {spec.name!r}: expected a 'class' to compose, got none"
                raise GraphError(msg)
            cls = getattr(importlib.import_module(spec.module), spec.cls)
            try:
                # the graph file's namespace (aec-launch also passes it as -r __ns:=, which wins)
                node = cls(**({"namespace": graph.namespace} if graph.namespace != "/" else {}))
            except START_ERRORS as err:
                raise ValueError(f"{spec.name}: {err}") from err
            nodes.append(node)  # destroyed below if it or a later node fails
            if node.get_name() != spec.name:
                msg = (
                    f"node {spec.name!r}: {spec.module}.{spec.cls} names itself "
                    f"{node.get_name()!r}; composed graphs must use the node's own name"
                )
                raise GraphError(msg)
            check_overrides(node)  # its message names the node already
    except BaseException:
        for made in nodes:
            made.destroy_node()
        raise
    return nodes


def main(args: Sequence[str] | None = None) -> int:
    """Entry point: ``python -m aec_nodes.nodes.composed graph.yaml [--ros-args ...]``."""
    argv = list(sys.argv if args is None else args)
    ros_args = rclpy.utilities.remove_ros_args(argv)
    if len(ros_args) != 2:
        print(f"usage: {ros_args[0]} <graph.yaml> [--ros-args ...]", file=sys.stderr)
        return BAD_PARAMETERS
    graph = load_graph(ros_args[1])
    stop = init_stoppable(argv)
    nodes: list[Node] = []
    try:
        try:
            nodes = build_nodes(graph)
        except START_ERRORS as err:
            # the graph names the process, the message the node (build_nodes)
            raise refuse_start(f"composed graph {graph.name!r}", err) from None
        spin_events(*nodes, stop=stop)
    except ExternalShutdownException:
        pass
    finally:
        for node in nodes:
            node.destroy_node()  # the recorder closes its bag here
        rclpy.try_shutdown()
    # A recorder whose disk filled up finished its bag and shut the context down (it says why
    # in ``storage_error``, a BagStorageError; the tools' recorder is not imported here).
    for node in nodes:
        err = getattr(node, "storage_error", None)
        if err is not None:
            print(f"recorder: error: {err}", file=sys.stderr, flush=True)
            return DISK_FULL if err.disk_full else NODE_DIED
    return 0


if __name__ == "__main__":
    sys.exit(main())
