"""The main job (the README's quick start): train the default experiment over the ROS graph.

``python -m aec_nodes.experiment [--frames N] [--saccades lbaim] [--env head] [--seed S]
[--run-name NAME] [--processes] [--respawn N] [--resume RUN_DIR]`` starts ``ros_ws/graphs/train_head.yaml`` through the launcher
(head in lock-step, the four aec nodes, the recorder; composed in one process, which is faster
(docs/performance.md), unless ``--processes``: the same results bit for bit), prints live
progress (frames, frames/s, reward, the RMSE of the newest checkpoint), stops the graph after N
frames and evaluates the run.

Everything of a run lands in ``bags/<run-name>/``::

    bag/                     rosbag2 MCAP bag (recorder node; eye images and saliency maps
                             decimated x10, everything else complete)
    bag-resume<k>/           the bag of the k-th resumed part, if the run was resumed
    checkpoints/             encoder_<frames:08d>.npz, vergence_policy_<frames:08d>.npz, and
                             for a resume sim_head_<frames:08d>.json and
                             saccade_scheduler_<frames:08d>.npz (resume_log.jsonl: resumes)
    run.json                 the run's options (what --resume starts again)
    launch.log               the launcher's prefixed node logs
    learning_curve.png       Fig. 5: vergence RMSE at the checkpoints
    summary.json             RMSE before/after, per checkpoint, throughput, restarts

With ``--respawn N`` a node that dies stops the graph, which resumes from the newest complete
checkpoint set (at most N times; ``aec-launch --respawn``); ``--resume RUN_DIR`` continues a
run that stopped before its budget (killed, machine down) from there, with its own options.

The RMSE is the paper's vergence test (:func:`aec_nodes.vergence_eval.evaluate_vergence`) on
the checkpoints, with an in-process simulator of the same kind; live checkpoints use a quick
subset of the test conditions, the summary the full protocol at the first and last checkpoint.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from aec_nodes.learning_curves import run_summary
from aec_nodes.saccade_policy import SACCADE_KINDS
from aec_nodes.vergence_eval import EVAL_SEED
from aec_wire import topics
from aec_wire.messages import header_stamp, image_to_array, parse_image, stamp_to_frame

__all__ = ["ExperimentConfig", "FrameMonitor", "RewardMonitor", "default_ros_env", "evaluate_checkpoint", "run_experiment", "main"]

ROOT = Path(__file__).resolve().parents[1]
GRAPH = ROOT / "ros_ws" / "graphs" / "train_head.yaml"
DEFAULT_FRAMES = 20_000  # a few minutes of the composed graph (docs/performance.md)
QUICK_CONDITIONS = 20
# Bag size: every frame's eyes (2 x 77 kB) and every fixation's maps (0.7 MB) would be ~3 GB
# for the default budget; keeping every 10th (eyes: each fixation's first frame) gives ~0.5 GB.
# Per-frame arrays (features, rewards, policy, joints, ground truth) are all recorded.
IMAGE_DECIMATION = 10
RUN_FILE = "run.json"
DECIMATED = "image_raw$|^/aec/saliency_(responses|map)$"


@dataclass(frozen=True)
class ExperimentConfig:
    """One run: budget, saccade policy, scene, seed, where it goes."""

    frames: int = DEFAULT_FRAMES
    saccades: str = "lbaim"
    env: str = "head"
    seed: int = 0
    run_name: str = ""
    n_checkpoints: int = 10
    composed: bool = True
    bags_dir: Path = ROOT / "bags"
    respawn: int = 0  # restarts after a node died (aec-launch --respawn)

    def __post_init__(self) -> None:
        if self.frames < self.n_checkpoints or self.frames % self.n_checkpoints:
            msg = f"expected --frames a positive multiple of {self.n_checkpoints}, got {self.frames}"
            raise ValueError(msg)
        if self.saccades not in SACCADE_KINDS:
            raise ValueError(f"expected --saccades in {SACCADE_KINDS}, got {self.saccades!r}")
        if self.respawn < 0:
            raise ValueError(f"expected --respawn N >= 0, got {self.respawn}")
        if self.env != "head":
            msg = f"expected --env head (the graph's simulator), got {self.env!r}"
            raise ValueError(msg)
        if not self.run_name:  # stamped once: folder, summary and log all use the same name
            stamp = time.strftime("%Y%m%d-%H%M%S")
            object.__setattr__(self, "run_name", f"{self.saccades}_{self.env}_seed{self.seed}_{stamp}")

    @property
    def name(self) -> str:
        return self.run_name

    @property
    def checkpoint_every(self) -> int:
        return self.frames // self.n_checkpoints

    def options(self) -> dict:
        """What ``run.json`` keeps: the options that make the run (not where it lies)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name not in ("bags_dir", "respawn")}  # fmt: skip

    @classmethod
    def of_run(cls, run_dir: Path, **changes) -> ExperimentConfig:
        """The configuration a run folder's ``run.json`` was written with (``changes`` on
        top, e.g. ``respawn``); ValueError if the folder has none."""
        path = Path(run_dir) / RUN_FILE
        if not path.is_file():
            raise ValueError(f"--resume: expected a run folder with {RUN_FILE}, got {run_dir}")
        options = json.loads(path.read_text())
        # the folder given is the run, wherever it was moved or whatever it is called now
        options["run_name"] = Path(run_dir).name
        return cls(**options, bags_dir=Path(run_dir).parent, **changes)


@functools.cache
def savers() -> tuple[str, ...]:
    """The main job's nodes with state (:func:`aec_nodes.graph_spec.saving_nodes` of
    :data:`GRAPH`: the head, the learners, the saccade scheduler). Each is seeded and saves
    its state at the checkpoints: the learners' for the curve, all of them for a resume."""
    from aec_nodes.graph_spec import load_graph, saving_nodes

    return saving_nodes(load_graph(GRAPH))


def graph_overrides(cfg: ExperimentConfig, run_dir: Path) -> list[str]:
    """``--set`` arguments that turn the default graph into this run."""
    ckpt = run_dir / "checkpoints"
    sets = [
        f"recorder.output={run_dir / 'bag'}",
        f"recorder.image_decimation={IMAGE_DECIMATION}",
        f"recorder.decimate_topics={DECIMATED}",
        f"saliency.kind={cfg.saccades}",
    ]
    for node in savers():
        sets += [f"{node}.seed={cfg.seed}", f"{node}.checkpoint_dir={ckpt}",
                 f"{node}.checkpoint_every_frames={cfg.checkpoint_every}"]
    return sets


def evaluate_checkpoint(
    encoder: Path, policy: Path, *, seed: int, max_conditions: int | None
) -> tuple[float, str]:
    """Vergence RMSE (and its unit) of an encoder + policy checkpoint pair, in-process sim."""
    from aec_nodes.checkpoints import load_agent
    from aec_nodes.rigs import make_rig
    from aec_nodes.vergence_eval import evaluate_vergence

    agent = load_agent([encoder, policy])  # the configuration the files were saved with
    rig = make_rig("head", seed=seed)
    result = evaluate_vergence(
        agent, rig, np.random.default_rng(EVAL_SEED), max_conditions=max_conditions
    )
    return result.rmse, result.unit


def _evaluation_argv(enc: Path, pol: Path, seed: int, conditions: int | None) -> list[str]:
    argv = [sys.executable, "-m", "aec_nodes.experiment", "--evaluate", str(enc), str(pol),
            "--seed", str(seed)]  # fmt: skip
    return argv + ([] if conditions is None else ["--conditions", str(conditions)])


def _evaluate_all(
    pairs: dict[int, tuple[Path, Path]], *, seed: int, full: set[int], jobs: int = 2
) -> tuple[dict[int, float], str]:
    """RMSE of every checkpoint pair (full protocol for ``full``, a quick subset otherwise),
    ``jobs`` child processes at a time with one BLAS thread each (same numbers as live)."""
    from aec_nodes.tools.launch import child_env

    todo = sorted(pairs)
    running: dict[int, subprocess.Popen] = {}
    curve: dict[int, float] = {}
    unit = "deg"
    while todo or running:
        while todo and len(running) < jobs:
            frames = todo.pop(0)
            conditions = None if frames in full else QUICK_CONDITIONS
            running[frames] = subprocess.Popen(
                _evaluation_argv(*pairs[frames], seed, conditions), stdout=subprocess.PIPE,
                stderr=subprocess.PIPE, text=True, env=child_env(),
            )  # fmt: skip
        frames = min(running)
        out, err = running.pop(frames).communicate()
        if not out.startswith("vergence_rmse_"):
            raise RuntimeError(f"evaluating checkpoint {frames} failed:\n{err[-2000:]}")
        key, value = out.strip().split(": ")
        curve[frames], unit = float(value), key.removeprefix("vergence_rmse_")
    return curve, unit


def _pairs(ckpt_dir: Path) -> dict[int, tuple[Path, Path]]:
    """Frames -> (encoder, policy) checkpoint files present for both learners."""
    from aec_nodes.checkpoints import checkpoint_name, find_checkpoints

    out = {}
    for cp in find_checkpoints([ckpt_dir], recursive=False):
        enc, pol = (ckpt_dir / checkpoint_name(node, cp.frames)
                    for node in ("encoder", "vergence_policy"))
        if enc in cp.files and pol in cp.files:
            out[cp.frames] = (enc, pol)
    return out


class _LiveEvaluation:
    """Quick vergence test of the newest checkpoint pair, one at a time, in a child process
    (one BLAS thread) so the progress loop never blocks on it."""

    def __init__(self, seed: int) -> None:
        self._seed = seed
        self._proc: subprocess.Popen | None = None
        self._frames = -1
        self.results: dict[int, float] = {}

    def poll(self, pairs: dict[int, tuple[Path, Path]]) -> None:
        if self._proc is not None:
            if self._proc.poll() is None:
                return
            out = self._proc.stdout.read() if self._proc.stdout else ""
            if self._proc.returncode == 0 and out.strip():
                self.results[self._frames] = float(out.split()[-1])
            self._proc = None
        todo = [f for f in pairs if f not in self.results and f > self._frames]
        if todo:
            from aec_nodes.tools.launch import child_env

            self._frames = max(todo)
            enc, pol = pairs[self._frames]
            self._proc = subprocess.Popen(
                _evaluation_argv(enc, pol, self._seed, QUICK_CONDITIONS), stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL, text=True, env=child_env(),
            )  # fmt: skip

    def newest(self) -> str:
        if not self.results:
            return "-"
        frames = max(self.results)
        return f"{self.results[frames]:.2f} deg @ {frames} (quick)"

    def close(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()


def default_ros_env() -> None:
    """Unless the user chose them: a ROS_DOMAIN_ID of this run's own and localhost discovery.

    The id is claimed (:func:`aec_nodes.tools.ros_domain.claim_domain`): no other live run,
    sweep or test session of this machine holds it, so parallel runs never cross-talk (a
    random id alone was shared now and then, and the other graph's service calls reached this
    one). Printed, so the topics can be watched."""
    if "ROS_DOMAIN_ID" not in os.environ:
        from aec_nodes.tools.ros_domain import claim_domain

        os.environ["ROS_DOMAIN_ID"] = str(claim_domain(120, 220, random.Random(os.getpid())))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


class FrameMonitor:
    """In-process rclpy subscriber of a stamped topic (raw): the latest frame index (from the
    header stamp) and when each frame's first message arrived (``time.perf_counter``)."""

    def __init__(self, topic: str, msg_type: type) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, args=[])
        self.node = Node("experiment_monitor", context=self.context)
        self.frame = -1
        self.arrivals: dict[int, float] = {}
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(msg_type, topic, self._on_message, qos, raw=True)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_message(self, data: bytes) -> None:
        frame = stamp_to_frame(header_stamp(data))
        self.arrivals.setdefault(frame, time.perf_counter())
        self.frame = max(self.frame, frame)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=max(0.0, min(0.1, end - time.monotonic())))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.context)


class RewardMonitor(FrameMonitor):
    """:class:`FrameMonitor` of /aec/reward that also keeps the rewards, for the progress line."""

    def __init__(self) -> None:
        from sensor_msgs.msg import Image

        self._rewards: list[float] = []
        super().__init__(topics.REWARD, Image)

    def _on_message(self, data: bytes) -> None:
        super()._on_message(data)
        self._rewards.append(float(image_to_array(parse_image(data), encoding="32FC1")[0, 0]))

    def take_rewards(self) -> list[float]:
        out, self._rewards = self._rewards, []
        return out


def _stop(launcher: subprocess.Popen, timeout: float = 60.0) -> int:
    if launcher.poll() is None:
        launcher.send_signal(signal.SIGINT)
        try:
            launcher.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            launcher.kill()
            launcher.wait()
    return launcher.returncode


def _check_resumable(run_dir: Path) -> None:
    """ValueError (one line) unless ``run_dir/checkpoints`` holds a complete set of
    :func:`savers`, so a bad --resume is refused before anything starts."""
    from aec_nodes.checkpoints import newest_complete_set

    if (Path(run_dir) / "summary.json").exists():
        raise ValueError(f"--resume: {run_dir} holds a finished run (summary.json); nothing to resume")
    ckpt = Path(run_dir) / "checkpoints"
    if not ckpt.is_dir() or newest_complete_set(ckpt, savers()) is None:
        msg = f"--resume: no complete checkpoint set of {', '.join(savers())} in {ckpt}"
        raise ValueError(msg)


def _plot_curve(path: Path, frames: Sequence[int], rmse: Sequence[float], unit: str, title: str) -> None:
    """Fig. 5-style learning curve (matplotlib Agg, imported here only)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5), dpi=120)
    ax.plot(frames, rmse, "o-")
    ax.set_xlabel("training frames")
    ax.set_ylabel(f"vergence RMSE ({unit})")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def run_experiment(cfg: ExperimentConfig, *, out=sys.stdout, resume: bool = False) -> dict:
    """Train over the graph, then evaluate; returns the summary (also in summary.json).

    With ``resume`` the run folder exists (``ExperimentConfig.of_run``) and the graph continues
    from its newest complete checkpoint set (``aec-launch --resume``).

    Raises
    ------
    RuntimeError
        The graph stopped before the budget was reached (a node died): the log's tail says why.
    """
    run_dir = cfg.bags_dir / cfg.name
    if resume:
        if not (run_dir / "checkpoints").is_dir():
            raise ValueError(f"--resume: expected a run folder with checkpoints/, got {run_dir}")
    elif run_dir.exists():
        raise FileExistsError(f"{run_dir} exists already, not overwriting; pick another --run-name")
    else:
        (run_dir / "checkpoints").mkdir(parents=True)
        (run_dir / RUN_FILE).write_text(json.dumps(cfg.options(), indent=2))
    default_ros_env()

    def say(text: str) -> None:
        print(text, file=out, flush=True)

    say(f"[experiment] run {cfg.name}: {cfg.frames} frames, saccades {cfg.saccades}, env "
        f"{cfg.env}, seed {cfg.seed}, ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} -> {run_dir}")  # fmt: skip
    from aec_nodes.tools.launch import die_with_parent

    argv = [sys.executable, "-m", "aec_nodes.tools.launch", str(GRAPH)]
    for item in graph_overrides(cfg, run_dir):
        argv += ["--set", item]
    if cfg.composed:
        argv.append("--composed")
    if cfg.respawn:
        argv += ["--respawn", str(cfg.respawn)]
    if resume:
        argv += ["--resume", str(run_dir)]
    log_path = run_dir / "launch.log"
    ckpt_dir = run_dir / "checkpoints"
    monitor = RewardMonitor()
    live = _LiveEvaluation(seed=cfg.seed)
    t_start = time.monotonic()
    with log_path.open("a" if resume else "w") as log:
        launcher = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT,
                                    preexec_fn=die_with_parent)
        try:
            first: tuple[float, int] | None = None  # (time, frame) when frames started coming
            next_line = time.monotonic()
            rewards: list[float] = []
            while launcher.poll() is None and cfg.frames not in _pairs(ckpt_dir):
                monitor.spin_for(0.5)
                frame = monitor.frame + 1
                rewards += monitor.take_rewards()
                live.poll(_pairs(ckpt_dir))
                if frame > 0 and first is None:
                    first = (time.monotonic(), frame)
                if time.monotonic() < next_line:
                    continue
                next_line = time.monotonic() + 5.0
                fps = (frame - first[1]) / (time.monotonic() - first[0]) if first else 0.0
                reward = f"{np.mean(rewards):+.4f}" if rewards else "-"
                rewards = []
                say(f"[experiment] frames {frame:>7}/{cfg.frames}  {fps:6.1f} frames/s  "
                    f"reward {reward}  rmse {live.newest()}")  # fmt: skip
        finally:
            live.close()
            status = _stop(launcher)
            monitor.close()
    wall = time.monotonic() - t_start
    pairs = {f: p for f, p in _pairs(ckpt_dir).items() if f <= cfg.frames}
    if cfg.frames not in pairs:
        tail = "".join(log_path.read_text().splitlines(keepends=True)[-30:])
        msg = f"the graph stopped (status {status}) before {cfg.frames} frames; {log_path}:\n{tail}"
        raise RuntimeError(msg)
    say(f"[experiment] trained {cfg.frames} frames in {wall:.0f} s; evaluating {len(pairs)} checkpoints")
    full = {min(pairs), cfg.frames}
    curve, unit = _evaluate_all(pairs, seed=cfg.seed, full=full)
    for frames, rmse in curve.items():
        say(f"[experiment] checkpoint {frames:>7}: vergence RMSE {rmse:.3f} {unit}"
            + ("" if frames in full else f" ({QUICK_CONDITIONS} conditions)"))  # fmt: skip
    png = run_dir / "learning_curve.png"
    _plot_curve(png, list(curve), list(curve.values()), unit, f"{cfg.saccades} saccades, {cfg.env}")
    summary = {
        **run_summary(cfg.name, frames=cfg.frames, saccades=cfg.saccades, env=cfg.env,
                      seed=cfg.seed, wall=wall, unit=unit, curve=curve),
        # relative to the run folder, which moves (a sweep tars it back from its worker)
        "bag": "bag",
        "learning_curve": png.name,
        **_resumes(ckpt_dir, run_dir),
    }
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    say("")
    say(f"== {cfg.name} ==")
    say(f"vergence RMSE before: {summary['rmse_before']:.3f} {unit}")
    say(f"vergence RMSE after:  {summary['rmse_after']:.3f} {unit}  ({cfg.frames} frames)")
    say(f"throughput: {summary['frames_per_second']} frames/s (wall, incl. start-up)")
    say(f"bag: {run_dir / 'bag'}\nlearning curve: {png}\nsummary: {run_dir / 'summary.json'}")
    return summary


def _resumes(ckpt_dir: Path, run_dir: Path) -> dict:
    """The summary's record of restarts: ``restarts`` (respawns after a node died), the bag
    folders in order and each resume (frame, bag, reason) from ``resume_log.jsonl``; nothing
    for a run that never resumed (its summary stays as before)."""
    from aec_nodes.graph_spec import read_resume_log

    log = read_resume_log(ckpt_dir)
    if not log:
        return {}
    bags = ["bag"] + [Path(e["bag"]).name for e in log if e["bag"]]
    resumes = [{"frames": e["frames"], "bag": Path(e["bag"]).name if e["bag"] else None,
                "reason": e["reason"], "time": e["time"]} for e in log]  # fmt: skip
    restarts = sum(e["reason"].startswith("respawn") for e in log)
    return {"restarts": restarts, "bags": bags, "resumes": resumes}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point ``aec-experiment``."""
    parser = argparse.ArgumentParser(prog="aec-experiment", description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=DEFAULT_FRAMES, help="training budget")
    parser.add_argument("--saccades", default="lbaim", choices=SACCADE_KINDS)
    parser.add_argument("--env", default="head", choices=("head",))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--run-name", default="", help="folder under bags/ (default: from options)")
    parser.add_argument("--bags-dir", type=Path, default=ExperimentConfig.bags_dir,
                        help="where run folders go (default: bags/ of the repository)")  # fmt: skip
    parser.add_argument(
        "--processes", action="store_true",
        help="one process per node (default: all nodes composed in one process, faster here)",
    )  # fmt: skip
    parser.add_argument(
        "--evaluate", nargs=2, type=Path, metavar=("ENCODER", "POLICY"),
        help="only print the vergence RMSE of this checkpoint pair and exit",
    )  # fmt: skip
    parser.add_argument("--conditions", type=int, default=None, help="with --evaluate: subset")
    parser.add_argument(
        "--respawn", type=int, default=0, metavar="N",
        help="when a node dies, resume the graph from the newest complete checkpoint set, at "
             "most N times (the summary counts the restarts)",
    )  # fmt: skip
    parser.add_argument(
        "--resume", type=Path, metavar="RUN_DIR",
        help="continue the run in RUN_DIR (its run.json options) from its newest complete "
             "checkpoint set; its bag goes on in RUN_DIR/bag-resume<k>",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.evaluate:
        rmse, unit = evaluate_checkpoint(*args.evaluate, seed=args.seed,
                                         max_conditions=args.conditions)  # fmt: skip
        print(f"vergence_rmse_{unit}: {rmse:.6f}")
        return 0
    if args.resume is not None:
        try:
            cfg = ExperimentConfig.of_run(args.resume, respawn=args.respawn)
            _check_resumable(args.resume)
        except ValueError as exc:
            print(f"aec-experiment: error: {exc}", file=sys.stderr)
            return 2
    try:
        if args.resume is None:
            cfg = ExperimentConfig(
                frames=args.frames, saccades=args.saccades, env=args.env, seed=args.seed,
                run_name=args.run_name, composed=not args.processes, bags_dir=args.bags_dir,
                respawn=args.respawn,
            )  # fmt: skip
        summary = run_experiment(cfg, resume=args.resume is not None)
    except (ValueError, FileExistsError, RuntimeError) as exc:
        print(f"[experiment] error: {exc}", file=sys.stderr)
        return 1
    return 0 if math.isfinite(summary["rmse_after"]) else 1


if __name__ == "__main__":
    sys.exit(main())
