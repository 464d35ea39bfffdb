"""Throughput of the whole training graph in lock-step, against the in-process driver.

``python -m aec_nodes.bench_graph [--frames 600] [--rounds 5] [--warmup 40] [--saccades lbaim] [--profile]``

Runs ``ros_ws/graphs/train_head.yaml`` without the recorder (the head renders with the fast
renderer, the four aec nodes learn) for ``warmup + frames`` frames, once as one process per node
and once composed on one executor, and times the same schedule with the in-process driver
(:class:`aec_nodes.training.Trainer`, same seed and scene); ``rounds`` times, interleaved. Prints
``name: value`` lines, medians over the rounds (the ratio: the median of each round's ratio)::

    graph_processes_fps: X      graph_composed_fps: Y      in_process_fps: Z
    composed_over_in_process: Y / Z

The graph is timed between two saccades by a monitor of ``/aec/fixation`` (one small message
per fixation, arrival times), so the observer adds next to nothing to what it measures; a
per-frame subscriber in another process did (every frame's reward also crossed processes).
Also printed: each mode's per-round values and each process's CPU milliseconds per frame
(``processes_cpu_ms_per_frame_<node>``, ``composed_cpu_ms_per_frame_composed``): on a shared machine wall-clock frames/s swing with the
load, CPU per frame much less, and it shows which process the critical path runs through.

``--profile`` also runs the composed graph inside this process under cProfile and prints where
the time goes (top functions by own time).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml
from geometry_msgs.msg import PointStamped

from aec_nodes.experiment import GRAPH, ROOT, FrameMonitor, default_ros_env
from aec_nodes.graph_spec import (
    GraphSpec,
    apply_overrides,
    graph_document,
    load_graph,
    ros_params_document,
)
from aec_nodes.tools.launch import child_env, descendants, die_with_parent
from aec_wire import topics

__all__ = ["benchmark_graph", "bench_graph", "bench_in_process", "profile_composed", "main"]


def benchmark_graph(saccades: str, seed: int) -> GraphSpec:
    """The training graph without the recorder, for ``saccades`` and ``seed``."""
    graph = load_graph(GRAPH)
    graph = GraphSpec(graph.name, tuple(n for n in graph.nodes if n.name != "recorder"))
    sets = [f"saliency.kind={saccades}", "sim_head.stall_timeout=1.0", "sim_head.start_after_node="]
    sets += [f"{n}.seed={seed}" for n in ("sim_head", "encoder", "vergence_policy", "saccade_scheduler")]
    return apply_overrides(graph, sets)


def _cpu_seconds(pids: Sequence[int]) -> dict[int, float]:
    """User + system CPU seconds of each process (0 once it is gone)."""
    tick = os.sysconf("SC_CLK_TCK")
    out = {}
    for pid in pids:
        try:
            fields = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()
            out[pid] = (int(fields[11]) + int(fields[12])) / tick
        except (OSError, IndexError, ValueError):
            out[pid] = 0.0
    return out


def _process_name(pid: int, graph: GraphSpec) -> str:
    """The graph node a launcher child runs (by its module on the command line), or 'composed'."""
    try:
        argv = (Path("/proc") / str(pid) / "cmdline").read_bytes().decode().split("\0")
    except OSError:
        return str(pid)
    for spec in graph.nodes:
        if spec.module in argv:
            return spec.name
    return "composed" if "aec_nodes.nodes.composed" in argv else Path(argv[0]).name


def _timed(monitor: FrameMonitor, warmup: int, frames: int, launcher: subprocess.Popen,
           timeout: float) -> tuple[float, dict[int, float]]:
    """Frames/s between the first saccade at or after frame ``warmup`` and the first at or
    after ``warmup + frames`` (the monitor's arrival times), and each launcher child's CPU
    milliseconds per frame over about the same window."""
    deadline = time.monotonic() + timeout
    cpu0 = None
    while monitor.frame < warmup + frames:
        monitor.spin_for(0.05)
        if cpu0 is None and monitor.frame >= warmup:
            pids = descendants(launcher.pid)
            cpu0, c0 = _cpu_seconds(pids), monitor.frame
        if launcher.poll() is not None or time.monotonic() > deadline:
            msg = f"the graph stopped or stalled at frame {monitor.frame}"
            raise RuntimeError(msg)
    cpu1, c1 = _cpu_seconds(pids), monitor.frame
    f0 = min(f for f in monitor.arrivals if f >= warmup)
    f1 = max(monitor.arrivals)
    fps = (f1 - f0) / (monitor.arrivals[f1] - monitor.arrivals[f0])
    return fps, {p: 1e3 * (cpu1[p] - cpu0[p]) / (c1 - c0) for p in pids}


def bench_graph(graph: GraphSpec, *, composed: bool, warmup: int, frames: int
                ) -> tuple[float, dict[str, float]]:
    """Lock-step frames/s of ``graph`` started by the launcher (processes or composed), and
    CPU milliseconds per frame of each process (by node name; "composed" for the one process)."""
    with tempfile.TemporaryDirectory(prefix="aec-bench-") as tmp:
        path = Path(tmp) / "graph.yaml"
        path.write_text(yaml.safe_dump(graph_document(graph), sort_keys=False))
        argv = [sys.executable, "-m", "aec_nodes.tools.launch", str(path)]
        log = (Path(tmp) / "launch.log").open("w")
        launcher = subprocess.Popen(argv + (["--composed"] if composed else []), stdout=log,
                                    stderr=subprocess.STDOUT, cwd=ROOT,
                                    preexec_fn=die_with_parent)  # fmt: skip
        monitor = FrameMonitor(topics.FIXATION, PointStamped)  # tiny, every 10 frames
        try:
            fps, cpu = _timed(monitor, warmup, frames, launcher, 300.0)
            named = {_process_name(pid, graph): ms for pid, ms in cpu.items()}
            return fps, {name: ms for name, ms in named.items() if ms > 0.05}
        except RuntimeError as exc:
            log.flush()
            raise RuntimeError(f"{exc}:\n{(Path(tmp) / 'launch.log').read_text()[-3000:]}") from None
        finally:
            monitor.close()
            launcher.terminate()
            launcher.wait(timeout=60)
            log.close()


def bench_in_process(saccades: str, seed: int, *, warmup: int, frames: int) -> float:
    """Frames/s of the in-process driver on the same schedule (no ROS)."""
    from aec_nodes.rigs import make_rig
    from aec_nodes.saccade_policy import SaccadeChooser
    from aec_nodes.training import Trainer, TrainingConfig, default_agent

    rig = make_rig("head", seed=seed)
    trainer = Trainer(
        rig, default_agent(seed), TrainingConfig(frames=warmup + frames, progress_every=0),
        saccades=SaccadeChooser.for_seed(saccades, seed, rig=rig), log=None,
    )  # fmt: skip
    for _ in range(warmup):
        trainer.frame_step()
    t0 = time.perf_counter()
    for _ in range(frames):
        trainer.frame_step()
    return frames / (time.perf_counter() - t0)


def profile_composed(graph: GraphSpec, *, warmup: int, frames: int, top: int = 25) -> str:
    """cProfile of the composed graph spun in this process; the report's text."""
    import rclpy
    from rclpy.experimental.events_executor import EventsExecutor

    from aec_nodes.nodes.composed import build_nodes

    with tempfile.TemporaryDirectory(prefix="aec-bench-") as tmp:
        params = Path(tmp) / "params.yaml"
        params.write_text(yaml.safe_dump(ros_params_document(graph.nodes)))
        rclpy.init(args=["bench", "--ros-args", "--params-file", str(params)])
        nodes = build_nodes(graph)
        executor = EventsExecutor()  # as aec_nodes.nodes.composed
        for node in nodes:
            executor.add_node(node)
        encoder = next(n for n in nodes if n.get_name() == "encoder")
        try:
            while encoder.checkpoints.frames < warmup:
                executor.spin_once(timeout_sec=0.1)
            profiler = cProfile.Profile()
            profiler.enable()
            t0 = time.perf_counter()
            while encoder.checkpoints.frames < warmup + frames:
                executor.spin_once(timeout_sec=0.1)
            elapsed = time.perf_counter() - t0
            profiler.disable()
        finally:
            for node in nodes:
                node.destroy_node()
            rclpy.try_shutdown()
    text = io.StringIO()
    text.write(f"profiled_composed_fps: {frames / elapsed:.1f}\n")
    pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(top)
    return text.getvalue()


def _in_process_child(args: argparse.Namespace) -> float:
    """``bench_in_process`` in a child with the nodes' environment (one BLAS thread), so the
    comparison is fair."""
    child = subprocess.run(
        [sys.executable, "-m", "aec_nodes.bench_graph", "--in-process-only",
         "--frames", str(args.frames), "--warmup", str(args.warmup),
         "--saccades", args.saccades, "--seed", str(args.seed)],
        env=child_env(), capture_output=True, text=True, check=True,
    )  # fmt: skip
    return float(child.stdout.split(":")[-1])


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m aec_nodes.bench_graph", description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=600, help="timed frames per run")
    parser.add_argument("--rounds", type=int, default=5,
                        help="rounds of the three runs, interleaved (this machine's speed drifts "
                             "by a third within minutes; medians and per-round ratios absorb it)")
    parser.add_argument("--warmup", type=int, default=40, help="untimed frames first")
    parser.add_argument("--saccades", default="lbaim")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--profile", action="store_true", help="also cProfile the composed graph")
    parser.add_argument("--in-process-only", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.rounds < 1 or args.frames < 1:
        parser.error(f"expected --rounds and --frames >= 1, got {args.rounds} and {args.frames}")
    runs = dict(warmup=args.warmup, frames=args.frames)
    if args.in_process_only:
        print(f"in_process_fps: {bench_in_process(args.saccades, args.seed, **runs):.1f}")
        return 0
    default_ros_env()
    graph = benchmark_graph(args.saccades, args.seed)
    fps: dict[str, list[float]] = {"graph_processes_fps": [], "graph_composed_fps": [],
                                   "in_process_fps": []}
    cpu: dict[str, list[float]] = {}
    for r in range(args.rounds):
        for key, composed in (("graph_processes_fps", False), ("graph_composed_fps", True)):
            value, per_process = bench_graph(graph, composed=composed, **runs)
            fps[key].append(value)
            mode = "composed" if composed else "processes"
            for name, ms in per_process.items():
                cpu.setdefault(f"{mode}_cpu_ms_per_frame_{name}", []).append(ms)
        fps["in_process_fps"].append(_in_process_child(args))
        print(f"round {r + 1}/{args.rounds}: "
              + ", ".join(f"{k} {v[-1]:.1f}" for k, v in fps.items()), file=sys.stderr, flush=True)
    for key, values in fps.items():
        print(f"{key}: {np.median(values):.1f}")
    ratios = np.array(fps["graph_composed_fps"]) / np.array(fps["in_process_fps"])
    print(f"composed_over_in_process: {np.median(ratios):.2f}")  # paired within each round
    for key, values in fps.items():
        print(f"{key}_rounds: {', '.join(f'{v:.1f}' for v in values)}")
    for key, values in cpu.items():
        print(f"{key}: {np.median(values):.2f}")
    if args.profile:
        print(profile_composed(graph, **runs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
