"""``aec-evaluate`` / ``python -m aec_nodes.evaluation``: recorded runs -> figures and reports.

Usage::

    python -m aec_nodes.evaluation RUN [--out DIR] [--env head|pairs|synthetic]
    python -m aec_nodes.evaluation compare RUN [RUN ...] --out DIR [--labels A,B,...]

RUN is a bag directory, a bare ``.mcap`` file or a run folder holding one bag (checkpoints
``<node>_<frames>.npz`` anywhere in it). Errors are one line on stderr and exit status 1.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from aec_nodes.evaluation.config import EvalConfig, EvaluationError
from aec_nodes.evaluation.offline import evaluate_run
from aec_nodes.evaluation.report import compare_runs, default_out, headline, write_run_report
from aec_nodes.saccade_policy import SACCADE_KINDS
from aec_nodes.vergence_eval import EVAL_SEED

__all__ = ["main"]

_ENVS = ("head", "pairs", "synthetic")


def _config_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--env", choices=_ENVS, default="head",
                    help="rig for Figs. 5-6 (the run's environment; default: head)")
    ap.add_argument("--segments", type=int, default=EvalConfig.n_segments,
                    help="training segments of the V-curve fits (Figs. 8-9)")
    ap.add_argument("--running-window", type=int, default=EvalConfig.running_window,
                    help="fixations in Fig. 12's running mean (paper: 3000)")
    ap.add_argument("--fig5-conditions", type=int, default=None,
                    help="Fig. 5 test conditions per checkpoint (default: the full protocol)")
    ap.add_argument("--saccades", choices=SACCADE_KINDS,
                    help="the run's saliency kind for an in-process Fig. 11 when no depth was "
                    "recorded (default: from the run's summary.json, else lbaim)")
    ap.add_argument("--seed", type=int, default=EVAL_SEED,
                    help="seed of the test conditions, Figs. 4, 11 (default: the one used "
                    "everywhere)")


def _config(a: argparse.Namespace) -> EvalConfig:
    return EvalConfig(n_segments=a.segments, running_window=a.running_window,
                      fig5_conditions=a.fig5_conditions, eval_seed=a.seed)  # fmt: skip


def _evaluate(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(
        prog="aec-evaluate",
        description="Evaluate a recorded run into the paper's figures (PNG + CSV/JSON) and a "
        "Markdown report. 'aec-evaluate compare --help' compares runs.",
    )
    ap.add_argument("run", type=Path, help="bag directory, .mcap file, or run folder with one bag")
    ap.add_argument("--out", type=Path, help="report folder (default: <run>/evaluation)")
    _config_args(ap)
    a = ap.parse_args(argv)
    ev = evaluate_run(a.run, _config(a), env=a.env, saccades=a.saccades)
    out = a.out if a.out is not None else default_out(a.run)
    report = write_run_report(ev, out)
    for key, value in headline(ev.figures).items():
        print(f"{key}: {value}")
    for fig in ev.figures.values():
        if fig.skipped:
            print(f"skipped {fig.key}: {fig.skipped}")
    print(f"report: {report}")
    return 0


def _compare(argv: Sequence[str]) -> int:
    ap = argparse.ArgumentParser(
        prog="aec-evaluate compare",
        description="Comparison report across runs (e.g. saccade policies): headline table and "
        "every figure's curves overlaid. Runs without a report are evaluated first.",
    )
    ap.add_argument("runs", type=Path, nargs="+", help="run folders, bags or report folders")
    ap.add_argument("--out", type=Path, required=True, help="folder of the comparison report")
    ap.add_argument("--labels", help="comma-separated labels, one per run (default: run names)")
    _config_args(ap)
    a = ap.parse_args(argv)
    labels = a.labels.split(",") if a.labels else None
    report = compare_runs(a.runs, a.out, labels=labels, cfg=_config(a), env=a.env,
                          saccades=a.saccades)  # fmt: skip
    print(f"report: {report}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point ``aec-evaluate``; returns the exit status."""
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        if args and args[0] == "compare":
            return _compare(args[1:])
        return _evaluate(args)
    except (EvaluationError, ValueError, OSError) as err:
        print(f"aec-evaluate: error: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
