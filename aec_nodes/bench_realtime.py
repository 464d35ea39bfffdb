"""Real time under overload: the training graph with the head as a 25 Hz camera.

``python -m aec_nodes.bench_realtime --seconds 120 [--cpu-hog N] [--conditions 20] [--seed 0]``

Runs ``ros_ws/graphs/train_head.yaml`` without the recorder, one process per node, the head in
``mode:=realtime`` (a steady 25 Hz timer renders with the latest commands; nobody waits for
anybody), optionally beside N busy-loop processes (started first, stopped with the graph,
always). The timed window opens once the loop is closed (the head took a command and the
encoder paired a frame) and lasts ``--seconds``. Prints ``name: value`` lines:

- ``frames_published``: the head's count (``/sim_head/command_stats``) over the window.
- ``frames_learned``: frames the encoder's bases learned from over the window: ``n_frames`` of
  the encoder state it saves at the end (``/encoder/save_state``) minus the pairs it had
  encoded (= learned) when the window opened (``/encoder/pair_counts``).
- ``frames_skipped``: frames the encoder never got as a pair (gaps between consecutive pairs,
  ``/encoder/pair_counts``) over the window.
- ``stereo_mismatches``: pairs whose left and right stamps differed (the encoder checks the two
  messages' stamps and drops such a pair), over the whole run.
- ``stale_commands_rejected``: commands the head rejected as stale (stamped before the newest
  command it took for the same joint, or more than ``realtime_max_command_age`` frames before
  the frame then out; ``/sim_head/command_stats``), over the window; also
  ``commands_late``: commands taken after the next frame was out.
- ``command_latency_ms_p50`` / ``_p99``: from the head's publication of a frame (after its
  eyes and joint states went out) to the arrival at the head of each command stamped with it.
- ``rmse_after``: the vergence test (:func:`aec_nodes.experiment.evaluate_checkpoint`) of the
  learners' final states on ``--conditions`` test conditions, in-process, after the graph and
  the hogs stopped.

Also printed: the machine's 1-minute load average when the window opened and closed (others'
jobs count: the figures depend on them), when the loop closed, and the commands timed.

Bad options: one line, exit status 2. Ctrl-C or SIGTERM: every child (launcher, nodes, hogs)
is stopped, exit status 130.
"""

from __future__ import annotations

import json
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

import numpy as np
import yaml

from aec_nodes.evaluation.cli import OneLineParser
from aec_nodes.experiment import GRAPH, ROOT, default_ros_env, evaluate_checkpoint
from aec_nodes.graph_spec import GraphSpec, apply_overrides, graph_document, load_graph
from aec_nodes.nodes.encoder_node import PAIR_COUNTS_SERVICE
from aec_nodes.tools.launch import child_env, descendants, die_with_parent
from sim_head.command_stats import COMMAND_STATS_SERVICE

# the nodes' private services, by the names the nodes give them ("~/...")
HEAD_STATS = "/sim_head/" + COMMAND_STATS_SERVICE.removeprefix("~/")
PAIR_COUNTS = "/encoder/" + PAIR_COUNTS_SERVICE.removeprefix("~/")

__all__ = ["Services", "main", "realtime_graph", "run_benchmark"]

START_TIMEOUT_S = 180.0  # start-up under two hogs took up to a minute here
LEARNERS = ("encoder", "vergence_policy")
HOG = "while True: pass"


def realtime_graph(seed: int, checkpoint_dir: Path) -> GraphSpec:
    """The training graph without the recorder, the head in real time, the learners saving
    into ``checkpoint_dir`` on request only."""
    graph = load_graph(GRAPH)
    graph = GraphSpec(graph.name, tuple(n for n in graph.nodes if n.name != "recorder"))
    sets = ["sim_head.mode=realtime", "sim_head.start_after_node="]
    sets += [
        f"{n}.seed={seed}" for n in ("sim_head", "encoder", "vergence_policy", "saccade_scheduler")
    ]
    sets += [f"{n}.checkpoint_dir={checkpoint_dir}" for n in LEARNERS]
    sets += [f"{n}.checkpoint_every_frames=0" for n in LEARNERS]
    return apply_overrides(graph, sets)


class Services:
    """std_srvs/Trigger calls to the graph's nodes from an rclpy context of its own."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        self._rclpy = rclpy
        self.context = Context()
        # Ctrl-C stays a KeyboardInterrupt, so the children are always stopped
        rclpy.init(context=self.context, args=[], signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node("bench_realtime", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._clients: dict[str, Any] = {}

    def call(self, name: str, timeout: float = 10.0) -> str | None:
        """The ``message`` of a successful call of ``name``; None if it is not served (yet) or
        does not answer within ``timeout`` seconds."""
        from std_srvs.srv import Trigger

        client = self._clients.get(name)
        if client is None:
            client = self._clients[name] = self.node.create_client(Trigger, name)
        if not client.service_is_ready():
            self.executor.spin_once(timeout_sec=0.05)
            _check_stop()
            return None
        future = client.call_async(Trigger.Request())
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        _check_stop()
        result = future.result() if future.done() else None
        if result is None:
            client.remove_pending_request(future)
            return None
        if not result.success:
            msg = f"{name}: {result.message}"
            raise RuntimeError(msg)
        return result.message

    def counts(self, name: str, timeout: float = 10.0) -> dict[str, Any] | None:
        message = self.call(name, timeout)
        return None if message is None else json.loads(message)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def _start(argv: list[str], **kwargs: Any) -> subprocess.Popen:
    # called before rclpy starts its threads here: preexec_fn is safe then
    return subprocess.Popen(argv, preexec_fn=die_with_parent, env=child_env(), cwd=ROOT,  # noqa: PLW1509
                            **kwargs)  # fmt: skip


def _stop(
    procs: Sequence[subprocess.Popen], sig: int = signal.SIGINT, timeout: float = 30.0
) -> None:
    """Signal each live process, wait, then kill what is left (the launcher stops its nodes)."""
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(sig)
    for proc in procs:
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _wait_closed(services: Services, launcher: subprocess.Popen) -> tuple[dict, dict]:
    """Poll until the head took a command and the encoder paired a frame: both nodes' counts."""
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        _check_stop()
        if launcher.poll() is not None:
            msg = f"the graph stopped during start-up (launcher exit status {launcher.returncode})"
            raise RuntimeError(msg)
        head = services.counts(HEAD_STATS)
        pairs = services.counts(PAIR_COUNTS)
        if head and pairs and head["commands_taken"] > 0 and pairs["pairs"] > 0:
            return head, pairs
        time.sleep(0.2)
    msg = f"the loop did not close within {START_TIMEOUT_S:.0f} s"
    raise RuntimeError(msg)


def _saved(services: Services, node: str) -> Path:
    message = services.call(f"/{node}/save_state", timeout=30.0)
    if message is None:
        msg = f"/{node}/save_state did not answer"
        raise RuntimeError(msg)
    return Path(message)


def _figures(head0: dict, pairs0: dict, head1: dict, pairs1: dict, n_frames: int) -> dict[str, Any]:
    """The window's figures from the counts at its start (0) and end (1)."""
    new = head1["latencies_seen"] - head0["latencies_seen"]
    latencies = np.array(head1["latency_ms"][-new:] if new else [], dtype=np.float64)
    return {
        "frames_published": head1["frames_published"] - head0["frames_published"],
        "frames_learned": n_frames - pairs0["pairs"],
        "frames_skipped": pairs1["frames_skipped"] - pairs0["frames_skipped"],
        "stereo_mismatches": pairs1["stereo_mismatches"],
        "stale_commands_rejected": head1["stale_commands_rejected"]
        - head0["stale_commands_rejected"],
        "commands_late": head1["commands_late"] - head0["commands_late"],
        "command_latency_ms_p50": float(np.percentile(latencies, 50)) if new else float("nan"),
        "command_latency_ms_p99": float(np.percentile(latencies, 99)) if new else float("nan"),
        "commands_timed": int(new),
    }


def run_benchmark(seconds: float, *, hogs: int, conditions: int, seed: int) -> dict[str, Any]:
    """Run the real-time graph for ``seconds`` beside ``hogs`` busy loops; the figures.

    Every process started here is stopped before this returns or raises (a KeyboardInterrupt
    included)."""
    from aec_nodes.state import load_state

    with tempfile.TemporaryDirectory(prefix="aec-bench-realtime-") as tmp:
        ckpt = Path(tmp) / "checkpoints"
        path = Path(tmp) / "graph.yaml"
        path.write_text(yaml.safe_dump(graph_document(realtime_graph(seed, ckpt)), sort_keys=False))
        log_path = Path(tmp) / "launch.log"
        procs: list[subprocess.Popen] = []
        services = None
        try:
            procs += [_start([sys.executable, "-c", HOG], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL) for _ in range(hogs)]  # fmt: skip
            with log_path.open("w") as log:
                launcher = _start([sys.executable, "-m", "aec_nodes.tools.launch", str(path)],
                                  stdout=log, stderr=subprocess.STDOUT)  # fmt: skip
                procs.insert(0, launcher)  # stopped first, so the nodes stop before the hogs
                services = Services()
                t0 = time.monotonic()
                head0, pairs0 = _wait_closed(services, launcher)
                started_s = time.monotonic() - t0
                load0 = os.getloadavg()[0]
                end = time.monotonic() + seconds
                while time.monotonic() < end:
                    _check_stop()
                    if launcher.poll() is not None:
                        msg = f"the graph stopped (launcher exit status {launcher.returncode})"
                        raise RuntimeError(msg)
                    services.executor.spin_once(
                        timeout_sec=min(0.5, max(0.0, end - time.monotonic()))
                    )
                # the encoder first: the head's count is then at least what the encoder saw
                files = [_saved(services, node) for node in LEARNERS]
                pairs1 = services.counts(PAIR_COUNTS)
                head1 = services.counts(HEAD_STATS)
                if pairs1 is None or head1 is None:
                    msg = "the nodes' counts did not answer at the end"
                    raise RuntimeError(msg)
                nodes = len(descendants(launcher.pid))
                load1 = os.getloadavg()[0]
        except RuntimeError as err:
            tail = log_path.read_text()[-3000:] if log_path.exists() else ""
            raise RuntimeError(f"{err}\n{tail}") from None
        finally:
            if services is not None:
                services.close()
            _stop(procs)
        n_frames = int(load_state(files[0])["encoder"]["n_frames"])
        figures = _figures(head0, pairs0, head1, pairs1, n_frames)
        rmse, unit = evaluate_checkpoint(*files, seed=seed, max_conditions=conditions)
    return {"seconds": seconds, "cpu_hogs": hogs, "node_processes": nodes,
            "loop_closed_after_s": round(started_s, 1), "load_average_start": load0,
            "load_average_end": load1, **figures,
            "rmse_after": rmse, "rmse_unit": unit, "eval_conditions": conditions}  # fmt: skip


_STOP = threading.Event()  # set by Ctrl-C / SIGTERM; checked by every wait loop


def _interrupt(_signum: int, _frame: Any) -> None:
    _STOP.set()
    raise KeyboardInterrupt


def _check_stop() -> None:
    """KeyboardInterrupt once Ctrl-C or SIGTERM came, even if the exception the handler
    raised was swallowed inside a C call (rclpy's wait)."""
    if _STOP.is_set():
        raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    parser = OneLineParser(
        prog="python -m aec_nodes.bench_realtime", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--seconds", type=float, default=120.0, help="timed window (> 0)")
    parser.add_argument("--cpu-hog", type=int, default=0, metavar="N",
                        help="busy-loop processes beside the graph (>= 0)")  # fmt: skip
    parser.add_argument(
        "--conditions", type=int, default=20, help="vergence test conditions (>= 1)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of every node (>= 0)")
    args = parser.parse_args(argv)
    if not args.seconds > 0 or not np.isfinite(args.seconds):
        parser.error(f"--seconds must be a number > 0, got {args.seconds:g}")
    if args.cpu_hog < 0:
        parser.error(f"--cpu-hog must be >= 0, got {args.cpu_hog}")
    if args.conditions < 1 or args.seed < 0:
        parser.error(
            f"--conditions must be >= 1 and --seed >= 0, got {args.conditions} and {args.seed}"
        )
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, _interrupt)
    default_ros_env()
    try:
        figures = run_benchmark(args.seconds, hogs=args.cpu_hog, conditions=args.conditions,
                                seed=args.seed)  # fmt: skip
    except KeyboardInterrupt:
        print("interrupted: every child process stopped", file=sys.stderr)
        return 130
    except RuntimeError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    for key, value in figures.items():
        print(f"{key}: {value:.2f}" if isinstance(value, float) else f"{key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
