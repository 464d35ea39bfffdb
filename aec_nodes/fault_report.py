"""``python -m aec_nodes.fault_report [--quick] [--out docs/reliability.md] [--seed S]``: the
fault campaign, and its table in the reliability page.

It provokes, one after the other, on a ROS domain it claims (localhost discovery):

- node kills: one training run of the graph of processes (``aec-launch --respawn N``, every
  node with state checkpointing every ``EVERY`` frames) in which each node of the graph, the
  recorder too, is SIGKILLed ``kills`` times at frames drawn from ``--seed``; the run must reach
  its budget, the launcher must count one restart per kill, and its last checkpoint set must
  equal that of an undisturbed run of the same seed (array for array, the head's JSON byte for
  byte). Data lost: per kill, the frames since the set it resumed from, computed again;
- a killed main job: ``python -m aec_nodes.experiment`` SIGKILLed mid-run, then ``--resume``d;
  its summary must list the resume and its last set equal an undisturbed graph's;
- a long fuzz: :func:`aec_nodes.tools.fuzz_topics.run_campaign` (``--depth 10000``);
- a full disk: the recorder on a 2 MiB tmpfs (needs root to mount), as
  ``tests/test_disk_full.py``;
- bad parameters at start: ``aec-launch --set ITEM`` for a node's own refusals and the
  launcher's, as ``tests/test_bad_start.py``.

Only processes below the launchers and main jobs it started are ever signalled (found from
their pids, :func:`aec_nodes.tools.launch.descendants`, and the node's ``__node:=`` argument).
It prints the table ``fault | tried | survived | data lost`` and one ``name: value`` line per
figure, and writes the table into the page between :data:`BEGIN` and :data:`END` (the rest of
the page is kept). Exit status 0 if every fault was survived, 1 if not, 2 on bad options.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aec_nodes.checkpoints import checkpoint_name, newest_complete_set
from aec_nodes.evaluation.pages import replace_block, write_block
from aec_nodes.experiment import (
    GRAPH,
    ROOT,
    ExperimentConfig,
    FrameMonitor,
    graph_overrides,
    savers,
)
from aec_nodes.graph_spec import read_resume_log
from aec_nodes.tools.launch import child_env, descendants, die_with_parent

__all__ = [
    "BEGIN",
    "END",
    "KILLED_NODES",
    "FaultReportError",
    "Row",
    "bad_start_campaign",
    "disk_full_campaign",
    "fuzz_campaign",
    "main",
    "main_job_resume_campaign",
    "node_kill_campaign",
    "render_table",
    "replace_between_markers",
    "write_table",
]

BEGIN = "<!-- fault_report: begin (written by python -m aec_nodes.fault_report; edits are lost) -->"
END = "<!-- fault_report: end -->"
KILLED_NODES = ("sim_head", "encoder", "saliency", "vergence_policy", "saccade_scheduler", "recorder")
DEFAULT_PAGE = ROOT / "docs" / "reliability.md"
BAD_ITEMS = ("encoder.n_features=-1", "encoder.nosuchparam=1", "nosuchnode.x=1",
             "encoder.wide_scale=[1,")  # fmt: skip
JOINT_STATES = "/head/joint_states"
STALL = "sim_head.stall_timeout=1.0"  # the head re-sends a frame after 1 s (tests/helpers.py)


class FaultReportError(Exception):
    """A campaign that cannot run as asked (bad options, a page without room for the table)."""


@dataclass
class Row:
    """One fault of the table, and the figures behind it (``name: value`` lines)."""

    fault: str
    tried: str
    survived: str
    lost: str
    ok: bool
    figures: dict[str, object] = field(default_factory=dict)


# --- the table and the page


def render_table(rows: Iterable[Row]) -> str:
    """The markdown table ``fault | tried | survived | data lost`` of ``rows``."""
    lines = ["| fault | tried | survived | data lost |", "|---|---|---|---|"]
    for r in rows:
        cells = (c.replace("|", "\\|").replace("\n", " ") for c in (r.fault, r.tried, r.survived, r.lost))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def replace_between_markers(text: str, block: str) -> str:
    """``text`` with what lies between :data:`BEGIN` and :data:`END` replaced by ``block``; a
    page without the markers gets them (with ``block``) before its first ``## `` section, or at
    its end. FaultReportError if the markers are there but not once each, in order."""
    try:
        return replace_block(text, block, BEGIN, END)
    except ValueError as error:
        raise FaultReportError(str(error)) from None


def write_table(page: Path, rows: Sequence[Row], command: str) -> None:
    """Write the table of ``rows`` (with the ``command`` that measured it) into ``page``
    between the markers, atomically; the rest of the page is kept as it is."""
    stamp = time.strftime("%Y-%m-%d")
    block = f"Measured by `{command}` ({stamp}):\n\n{render_table(rows)}"
    try:
        write_block(Path(page), block, BEGIN, END)
    except ValueError as error:
        raise FaultReportError(str(error)) from None


# --- processes this campaign started, and only those


def _cmdline(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        state = next(line for line in Path(f"/proc/{pid}/status").read_text().splitlines()
                     if line.startswith("State:"))  # fmt: skip
    except (OSError, StopIteration):
        return False
    return "Z (zombie)" not in state


def _start_time(pid: int) -> int | None:
    """The start time of process ``pid`` (clock ticks since boot, ``/proc/<pid>/stat`` field
    22), or None if it is gone: with the pid it names one process, even after pid reuse."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return int(stat[stat.rindex(")") + 2:].split()[19])


def _identities(pids: Iterable[int]) -> set[tuple[int, int]]:
    """(pid, start time) of the processes ``pids`` that still exist."""
    return {(p, t) for p in pids if (t := _start_time(p)) is not None}


def _still_alive(ident: tuple[int, int]) -> bool:
    """Whether the process seen as ``ident`` (not another with its pid) is still running."""
    pid, start = ident
    return _start_time(pid) == start and _alive(pid)


def node_pids(root: int, node: str) -> list[int]:
    """Pids below process ``root`` running the graph node named ``node`` (``__node:=node``)."""
    return [p for p in descendants(root) if f"__node:={node}" in _cmdline(p) and _alive(p)]


class _Launch:
    """One ``aec-launch`` of the training graph started by this campaign, its log in a file."""

    def __init__(self, workdir: Path, sets: Sequence[str], *args: str, env: dict | None = None) -> None:
        workdir.mkdir(parents=True, exist_ok=True)
        self.log_path = workdir / "launch.log"
        self.err_path = workdir / "stderr.txt"
        argv = [sys.executable, "-m", "aec_nodes.tools.launch", *args]
        for item in sets:
            argv += ["--set", item]
        self.started = time.monotonic()
        with self.log_path.open("w") as out, self.err_path.open("w") as err:
            self.proc = subprocess.Popen(argv, stdout=out, stderr=err, cwd=ROOT, env=env,
                                         preexec_fn=die_with_parent)  # noqa: PLW1509  # fmt: skip
        self.seen: set[tuple[int, int]] = set()  # (pid, start time) of every process seen

    def watch(self) -> None:
        self.seen.update(_identities(descendants(self.proc.pid)))

    def wait(self, timeout: float) -> int:
        deadline = time.monotonic() + timeout
        while self.proc.poll() is None:
            self.watch()
            if time.monotonic() > deadline:
                self.stop()
                raise FaultReportError(f"aec-launch still running after {timeout:.0f} s")
            time.sleep(0.05)
        return self.proc.returncode

    def stop(self, timeout: float = 90.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                _kill_left(_identities(descendants(self.proc.pid)))
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode

    def left(self) -> list[tuple[int, int]]:
        """Processes seen below the launcher that are still alive (after it ended), as
        (pid, start time)."""
        return sorted(i for i in self.seen if i[0] != self.proc.pid and _still_alive(i))

    def tail(self, n: int = 15) -> str:
        return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])

    def stderr_lines(self) -> list[str]:
        return [x for x in self.err_path.read_text(errors="replace").splitlines() if x.strip()]


def _kill_left(idents: Iterable[tuple[int, int]]) -> None:
    """SIGKILL the processes seen as (pid, start time) that still run (never a process that
    took over one of their pids)."""
    for ident in idents:
        if not _still_alive(ident):
            continue
        try:
            os.kill(ident[0], signal.SIGKILL)
        except ProcessLookupError:
            pass


def _wait_for_set(folder: Path, frames: int, alive: Callable[[], bool], timeout: float,
                  on_wait: Callable[[], None] = lambda: time.sleep(0.5)) -> None:  # fmt: skip
    deadline = time.monotonic() + timeout
    while (found := newest_complete_set(folder, savers())) is None or found.frames < frames:
        if not alive():
            raise FaultReportError(f"the graph ended before the checkpoint set at {frames}")
        if time.monotonic() > deadline:
            raise FaultReportError(f"no checkpoint set at {frames} after {timeout:.0f} s")
        on_wait()


def state_differences(a: Path, b: Path, frames: int) -> list[str]:
    """What differs between two checkpoint folders' sets at ``frames`` (each saving node's
    arrays, the head's JSON text); empty: the same state bit for bit."""
    out = []
    for node in savers():
        suffix = ".json" if node == "sim_head" else ".npz"
        pa, pb = (Path(f) / checkpoint_name(node, frames, suffix) for f in (a, b))
        if not (pa.is_file() and pb.is_file()):
            out.append(f"{node}: file missing")
        elif suffix == ".json":
            if pa.read_text() != pb.read_text():
                out.append(f"{node}: JSON differs")
        else:
            with np.load(pa) as x, np.load(pb) as y:
                if sorted(x.files) != sorted(y.files):
                    out.append(f"{node}: other arrays")
                    continue
                out += [f"{node}: {k}" for k in x.files
                        if x[k].dtype != y[k].dtype or not np.array_equal(x[k], y[k])]  # fmt: skip
    return out


def _bag_readable(bag: Path) -> bool:
    from aec_nodes.bagio import BagReader

    try:
        with BagReader(bag) as reader:
            reader.summary()
    except Exception:  # noqa: BLE001 (any failure to read is the answer)
        return False
    return True


def _reindexed_readable(bag: Path) -> bool:
    """Whether ``aec-bag reindex`` (:func:`aec_nodes.bagio.reindex`) makes ``bag`` readable."""
    from aec_nodes.bagio import reindex

    try:
        reindex(bag)
    except Exception:  # noqa: BLE001 (any failure to recover is the answer)
        return False
    return _bag_readable(bag)


def _run_sets(run_dir: Path, frames: int, every: int, seed: int, *extra: str) -> list[str]:
    """The main job's ``--set`` items (:func:`aec_nodes.experiment.graph_overrides`) for a run
    of ``frames`` with every node with state checkpointing every ``every`` frames."""
    cfg = ExperimentConfig(frames=frames, n_checkpoints=frames // every, seed=seed,
                           run_name=run_dir.name, bags_dir=run_dir.parent)  # fmt: skip
    return [*graph_overrides(cfg, run_dir), *extra]


def _undisturbed(run_dir: Path, frames: int, every: int, seed: int, *args: str,
                 sets: Sequence[str] = (), timeout: float) -> Path:  # fmt: skip
    """Run the graph (launcher ``args``, ``sets`` on top of the run's) without faults to
    ``frames``; its checkpoint folder."""
    run = _Launch(run_dir, _run_sets(run_dir, frames, every, seed, *sets), str(GRAPH), *args)
    try:
        _wait_for_set(run_dir / "checkpoints", frames, lambda: run.proc.poll() is None, timeout)
    finally:
        run.stop()
    return run_dir / "checkpoints"


# --- the faults


def node_kill_campaign(workdir: Path, *, nodes: Sequence[str] = KILLED_NODES, kills: int = 3,
                       frames: int = 2000, every: int = 250, seed: int = 0,
                       compare: bool = True, log: Callable[[str], None] = print) -> Row:  # fmt: skip
    """Each of ``nodes`` SIGKILLed ``kills`` times in one ``--respawn`` run (processes) of
    ``frames`` frames, at frames drawn from ``seed`` after the first checkpoint set; with
    ``compare``, the last set against an undisturbed run's."""
    rng = random.Random(seed)
    n = len(nodes) * kills
    targets = sorted(rng.sample(range(every + 20, frames - 20), n))
    order = [node for node in nodes for _ in range(kills)]
    rng.shuffle(order)
    run_dir = workdir / "respawned"
    ckpt = run_dir / "checkpoints"
    t0 = time.monotonic()
    sets = _run_sets(run_dir, frames, every, seed, STALL)
    run = _Launch(run_dir, sets, str(GRAPH), "--respawn", str(n))
    monitor = FrameMonitor(JOINT_STATES, _joint_state())
    kills_done: list[dict] = []
    failure = ""
    try:
        for target, node in zip(targets, order):
            deadline = time.monotonic() + 600
            while monitor.frame < target:
                if run.proc.poll() is not None or time.monotonic() > deadline:
                    raise FaultReportError(f"frame {target} never came (kill {len(kills_done) + 1})")
                monitor.spin_for(0.05)
            pids = node_pids(run.proc.pid, node)
            if len(pids) != 1:
                raise FaultReportError(f"expected one process of {node}, found {pids}")
            os.kill(pids[0], signal.SIGKILL)
            at = monitor.frame
            while len(read_resume_log(ckpt)) <= len(kills_done):
                if run.proc.poll() is not None or time.monotonic() > deadline:
                    raise FaultReportError(f"no respawn after {node} was killed at frame {at}")
                monitor.spin_for(0.1)
            entry = read_resume_log(ckpt)[len(kills_done)]
            kills_done.append({"node": node, "frame": at, "resumed_at": entry["frames"]})
            log(f"fault_report: kill {len(kills_done)}/{n}: {node} at frame {at}, "
                f"resumed from {entry['frames']}")  # fmt: skip
            monitor.frame = -1  # the resumed graph counts again from its set's frame
        _wait_for_set(ckpt, frames, lambda: run.proc.poll() is None, 900,
                      on_wait=lambda: monitor.spin_for(0.5))  # fmt: skip
    except FaultReportError as exc:
        failure = str(exc)
        log(f"fault_report: node kills: {exc}\n{run.tail()}")
    finally:
        monitor.close()
        status = run.stop()
    wall = time.monotonic() - t0
    out = run.log_path.read_text(errors="replace")
    found = re.search(r"all nodes stopped \(exit status (\d+)\); (\d+) restart\(s\)", out)
    restarts = int(found.group(2)) if found else -1
    lost = [k["frame"] - k["resumed_at"] for k in kills_done]
    bags = sorted(p for p in run_dir.glob("bag*") if p.is_dir())
    readable = [b.name for b in bags if _bag_readable(b)]
    # a part the recorder was writing when killed has no footer: the documented way back
    recovered = [b.name for b in bags if b.name not in readable and _reindexed_readable(b)]
    diffs: list[str] | None = None
    if compare and not failure:
        t1 = time.monotonic()
        plain = _undisturbed(workdir / "undisturbed", frames, every, seed, sets=[STALL], timeout=900)
        diffs = state_differences(plain, ckpt, frames)
        log(f"fault_report: undisturbed run {time.monotonic() - t1:.0f} s; differences: {diffs}")
    ok = not failure and status == 0 and restarts == n and len(kills_done) == n and not diffs
    per_node = {node: sum(k["node"] == node for k in kills_done) for node in nodes}
    figures = {
        "node kills tried": n, "node kills done": len(kills_done),
        "node kills per node": ", ".join(f"{k} {v}" for k, v in per_node.items()),
        "node kills restarts counted": restarts, "node kills exit status": status,
        "node kills frames redone total": sum(lost),
        "node kills frames redone max": max(lost, default=0),
        "node kills frames redone mean": round(float(np.mean(lost)), 1) if lost else 0,
        "node kills wall s": round(wall),
        "node kills bags readable": f"{len(readable)} of {len(bags)}",
        "node kills bags readable after reindex": f"{len(readable) + len(recovered)} of {len(bags)}",
        "node kills final state equals undisturbed": ("not compared" if diffs is None else
                                                      "yes" if not diffs else "no: " + "; ".join(diffs[:5])),
    }  # fmt: skip
    if failure:
        figures["node kills failure"] = failure
    unreadable = [b.name for b in bags if b.name not in readable and b.name not in recovered]
    survived = (f"{'yes' if ok else 'NO'}: {len(kills_done)} of {n} kills respawned, launcher exit "
                f"status {status}, `{restarts} restart(s)` counted, budget reached in {wall:.0f} s"
                + ("" if diffs is None else
                   "; last checkpoint set equal to an undisturbed run's bit for bit" if not diffs
                   else f"; last set DIFFERS from an undisturbed run's ({len(diffs)} arrays)"))  # fmt: skip
    return Row(
        fault="a node SIGKILLed mid-run (each node 3 times)" if kills == 3 else
              f"a node SIGKILLed mid-run (each node {kills} times)",
        tried=(f"`aec-launch` training graph, processes, `--respawn {n}`, {frames} frames, every "
               f"node with state checkpointing every {every}; {', '.join(f'`{x}`' for x in nodes)} "
               f"each SIGKILLed {kills} times at frames drawn from seed {seed}"),
        survived=survived,
        lost=(f"frames computed again: {sum(lost)} in all, {max(lost, default=0)} at most, "
              f"{np.mean(lost) if lost else 0:.0f} on average (kill frame - resume frame); the "
              f"recorder's killed bags are cut ({len(readable)} of {len(bags)} open as written, "
              f"{len(readable) + len(recovered)} after `aec-bag reindex`"
              + (f"; not: {', '.join(unreadable)}" if unreadable else "") + ")"),
        ok=ok, figures=figures,
    )  # fmt: skip


def _joint_state() -> type:
    from sensor_msgs.msg import JointState

    return JointState


def main_job_resume_campaign(workdir: Path, *, frames: int = 400, seed: int = 0,
                             log: Callable[[str], None] = print) -> Row:  # fmt: skip
    """The main job (composed) SIGKILLed at a frame drawn from ``seed``, then ``--resume``d;
    its last set against an undisturbed graph's of the same options."""
    kill_at = random.Random(seed).randrange(frames // 4, frames * 3 // 4)
    name = f"killed_main_job_seed{seed}"
    argv = [sys.executable, "-m", "aec_nodes.experiment", "--frames", str(frames), "--seed",
            str(seed), "--run-name", name, "--bags-dir", str(workdir)]  # fmt: skip
    run_dir = workdir / name
    t0 = time.monotonic()
    failure, at, resumed_at, status = "", -1, -1, None
    seen: set[tuple[int, int]] = set()  # (pid, start time)
    with (workdir / "main_job_first.log").open("w") as out:
        job = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT,
                               preexec_fn=die_with_parent)  # noqa: PLW1509  # fmt: skip
    monitor = FrameMonitor(JOINT_STATES, _joint_state())
    try:
        deadline = time.monotonic() + 600
        while monitor.frame < kill_at and job.poll() is None and time.monotonic() < deadline:
            seen.update(_identities(descendants(job.pid)))
            monitor.spin_for(0.05)
        seen.update(_identities(descendants(job.pid)))
        if job.poll() is None and monitor.frame >= kill_at:
            job.kill()
            at = monitor.frame
        else:
            failure = f"frame {kill_at} never came (main job status {job.poll()})"
        job.wait()
    finally:
        monitor.close()
    deadline = time.monotonic() + 60
    while [i for i in seen if _still_alive(i)] and time.monotonic() < deadline:
        time.sleep(0.2)  # the launcher and its nodes stop on their parent's death
    left = [i for i in seen if _still_alive(i)]
    _kill_left(left)
    if not failure:
        log(f"fault_report: main job killed at frame {at}; resuming")
        with (workdir / "main_job_resume.log").open("w") as out:
            status = subprocess.run([sys.executable, "-m", "aec_nodes.experiment", "--resume",
                                     str(run_dir)], stdout=out, stderr=subprocess.STDOUT, cwd=ROOT,
                                    timeout=1800, check=False).returncode  # fmt: skip
    summary_path = run_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    resumes = summary.get("resumes", [])
    if resumes:
        resumed_at = resumes[0]["frames"]
    wall = time.monotonic() - t0
    diffs = None
    if status == 0 and summary:
        every = frames // ExperimentConfig.n_checkpoints
        plain = _undisturbed(workdir / "main_job_undisturbed", frames, every, seed, "--composed",
                             timeout=900)  # fmt: skip
        diffs = state_differences(plain, run_dir / "checkpoints", frames)
    ok = (not failure and status == 0 and len(resumes) == 1 and not left and diffs == [])
    figures = {
        "main job killed at frame": at, "main job resumed from frame": resumed_at,
        "main job resume exit status": status, "main job processes left after the kill": len(left),
        "main job summary resumes": len(resumes), "main job wall s": round(wall),
        "main job final state equals undisturbed": ("not compared" if diffs is None else
                                                    "yes" if not diffs else "no: " + "; ".join(diffs[:5])),
    }  # fmt: skip
    if failure:
        figures["main job failure"] = failure
    return Row(
        fault="the main job SIGKILLed mid-run",
        tried=(f"`python -m aec_nodes.experiment --frames {frames} --seed {seed}` (composed, "
               f"checkpoints every {frames // 10}), SIGKILL at frame {at}, then `--resume RUN_DIR`"),
        survived=(f"{'yes' if ok else 'NO'}: launcher and nodes gone after the kill "
                  f"({len(left)} left), the resume ended with status {status}, `summary.json` lists "
                  f"{len(resumes)} resume(s) (from frame {resumed_at})"
                  + ("" if diffs is None else "; last set equal to an undisturbed graph's bit for bit"
                     if not diffs else f"; last set DIFFERS ({len(diffs)} arrays)")),
        lost=(f"{at - resumed_at} frames computed again (kill frame - resume frame)"
              if resumed_at >= 0 else "the run"),
        ok=ok, figures=figures,
    )  # fmt: skip


def fuzz_campaign(workdir: Path, *, seconds: float = 60.0, seed: int = 0,
                  log: Callable[[str], None] = print) -> Row:  # fmt: skip
    """:func:`aec_nodes.tools.fuzz_topics.run_campaign` for ``seconds`` (processes, deep queues)."""
    from aec_nodes.tools.fuzz_topics import FuzzError, run_campaign

    t0 = time.monotonic()
    try:
        result = run_campaign(seconds=seconds, rate=250.0, seed=seed, depth=10_000,
                              graph_log=workdir / "fuzz_launch.log", log=log)  # fmt: skip
    except FuzzError as exc:
        return Row("bad messages on every subscribed topic (long fuzz)", f"{seconds:.0f} s",
                   f"NO: {exc}", "-", ok=False, figures={"fuzz failure": str(exc)})  # fmt: skip
    sent = sum(result.sent.values())
    counted = min((result.counted.get(node, {}).get(t, 0) / n
                   for t, n in result.sent.items() for node in result.subscribers[t] if n),
                  default=0.0)  # fmt: skip
    figures = {"fuzz topics": len(result.sent), "fuzz messages sent": sent,
               "fuzz smallest share counted by a subscriber": round(counted, 4),
               "fuzz node deaths": len(result.deaths), **{f"fuzz frame {k}": v
               for k, v in result.frames.items()}, "fuzz wall s": round(time.monotonic() - t0)}  # fmt: skip
    frames = result.frames
    return Row(
        fault="bad messages on every subscribed topic (long fuzz)",
        tried=(f"`python -m aec_nodes.tools.fuzz_topics --seconds {seconds:.0f} --depth 10000 --seed "
               f"{seed}` (processes): {len(result.sent)} topics, {sent} bad messages"),
        survived=(f"{'yes' if result.ok else 'NO'}: {len(result.deaths)} node deaths"
                  + (f" ({', '.join(result.deaths)})" if result.deaths else "")
                  + f"; every subscriber counted {counted:.0%} of its topic's bad messages at the "
                  f"least; lock-step frames {frames.get('at fuzz start')} -> "
                  f"{frames.get('at fuzz end')}, then {frames.get('after')}"),
        lost="none: bad messages dropped and counted" if result.ok else "see the figures",
        ok=result.ok, figures=figures,
    )  # fmt: skip


def disk_full_campaign(workdir: Path, *, size: str = "2m", log: Callable[[str], None] = print) -> Row:
    """The training graph (processes) recording onto a ``size`` tmpfs; exit 3, one line, a bag
    that reads."""
    fault = "full disk under the recorder"
    mnt = workdir / "disk"
    mnt.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)],
                          capture_output=True, text=True, check=False)  # fmt: skip
    if done.returncode != 0:
        why = done.stderr.strip() or "mount refused"
        return Row(fault, f"tmpfs of {size}", f"not tried: cannot mount ({why}; needs root)", "-",
                   ok=False, figures={"disk full": f"not tried: {why}"})  # fmt: skip
    try:
        env = dict(os.environ, TMPDIR=str(workdir))
        run = _Launch(workdir / "disk_full", [f"recorder.output={mnt / 'bag'}"], "aec_nodes",
                      "train_head.launch.yaml", env=env)  # fmt: skip
        try:
            status = run.wait(300)
        except FaultReportError as exc:
            return Row(fault, f"tmpfs of {size}", f"NO: {exc}", "-", ok=False)
        wall = time.monotonic() - run.started
        lines = run.stderr_lines()
        left = run.left()
        _kill_left(left)
        found = re.search(r"holds its first (\d+) of the (\d+) messages", " ".join(lines))
        kept, written = (int(found.group(1)), int(found.group(2))) if found else (-1, -1)
        info = subprocess.run([sys.executable, "-m", "aec_nodes.tools.bag", "info", str(mnt / "bag")],
                              capture_output=True, text=True, cwd=ROOT, check=False)  # fmt: skip
        got = re.search(r"^Messages:\s+(\d+)$", info.stdout, re.MULTILINE)
        counted = int(got.group(1)) if got else -1
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)
    ok = status == 3 and len(lines) == 1 and kept > 0 and counted == kept and not left
    return Row(
        fault=fault,
        tried=f"`aec-launch aec_nodes train_head.launch.yaml --set recorder.output=DIR/bag`, DIR a "
              f"{size.upper().replace('M', ' MiB')} tmpfs (processes)",
        survived=(f"{'yes' if ok else 'NO'}: exit status {status} after {wall:.1f} s, {len(lines)} "
                  f"stderr line(s), `aec-bag info` reads {counted} messages, {len(left)} "
                  "processes left"),
        lost=f"kept {kept} of {written} messages written (those after the last flush)",
        ok=ok, figures={"disk full exit status": status, "disk full stderr lines": len(lines),
                        "disk full kept": kept, "disk full written": written,
                        "disk full bag info messages": counted, "disk full wall s": round(wall, 1)},
    )  # fmt: skip


def bad_start_campaign(workdir: Path, *, items: Sequence[str] = BAD_ITEMS,
                       log: Callable[[str], None] = print) -> Row:  # fmt: skip
    """``aec-launch ... record:=false --set ITEM`` for each of ``items``: exit 2, one
    ``aec-launch: error:`` line, nothing left running."""
    results = []
    env = dict(os.environ, TMPDIR=str(workdir))
    for i, item in enumerate(items):
        run = _Launch(workdir / f"bad_start_{i}", [item], "aec_nodes", "train_head.launch.yaml",
                      "record:=false", env=env)  # fmt: skip
        status = run.wait(180)
        lines = run.stderr_lines()
        left = run.left()
        _kill_left(left)
        one = len(lines) == 1 and lines[0].startswith("aec-launch: error: ")
        results.append((item, status, one, len(left), time.monotonic() - run.started))
        log(f"fault_report: --set {item}: status {status}, {len(lines)} stderr line(s)")
    ok = all(s == 2 and one and not left for _, s, one, left, _ in results)
    walls = [w for *_, w in results]
    return Row(
        fault="bad parameter at start",
        tried="`aec-launch aec_nodes train_head.launch.yaml record:=false --set ITEM` with "
              + ", ".join(f"`{i}`" for i in items),
        survived=(f"{'yes' if ok else 'NO'}: "
                  + "; ".join(f"`{i}` exit {s}, {'one error line' if one else 'NOT one error line'}"
                              f"{f', {n} processes left' if n else ''}" for i, s, one, n, _ in results)
                  + f" ({min(walls):.1f}-{max(walls):.1f} s each)"),
        lost="nothing ran",
        ok=ok, figures={f"bad start {i} exit status": s for i, s, *_ in results},
    )  # fmt: skip


# --- the command line


def run_all(workdir: Path, *, quick: bool, seed: int, log: Callable[[str], None]) -> list[Row]:
    """Every fault in turn on one claimed ROS domain; ``quick``: smaller budgets."""
    from aec_nodes.tools.ros_domain import claim_domain

    if "ROS_DOMAIN_ID" not in os.environ:
        os.environ["ROS_DOMAIN_ID"] = str(claim_domain(120, 220, random.Random(os.getpid())))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    for var, value in child_env().items():  # one BLAS thread in this process's children too
        os.environ.setdefault(var, value)
    log(f"fault_report: ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, work in {workdir}")
    steps = [
        ("bad_start", lambda d: bad_start_campaign(d, items=BAD_ITEMS[::3] if quick else BAD_ITEMS, log=log)),
        ("disk_full", lambda d: disk_full_campaign(d, log=log)),
        ("fuzz", lambda d: fuzz_campaign(d, seconds=10.0 if quick else 60.0, seed=seed, log=log)),
        ("main_job", lambda d: main_job_resume_campaign(d, frames=400, seed=seed, log=log)),
        ("node_kills", lambda d: node_kill_campaign(d, kills=1 if quick else 3,
                                                    frames=1000 if quick else 2000, seed=seed,
                                                    compare=not quick, log=log)),
    ]  # fmt: skip
    rows = []
    for name, step in steps:
        folder = workdir / name
        folder.mkdir(parents=True, exist_ok=True)
        t0 = time.monotonic()
        rows.append(step(folder))
        log(f"fault_report: {name} done in {time.monotonic() - t0:.0f} s")
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: ``python -m aec_nodes.fault_report``."""
    parser = argparse.ArgumentParser(prog="fault_report", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="smaller budgets: each node killed once in 1 000 frames, 10 s of fuzz")
    parser.add_argument("--out", type=Path, default=DEFAULT_PAGE,
                        help="the page the table goes into, between its markers (default "
                             "docs/reliability.md)")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="seed of the kill frames and the fuzz")
    parser.add_argument("--workdir", type=Path, help="keep the runs here (default: a temporary folder)")
    args = parser.parse_args(argv)
    try:
        if args.seed < 0:
            raise FaultReportError(f"expected --seed >= 0, got {args.seed}")
        if not args.out.parent.is_dir():
            raise FaultReportError(f"--out: expected a file in an existing folder, got {args.out}")
        if args.out.exists():
            replace_between_markers(args.out.read_text(), "")  # refused now, not after the runs
        if args.workdir is not None and args.workdir.exists() and any(args.workdir.iterdir()):
            raise FaultReportError(f"--workdir: expected a new or empty folder, got {args.workdir}")
    except FaultReportError as exc:
        print(f"fault_report: error: {exc}", file=sys.stderr)
        return 2

    def log(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    command = "python -m aec_nodes.fault_report" + (" --quick" if args.quick else "") + f" --seed {args.seed}"
    with tempfile.TemporaryDirectory(prefix="aec-faults-") as tmp:
        workdir = args.workdir if args.workdir is not None else Path(tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        rows = run_all(workdir.resolve(), quick=args.quick, seed=args.seed, log=log)
    print(render_table(rows), end="")
    for row in rows:
        for name, value in row.figures.items():
            print(f"{name}: {value}")
    write_table(args.out, rows, command)
    print(f"table written to {args.out}")
    return 0 if all(r.ok for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
