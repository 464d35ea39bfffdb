"""``aec-launch``: start a node graph described by a ROS 2 launch file, as processes or composed.

ros2 launch is not available as a wheel, so this is the project's launcher. It reads the same
YAML launch files ``ros2 launch`` does (``ros_ws/src/aec_nodes/launch/*.launch.yaml``; the
subset it understands is listed in :mod:`aec_nodes.launch_file`)::

    aec-launch ros_ws/src/aec_nodes/launch/train_head.launch.yaml seed:=3 record:=false
    aec-launch aec_nodes train_head.launch.yaml            # package + file, as ros2 launch takes
    aec-launch ... --show-args                             # the declared launch arguments

Parameters of a node = what its launch-file ``param`` entries give (its section of the params
file, then the inline values), updated by ``--set node.param=value`` and ``--initial-state``.
It also starts a resolved graph document (``aec_nodes.graph_spec.graph_document``: every node's
``module``, ``class``, ``params``, ``composable``, ``remaps`` inline), the form it hands to the
composed process.

Namespace: every node starts with ``--ros-args -r __ns:=<namespace>`` (the composed process
too), so its relative topic names (all of the graph's but ``/clock`` and ``/tf``) resolve under
it: ``--namespace /a`` (or the launch files' ``namespace:=/a``) gives ``/a/head/joint_states`` and
``/a/aec/reward``, and two graphs in ``/a`` and ``/b`` share a ROS domain without seeing each
other's topics. The parameter sections the launcher writes are keyed by the nodes' fully
qualified names (``/a/encoder``). A node's ``remap`` entries become ``-r from:=to``; with
``--composed`` such a node runs as a process of its own (the composed executor has no per-node
remapping).

Behaviour: every child runs in its own process group with ``ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST`` and one BLAS thread unless the caller set them (ROS_DOMAIN_ID is inherited); each
child's output lines are prefixed ``[node]``; Ctrl-C/SIGTERM stops all groups (SIGINT, then SIGTERM, then SIGKILL); when
any child exits the rest are stopped and the launcher exits with status 0 if that child ended
with 0, 2 if it refused its parameters, 3 if it was the recorder on a full disk (both with the
child's reason as one ``aec-launch: error:`` line on stderr; :mod:`aec_wire.exit_status`), else
1. Bad ``--set`` items (unknown node, value that is not YAML) are refused before anything
starts, exit status 2. ``--resume RUN_DIR`` starts every node with state (those with a
``checkpoint_every_frames`` parameter) from the newest complete checkpoint set in
``RUN_DIR/checkpoints`` (or ``RUN_DIR``), at its frame, and a recorder with a fixed ``output``
writes ``<output>-resume<k>`` beside the old bag; ``--respawn N`` does the same, up to N times,
when a node dies (each resume is a line of ``resume_log.jsonl`` in the checkpoint folder; no
complete set: exit status 2 at start, 1 at a death). Children also get SIGTERM if the launcher itself dies (``PR_SET_PDEATHSIG``), so no
orphans are left even after ``kill -9`` of the launcher.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from aec_nodes.graph_spec import (
    GraphError,
    GraphSpec,
    NodeSpec,
    append_resume_log,
    apply_initial_state,
    apply_overrides,
    checkpoint_folder,
    graph_document,
    in_namespace,
    load_graph,
    resume_graph,
    ros_params_document,
    run_checkpoints,
    with_checkpoint_dir,
)
from aec_wire.exit_status import BAD_PARAMETERS, DISK_FULL, launcher_status

__all__ = ["child_env", "descendants", "die_with_parent", "main", "run_graph"]

_STOP_TIMEOUTS_S = (8.0, 3.0)  # after SIGINT, after SIGTERM; then SIGKILL
_PR_SET_PDEATHSIG = 1


_BLAS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def child_env() -> dict[str, str]:
    """The children's environment: the caller's, plus localhost discovery and one BLAS thread
    per process (unless set): a graph is several busy processes, and a BLAS pool in each
    oversubscribes the cores (docs/performance.md, "What sets the speed")."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    for var in _BLAS_THREADS:
        env.setdefault(var, "1")
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


def die_with_parent() -> None:
    """``preexec_fn`` of a child: new process group, SIGTERM when its parent dies (no orphans
    even if the parent is SIGKILLed; the child then stops as on Ctrl-C)."""
    os.setpgid(0, 0)
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:  # not glibc/Linux: process groups still give a clean stop on Ctrl-C
        pass


def descendants(pid: int) -> list[int]:
    """Pids of every live process below ``pid`` (the launcher's node processes)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        kids = children.get(todo.pop(), [])
        out += kids
        todo += kids
    return out


class _Child:
    """One started process, its output pump and its stop sequence."""

    def __init__(self, label: str, argv: list[str], env: dict[str, str], out_lock: threading.Lock):
        self.label = label
        self.proc = subprocess.Popen(
            argv,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            env=env,
            preexec_fn=die_with_parent,
        )
        self.last_line = ""  # the child's last line of output (a refusing node's reason)
        self._pump = threading.Thread(target=self._copy_output, args=(out_lock,), daemon=True)
        self._pump.start()

    def _copy_output(self, out_lock: threading.Lock) -> None:
        assert self.proc.stdout is not None
        for raw in iter(self.proc.stdout.readline, b""):
            line = raw.decode(errors="replace").rstrip("\n")
            if line.strip():
                self.last_line = line
            with out_lock:
                sys.stdout.write(f"[{self.label}] {line}\n")
                sys.stdout.flush()

    def signal_group(self, sig: int) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass

    def finish(self) -> None:
        self._pump.join(timeout=2.0)


def _stop_all(children: Sequence[_Child], log) -> None:
    """SIGINT every live group, escalate to SIGTERM and SIGKILL on timeouts, reap everything."""
    for sig, timeout in ((signal.SIGINT, _STOP_TIMEOUTS_S[0]), (signal.SIGTERM, _STOP_TIMEOUTS_S[1])):
        live = [c for c in children if c.proc.poll() is None]
        for child in live:
            child.signal_group(sig)
        deadline = time.monotonic() + timeout
        while live and time.monotonic() < deadline:
            time.sleep(0.05)
            live = [c for c in live if c.proc.poll() is None]
        if not live:
            break
        log(f"{', '.join(c.label for c in live)} ignored {signal.Signals(sig).name}; escalating")
    for child in children:
        if child.proc.poll() is None:
            child.signal_group(signal.SIGKILL)
            child.proc.wait()
        else:
            child.signal_group(signal.SIGKILL)  # grandchildren left in the group, if any
        child.finish()


def _namespace_args(namespace: str) -> list[str]:
    return [] if namespace == "/" else ["-r", f"__ns:={namespace}"]


def _node_argv(spec: NodeSpec, params_file: Path, namespace: str = "/") -> list[str]:
    remaps = [arg for old, new in spec.remaps for arg in ("-r", f"{old}:={new}")]
    return [
        sys.executable, "-m", spec.module,
        "--ros-args", "-r", f"__node:={spec.name}", *_namespace_args(namespace), *remaps,
        "--params-file", str(params_file),
    ]  # fmt: skip


def _run_once(graph: GraphSpec, composed: bool, stop_requested: list[bool], log,
              out_lock: threading.Lock) -> tuple[int, str | None]:  # fmt: skip
    """Start ``graph``, wait until a node exits or a stop is requested, stop everything.
    Returns the exit status and the label of the child that died (None: stopped on request,
    finished with 0, or refused / out of disk)."""
    children: list[_Child] = []
    env = child_env()
    died = None
    with tempfile.TemporaryDirectory(prefix=f"aec-launch-{graph.name}-") as tmp:
        params_file = Path(tmp) / "params.yaml"
        params_file.write_text(yaml.safe_dump(ros_params_document(graph.nodes, graph.namespace)))
        try:
            in_one = [s for s in graph.nodes if s.composable and not s.remaps] if composed else []
            if in_one:
                separate = [s for s in graph.nodes if s not in in_one]
                graph_file = Path(tmp) / "graph.yaml"
                graph_file.write_text(yaml.safe_dump(graph_document(graph, in_one), sort_keys=False))
                argv = [
                    sys.executable, "-m", "aec_nodes.nodes.composed", str(graph_file),
                    "--ros-args", *_namespace_args(graph.namespace),
                    "--params-file", str(params_file),
                ]  # fmt: skip
                children.append(_Child("composed", argv, env, out_lock))
            else:
                separate = list(graph.nodes)
            for spec in separate:
                children.append(_Child(spec.name, _node_argv(spec, params_file, graph.namespace),
                                       env, out_lock))  # fmt: skip
            where = f" in namespace {graph.namespace}" if graph.namespace != "/" else ""
            log(f"graph {graph.name!r}{where}: started {', '.join(c.label for c in children)}")
            status = 0
            while not stop_requested[0]:
                ended = [c for c in children if c.proc.poll() is not None]
                if ended:
                    code = ended[0].proc.returncode
                    status = launcher_status(code)
                    if status in (BAD_PARAMETERS, DISK_FULL):
                        ended[0].finish()  # its last line read: the reason, printed below
                        why = "did not start" if status == BAD_PARAMETERS else "stopped"
                        reason = f"{ended[0].label} {why} (exit status {code}): {ended[0].last_line}"
                        log(f"{reason}; stopping the graph")
                        with out_lock:
                            print(f"aec-launch: error: {reason}", file=sys.stderr, flush=True)
                    elif code != 0:
                        log(f"{ended[0].label} died (exit status {code}); stopping the graph")
                        died = f"{ended[0].label} (exit status {code})"
                    else:
                        log(f"{ended[0].label} finished; stopping the graph")
                    break
                time.sleep(0.05)
            else:
                log("stop requested; stopping the graph")
            _stop_all(children, log)
        finally:
            if any(c.proc.poll() is None for c in children):
                _stop_all(children, log)
    return status, died


def run_graph(graph: GraphSpec, *, composed: bool = False, respawn: int = 0,
              base: GraphSpec | None = None) -> int:  # fmt: skip
    """Start ``graph``, block until a node exits or SIGINT/SIGTERM, stop everything.

    With ``respawn`` N > 0, a node that dies (not one that refuses its parameters or stops on
    a full disk) stops the graph, which then starts again from the newest complete checkpoint
    set of ``base`` (default ``graph``; :func:`aec_nodes.graph_spec.resume_graph`), at most N
    times; each restart is a line of the checkpoint folder's ``resume_log.jsonl``.

    Returns
    -------
    int
        0 when stopped on request or when the first node to end exited with status 0;
        2 when a node refused its parameters, 3 when the recorder stopped on a full disk
        (:mod:`aec_wire.exit_status`; the reason is one ``aec-launch: error:`` line on stderr);
        1 when a node died otherwise (another status, or killed by a signal) and no respawn
        was left.
    """
    out_lock = threading.Lock()

    def log(text: str) -> None:
        with out_lock:
            sys.stdout.write(f"[launch] {text}\n")
            sys.stdout.flush()

    # A plain flag, not a threading.Event: Event.set takes a lock, and a second signal arriving
    # while the first handler holds it (SIGTERM from the parent's death beside a Ctrl-C, say)
    # ran the handler again inside it and deadlocked the launcher with its nodes still running.
    stop_requested = [False]

    def on_signal(signum: int, _frame: Any) -> None:
        stop_requested[0] = True

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    base = graph if base is None else base
    restarts = 0
    try:
        while True:
            status, died = _run_once(graph, composed, stop_requested, log, out_lock)
            if died is None or restarts >= respawn or stop_requested[0]:
                break
            restarts += 1
            try:
                resume = resume_graph(base, option="--respawn")
            except GraphError as exc:
                log(f"cannot respawn: {exc}")
                break
            reason = f"respawn {restarts} of {respawn}: {died} died"
            append_resume_log(checkpoint_folder(base), resume, reason)
            graph = resume.graph
            log(f"{reason}; resuming from frame {resume.checkpoint.frames}"
                + (f", bag {resume.bag}" if resume.bag else ""))  # fmt: skip
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    log(f"all nodes stopped (exit status {status})" + (f"; {restarts} restart(s)" if respawn else ""))
    return status


def _launch_target(graph: str, arguments: list[str]) -> tuple[Path, dict[str, str]]:
    """The launch file and ``name:=value`` arguments of the command line: ``FILE [args]`` or,
    as ros2 launch takes them, ``PACKAGE FILE [args]`` (the file in the package's launch/)."""
    from aec_nodes.launch_file import find_package_share

    path = Path(graph)
    if arguments and ":=" not in arguments[0] and not path.is_file():
        path = find_package_share(graph) / "launch" / arguments[0]
        arguments = arguments[1:]
    pairs = {}
    for item in arguments:
        name, sep, value = item.partition(":=")
        if not sep or not name:
            raise GraphError(f"expected a launch argument name:=value, got {item!r}")
        pairs[name] = value
    return path, pairs


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point ``aec-launch``."""
    from aec_nodes.launch_file import is_launch_file, launch_arguments

    parser = argparse.ArgumentParser(prog="aec-launch", description=__doc__.split("\n\n")[0])
    parser.add_argument("graph", help="launch file (ros_ws/src/aec_nodes/launch/*.launch.yaml) "
                        "or a package whose launch/ holds the next argument")  # fmt: skip
    parser.add_argument("arguments", nargs="*", metavar="NAME:=VALUE",
                        help="launch arguments (after the file name of PACKAGE FILE)")  # fmt: skip
    parser.add_argument("--composed", action="store_true", help="all nodes on one executor")
    parser.add_argument("-s", "--show-args", action="store_true",
                        help="list the launch file's arguments and exit")  # fmt: skip
    parser.add_argument(
        "--namespace", metavar="NS",
        help="ROS namespace of every node, e.g. /robot1 (default: the launch file's, else /)",
    )  # fmt: skip
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="NODE.PARAM=VALUE",
        help="override a node parameter (value parsed as YAML); repeatable",
    )  # fmt: skip
    start = parser.add_mutually_exclusive_group()
    start.add_argument(
        "--initial-state", type=Path, metavar="DIR",
        help="start learners from their newest <node>_<frame>.npz in DIR",
    )  # fmt: skip
    start.add_argument(
        "--resume", type=Path, metavar="RUN_DIR",
        help="continue the run whose checkpoints are in RUN_DIR/checkpoints (or RUN_DIR): every "
             "node with state from the newest complete set, at its frame; a recorder with a "
             "fixed output writes <output>-resume<k>",
    )  # fmt: skip
    parser.add_argument(
        "--respawn", type=int, default=0, metavar="N",
        help="when a node dies, stop the graph and resume it from the newest complete "
             "checkpoint set, at most N times (default 0)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.respawn < 0:
        parser.error(f"--respawn: expected N >= 0, got {args.respawn}")
    try:
        path, launch_args = _launch_target(args.graph, args.arguments)
        if args.show_args:
            if not is_launch_file(path):
                raise GraphError(f"--show-args: expected a *.launch.yaml file, got {path}")
            for arg in launch_arguments(path, launch_args):
                choices = f" (one of {', '.join(arg.choices)})" if arg.choices else ""
                print(f"    '{arg.name}':\n        {arg.description}{choices}\n"
                      f"        (default: '{arg.default}')")  # fmt: skip
            return 0
        graph = apply_overrides(load_graph(path, launch_args), args.overrides)
        if args.namespace is not None:
            graph = in_namespace(graph, args.namespace)
        if args.initial_state is not None:
            graph = apply_initial_state(graph, args.initial_state)
        base, first = graph, graph
        if args.resume is not None:
            if not args.resume.is_dir():
                raise GraphError(f"--resume: expected a run folder, got {args.resume}")
            base = with_checkpoint_dir(graph, run_checkpoints(args.resume))
            resume = resume_graph(base)
            first = resume.graph
        if args.respawn:
            checkpoint_folder(base, option="--respawn")  # refused now, not at the first death
    except GraphError as exc:
        print(f"aec-launch: error: {exc}", file=sys.stderr)  # one line, as the other CLIs
        return BAD_PARAMETERS
    if args.resume is not None:
        append_resume_log(checkpoint_folder(base), resume, "--resume")
        print(f"[launch] resuming from frame {resume.checkpoint.frames} of {args.resume}"
              + (f", bag {resume.bag}" if resume.bag else ""), flush=True)  # fmt: skip
    respawn = {"respawn": args.respawn, "base": base} if args.respawn else {}
    return run_graph(first, composed=args.composed, **respawn)


if __name__ == "__main__":
    sys.exit(main())
