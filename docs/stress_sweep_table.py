"""The stress suite's per-family table of docs/results.md from `mmqp sweep` results.

    python docs/stress_sweep_table.py OUT/results.parquet [OTHER/results.parquet=LABEL ...]

Each argument is a sweep's results.parquet, optionally ``=LABEL`` to name its runs (default:
their solver). An *entry* is a run whose verdict has an ``entered r_min`` reason; *reached*
counts the runs without ``did not reach``, among the scenes whose target is not blocked. Runs
recorded with an error (stopped at the time limit, a lost worker) have no metrics: they are
left out, each named on stderr.
"""

import sys

import numpy as np
import pyarrow.parquet as pq

from mmqp.scenes import FAMILIES


def rows(path, label=None):
    t = pq.read_table(path).to_pylist()
    for r in t:
        r["label"] = label or r["solver"]
    return t


runs = []
for arg in sys.argv[1:]:
    path, _, label = arg.partition("=")
    runs += rows(path, label or None)
errors = [r for r in runs if r["error"]]
for r in errors:  # a run stopped or lost has no metrics: rerun it (`mmqp sweep --retry-errors`)
    print(f"left out, no metrics: {r['scene']} {r['label']}: {r['error']}", file=sys.stderr)
runs = [r for r in runs if not r["error"]]
labels = list(dict.fromkeys(r["label"] for r in runs))


def cell(rs):
    av = [r for r in rs if r["avoidable"]]
    un = [r for r in rs if not r["avoidable"]]

    def ent(xs):
        return sum("entered r_min" in (r["failures"] or "") for r in xs)

    free = [r for r in rs if not r["target_blocked"]]
    reached = sum("did not reach" not in (r["failures"] or "") for r in free)
    margin = np.median([r["min_margin_to_r_min"] for r in rs]) * 1e3
    return (
        len(rs),
        f"{ent(av)} of {len(av)}",
        f"{ent(un)} of {len(un)}",
        f"{reached} of {len(free)}",
        int(sum(r["chatter_ticks"] for r in rs)),
        sum(r["fallback_ticks"] > 0 for r in rs),
        f"{margin:.0f}",
        f"{sum(r['ok'] for r in rs)}",
    )


head = (
    "| family | solver | scenes | entries: avoidable | entries: unavoidable | reached (not blocked) "
    "| chatter ticks | scenes with fallback | median min margin [mm] | ok |\n|---|---|---|---|---|---|---|---|---|---|"
)
out = [head]
for label in labels:
    rs = [r for r in runs if r["label"] == label]
    out.append("| **all** | " + label + " | " + " | ".join(map(str, cell(rs))) + " |")
for fam in FAMILIES:
    for label in labels:
        rs = [r for r in runs if r["label"] == label and r["family"] == fam]
        if rs:
            out.append(f"| {fam} | {label} | " + " | ".join(map(str, cell(rs))) + " |")
print("\n".join(out))
