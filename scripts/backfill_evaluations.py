"""Write ``evaluations.csv`` for finished in-process runs that ended before runs wrote it.

``python scripts/backfill_evaluations.py SWEEP_DIR [--snapshots DIR]`` tests each finished run's
final agent (``runs/*/agent.npz``) again on a rig built as the run built its test rig (one BLAS
thread, as the sweep runs), and writes nothing for a run unless that test's RMSE equals the
run's own final RMSE (``summary.json`` ``rmse_after``) exactly: then the set-ups, their order and
their conditions are the run's. With ``--snapshots``, a copy of the run's last resume snapshot
(``DIR/<run>.npz``, taken while it ran) adds the earlier checkpoints' errors, if it is the
run's: its options must be the run's and every checkpoint's RMSE the run's learning curve's.
Runs that already have the file are left alone. Prints one line per run; exits 1 if a run was
not written, 2 on a bad command line.
"""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import json  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from aec_nodes.agent import AecAgent  # noqa: E402
from aec_nodes.evaluation.cli import OneLineParser  # noqa: E402
from aec_nodes.rigs import make_rig  # noqa: E402
from aec_nodes.state import StateFormatError, load_state  # noqa: E402
from aec_nodes.vergence_eval import (  # noqa: E402
    EVAL_SEED,
    EVALUATIONS_CSV,
    VergenceEvaluation,
    evaluate_vergence,
    write_evaluations,
)


def _earlier(snapshot: Path, summary: dict, final: VergenceEvaluation, last: int) -> list:
    """The snapshot's checkpoints before ``last``, with ``final``'s set-ups; ValueError if the
    snapshot is not this run's."""
    state = load_state(snapshot)
    spec = json.loads(str(state["meta"]["spec"]))
    mine = {"env": summary["env"], "policy": summary["saccades"], "seed": summary["seed"],
            "frames": summary["frames"], "world": summary.get("world")}
    if any(spec.get(k) != v for k, v in mine.items()):
        raise ValueError(f"{snapshot} is a snapshot of another run ({spec})")
    curve = summary["rmse_curve"]
    saved = state["trainer"].get("checkpoints", {})
    out = []
    for i in range(len(saved)):
        c = saved[str(i)]
        frame, rmse, errors = int(c["frame"]), float(c["rmse"]), np.asarray(c["final_errors"])
        if curve.get(str(frame)) != rmse:
            raise ValueError(f"{snapshot}: its checkpoint {frame} scored {rmse!r}, the run "
                             f"{curve.get(str(frame))!r}")
        if frame == last and not np.array_equal(errors, final.final_errors):
            raise ValueError(f"{snapshot}: its last checkpoint's set-ups come in another order")
        if frame < last and errors.shape == final.final_errors.shape:
            out.append((frame, VergenceEvaluation(rmse, np.asarray(c["initial_errors"]), errors,
                                                  str(c["unit"]), final.conditions)))
    return out


def _backfill(run: Path, snapshots: Path | None) -> bool:
    """One run: True when its file is there or written."""
    if (run / EVALUATIONS_CSV).exists():
        print(f"{run.name}: has {EVALUATIONS_CSV}", flush=True)
        return True
    s = json.loads((run / "summary.json").read_text())
    if s.get("runner") != "in-process":
        print(f"{run.name}: not an in-process run, left alone", flush=True)
        return True
    agent = AecAgent.from_state(load_state(run / s.get("agent", "agent.npz")))
    rig = make_rig(s["env"], seed=int(s["seed"]), world=s.get("world"))
    final = evaluate_vergence(agent, rig, np.random.default_rng(EVAL_SEED),
                              max_conditions=s.get("eval_conditions"),
                              draws=int(s.get("eval_draws", 1)))
    if final.rmse != s["rmse_after"]:
        print(f"{run.name}: not written, the test again gives {final.rmse!r} against the "
              f"run's {s['rmse_after']!r}", flush=True)
        return False
    last = max(int(k) for k in s["rmse_curve"])
    snap = None if snapshots is None else snapshots / f"{run.name}.npz"
    earlier = _earlier(snap, s, final, last) if snap is not None and snap.exists() else []
    write_evaluations(run / EVALUATIONS_CSV, [*earlier, (last, final)])
    print(f"{run.name}: wrote {len(earlier) + 1} checkpoints ({final.rmse:.4f} {final.unit} at "
          f"{last}, equal to the run's)", flush=True)
    return True


def main(argv=None) -> int:
    p = OneLineParser(description=__doc__.split("\n\n")[0])
    p.add_argument("sweep", type=Path, help="a sweep folder (its runs/*/ are read)")
    p.add_argument("--snapshots", type=Path, help="copies of the runs' resume snapshots")
    a = p.parse_args(argv)
    runs = sorted(path.parent for path in (a.sweep / "runs").glob("*/summary.json"))
    if not runs:
        p.error(f"expected finished runs in {a.sweep / 'runs'}, got none")
    if a.snapshots is not None and not a.snapshots.is_dir():
        p.error(f"expected --snapshots to be a folder, got {a.snapshots}")
    ok = True
    for run in runs:
        try:
            ok &= _backfill(run, a.snapshots)
        except (OSError, ValueError, KeyError, StateFormatError) as exc:
            print(f"{run.name}: not written: {exc}", flush=True)
            ok = False
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
