#!/usr/bin/env bash
# Sweep throughput (docs/sweeps.md, "Measured here"): the example spec as a serial loop of
# mmqp.simulate, then `mmqp sweep` on 1 and 2 local workers and 1 and 2 Ray workers; prints
# each command's wall time, the sum of its runs' wall_s and the sweep's throughput (runs per
# minute while runs were in flight, the summary's). Run it on free cores:
#   bash docs/measure_throughput.sh [PYTHON] [SPEC]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${1:-.venv/bin/python}
SPEC=${2:-docs/examples/sweep.toml}
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
echo "serial loop of mmqp.simulate"
/usr/bin/time -f "  wall %e s" "$PY" -c "
import time, mmqp
from mmqp.sweeps import expand, load_spec
start = time.perf_counter()
for task in expand(load_spec('$SPEC')):
    mmqp.simulate(task.scenario, solver=task.solver, backend=task.backend)
print(f'  sum of the runs {time.perf_counter() - start:.1f} s')
"
for options in "--workers 1" "--workers 2" "--engine ray --workers 1" "--engine ray --workers 2"; do
  rm -rf "$OUT/sweep"
  echo "mmqp sweep $options"
  # shellcheck disable=SC2086  # the options are words
  /usr/bin/time -f "  wall %e s" "$PY" -m mmqp sweep "$SPEC" --out "$OUT/sweep" --quiet $options >/dev/null
  "$PY" -c "
import pyarrow.parquet as pq
from mmqp.sweeps import summarize
table = pq.read_table('$OUT/sweep/results.parquet')
print(f'  {table.num_rows} rows, sum of wall_s {sum(table.column(\"wall_s\").to_pylist()):.1f} s')
print('  ' + summarize(table.to_pylist()).throughput.to_text())
"
done
