"""One training run in-process (no ROS), written as a run folder the sweep collects.

``python -m aec_nodes.inprocess_run --env head --world head_natural --saccades lbaim --seed 0
--frames 100000 --out runs/x/head-lbaim-s0`` trains with the in-process driver
(:class:`aec_nodes.training.Trainer`, the same cores and schedule as the node graph), evaluates
the Fig. 5 protocol (all test conditions) at ``--checkpoints`` equally spaced checkpoints and
writes to ``--out``:

- ``summary.json``: the graph experiment's keys (``run``, ``env``, ``saccades``, ``seed``,
  ``frames``, ``rmse_unit``, ``rmse_before``, ``rmse_after``, ``rmse_curve``) plus
  ``runner: "in-process"``, ``world``, ``agent_config`` and per checkpoint ``median_abs`` and
  ``within_1`` (the robust figures);
- ``fixations.csv``: one row per training fixation that follows a saccade (the first
  fixation of a scene has none; checkpoints are tested on a rig of their own), for Figs. 7, 11 and
  12: its first frame; ``disparity_difference``, the change of the vergence error that the
  saccade made (the vergence demand at the new target minus that at the last fixation, since
  a saccade keeps the vergence: Fig. 11's disparity difference, in rig units, signed);
  ``saccade_error``, the vergence error right after the saccade (what the learner then faces:
  that change plus the error the last fixation ended with); the error at the fixation's end;
  the grey-level entropy of the fine 55 x 55 window of its first left view (Fig. 7); and
  E_avg at its first and last frame (Fig. 12);
- ``evaluations.csv`` (:data:`aec_nodes.vergence_eval.EVALUATIONS_CSV`): every checkpoint's
  test set-up by set-up, with the set-up's condition (head: depth, initial vergence and test
  texture; pairs: test pair, fixation and initial disparity) and its initial and final error,
  so which set-ups fail can be read without testing again;
- ``agent.npz``: the trained agent; ``learning_curve.png``.

``summary.json`` is written last, so a folder without it is an unfinished run. Progress lines
go to stderr every ``--progress-every`` frames.

After every checkpoint the run writes ``resume.npz`` (:data:`SNAPSHOT`), everything it needs to
go on: the agent, the driver's counters, generators and checkpoints, the saccade chooser, the
rigs' states and the fixation log so far. The same command on a folder that holds a snapshot
and no ``summary.json`` resumes from it, and ends exactly as an uninterrupted run would; a
snapshot of other options, of another :data:`SNAPSHOT_VERSION` or missing a part is refused
(one line, exit 2). The snapshot is removed once
``summary.json`` is written.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SNAPSHOT", "SNAPSHOT_VERSION", "FixationLog", "InProcessSpec", "RecordingRig",
           "ResumeError", "main", "run", "snapshot_frame", "snapshot_version"]

FIXATION_COLUMNS = ("frame", "disparity_difference", "saccade_error", "final_error",
                    "entropy_bits", "e_first", "e_last")
SNAPSHOT = "resume.npz"
"""The run folder's resume snapshot (one, the newest checkpoint's)."""
SNAPSHOT_VERSION = 2
"""The layout and frame order of :data:`SNAPSHOT` this code resumes. Version 1 is any snapshot
without a version (written before 2026-12-18's alignment fixes: another saccade order or
fixation log); a snapshot of another version is refused."""
# options that change what a run learns or reports; a snapshot must have been made with these
_PROGRESS_ONLY = ("progress_every",)


class ResumeError(ValueError):
    """The run folder's snapshot cannot be resumed by this command (other options, other code)."""


class RecordingRig:
    """A rig that notes, while ``recording``, each fixation's start: the vergence error before
    and right after the saccade, and the entropy of the first rendered view. It only reads the
    ground truth; everything else is the rig's own (attributes and methods are delegated), so
    the driver and the saccade chooser see the rig itself and training is unchanged."""

    def __init__(self, rig: Any) -> None:
        self._rig = rig
        self.recording = False
        self._pending: tuple[float, float] | None = None
        # (disparity_difference, saccade_error, entropy_bits) per saccade
        self.starts: list[tuple[float, float, float]] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._rig, name)

    def saccade_to_pixel(self, u: float, v: float) -> None:
        self._saccade(self._rig.saccade_to_pixel, u, v)

    def set_gaze(self, tilt: float, version: float) -> None:
        self._saccade(self._rig.set_gaze, tilt, version)

    def _saccade(self, move: Any, *args: float) -> None:
        before = float(self._rig.vergence_error()) if self.recording else math.nan
        move(*args)
        if self.recording:
            after = float(self._rig.vergence_error())
            self._pending = (after - before, after)

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        left, right = self._rig.render()
        if self.recording and self._pending is not None:
            from sim_head.textures import window_entropy

            self.starts.append((*self._pending, window_entropy(np.asarray(left, np.uint8))))
            self._pending = None
        return left, right

    def get_state(self) -> dict[str, Any]:
        """The rig's state (``get_state()``) and what this wrapper noted, JSON-able."""
        return {"rig": self._rig.get_state(), "recording": self.recording,
                "pending": None if self._pending is None else [float(x) for x in self._pending],
                "starts": [[float(x) for x in start] for start in self.starts]}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`get_state` output."""
        self._rig.set_state(state["rig"])
        self.recording = bool(state["recording"])
        self._pending = None if state["pending"] is None else tuple(state["pending"])
        self.starts = [tuple(start) for start in state["starts"]]


@dataclass
class FixationLog:
    """Rows of ``fixations.csv``, built from the frame records and the recording rig."""

    rows: list[tuple[int, float, float, float, float, float, float]]

    def write(self, path: Path) -> None:
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(FIXATION_COLUMNS)
            for row in self.rows:
                w.writerow([row[0], *(f"{x:.6g}" for x in row[1:])])


@dataclass(frozen=True)
class InProcessSpec:
    """What one in-process run trains."""

    env: str
    policy: str
    seed: int
    frames: int
    world: str | None = None
    checkpoints: int = 10
    eval_draws: int = 1
    wide_scale: int | None = None  # None: AgentConfig's default
    greedy_average: float | None = None  # None: NacConfig's default
    progress_every: int = 5000
    vergence_start: tuple[float, float, float] | None = None
    wide_in_reward: bool = True
    wide_rate_gain: float | None = None  # None: AgentConfig's default (the patch-count ratio)
    vergence_kick: tuple[float, float] | None = None
    vergence_code: int | None = None  # None: AgentConfig's default (9 tuning curves)
    greedy_average_share: float | None = None  # None: NacConfig's default (0.5)
    eval_conditions: int | None = None  # None: every test condition at every checkpoint
    weight_decay: float | None = None  # None: NacConfig's default (0.01 of the actor rate)

    @property
    def name(self) -> str:
        return f"{self.world or self.env}-{self.policy}-s{self.seed}"

    def resume_key(self) -> dict[str, Any]:
        """The options a resumed run must share with its snapshot (JSON values)."""
        return {k: v for k, v in json.loads(json.dumps(asdict(self))).items()
                if k not in _PROGRESS_ONLY}

    def agent_config(self) -> Any:
        """The run's ``AgentConfig`` (raises ValueError on a bad option)."""
        from aec_nodes.agent import AgentConfig
        from aec_nodes.nac import NacConfig
        from aec_nodes.rigs import vergence_range

        wide = {} if self.wide_scale is None else {"wide_scale": self.wide_scale}
        if self.vergence_code is not None:
            wide["vergence_code"] = self.vergence_code
        wide["vergence_code_range"] = vergence_range(self.env)
        nac = {k: v for k, v in (("greedy_average", self.greedy_average),
                                 ("greedy_average_share", self.greedy_average_share),
                                 ("weight_decay", self.weight_decay))
               if v is not None}
        return AgentConfig.with_policy(NacConfig(**nac),
                                       wide_in_reward=self.wide_in_reward,
                                       wide_rate_gain=self.wide_rate_gain, **wide)

    def training_config(self) -> Any:
        """The run's ``TrainingConfig``: the full Fig. 5 test at every checkpoint (or an
        evenly spaced subset of ``eval_conditions`` set-ups, for quick runs)."""
        from aec_nodes.training import TrainingConfig

        if self.eval_conditions is not None and self.eval_conditions < 1:
            raise ValueError(f"expected --eval-conditions >= 1, got {self.eval_conditions}")
        return TrainingConfig(frames=self.frames, n_checkpoints=self.checkpoints,
                              eval_conditions=self.eval_conditions,
                              final_eval_conditions=self.eval_conditions,
                              progress_every=0, eval_draws=self.eval_draws,
                              vergence_start=self.vergence_start,
                              vergence_kick=self.vergence_kick)


def snapshot_frame(out: Path) -> int | None:
    """The frame of the resume snapshot in the run folder ``out`` (None: there is none)."""
    path = out / SNAPSHOT
    if not path.exists():
        return None
    with np.load(path, allow_pickle=False) as data:
        return int(data["meta/frame"])


def snapshot_version(out: Path) -> int | None:
    """The format version of the resume snapshot in ``out`` (1: none recorded; None: no
    snapshot)."""
    path = out / SNAPSHOT
    if not path.exists():
        return None
    with np.load(path, allow_pickle=False) as data:
        return int(data["meta/version"]) if "meta/version" in data.files else 1


def _read_snapshot(out: Path, spec: InProcessSpec) -> dict[str, Any]:
    """The snapshot in ``out``, checked against ``spec``; raises ResumeError."""
    from aec_nodes.state import StateFormatError, load_state

    path = out / SNAPSHOT
    try:
        state = load_state(path)
        saved = json.loads(str(state["meta"]["spec"]))
        version = int(state["meta"].get("version", 1))
    except (StateFormatError, KeyError, IndexError, AttributeError, ValueError,
            TypeError) as exc:
        raise ResumeError(f"{path} is not a readable resume snapshot ({exc}); remove it to "
                          "start the run afresh") from exc
    if version != SNAPSHOT_VERSION:
        raise ResumeError(f"{path} is a version {version} snapshot, this code resumes version "
                          f"{SNAPSHOT_VERSION} only (it learns in another order); remove it to "
                          "start the run afresh")
    wanted = spec.resume_key()
    differ = sorted(k for k in set(saved) | set(wanted) if saved.get(k) != wanted.get(k))
    if differ:
        was = ", ".join(f"{k} {saved.get(k)!r}" for k in differ)
        now = ", ".join(f"{k} {wanted.get(k)!r}" for k in differ)
        raise ResumeError(f"{out} holds a snapshot of another run ({was}; this command: {now}); "
                          "resume with the same options or choose another --out")
    return state


def _write_snapshot(out: Path, spec: InProcessSpec, *, agent: Any, trainer: Any, rig: Any,
                    driver: dict[str, Any]) -> tuple[Path, float]:
    """Write the resume snapshot atomically (a temporary file, fsync, rename); returns its path
    and the seconds it took."""
    from aec_nodes.state import save_state

    t0 = time.perf_counter()
    parts = {
        "meta": {"spec": np.array(json.dumps(spec.resume_key())),
                 "frame": np.int64(trainer.frame_), "version": np.int64(SNAPSHOT_VERSION)},
        "agent": agent.state_dict(),
        "trainer": trainer.state_dict(),
        "rigs": {"train": np.array(json.dumps(rig.get_state())),
                 "eval": np.array(json.dumps(trainer.eval_rig.get_state()))},
        "driver": driver,
    }
    path = save_state(out / SNAPSHOT, parts)
    return path, time.perf_counter() - t0


def _driver_state(fixations: list[tuple], e_first: float, e_last: float, start_frame: int,
                  elapsed: float, resumed_at: list[int]) -> dict[str, np.ndarray]:
    """The driver loop's own state, as arrays for the snapshot."""
    return {"fixation_frames": np.asarray([row[0] for row in fixations], np.int64),
            "fixation_values": np.asarray([row[1:] for row in fixations],
                                          np.float64).reshape(-1, len(FIXATION_COLUMNS) - 1),
            "e_first": np.float64(e_first), "e_last": np.float64(e_last),
            "start_frame": np.int64(start_frame), "elapsed": np.float64(elapsed),
            "resumed_at": np.asarray(resumed_at, np.int64)}


def run(spec: InProcessSpec, out: Path, *, log=None) -> dict:
    """Train ``spec`` into the run folder ``out``, its progress to ``log`` (default: the
    standard error of the moment); returns the summary.

    A folder holding a resume snapshot (:data:`SNAPSHOT`) and no ``summary.json`` is resumed
    from it; a snapshot of other options raises :class:`ResumeError`, a finished run
    FileExistsError.
    """
    log = sys.stderr if log is None else log
    from aec_nodes.agent import AecAgent
    from aec_nodes.learning_curves import run_summary
    from aec_nodes.rigs import make_rig
    from aec_nodes.saccade_policy import SaccadeChooser
    from aec_nodes.state import save_state
    from aec_nodes.training import Trainer
    from aec_nodes.vergence_eval import EVALUATIONS_CSV, input_name, write_evaluations

    if (out / "summary.json").exists():
        raise FileExistsError(f"{out} holds a finished run (summary.json); choose another --out")
    snapshot = _read_snapshot(out, spec) if (out / SNAPSHOT).exists() else None
    agent_cfg = spec.agent_config()
    cfg = spec.training_config()
    rig = RecordingRig(make_rig(spec.env, seed=spec.seed, world=spec.world))
    agent = AecAgent(agent_cfg, seed=spec.seed)
    chooser = SaccadeChooser.for_seed(spec.policy, spec.seed, rig=rig)
    # the tests run on a rig of their own, so checkpoints do not change what is learned
    trainer = Trainer(rig, agent, cfg, saccades=chooser, seed=spec.seed, log=None,
                      eval_rig=make_rig(spec.env, seed=spec.seed, world=spec.world))
    out.mkdir(parents=True, exist_ok=True)

    marks = cfg.checkpoint_frames()
    fixations: list[tuple[int, float, float, float, float, float, float]] = []
    e_first = e_last = math.nan
    start_frame = 0
    elapsed = 0.0  # wall seconds of the run before this process (resumed runs)
    resumed_at: list[int] = []
    if snapshot is not None:
        from aec_nodes.state import StateFormatError

        try:
            agent.load_state_dict(snapshot["agent"])
            trainer.load_state_dict(snapshot["trainer"])
            rig.set_state(json.loads(str(snapshot["rigs"]["train"])))
            trainer.eval_rig.set_state(json.loads(str(snapshot["rigs"]["eval"])))
            d = snapshot["driver"]
            fixations = [(int(f), *(float(x) for x in values))
                         for f, values in zip(d["fixation_frames"], d["fixation_values"])]
            e_first, e_last = float(d["e_first"]), float(d["e_last"])
            start_frame, elapsed = int(d["start_frame"]), float(d["elapsed"])
            resumed_at = [int(f) for f in d["resumed_at"]] + [trainer.frame_]
        except (StateFormatError, KeyError, IndexError) as exc:  # a part or entry missing
            raise ResumeError(f"{out / SNAPSHOT} does not fit this run ({exc!r}); remove it "
                              "to start the run afresh") from exc
        print(f"[{spec.name}] resuming at frame {trainer.frame_} from {out / SNAPSHOT}",
              file=log, flush=True)
    done = trainer.checkpoints_[-1].frame if trainer.checkpoints_ else -1
    t0 = time.perf_counter() - elapsed
    # progress rates count this process's frames only: a resumed run's saved elapsed time
    # includes whatever the run sat paused or cut
    t_start, f_start = time.perf_counter(), trainer.frame_
    for mark in (m for m in marks if m > done):
        rig.recording = True
        while trainer.frame_ < mark:
            rec = trainer.frame_step()
            if rec.new_fixation:
                start_frame, e_first = rec.frame, -rec.reward
            e_last = -rec.reward
            if trainer.frame_ % cfg.frames_per_fixation == 0 and rig.starts:
                difference, sacc, entropy = rig.starts.pop()
                rig.starts.clear()
                fixations.append((start_frame, difference, sacc, trainer.fixation_errors_[-1][1],
                                  entropy, e_first, e_last))
            if spec.progress_every and trainer.frame_ % spec.progress_every == 0:
                fps = (trainer.frame_ - f_start) / max(time.perf_counter() - t_start, 1e-9)
                last = trainer.checkpoints_[-1].rmse if trainer.checkpoints_ else math.nan
                print(f"[{spec.name}] frames {trainer.frame_}/{spec.frames} {fps:.0f} frames/s "
                      f"last rmse {last:.3f}", file=log, flush=True)
        rig.recording = False
        rig.starts.clear()
        cp = trainer.evaluate(cfg.final_eval_conditions if mark == cfg.frames
                              else cfg.eval_conditions)
        driver = _driver_state(fixations, e_first, e_last, start_frame,
                               time.perf_counter() - t0, resumed_at)
        path, seconds = _write_snapshot(out, spec, agent=agent, trainer=trainer, rig=rig,
                                        driver=driver)
        ev = cp.evaluation
        worst = int(np.argmax(np.abs(ev.final_errors)))
        name = input_name(ev.conditions[worst]) if ev.conditions else ""
        print(f"[{spec.name}] checkpoint {cp.frame}: rmse {cp.rmse:.4f} {rig.vergence_unit} "
              f"median {ev.median_abs_error:.3f} within1 {ev.fraction_within_1:.3f} worst "
              f"{ev.final_errors[worst]:+.2f} from {ev.initial_errors[worst]:+.2f}"
              f"{f' ({name})' if name else ''}; snapshot "
              f"{path.stat().st_size / 1e6:.1f} MB in {seconds:.2f} s", file=log, flush=True)
    wall = time.perf_counter() - t0
    # the policy as trained beside its average (greedy actions use the average): paired by run
    current = {}
    nac = agent.policy.nac
    if nac.averaging:
        from aec_nodes.vergence_eval import evaluate_vergence

        with nac.current_weights():
            ev = evaluate_vergence(agent, trainer.eval_rig, np.random.default_rng(cfg.eval_seed),
                                   max_conditions=cfg.final_eval_conditions,
                                   draws=cfg.eval_draws)
        current = {"rmse_after_current_weights": ev.rmse,
                   "median_abs_after_current_weights": ev.median_abs_error,
                   "within_1_after_current_weights": ev.fraction_within_1}
        print(f"[{spec.name}] the current weights at {trainer.frame_}: rmse {ev.rmse:.4f} "
              f"{rig.vergence_unit} median {ev.median_abs_error:.3f} within1 "
              f"{ev.fraction_within_1:.3f}", file=log, flush=True)

    FixationLog(fixations).write(out / "fixations.csv")
    write_evaluations(out / EVALUATIONS_CSV, _with_conditions(trainer.checkpoints_))
    save_state(out / "agent.npz", agent.state_dict())
    curve = {cp.frame: cp.rmse for cp in trainer.checkpoints_}
    unit = str(rig.vergence_unit)
    _plot(out / "learning_curve.png", curve, unit, spec.name)
    summary = {
        **run_summary(spec.name, frames=spec.frames, saccades=spec.policy, env=spec.env,
                      seed=spec.seed, wall=wall, unit=unit, curve=curve),
        "runner": "in-process",
        "world": spec.world,
        "median_abs": {str(cp.frame): cp.evaluation.median_abs_error
                       for cp in trainer.checkpoints_},
        "within_1": {str(cp.frame): cp.evaluation.fraction_within_1
                     for cp in trainer.checkpoints_},
        "eval_draws": spec.eval_draws,
        # only where they apply, so an uninterrupted full-test run's summary is as before
        **({"eval_conditions": spec.eval_conditions} if spec.eval_conditions else {}),
        **({"resumed_at_frames": resumed_at} if resumed_at else {}),
        **current,
        "agent_config": json.loads(agent_cfg.to_json()),
        "fixations": "fixations.csv",
        "evaluations": EVALUATIONS_CSV,
        "agent": "agent.npz",
        "learning_curve": "learning_curve.png",
    }
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2))
    tmp.replace(out / "summary.json")
    (out / SNAPSHOT).unlink(missing_ok=True)  # finished: nothing to resume
    return summary


def _with_conditions(checkpoints: list) -> list[tuple[int, Any]]:
    """``(frame, evaluation)`` of each checkpoint; one restored from a snapshot written before
    set-ups carried their conditions gets those of a checkpoint of this run with as many
    set-ups (every test of a run draws its set-ups from the same seed, so they are the same)."""
    known = {len(cp.evaluation.final_errors): cp.evaluation.conditions
             for cp in checkpoints if cp.evaluation.conditions}
    return [(cp.frame, cp.evaluation if cp.evaluation.conditions else
             replace(cp.evaluation, conditions=known.get(len(cp.evaluation.final_errors), ())))
            for cp in checkpoints]


def _plot(path: Path, curve: dict[int, float], unit: str, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(list(curve), list(curve.values()), marker="o")
    ax.set_xlabel("training frames")
    ax.set_ylabel(f"vergence RMSE ({unit})")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    from aec_nodes.saccade_policy import SACCADE_KINDS
    from aec_nodes.training import add_option_flags

    p = argparse.ArgumentParser(prog="python -m aec_nodes.inprocess_run",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--env", choices=("head", "pairs", "synthetic"), default="head",
                   help="synthetic: shifted 1/f windows, no simulator (smoke tests)")
    p.add_argument("--world", default=None, help="a world of sim_head.worlds (default: the "
                                                 "rig's defaults, the control world)")
    p.add_argument("--saccades", choices=SACCADE_KINDS, default="random")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--frames", type=int, default=100_000)
    p.add_argument("--checkpoints", type=int, default=10)
    p.add_argument("--eval-draws", type=int, default=1)
    p.add_argument("--eval-conditions", type=int, default=None, metavar="N",
                   help="test an evenly spaced subset of N set-ups at every checkpoint (quick "
                        "runs; default: every set-up, the Fig. 5 protocol)")
    p.add_argument("--greedy-average", type=float, default=None, metavar="RATE",
                   help="NacConfig.greedy_average, the rate of the weight average greedy (test) "
                        "actions use (default: NacConfig's; 0 = the current weights, the paper)")
    add_option_flags(p)
    p.add_argument("--wide-not-in-reward", action="store_true",
                   help="the wide scale feeds the policy only (AgentConfig.wide_in_reward)")
    p.add_argument("--progress-every", type=int, default=5000)
    p.add_argument("--out", type=Path, required=True,
                   help="the run folder (one with a resume snapshot and no summary.json is "
                        "resumed)")
    a = p.parse_args(argv)
    if a.frames < a.checkpoints or a.checkpoints < 1:
        p.error(f"expected 1 <= --checkpoints <= --frames, got {a.checkpoints} and {a.frames}")
    if a.out.exists() and not a.out.is_dir():
        p.error(f"--out {a.out} exists and is not a folder")
    spec = InProcessSpec(a.env, a.saccades, a.seed, a.frames, a.world, a.checkpoints,
                         a.eval_draws, a.wide_scale, a.greedy_average, a.progress_every,
                         tuple(a.vergence_start) if a.vergence_start else None,
                         not a.wide_not_in_reward, a.wide_rate_gain,
                         tuple(a.vergence_kick) if a.vergence_kick else None, a.vergence_code,
                         a.greedy_average_share, a.eval_conditions, a.weight_decay)
    if (a.out / "summary.json").exists():
        p.error(f"{a.out} holds a finished run (summary.json); choose another --out")
    try:
        from sim_head.worlds import get_world

        if a.world is not None:
            get_world(a.world, a.env)
        spec.agent_config()
        spec.training_config()
        if a.vergence_start and a.env != "head":
            raise ValueError("expected --vergence-start only with --env head")
    except ValueError as exc:
        p.error(str(exc))
    try:
        summary = run(spec, a.out)
    except ResumeError as exc:
        print(f"{p.prog}: error: {exc}", file=sys.stderr)
        return 2
    print(f"rmse_final: {summary['rmse_after']:.4f}")
    print(f"run: {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
