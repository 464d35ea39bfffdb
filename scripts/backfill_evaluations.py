"""Write ``evaluations.csv`` for finished in-process runs that ended before runs wrote it.

``python scripts/backfill_evaluations.py SWEEP_DIR [--snapshots DIR]`` tests each finished run's
final agent (``runs/*/agent.npz``) again on a rig built as the run built its test rig, and
refuses to write anything unless that test's RMSE equals the run's own final RMSE
(``summary.json`` ``rmse_after``) exactly: then the set-ups, their order and their conditions
are the run's. With ``--snapshots``, a copy of the run's last resume snapshot
(``DIR/<run>.npz``, taken while it ran) adds the earlier checkpoints' errors, which come in the
same set-up order. Runs that already have the file are left alone. Prints one line per run.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from aec_nodes.agent import AecAgent
from aec_nodes.rigs import make_rig
from aec_nodes.state import load_state
from aec_nodes.vergence_eval import (
    EVAL_SEED,
    EVALUATIONS_CSV,
    VergenceEvaluation,
    evaluate_vergence,
    write_evaluations,
)


def _earlier(snapshot: Path, final: VergenceEvaluation, last_frame: int) -> list:
    """The snapshot's checkpoints before ``last_frame`` with ``final``'s set-ups."""
    state = load_state(snapshot)
    saved = state["trainer"].get("checkpoints", {})
    out = []
    for i in range(len(saved)):
        c = saved[str(i)]
        frame, errors = int(c["frame"]), np.asarray(c["final_errors"])
        if frame < last_frame and errors.shape == final.final_errors.shape:
            out.append((frame, VergenceEvaluation(float(c["rmse"]), np.asarray(c["initial_errors"]),
                                                  errors, str(c["unit"]), final.conditions)))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sweep", type=Path, help="a sweep folder (its runs/*/ are read)")
    p.add_argument("--snapshots", type=Path, help="copies of the runs' resume snapshots")
    a = p.parse_args(argv)
    runs = sorted((a.sweep / "runs").glob("*/summary.json"))
    if not runs:
        print(f"backfill_evaluations: no finished runs in {a.sweep / 'runs'}", file=sys.stderr)
        return 2
    for path in runs:
        run = path.parent
        if (run / EVALUATIONS_CSV).exists():
            print(f"{run.name}: has {EVALUATIONS_CSV}", flush=True)
            continue
        s = json.loads(path.read_text())
        agent = AecAgent.from_state(load_state(run / s.get("agent", "agent.npz")))
        rig = make_rig(s["env"], seed=int(s["seed"]), world=s.get("world"))
        final = evaluate_vergence(agent, rig, np.random.default_rng(EVAL_SEED),
                                  max_conditions=s.get("eval_conditions"),
                                  draws=int(s.get("eval_draws", 1)))
        if final.rmse != s["rmse_after"]:
            print(f"{run.name}: not written, the test again gives {final.rmse!r} against the "
                  f"run's {s['rmse_after']!r}", flush=True)
            continue
        last = max(int(k) for k in s["rmse_curve"])
        snap = None if a.snapshots is None else a.snapshots / f"{run.name}.npz"
        earlier = _earlier(snap, final, last) if snap is not None and snap.exists() else []
        write_evaluations(run / EVALUATIONS_CSV, [*earlier, (last, final)])
        print(f"{run.name}: wrote {len(earlier) + 1} checkpoints ({final.rmse:.4f} "
              f"{final.unit} at {last}, equal to the run's)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
