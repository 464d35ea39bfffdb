"""Shared by the tests: a launcher run of the training graph (test_graph, test_replay), and
in-process nodes on one context that are destroyed whatever happens (test_js_clients, test_tf).

Not a test module: pytest collects nothing here, and test modules import it instead of each other.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import yaml

from aec_nodes.graph_spec import apply_overrides, graph_document, load_graph

__all__ = ["FPF", "FRAMES", "PER_SCENE", "ROOT", "GraphRun", "NodeGroup", "assert_nothing_left",
           "children", "kill", "node_group"]  # fmt: skip

ROOT = Path(__file__).resolve().parents[1]
FRAMES = 120
FPF, PER_SCENE = 10, 4  # saccades every 10 frames, a new scene every 40


def children(tag: str) -> list[int]:
    """Pids of live processes whose command line mentions ``tag`` (the launcher's temp dir)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
                state = next(
                    line for line in (entry / "status").read_text().splitlines()
                    if line.startswith("State:")
                )  # fmt: skip
            except (OSError, StopIteration):
                continue
            if tag in cmdline and "Z (zombie)" not in state:
                pids.append(int(entry.name))
    return pids


def kill(pid: int) -> None:
    """SIGKILL ``pid`` if it is still there."""
    try:
        psutil.Process(pid).kill()
    except psutil.Error:
        pass


def assert_nothing_left(tag: str, seen: set[int], parent: str = "the launcher") -> None:
    """Fail (after killing them) if a process of ``seen`` (the pids watched below ``parent``)
    or one whose command line mentions ``tag`` (its temporary folder) still runs."""
    alive = []
    for pid in seen:
        try:
            p = psutil.Process(pid)
            if p.status() != psutil.STATUS_ZOMBIE:
                alive.append((pid, " ".join(p.cmdline())))
        except psutil.NoSuchProcess:
            pass
    left = children(tag)
    for pid in [p for p, _ in alive] + left:  # clean up before failing
        kill(pid)
    assert not alive, f"children of {parent} still running: {alive}"
    assert not left, f"processes started from {parent}'s folder still running: {left}"


class GraphRun:
    """One launcher process on a graph written to ``tmp``; ``tag`` finds its children."""

    def __init__(self, tmp: Path, seed: int = 0, *extra: str, composed: bool = False,
                 namespace: str | None = None, launcher_args: tuple[str, ...] = ()) -> None:
        self.tmp = tmp
        self.bag = tmp / "bag"
        self.ckpt = tmp / "ckpt"
        self.tag = f"aec-launch-g{uuid.uuid4().hex[:10]}-"
        graph = load_graph(ROOT / "ros_ws" / "graphs" / "train_head.yaml")
        graph = apply_overrides(graph, [
            f"recorder.output={self.bag}", "sim_head.stall_timeout=1.0",
            f"saccade_scheduler.fixations_per_scene={PER_SCENE}",
            *(f"{n}.seed={seed}" for n in ("sim_head", "encoder", "vergence_policy", "saccade_scheduler")),
            *(f"{n}.frames_per_fixation={FPF}" for n in ("sim_head", "encoder", "saliency", "vergence_policy", "saccade_scheduler")),
            *(f"{n}.checkpoint_dir={self.ckpt}" for n in ("encoder", "vergence_policy")),
            *(f"{n}.checkpoint_every_frames={FRAMES}" for n in ("encoder", "vergence_policy")),
            *extra,
        ])  # fmt: skip
        doc = graph_document(graph)
        doc["graph"] = self.tag[len("aec-launch-") : -1]
        path = tmp / "graph.yaml"
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        self.log = (tmp / "launch.log").open("w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "aec_nodes.tools.launch", str(path)]
            + (["--composed"] if composed else [])
            + (["--namespace", namespace] if namespace else []) + list(launcher_args),
            stdout=self.log, stderr=subprocess.STDOUT, cwd=ROOT,
        )  # fmt: skip

    def wait_checkpoints(self, frames: int, timeout: float = 120.0) -> None:
        want = [self.ckpt / f"{n}_{frames:08d}.npz" for n in ("encoder", "vergence_policy")]
        deadline = time.monotonic() + timeout
        while not all(p.exists() for p in want):
            assert self.proc.poll() is None, f"launcher ended early:\n{self.output()}"
            assert time.monotonic() < deadline, f"no checkpoint at {frames}:\n{self.output()}"
            time.sleep(0.1)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 60.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        code = self.proc.wait(timeout=timeout)
        self.log.close()
        return code

    def output(self) -> str:
        if not self.log.closed:
            self.log.flush()
        return (self.tmp / "launch.log").read_text()


class NodeGroup:
    """Nodes on one rclpy context and executor (see :func:`node_group`)."""

    def __init__(self, context: Any, executor: Any) -> None:
        self.context, self.executor = context, executor
        self._nodes: list[Any] = []

    def add(self, node: Any) -> Any:
        """Spin ``node`` with the group and destroy it at the end; returns it."""
        self._nodes.append(node)
        self.executor.add_node(node)
        return node

    def destroy(self, node: Any) -> None:
        """Destroy ``node`` now (a recorder: its bag is finished)."""
        self._nodes.remove(node)
        self.executor.remove_node(node)
        node.destroy_node()

    def destroy_all(self) -> None:
        errors = []
        for node in reversed(list(self._nodes)):
            try:
                self.destroy(node)
            except Exception as exc:  # noqa: BLE001 (destroy the others regardless, then raise)
                errors.append(exc)
        if errors:
            raise errors[0]


@contextlib.contextmanager
def node_group() -> Iterator[NodeGroup]:
    """A fresh rclpy context and single-threaded executor whose nodes (added with
    :meth:`NodeGroup.add` right after each is made) are all destroyed on the way out, even when
    the test fails half-way, so none lingers on the domain or leaves a bag open."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    context = Context()
    rclpy.init(context=context)
    group = NodeGroup(context, SingleThreadedExecutor(context=context))
    try:
        yield group
    finally:
        try:
            group.destroy_all()
        finally:
            group.executor.shutdown()
            rclpy.shutdown(context=context)


def node_js(packages: tuple[str, ...]) -> str:
    """The ``node`` executable, after checking that each of ``packages`` is installed in
    tests/js/node_modules (``bash scripts/setup.sh``); the test fails with what is missing."""
    import shutil

    import pytest

    node = shutil.which("node")
    if node is None:
        pytest.fail("node is not installed: the JavaScript client tests need Node.js (>= 18) on PATH")
    modules = Path(__file__).resolve().parent / "js" / "node_modules"
    missing = [p for p in packages if not (modules / p / "package.json").exists()]
    if missing:
        pytest.fail(f"{', '.join(missing)} missing in {modules}: run `bash scripts/setup.sh` "
                    "(or `npm ci --prefix tests/js`)")
    return node


def hash_tree(h: Any, tree: object) -> None:
    """Feed the keys, dtypes, shapes and bytes of a state tree (nested dicts of arrays) into
    the hash ``h`` (a ``hashlib`` object); the "config" entries (JSON text) are skipped."""
    if isinstance(tree, dict):
        for key in sorted(tree):
            if key == "config":  # JSON text of the configuration, not a learned number
                continue
            h.update(str(key).encode())
            hash_tree(h, tree[key])
    else:
        a = np.asarray(tree)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes() if a.dtype != object else str(a).encode())
