#!/bin/bash
# The headline experiment of docs/results.md: four in-process sweeps into one folder, then the
# report into docs/results.md. Resumable: run it again and every sweep continues where it
# stopped (finished runs are kept, cut runs continue from their last checkpoint's snapshot).
#
#   nohup bash scripts/headline_sweep.sh [OUT] >> runs/headline.log 2>&1 &
#
# OUT defaults to runs/headline. About 25 CPU-hours on a 2-core machine of this kind.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-runs/headline}
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
PY=.venv/bin/python
S="$PY -m aec_nodes.sweep --runner in-process --workers 2 --out $OUT"
stage() { echo "[headline] $(date -Is) $1"; }
# a sweep exits 1 when some of its runs failed (kept in OUT/failed; a crash of the sweep
# itself exits 1 too): go on to the next; 2 (bad options, a folder planned otherwise) stops
sweep() {
  local rc=0
  $S "$@" || rc=$?
  if [ "$rc" -eq 1 ]; then stage "some runs failed (see above and $OUT/failed); going on";
  elif [ "$rc" -ne 0 ]; then exit "$rc"; fi
}
stage "control world, seeds 0-3 (the negative control)"
sweep --worlds head_control --policies lbaim random --seeds 0 1 2 3 --frames 100000 -- --checkpoints 10
stage "natural head world"
sweep --worlds head_natural --policies random itti aim gbaim lbaim --seeds 0 1 2 3 4 5 6 7 \
   --frames 60000 -- --checkpoints 6 --eval-conditions 420
stage "natural pairs world"
sweep --worlds pairs_natural --policies random itti aim gbaim lbaim --seeds 0 1 2 3 4 5 6 7 \
   --frames 60000 -- --checkpoints 6 --eval-conditions 420
stage "control world, seeds 0-9 (the stable learner's ten-seed check)"
sweep --worlds head_control --policies lbaim random --seeds 0 1 2 3 4 5 6 7 8 9 --frames 100000 \
   -- --checkpoints 10
stage "report"
$PY -m aec_nodes.evaluation.sweep_report "$OUT" --docs docs/results.md
stage "done"
