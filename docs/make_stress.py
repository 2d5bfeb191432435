"""Run the seeded stress suite (mmqp.scenes) and write its results table into docs/stress.md.

    python docs/make_stress.py --count 42 --seed 0 --solvers closed_form qp --out stress-out

Every scene runs with every solver in a pool of worker processes (2 by default); each run's
record goes to ``<out>/runs.jsonl`` and the per-family table replaces the block between the
markers in docs/stress.md (with the command, the date and the commit).
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from tqdm import tqdm

PAGE = Path(__file__).resolve().parent / "stress.md"
BEGIN, END = "<!-- stress-table: begin -->", "<!-- stress-table: end -->"
_ROBOT = None


def run_one(job: tuple[object, str, str, bool, bool]) -> dict:
    """Simulate one scene with one solver; its record (labels, verdict, figures)."""
    global _ROBOT
    import mmqp

    scenario, family, solver, avoidable, blocked = job
    if _ROBOT is None:
        _ROBOT = mmqp.Robot.mir100_ur10()
    start = time.perf_counter()
    result = mmqp.simulate(scenario, solver=solver, robot=_ROBOT)  # type: ignore[arg-type]
    m = result.metrics
    stop = mmqp.Status.FALLBACK_STOP.code
    return {
        "scene": result.scenario,
        "family": family,
        "solver": solver,
        "avoidable": avoidable,
        "target_blocked": blocked,
        "entered": any(f.startswith("entered r_min") for f in result.failures),
        "reached": m["final_position_error"] <= scenario.goal_tolerance,  # type: ignore[attr-defined]
        "fallback_ticks": int(m["fallback_ticks"]),
        "fallback_stop_ticks": int(np.sum(result.log["status"] == stop)),
        "min_margin": float(m["min_margin_to_r_min"]),
        "chatter_ticks": int(m["chatter_ticks"]),
        "failures": list(result.failures),
        "seconds": time.perf_counter() - start,
    }


def table(records: list[dict]) -> str:
    """The per-family, per-solver table (Markdown) and a total row per solver."""
    head = (
        "| family | solver | scenes | entries: avoidable | entries: unavoidable | "
        "scenes with fallback | fallback ticks | fallback_stop ticks | reached (not blocked) | "
        "median min margin [mm] |\n|---|---|---|---|---|---|---|---|---|---|\n"
    )
    families = [*dict.fromkeys(r["family"] for r in records), "all"]
    solvers = list(dict.fromkeys(r["solver"] for r in records))
    lines = []
    for family in families:
        for solver in solvers:
            rows = [r for r in records if r["solver"] == solver and family in ("all", r["family"])]
            if not rows:
                continue
            avoid = [r for r in rows if r["avoidable"]]
            unavoid = [r for r in rows if not r["avoidable"]]
            free = [r for r in rows if not r["target_blocked"]]
            reached = (
                f"{100 * sum(r['reached'] for r in free) / len(free):.0f} % of {len(free)}"
                if free
                else "–"
            )
            margin = 1e3 * float(np.median([r["min_margin"] for r in rows]))
            name = f"**{family}**" if family == "all" else family
            lines.append(
                f"| {name} | {solver} | {len(rows)} | "
                f"{sum(r['entered'] for r in avoid)} of {len(avoid)} | "
                f"{sum(r['entered'] for r in unavoid)} of {len(unavoid)} | "
                f"{sum(r['fallback_ticks'] > 0 for r in rows)} | "
                f"{sum(r['fallback_ticks'] for r in rows)} | "
                f"{sum(r['fallback_stop_ticks'] for r in rows)} | {reached} | {margin:.0f} |"
            )
    return head + "\n".join(lines) + "\n"


def head_commit() -> str:
    """The repository's short HEAD commit ("?" outside a git checkout)."""
    done = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"],
        capture_output=True,
        text=True,
        check=False,
        cwd=PAGE.parent,
    )
    return done.stdout.strip() or "?"


def write_page(records: list[dict], command: str, seconds: float, commit: str) -> None:
    """Replace the table block of docs/stress.md (commit: the code that ran)."""
    per_run = np.median([r["seconds"] for r in records])
    block = (
        f"{BEGIN}\nMeasured {datetime.date.today().isoformat()} at commit `{commit}` "
        f"with `{command}`: {len({r['scene'] for r in records})} scenes, "
        f"{len(records)} runs, {seconds / 60:.0f} min on 2 worker processes, median "
        f"{per_run:.1f} s per run.\n\n{table(records)}{END}"
    )
    text = PAGE.read_text()
    start, end = text.index(BEGIN), text.index(END) + len(END)
    PAGE.write_text(text[:start] + block + text[end:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=42, help="scenes per family")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--solvers", nargs="+", default=["closed_form", "qp"])
    parser.add_argument("--out", default="stress-out", help="folder for runs.jsonl")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--no-page", action="store_true", help="do not rewrite docs/stress.md")
    parser.add_argument(
        "--from-runs",
        default=None,
        help="write the page from an existing runs.jsonl (e.g. of a stopped run) instead",
    )
    args = parser.parse_args()
    if args.from_runs:
        records = [json.loads(line) for line in Path(args.from_runs).read_text().splitlines()]
        print(table(records))
        command = f"python docs/make_stress.py --from-runs {args.from_runs}"
        write_page(records, command, float("nan"), head_commit())
        return
    from mmqp.scenes import generate_suite

    commit = head_commit()  # before the runs: the code they ran
    scenes = generate_suite(args.count, args.seed)
    # Scene i of every family before scene i + 1 of any: a stopped run covers every family.
    by_index = sorted(scenes, key=lambda s: int(s.scenario.name.rsplit("-", 1)[1]))
    jobs = [
        (s.scenario, s.family, solver, s.avoidable, s.target_blocked)
        for s in by_index
        for solver in args.solvers
    ]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    records = []
    start = time.perf_counter()
    with (
        ProcessPoolExecutor(args.workers) as pool,
        (out / "runs.jsonl").open("w") as fh,
    ):
        futures = [pool.submit(run_one, job) for job in jobs]
        for future in tqdm(as_completed(futures), total=len(futures), unit="run"):
            record = future.result()
            records.append(record)
            fh.write(json.dumps(record) + "\n")
            fh.flush()
    order = {
        (s.scenario.name, solver): i
        for i, (s, solver) in enumerate((s, solver) for s in scenes for solver in args.solvers)
    }
    records.sort(key=lambda r: order[(r["scene"], r["solver"])])
    print(table(records))
    if not args.no_page:
        command = (
            f"python docs/make_stress.py --count {args.count} --seed {args.seed} "
            f"--solvers {' '.join(args.solvers)} --out {args.out}"
        )
        write_page(records, command, time.perf_counter() - start, commit)


if __name__ == "__main__":
    main()
