"""Sweep: saccade policies x seeds x environments (or worlds), each run trained and evaluated.

Two runners train each run. ``--runner graph`` (the default) starts the recorded node graph
(``python -m aec_nodes.experiment``, head only). ``--runner in-process`` trains with the same
cores and schedule without ROS (``python -m aec_nodes.inprocess_run``, one core per run), on
the head or the stereo pairs, in any world of ``sim_head.worlds`` (``--worlds``); its runs
carry per-fixation records for Figs. 7, 11 and 12 instead of a bag.

Runs are dispatched through Dask distributed: by default a local cluster with one worker process
per core; ``--scheduler tcp://host:8786`` sends them to an existing cluster spanning several
machines instead. Each run is one ``python -m aec_nodes.experiment`` process tree on its own
ROS domain, working in a scratch folder on the worker; its folder (bag, checkpoints, evaluation)
comes back to the sweep folder as a tar archive, so workers need no shared filesystem.

The sweep is resumable: a run whose folder holds ``summary.json`` is not redone. A failed run is
reported (its log is kept in ``<sweep>/failed/<run>.log``) and does not stop the others. At the
end the comparison report across all finished runs is written to ``<sweep>/comparison/``.

On a local cluster in-process runs work in ``<sweep>/unfinished/<run>/`` instead of a scratch
folder, so a run cut short (the sweep killed, the machine restarted) keeps its resume snapshot
there (``aec_nodes.inprocess_run`` writes one at every checkpoint) and the next sweep continues
it from its last checkpoint, to the result an uninterrupted run gives; the folder goes once the
run is stored under ``runs/``. With ``--scheduler`` runs work in scratch folders on the workers
and a cut run starts again.

Examples::

    python -m aec_nodes.sweep --out runs/sweep-head --policies random lbaim --seeds 0 1 2 \\
        --env head --frames 30000
    python -m aec_nodes.sweep --runner in-process --out runs/headline --seeds 0 1 2 3 4 5 6 7 \\
        --worlds head_natural pairs_natural --frames 100000
"""

from __future__ import annotations

import argparse
import io
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from aec_nodes.tools.ros_domain import (
    MAX_DOMAIN,
    claim_domain,
    hold_domain,
    holds_domain,
    release_domain,
)

POLICIES = ("random", "itti", "aim", "gbaim", "lbaim")
RUNNERS = ("graph", "in-process")
# The graph runs the simulated head only: the head node has no stereo-pair mode yet (the pairs
# environment trains in-process).
ENVIRONMENTS = {"graph": ("head",), "in-process": ("head", "pairs", "synthetic")}


@dataclass(frozen=True)
class RunSpec:
    """One training run of the sweep; ``name`` is its folder under ``<sweep>/runs``."""

    policy: str
    seed: int
    env: str
    frames: int
    domain_id: int
    extra_args: tuple[str, ...] = ()
    runner: str = "graph"
    world: str | None = None

    @property
    def name(self) -> str:
        return f"{self.world or self.env}-{self.policy}-s{self.seed}"

    def command(self, out_root: str) -> list[str]:
        """The run's command line; its folder is ``<out_root>/<name>``."""
        if self.runner == "in-process":
            return [
                sys.executable, "-m", "aec_nodes.inprocess_run", "--env", self.env,
                *(["--world", self.world] if self.world else []), "--saccades", self.policy,
                "--seed", str(self.seed), "--frames", str(self.frames),
                "--out", str(Path(out_root) / self.name), *self.extra_args,
            ]  # fmt: skip
        return [
            sys.executable, "-m", "aec_nodes.experiment",
            "--frames", str(self.frames), "--saccades", self.policy, "--env", self.env,
            "--seed", str(self.seed), "--bags-dir", out_root, "--run-name", self.name,
            *self.extra_args,
        ]  # fmt: skip


@dataclass(frozen=True)
class RunOutcome:
    name: str
    ok: bool
    seconds: float
    archive: bytes  # tar.gz of the run folder (ok) or of its log (failed)
    message: str


def execute_run(spec: RunSpec, work_root: str | None = None) -> RunOutcome:
    """Run one experiment on the worker in a scratch folder and return its folder as tar.gz.

    Executed on a Dask worker, possibly on another machine: it only needs the project installed
    there. The child gets its own ROS domain and localhost-only discovery; an in-process run
    also one BLAS thread (one run per core). ``work_root`` (in-process runs): work in
    ``<work_root>/<name>`` instead, a folder kept until the run finishes, so that a run cut
    short resumes from its snapshot there the next time (``aec_nodes.inprocess_run``).
    """
    start = time.monotonic()
    if work_root is not None and spec.runner == "in-process":
        Path(work_root).mkdir(parents=True, exist_ok=True)
        return _execute_in(spec, Path(work_root), start)
    with tempfile.TemporaryDirectory(prefix=f"aec-{spec.name}-") as scratch:
        return _execute_in(spec, Path(scratch), start)


def _execute_in(spec: RunSpec, root: Path, start: float) -> RunOutcome:
    """:func:`execute_run` with the run's folder and log under ``root``."""
    from aec_nodes.inprocess_run import snapshot_frame

    run_dir = root / spec.name
    log_path = root / f"{spec.name}.log"
    # The run's domain is held while it lasts, so main jobs and test sessions claim others
    # meanwhile; one that another live process holds (a main job or a test session that
    # took it first) stays that process's, and the run claims a free one instead.
    domain, taken = spec.domain_id, False
    if spec.runner == "graph" and not holds_domain(domain):
        taken = hold_domain(domain)
        if not taken:
            domain, taken = claim_domain(100, MAX_DOMAIN), True
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if spec.runner == "in-process":
        env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cmd = spec.command(str(root))
    resumed = snapshot_frame(run_dir) if spec.runner == "in-process" else None
    rc = 0
    try:
        # a kept folder's log goes on (append), so it also tells what the cut attempt did
        with open(log_path, "a") as log:
            if (run_dir / "summary.json").exists():  # finished, then cut before it was stored
                log.write(f"{run_dir} holds a finished run: not run again\n")
            else:
                if resumed is not None:
                    log.write(f"resuming from the snapshot at frame {resumed}\n")
                log.write(" ".join(cmd) + "\n")
                if domain != spec.domain_id:
                    log.write(f"ROS_DOMAIN_ID {spec.domain_id} is another process's: this run "
                              f"uses {domain}\n")  # fmt: skip
                log.flush()
                rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, env=env).returncode
    finally:
        if taken:
            release_domain(domain)
    ok = rc == 0 and (run_dir / "summary.json").exists()
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        if ok:
            tar.add(log_path, arcname=f"{spec.name}/experiment.log")
            tar.add(run_dir, arcname=spec.name)
        else:
            tar.add(log_path, arcname=f"{spec.name}.log")
    message = "ok" if ok else f"experiment exited with {rc}"
    if resumed is not None:
        message += f" (resumed at frame {resumed})"
    return RunOutcome(spec.name, ok, time.monotonic() - start, buffer.getvalue(), message)


def plan_runs(
    policies: list[str], seeds: list[int], envs: list[str], frames: int, domain_base: int,
    extra_args: tuple[str, ...] = (), *, runner: str = "graph", worlds: list[str] | None = None,
) -> list[RunSpec]:  # fmt: skip
    """All combinations, each with a distinct ROS domain id so concurrent runs never cross-talk.

    ``worlds`` (in-process only) replaces ``envs``: each world names its environment
    (``sim_head.worlds``)."""
    if runner not in RUNNERS:
        raise ValueError(f"expected a runner in {RUNNERS}, got {runner!r}")
    for what, items in (("policies", policies), ("seeds", seeds), ("environments", envs),
                        ("worlds", worlds or [])):
        if len(set(items)) != len(items):
            raise ValueError(f"expected distinct {what}, got {list(items)}")
    if worlds:
        if runner != "in-process":
            raise ValueError("expected --worlds only with --runner in-process")
        from sim_head.worlds import WORLDS

        unknown = [w for w in worlds if w not in WORLDS]
        if unknown:
            raise ValueError(f"expected worlds among {sorted(WORLDS)}, got {unknown}")
        places = [(WORLDS[w].env, w) for w in worlds]
    else:
        bad = [e for e in envs if e not in ENVIRONMENTS[runner]]
        if bad:
            raise ValueError(f"expected environments among {ENVIRONMENTS[runner]} for the "
                             f"{runner} runner, got {bad}")
        places = [(e, None) for e in envs]
    # seed by seed, so that a sweep stopped early holds whole pairs of policies to compare
    combos = [(e, w, p, s) for e, w in places for s in seeds for p in policies]
    last = domain_base + len(combos) - 1
    if runner == "graph" and last > MAX_DOMAIN:  # in-process runs use no ROS
        msg = f"domain ids {domain_base}..{last} exceed {MAX_DOMAIN}, the highest ROS_DOMAIN_ID"
        raise ValueError(msg)
    return [RunSpec(p, s, e, frames, domain_base + i, extra_args, runner, w)
            for i, (e, w, p, s) in enumerate(combos)]


def check_plan(sweep_dir: Path, specs: list[RunSpec]) -> list[dict]:
    """Refuse to resume a sweep folder planned with other options (budget, runner, extra
    options, ...): its finished runs would be mixed with runs of another kind. More or fewer
    seeds or policies are fine; a run of the same name must have the same spec. Returns the
    plan to store: the runs planned before and these, by name."""
    stored = sweep_dir / "sweep.json"
    entries = json.loads(stored.read_text()) if stored.exists() else []
    named = [(RunSpec(**{**d, "extra_args": tuple(d.get("extra_args", ()))}).name, d)
             for d in entries]
    old = {name: {k: v for k, v in d.items() if k != "domain_id"} for name, d in named}
    for spec in specs:
        new = {k: v for k, v in asdict(spec).items() if k != "domain_id"}
        new["extra_args"] = list(new["extra_args"])
        was = old.get(spec.name)
        if was is not None:
            was = {**was, "extra_args": list(was.get("extra_args", ())),
                   "runner": was.get("runner", "graph"), "world": was.get("world")}
            if was != new:
                diff = sorted(k for k in new if was.get(k) != new[k])
                raise ValueError(f"{sweep_dir} holds run {spec.name} planned with other "
                                 f"{', '.join(diff)} ({[was[k] for k in diff]} against "
                                 f"{[new[k] for k in diff]}); resume with the same options "
                                 f"or choose another --out")
    names = {s.name for s in specs}
    return [d for name, d in named if name not in names] + [asdict(s) for s in specs]


def is_finished(sweep_dir: Path, spec: RunSpec) -> bool:
    return (sweep_dir / "runs" / spec.name / "summary.json").exists()


def store_outcome(sweep_dir: Path, outcome: RunOutcome) -> None:
    """Unpack a run's archive into the sweep folder (runs/ when ok, failed/ otherwise)."""
    target = sweep_dir / ("runs" if outcome.ok else "failed")
    target.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(outcome.archive), mode="r:gz") as tar:
        tar.extractall(target, filter="data")


def run_sweep(
    sweep_dir: Path, specs: list[RunSpec], *, workers: int, scheduler: str | None
) -> list[RunOutcome]:
    """Dispatch the unfinished runs through Dask and collect them as they complete."""
    from distributed import Client, LocalCluster, as_completed

    from aec_nodes.inprocess_run import SNAPSHOT_VERSION, snapshot_frame, snapshot_version

    todo = [s for s in specs if not is_finished(sweep_dir, s)]
    for spec in specs:
        if spec not in todo:
            print(f"[sweep] {spec.name}: finished before, skipped", flush=True)
    if not todo:
        return []
    # in-process runs work in the sweep folder, where a cut run's snapshot survives the sweep
    work_root = None if scheduler else sweep_dir.resolve() / "unfinished"
    for spec in todo:
        frame = None if work_root is None or spec.runner != "in-process" else \
            snapshot_frame(work_root / spec.name)
        if frame is None:
            continue
        version = snapshot_version(work_root / spec.name)
        if version != SNAPSHOT_VERSION:
            print(f"[sweep] {spec.name}: its snapshot ({work_root / spec.name}) is of version "
                  f"{version}, this code resumes version {SNAPSHOT_VERSION} only: the run will "
                  "be refused; remove that folder to run it afresh", flush=True)
        else:
            print(f"[sweep] {spec.name}: resuming the cut run from its snapshot at frame "
                  f"{frame} ({work_root / spec.name})", flush=True)
    if scheduler:
        client = Client(scheduler)
        cluster = None
    else:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = Client(cluster)
    outcomes = []
    try:
        futures = [client.submit(execute_run, spec, None if work_root is None else str(work_root),
                                 key=f"run-{spec.name}", pure=False)
                   for spec in todo]  # fmt: skip
        for done, future in enumerate(as_completed(futures), start=1):
            try:
                outcome = future.result()
            except Exception as error:  # a worker died: report, keep the others going
                name = future.key.removeprefix("run-")
                outcome = RunOutcome(name, False, 0.0, _log_archive(name, repr(error)), repr(error))
            store_outcome(sweep_dir, outcome)
            if outcome.ok and work_root is not None:  # stored: its work folder is not needed
                shutil.rmtree(work_root / outcome.name, ignore_errors=True)
                (work_root / f"{outcome.name}.log").unlink(missing_ok=True)
            outcomes.append(outcome)
            status = (outcome.message if outcome.ok
                      else f"FAILED ({outcome.message}; log in failed/)")
            print(f"[sweep] {done}/{len(todo)} {outcome.name}: {status}, "
                  f"{outcome.seconds:.0f} s", flush=True)  # fmt: skip
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return outcomes


def _log_archive(name: str, text: str) -> bytes:
    buffer = io.BytesIO()
    data = text.encode()
    with tarfile.open(fileobj=buffer, mode="w:gz") as tar:
        info = tarfile.TarInfo(f"{name}.log")
        info.size = len(data)
        tar.addfile(info, io.BytesIO(data))
    return buffer.getvalue()


def write_comparison(sweep_dir: Path, *, fig5_conditions: int | None) -> Path | None:
    """Comparison report over every finished run, plus the per-policy aggregate over seeds."""
    from aec_nodes.evaluation.config import EvalConfig
    from aec_nodes.evaluation.report import compare_runs

    runs = sorted(p for p in (sweep_dir / "runs").glob("*") if (p / "summary.json").exists())
    if not runs:
        return None
    out = sweep_dir / "comparison"
    compare_runs(runs, out, labels=[p.name for p in runs],
                 cfg=EvalConfig(fig5_conditions=fig5_conditions))  # fmt: skip
    return write_policy_table(runs, out)


def policy_groups(runs: list[Path]) -> dict[tuple[str, str], list[dict]]:
    """Run summaries grouped by (environment, saccade policy)."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for run in runs:
        summary = json.loads((run / "summary.json").read_text())
        groups.setdefault((summary["env"], summary["saccades"]), []).append(summary)
    return groups


def frames_below(curve: dict[int, float], threshold: float) -> int | None:
    """First checkpoint (frames) from which the RMSE stays below ``threshold``, or None."""
    below = None
    for frames in sorted(curve):
        if curve[frames] < threshold:
            below = frames if below is None else below
        else:
            below = None
    return below


def write_policy_table(runs: list[Path], out: Path) -> Path:
    """``policies.md`` / ``policies.json`` and Fig. 5 per policy with its spread over seeds.

    The learning curves are the experiment's own checkpoint RMSEs (``summary.json``); entropy and
    the normalised disparity difference come from the comparison report's per-run numbers.
    """
    import numpy as np

    per_run = json.loads((out / "comparison.json").read_text())
    rows = {}
    curves = {}
    for (env, policy), summaries in sorted(policy_groups(runs).items()):
        label = f"{env}/{policy}"
        frames = sorted(int(k) for k in summaries[0]["rmse_curve"])
        matrix = np.array([[s["rmse_curve"][str(f)] for f in frames] for s in summaries])
        finals = matrix[:, -1]
        reached = [frames_below({f: v for f, v in zip(frames, row)}, 1.0) for row in matrix]
        names = [s["run"] for s in summaries]
        entropy = _known(per_run, names, "median_entropy_bits")
        ddiff = _known(per_run, names, "normalised_dd")
        rows[label] = {
            "unit": summaries[0]["rmse_unit"], "seeds": len(summaries),
            "rmse_final_mean": float(finals.mean()), "rmse_final_std": float(finals.std()),
            "rmse_untrained_mean": float(matrix[:, 0].mean()),
            "frames_to_rmse_below_1": reached,
            "median_entropy_bits": float(np.mean(entropy)) if entropy else None,
            "normalised_disparity_difference": float(np.mean(ddiff)) if ddiff else None,
        }  # fmt: skip
        curves[label] = (frames, matrix)
    (out / "policies.json").write_text(json.dumps(rows, indent=1) + "\n")
    png = out / "fig5_policies.png"
    _plot_policy_curves(curves, png)
    lines = ["# Saccade policies compared (mean +- std over seeds)", "",
             "| env/policy | seeds | untrained RMSE | final RMSE | frames to RMSE < 1 "
             "(per seed) | median entropy (bits) | disparity difference / random |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for label, r in rows.items():
        fmt = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
        lines.append(
            f"| {label} | {r['seeds']} | {r['rmse_untrained_mean']:.2f} {r['unit']} | "
            f"{r['rmse_final_mean']:.2f} +- {r['rmse_final_std']:.2f} {r['unit']} | "
            f"{', '.join('never' if f is None else str(f) for f in r['frames_to_rmse_below_1'])} | "
            f"{fmt(r['median_entropy_bits'])} | {fmt(r['normalised_disparity_difference'])} |"
        )  # fmt: skip
    lines += ["", f"![Fig. 5 per policy]({png.name})", ""]
    report = out / "policies.md"
    report.write_text("\n".join(lines))
    return report


def _known(per_run: dict, names: list[str], key: str) -> list[float]:
    """The runs' values of a headline number, leaving out runs where it is unknown."""
    return [per_run[n][key] for n in names if per_run.get(n, {}).get(key) is not None]


def _plot_policy_curves(curves: dict, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for label, (frames, matrix) in curves.items():
        mean, std = matrix.mean(axis=0), matrix.std(axis=0)
        ax.plot(frames, mean, marker="o", label=f"{label} (n={len(matrix)})")
        ax.fill_between(frames, mean - std, mean + std, alpha=0.2)
    ax.set_xlabel("training frames")
    ax.set_ylabel("vergence RMSE (Fig. 5 protocol)")
    ax.set_title("Fig. 5: vergence RMSE during training, mean +- std over seeds")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m aec_nodes.sweep", description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    parser.add_argument("--out", type=Path, required=True, help="sweep folder (resumable)")
    parser.add_argument("--policies", nargs="+", default=list(POLICIES), choices=POLICIES)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--runner", choices=RUNNERS, default="graph",
                        help="graph: the recorded node graph (head only); in-process: the same "
                             "cores and schedule without ROS, one core per run")
    parser.add_argument("--env", nargs="+", default=["head"], choices=("head", "pairs", "synthetic"))
    parser.add_argument("--worlds", nargs="+", metavar="WORLD",
                        help="in-process: named worlds of sim_head.worlds instead of --env")
    parser.add_argument("--frames", type=int, default=30000, help="training budget per run")
    parser.add_argument("--workers", type=int, default=None,
                        help="local worker processes (default: cores / 2 for the graph, whose "
                             "runs use about 2 cores each; cores for in-process runs)")
    parser.add_argument("--scheduler", help="address of an existing Dask scheduler instead of a "
                                            "local cluster, e.g. tcp://10.0.0.5:8786")  # fmt: skip
    parser.add_argument("--domain-base", type=int, default=120,
                        help="first ROS_DOMAIN_ID; run i uses base + i")  # fmt: skip
    parser.add_argument("--fig5-conditions", type=int, default=6,
                        help="Fig. 5 test conditions per checkpoint in the comparison report's "
                             "own evaluation (the per-policy table uses the runs' summaries)")
    parser.add_argument("experiment_args", nargs=argparse.REMAINDER,
                        help="after --, extra options passed to every aec_nodes.experiment run")
    args = parser.parse_args(argv)
    if args.frames < 1:
        parser.error(f"--frames must be >= 1, got {args.frames}")
    cores = os.cpu_count() or 2
    if args.workers is None:
        args.workers = cores if args.runner == "in-process" else max(1, cores // 2)
    if args.workers < 1:
        parser.error(f"--workers must be >= 1, got {args.workers}")
    args.experiment_args = tuple(a for a in args.experiment_args if a != "--")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        specs = plan_runs(args.policies, args.seeds, args.env, args.frames, args.domain_base,
                          args.experiment_args, runner=args.runner, worlds=args.worlds)
        planned = check_plan(args.out, specs)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sweep.json").write_text(json.dumps(planned, indent=1))
    print(f"[sweep] {len(specs)} runs into {args.out} ({args.workers} local workers"
          f"{'' if not args.scheduler else ', scheduler ' + args.scheduler})", flush=True)
    outcomes = run_sweep(args.out, specs, workers=args.workers, scheduler=args.scheduler)
    if args.runner == "in-process":
        from aec_nodes.evaluation.sweep_report import write_report

        report = write_report(args.out)
    else:
        report = write_comparison(args.out, fig5_conditions=args.fig5_conditions)
    failed = [o.name for o in outcomes if not o.ok]
    if report:
        print(f"[sweep] comparison report: {report}")
    if failed:
        print(f"[sweep] {len(failed)} run(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
