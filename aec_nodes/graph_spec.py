"""Graphs: the nodes a launch starts, parameter overrides, the documents the launcher writes.

A graph is described by a ROS 2 launch file in YAML (``ros_ws/src/aec_nodes/launch/
*.launch.yaml``, read by :mod:`aec_nodes.launch_file`); :func:`load_graph` also reads the
resolved graph document :func:`graph_document` writes (every node's module, class and
parameters inline), which the launcher hands to the composed process. No processes and no rclpy:
the launcher (:mod:`aec_nodes.tools.launch`) and the composed entry point
(:mod:`aec_nodes.nodes.composed`) both read graphs through it.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import re
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from aec_nodes.checkpoints import Checkpoint, merged_parts, newest_checkpoint, newest_complete_set
from aec_wire.topics import check_namespace

__all__ = [
    "RESUME_LOG",
    "GraphError",
    "GraphSpec",
    "NodeSpec",
    "Resume",
    "append_resume_log",
    "apply_initial_state",
    "apply_overrides",
    "checkpoint_folder",
    "graph_document",
    "in_namespace",
    "load_graph",
    "read_params_file",
    "read_resume_log",
    "resume_graph",
    "ros_params_document",
    "run_checkpoints",
    "saving_nodes",
    "with_checkpoint_dir",
    "with_params",
]

RECORDER_MODULE = "aec_nodes.tools.recorder"
RESUME_LOG = "resume_log.jsonl"  # in the checkpoint folder: one JSON line per resume


class GraphError(ValueError):
    """A graph description or a command-line override is malformed."""


@dataclass(frozen=True)
class NodeSpec:
    """One node of a graph: how to start it and with which ROS parameters."""

    name: str
    module: str
    cls: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    composable: bool = True
    remaps: tuple[tuple[str, str], ...] = ()  # (from, to) name remappings, ``-r from:=to``


@dataclass(frozen=True)
class GraphSpec:
    """A whole graph: its name, its nodes in start order and the ROS namespace they all run
    in (``/``: the root, where the topics are ``/head/...``; ``/a``: ``/a/head/...``)."""

    name: str
    nodes: tuple[NodeSpec, ...]
    namespace: str = "/"

    def node(self, name: str) -> NodeSpec:
        """Return the node called ``name`` or raise GraphError naming the known nodes."""
        for spec in self.nodes:
            if spec.name == name:
                return spec
        msg = f"expected a node of graph {self.name!r} ({', '.join(self.names)}), got {name!r}"
        raise GraphError(msg)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(spec.name for spec in self.nodes)


def _node_key(key: str) -> str:
    """The node name a params-file section is for: ``node``, ``/node`` or ``/**/node`` (the
    wildcard form, which matches the node in any namespace, as ros2 launch needs)."""
    for prefix in ("/**/", "/"):
        if key.startswith(prefix):
            return key[len(prefix):]
    return key


def read_params_file(path: Path) -> dict[str, dict[str, Any]]:
    """``{node: {param: value}}`` of a ROS 2 params file (``node: {ros__parameters: ...}``,
    the key also ``/**/node``; ``/**`` sections come out under ``**``)."""
    if not path.is_file():
        raise GraphError(f"params_file {path} does not exist")
    with path.open() as fh:
        doc = yaml.safe_load(fh) or {}
    out = {}
    for node, section in doc.items():
        if not isinstance(section, Mapping) or not isinstance(
            section.get("ros__parameters"), Mapping
        ):
            msg = f"{path}: expected '{node}: {{ros__parameters: {{...}}}}', got {section!r}"
            raise GraphError(msg)
        out[_node_key(str(node))] = dict(section["ros__parameters"])
    return out


def _parse_graph(doc: Any, source: str) -> GraphSpec:
    if not isinstance(doc, Mapping) or not isinstance(doc.get("nodes"), Mapping):
        msg = f"{source}: expected a mapping with a 'nodes' mapping, got {type(doc).__name__}"
        raise GraphError(msg)
    from_file = {}
    if doc.get("params_file"):
        from_file = read_params_file(Path(source).parent / doc["params_file"])
    nodes = []
    for name, entry in doc["nodes"].items():
        if not isinstance(entry, Mapping) or not isinstance(entry.get("module"), str):
            msg = f"{source}: node {name!r}: expected a mapping with a 'module' string"
            raise GraphError(msg)
        unknown = set(entry) - {"module", "class", "params", "composable", "remaps"}
        if unknown:
            msg = f"{source}: node {name!r}: unknown keys {sorted(unknown)}"
            raise GraphError(msg)
        params = entry.get("params") or {}
        if not isinstance(params, Mapping):
            msg = f"{source}: node {name!r}: expected 'params' to be a mapping, got {params!r}"
            raise GraphError(msg)
        params = {**from_file.get(str(name), {}), **params}
        nodes.append(
            NodeSpec(
                name=str(name),
                module=entry["module"],
                cls=entry.get("class"),
                params=dict(params),
                composable=bool(entry.get("composable", True)),
                remaps=tuple((str(a), str(b)) for a, b in entry.get("remaps") or ()),
            )
        )
    if not nodes:
        raise GraphError(f"{source}: expected at least one node, got none")
    graph = GraphSpec(name=str(doc.get("graph", Path(source).stem)), nodes=tuple(nodes))
    return in_namespace(graph, doc.get("namespace") or "/", source=source)


def in_namespace(graph: GraphSpec, namespace: str, *, source: str = "--namespace") -> GraphSpec:
    """``graph`` with all its nodes in ``namespace`` (absolute: ``/``, ``/robot1``)."""
    try:
        check_namespace(namespace)
    except ValueError as err:
        raise GraphError(f"{source}: {err}") from None
    return dataclasses.replace(graph, namespace=namespace)


def load_graph(
    path: str | os.PathLike[str], arguments: Mapping[str, str] | None = None
) -> GraphSpec:
    """Read a graph from a launch file (``*.launch.yaml``, with ``name:=value`` ``arguments``)
    or from a resolved graph document (see the module docstring)."""
    from aec_nodes.launch_file import is_launch_file, load_launch_file  # it imports this module

    path = Path(path)
    if not path.is_file():
        raise GraphError(f"graph file {path} does not exist")
    if is_launch_file(path):
        return load_launch_file(path, arguments)
    if arguments:
        msg = f"{path}: launch arguments ({', '.join(arguments)}:=...) need a *.launch.yaml file"
        raise GraphError(msg)
    with path.open() as fh:
        return _parse_graph(yaml.safe_load(fh), str(path))


def with_params(graph: GraphSpec, values: Mapping[str, Mapping[str, Any]]) -> GraphSpec:
    """A copy of ``graph`` with ``{node: {param: value}}`` set (values taken as they are)."""
    for name in values:
        graph.node(name)  # raises with the known names
    return dataclasses.replace(graph, nodes=tuple(
        dataclasses.replace(s, params={**copy.deepcopy(s.params), **values.get(s.name, {})})
        for s in graph.nodes
    ))  # fmt: skip


def apply_overrides(graph: GraphSpec, overrides: Sequence[str]) -> GraphSpec:
    """Return a copy of ``graph`` with ``node.param=value`` overrides (value parsed as YAML)."""
    nodes: dict[str, dict[str, Any]] = {spec.name: {} for spec in graph.nodes}
    for item in overrides:
        # parameter names may hold dots and slashes: qos_overrides./head/command.publisher.depth
        match = re.fullmatch(r"([A-Za-z_][\w]*)\.([A-Za-z_][\w./]*)=(.*)", item)
        if match is None:
            raise GraphError(f"expected --set node.param=value, got {item!r}")
        node, param, raw = match.groups()
        graph.node(node)  # raises with the known names
        try:
            nodes[node][param] = yaml.safe_load(raw) if raw != "" else ""
        except yaml.YAMLError as err:
            problem = getattr(err, "problem", None) or str(err).splitlines()[0]
            raise GraphError(f"--set {item!r}: the value is not YAML ({problem})") from None
    return with_params(graph, nodes)


def apply_initial_state(graph: GraphSpec, state_dir: str | os.PathLike[str]) -> GraphSpec:
    """Point each learner's ``initial_state`` at its newest ``<node>_<frame>.npz`` in
    ``state_dir``: a new run from learned weights. Only files that hold learned parts (an
    ``encoder`` or ``policy``) count, so the head and the saccade scheduler start afresh (a
    run continued where it stopped is ``--resume``, from one complete checkpoint set).

    Nodes without a checkpoint in the folder are left alone; a folder holding no checkpoint for
    any learner of the graph is an error (almost certainly the wrong folder).
    """
    state_dir = Path(state_dir)
    if not state_dir.is_dir():
        raise GraphError(f"--initial-state: expected a folder of checkpoints, got {state_dir}")
    overrides = []
    for spec in graph.nodes:
        found = newest_checkpoint(state_dir, spec.name, suffixes=(".npz",))
        if found is not None and _holds_learned_parts(found):
            overrides.append(f"{spec.name}.initial_state={found.resolve()}")
    if not overrides:
        msg = f"--initial-state: no <node>_<frame>.npz for nodes {graph.names} in {state_dir}"
        raise GraphError(msg)
    return apply_overrides(graph, overrides)


def _holds_learned_parts(path: Path) -> bool:
    """Whether the state file ``path`` holds an ``encoder`` or ``policy`` part; a file that
    does not load is passed on (the node then refuses it with its reason)."""
    try:
        return bool(merged_parts([path]))
    except Exception:  # noqa: BLE001 (any failure to read: the node's to report)
        return True


def saving_nodes(graph: GraphSpec) -> tuple[str, ...]:
    """The nodes whose state a resumed run needs: those with a ``checkpoint_every_frames``
    parameter (the params file gives it to every node with state: the head, the learners and
    the saccade scheduler)."""
    return tuple(s.name for s in graph.nodes if "checkpoint_every_frames" in s.params)


def checkpoint_folder(graph: GraphSpec, *, option: str = "--resume") -> Path:
    """The one folder every saving node of ``graph`` checkpoints into periodically; GraphError
    (naming ``option``) if a saving node does not, or they use different folders."""
    nodes = saving_nodes(graph)
    if not nodes:
        raise GraphError(f"{option}: graph {graph.name!r} has no node that saves its state")
    params = {n: graph.node(n).params for n in nodes}
    off = [n for n in nodes if not int(params[n]["checkpoint_every_frames"] or 0) > 0]
    if off:
        msg = (f"{option}: {', '.join(off)} save no checkpoints (set NODE.checkpoint_every_frames "
               "> 0 for every node with state, at the same frames)")  # fmt: skip
        raise GraphError(msg)
    folders = sorted({str(params[n].get("checkpoint_dir") or "") for n in nodes})
    if len(folders) != 1 or not folders[0]:
        msg = f"{option}: expected one checkpoint_dir for {', '.join(nodes)}, got {folders}"
        raise GraphError(msg)
    return Path(folders[0])


def with_checkpoint_dir(graph: GraphSpec, folder: Path) -> GraphSpec:
    """``graph`` with every saving node's ``checkpoint_dir`` set to ``folder``."""
    return with_params(graph, {n: {"checkpoint_dir": str(folder)} for n in saving_nodes(graph)})


def run_checkpoints(run_dir: str | os.PathLike[str]) -> Path:
    """The checkpoint folder of a run folder: ``RUN_DIR/checkpoints`` (the main job's layout)
    if there is one, else ``RUN_DIR`` itself."""
    run_dir = Path(run_dir)
    return run_dir / "checkpoints" if (run_dir / "checkpoints").is_dir() else run_dir


@dataclass(frozen=True)
class Resume:
    """A graph restarted from a checkpoint set: every saving node at ``checkpoint.frames``."""

    graph: GraphSpec
    checkpoint: Checkpoint
    bag: str | None  # the recorder's new bag folder (None: no recorder with a fixed output)


def _next_bag(output: str) -> str:
    """``<output>-resume<k>``, the first k >= 1 that does not exist: beside the old bag."""
    output, k = output.rstrip("/") or output, 1
    while Path(f"{output}-resume{k}").exists():
        k += 1
    return f"{output}-resume{k}"


def resume_graph(graph: GraphSpec, *, option: str = "--resume") -> Resume:
    """``graph`` restarted from the newest complete checkpoint set of its saving nodes
    (:func:`aec_nodes.checkpoints.newest_complete_set`): each node's ``initial_state`` is its
    file of that set, and a recorder with a fixed ``output`` writes a new bag beside it.

    Raises GraphError (naming ``option``) when there is no complete set.
    """
    folder = checkpoint_folder(graph, option=option)
    nodes = saving_nodes(graph)
    found = newest_complete_set(folder, nodes) if folder.is_dir() else None
    if found is None:
        msg = f"{option}: no complete checkpoint set of {', '.join(nodes)} in {folder}"
        raise GraphError(msg)
    values: dict[str, dict[str, Any]] = {
        n: {"initial_state": str(p.resolve())} for n, p in zip(nodes, found.files)
    }
    bag = None
    for spec in graph.nodes:
        if spec.module == RECORDER_MODULE and spec.params.get("output"):
            bag = _next_bag(str(spec.params["output"]))
            values[spec.name] = {"output": bag}
    return Resume(with_params(graph, values), found, bag)


def append_resume_log(folder: Path, resume: Resume, reason: str) -> dict[str, Any]:
    """Add a line to ``<folder>/resume_log.jsonl`` (the checkpoint folder): when, from which
    frame and files, into which bag, and why; returns the entry."""
    entry = {
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "frames": resume.checkpoint.frames,
        "files": [p.name for p in resume.checkpoint.files],
        "bag": resume.bag,
        "reason": reason,
    }
    with (Path(folder) / RESUME_LOG).open("a") as fh:
        fh.write(json.dumps(entry) + "\n")
        fh.flush()
        os.fsync(fh.fileno())
    return entry


def read_resume_log(folder: Path) -> list[dict[str, Any]]:
    """The entries of ``<folder>/resume_log.jsonl`` (none: the run never resumed)."""
    path = Path(folder) / RESUME_LOG
    if not path.is_file():
        return []
    entries = []
    for line in path.read_text().splitlines():
        try:
            entries.append(json.loads(line))
        except json.JSONDecodeError:
            continue  # blank, or a line cut by a kill while it was appended
    return entries


def ros_params_document(nodes: Sequence[NodeSpec], namespace: str = "/") -> dict[str, Any]:
    """The ROS 2 ``--params-file`` document for ``nodes`` in ``namespace``; sim time unless a
    node's params set ``use_sim_time`` (the training graph's: only the recorder reads a clock).

    Sections are keyed by the node name in the root namespace and by the fully qualified name
    (``/a/encoder``) in another: a bare ``encoder`` section only matches ``/encoder``."""
    prefix = "" if check_namespace(namespace) == "/" else namespace + "/"
    return {
        prefix + spec.name: {"ros__parameters": {"use_sim_time": True, **spec.params}}
        for spec in nodes
    }


def graph_document(graph: GraphSpec, nodes: Sequence[NodeSpec] | None = None) -> dict[str, Any]:
    """The YAML document of ``graph`` (or of its ``nodes`` only), parameters inline."""
    nodes = graph.nodes if nodes is None else nodes
    return {
        "graph": graph.name,
        **({"namespace": graph.namespace} if graph.namespace != "/" else {}),
        "nodes": {
            s.name: {"module": s.module, "class": s.cls, "params": s.params,
                     "composable": s.composable,
                     **({"remaps": [list(r) for r in s.remaps]} if s.remaps else {})}
            for s in nodes
        },
    }
