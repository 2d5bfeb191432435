"""The ``mmqp`` command line: list the scenarios, run one, print its metrics and write its outputs."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import (
    InvalidInputError,
    MissingDependencyError,
    MmqpError,
    ScenarioError,
    UnknownNameError,
)
from .scenario import MAX_TICKS, Scenario, check_ticks, list_scenarios, load_scenario

if TYPE_CHECKING:
    from .benchmark import CallProfile
    from .simulation import Result

# The controller's modules (MuJoCo, mink, qpsolvers, the compiled kernels) are imported by
# the commands that need them: ``--help`` and ``list`` start at once.

#: The solvers the command line offers (``mmqp.SOLVERS``; a test keeps the two the same).
SOLVERS = ("closed_form", "qp_equivalent", "qp")

#: Exit codes: success; the run failed (its verdict); bad input (a file, key, value or option,
#: an unreachable start pose included); the environment lacks something (no display, no
#: renderer, a missing package).
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_ENVIRONMENT = 0, 1, 2, 3
#: Solver of every command unless --solver says otherwise.
DEFAULT_SOLVER = "closed_form"
#: Columns of ``mmqp compare``'s table without --wide, with their short headers: the table
#: then fits 100 columns.
COMPARE_NARROW = {
    "solver": "solver",
    "backend": "backend",
    "delta_L": "ΔL [m]",
    "min_distance": "d_min [m]",
    "final_position_error": "final [m]",
    "deviation_from_closed_form": "dev_cf [m]",
    "stop_ticks": "stops",
    "tick_us_median": "tick [µs]",
}


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (also used to generate the CLI reference)."""
    parser = argparse.ArgumentParser(
        prog="mmqp",
        description="Reactive obstacle avoidance for non-holonomic mobile manipulators.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    listing = sub.add_parser("list", help="list the shipped scenarios with one-line descriptions")
    _output_options(listing, "print one JSON object {name: description}")
    run = sub.add_parser("run", help="simulate a scenario and print its metrics")
    run.add_argument("scenario", help="shipped scenario name (see `mmqp list`) or a TOML path")
    _solver_options(run)
    _dt_options(run)
    run.add_argument("--out", default=None, help="folder for metrics.json, log.npz and plots")
    run.add_argument("--plot", action="store_true", help="write the PNG figures into --out")
    run.add_argument("--video", default=None, help="also render the run to this .mp4 (or .gif)")
    _video_options(run)
    _output_options(run, "print one JSON object instead of a table")
    render = sub.add_parser("render", help="simulate a scenario and render it to a video file")
    render.add_argument("scenario", help="shipped scenario name or a TOML path")
    render.add_argument("video", help="output .mp4 (or .gif) file")
    _solver_options(render)
    _dt_options(render)
    _video_options(render)
    _output_options(render, "print one JSON object")
    view = sub.add_parser("view", help="replay a scenario in MuJoCo's interactive viewer")
    view.add_argument("scenario", help="shipped scenario name or a TOML path")
    _solver_options(view)
    _dt_options(view)
    _output_options(view, "print one JSON object (the solver, backend and scenario) at the start")
    compare = sub.add_parser("compare", help="run several solvers and backends on one scenario")
    compare.add_argument("scenario", help="shipped scenario name or a TOML path")
    compare.add_argument("--solvers", default=",".join(SOLVERS), help="comma-separated solvers")
    compare.add_argument("--backends", default="daqp", help="comma-separated QP backends")
    _dt_options(compare)
    compare.add_argument(
        "--out", default=None, help="folder for compare.md, compare.csv and compare.png"
    )
    compare.add_argument(
        "--wide", action="store_true", help="print every column (default: a 100-column table)"
    )
    _output_options(compare, "print one JSON object per run")
    bench = sub.add_parser(
        "bench",
        help="time the controller tick (median and p99) per solver and backend, beside a bare "
        "mink.solve_ik",
        description="Time Controller.step over a closed-loop run of the scenario; each tick is "
        "followed by one bare mink.solve_ik (one frame task, two limits), the yardstick of the "
        "tick's targets: a median of 0.5× its median for qp and closed_form over whole runs, "
        "0.7× for qp on the ticks with active dampers, and a p99 within 2× the median.",
    )
    bench.add_argument(
        "scenario",
        nargs="?",
        default="example1_equal",
        help="scenario to run closed-loop (default example1_equal)",
    )
    bench.add_argument("--solvers", default=",".join(SOLVERS), help="comma-separated solvers")
    bench.add_argument("--backends", default="daqp", help="comma-separated QP backends")
    _dt_options(bench)
    bench.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="replays of the closed-loop run per solver and backend, their ticks pooled "
        "(default 3)",
    )
    bench.add_argument(
        "--profile",
        type=int,
        nargs="?",
        const=12,
        default=None,
        metavar="N",
        help="also replay the run once under cProfile: Python calls a tick beside the "
        "yardstick's, and the N functions of most own time (default 12)",
    )
    _output_options(bench, "print one JSON object per run")
    _add_sweep_parser(sub)
    return parser


def _solver_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--solver",
        default=DEFAULT_SOLVER,
        choices=SOLVERS,
        help="tick solver: the paper's closed form, the same as QPs, or the "
        f"constrained QP controller (default {DEFAULT_SOLVER})",
    )
    parser.add_argument(
        "--backend",
        default="daqp",
        help="QP backend of the QP solvers: a qpsolvers name (daqp, quadprog, osqp, proxqp, "
        "clarabel …; an unknown or missing one is named with those installed; default daqp)",
    )


def _dt_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--dt", type=float, default=None, help="control period in s (default: the scenario's)"
    )
    parser.add_argument(
        "--max-ticks",
        type=int,
        default=MAX_TICKS,
        help=f"refuse runs of more control ticks than this (default {MAX_TICKS})",
    )


def _output_options(parser: argparse.ArgumentParser, json_help: str) -> None:
    parser.add_argument("--json", action="store_true", help=json_help)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _video_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--fps", type=float, default=30.0, help="video frame rate (default 30)")
    parser.add_argument("--size", default="640x480", help="video WIDTHxHEIGHT (default 640x480)")
    parser.add_argument(
        "--camera",
        default="auto",
        choices=("auto", "fixed", "track"),
        help="a fixed view framing the whole run, or a camera tracking the base (auto: "
        "track only beyond 6 m of base travel)",
    )


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise InvalidInputError(f"--size must be WIDTHxHEIGHT, e.g. 640x480, got {text!r}") from exc
    return width, height


def _check_video_options(args: argparse.Namespace) -> None:
    """--size, --fps and the output path, checked before a long simulation."""
    from .render.video import check_size, check_video_path, check_video_requirements
    from .robot import Robot

    width, height = _size(args.size)
    check_size(Robot.mir100_ur10().model, width, height)
    if not args.fps > 0:
        raise InvalidInputError(f"--fps must be > 0, got {args.fps}")
    check_video_path(Path(args.video))
    check_video_requirements()  # imageio and an OpenGL backend (exit 3 without)


def _split(text: str) -> list[str]:
    return [name.strip() for name in text.split(",") if name.strip()]


def _scenario(args: argparse.Namespace) -> Scenario:
    """The scenario of ``args`` with its --dt, refused if its run is unbounded or cannot start."""
    scenario = load_scenario(args.scenario)
    if getattr(args, "dt", None) is not None:
        scenario = scenario.with_dt(args.dt)
    check_ticks(scenario, getattr(args, "max_ticks", MAX_TICKS))
    _check_start(scenario)
    return scenario


def _check_start(scenario: Scenario) -> None:
    """Refuse a start pose the arm cannot take (bad input: exit 2) before any run."""
    from .controller import initial_configuration
    from .robot import Robot

    try:
        initial_configuration(Robot.mir100_ur10(), scenario)
    except InvalidInputError:
        raise
    except MmqpError as exc:  # Robot.inverse_kinematics: out of reach, or not reached
        raise InvalidInputError(f"{scenario.name}: start pose: {exc}") from exc


def _used(solver: str, backend: str | None) -> str:
    """ "solver" or "solver, backend": what a command ran with."""
    return solver if solver == "closed_form" or backend is None else f"{solver}, {backend}"


def _render(
    args: argparse.Namespace, result: Result | None = None, scenario: Scenario | None = None
) -> str:
    from .render import render_video
    from .simulation import simulate

    scenario = scenario or _scenario(args)
    if result is None:
        _check_video_options(args)
        result = simulate(
            scenario,
            solver=args.solver,
            backend=args.backend,
            progress=not (args.quiet or getattr(args, "json", False)),
        )
    width, height = _size(args.size)
    path = render_video(
        result,
        scenario,
        args.video,
        fps=args.fps,
        width=width,
        height=height,
        camera=args.camera,
        progress=not (args.quiet or getattr(args, "json", False)),
    )
    return str(path)


def _compare(args: argparse.Namespace) -> int:
    from .compare import compare

    scenario = _scenario(args)
    table = compare(
        scenario,
        _split(args.solvers),
        _split(args.backends),
        progress=not (args.quiet or args.json),
    )
    written = []
    if args.out:
        from .plots import plot_comparison

        folder = Path(args.out)
        _check_writable(folder)
        (folder / "compare.md").write_text(table.to_markdown())
        (folder / "compare.csv").write_text(_compare_csv(table.rows))
        fig = plot_comparison(table.results)
        fig.savefig(folder / "compare.png", dpi=110, bbox_inches="tight")
        written = [str(folder / n) for n in ("compare.md", "compare.csv", "compare.png")]
    if args.json:
        for result, row in zip(table.results, table.rows, strict=True):
            record = result.record()
            record["comparison"] = {
                k: _json_cell(row[k]) for k in ("deviation_from_closed_form", "limit_violations")
            }
            print(json.dumps(record))
    else:
        print(f"{scenario.name}: {scenario.description}")
        print(_compare_table(table.rows, wide=args.wide), end="")
        for path in written:
            print(f"wrote {path}")
    return EXIT_OK


def _json_cell(value: float | str | None) -> float | int | str | None:
    """A table cell for JSON: non-finite numbers and the "–" of no backend as null."""
    import numpy as np

    if value is None or isinstance(value, str):
        return None if value == "–" else value
    if isinstance(value, int | np.integer):
        return int(value)
    return float(value) if np.isfinite(value) else None


def _compare_table(rows: Sequence[dict[str, float | str]], wide: bool) -> str:
    """The comparison as a Markdown table: :data:`COMPARE_NARROW`'s columns, or all (wide)."""
    from .compare import COLUMNS, format_value

    keys = list(COLUMNS) if wide else list(COMPARE_NARROW)
    if wide:
        head = [f"{k} [{COLUMNS[k]}]" if COLUMNS[k] else k for k in keys]
    else:
        head = list(COMPARE_NARROW.values())
    cells = [[format_value(row[k], 0 if COLUMNS[k] == "µs" else 4) for k in keys] for row in rows]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(head)]
    lines = [
        "| " + " | ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)) + " |",
        "|" + "|".join("-" * (w + 2) for w in widths) + "|",
    ]
    for row_cells in cells:
        lines.append(
            "| " + " | ".join(c.ljust(w) for c, w in zip(row_cells, widths, strict=True)) + " |"
        )
    if not wide:
        lines.append(
            "ΔL: path lengthening, d_min: closest approach, final: final position error,\n"
            "dev_cf: largest deviation from the closed form, stops: stop ticks, tick: median "
            "tick time;\n--wide: every column"
        )
    return "\n".join(lines) + "\n"


def _compare_csv(rows: Sequence[dict[str, float | str]]) -> str:
    """The comparison as CSV, full precision, empty cells where a value is missing."""
    import csv
    import io

    from .compare import COLUMNS

    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(list(COLUMNS))
    for row in rows:
        cells = (_json_cell(row.get(k)) for k in COLUMNS)
        writer.writerow(["" if v is None else v for v in cells])
    return out.getvalue()


#: Printed under a run's metrics: its tick times are not speed figures.
TIMING_NOTE = (
    "  (tick_us_*: wall time of this run's ticks; on a shared machine p99 includes "
    "preemption — speed figures come from `mmqp bench`)"
)


def _format_table(metrics: dict[str, float]) -> str:
    import numpy as np

    from .simulation import METRIC_UNITS

    lines = []
    for key, value in metrics.items():
        unit = METRIC_UNITS.get(key, "")
        if not np.isfinite(value):
            text = "–"
        else:
            text = (
                f"{value:.0f}" if float(value).is_integer() and abs(value) > 1 else f"{value:.4g}"
            )
        lines.append(f"  {key:<22s} {text:>12s} {unit}")
    if "tick_us_median" in metrics:
        lines.append(TIMING_NOTE)
    return "\n".join(lines)


def _check_writable(folder: Path) -> None:
    """Fail before a long run if ``folder`` cannot be created or written."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".mmqp-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise InvalidInputError(f"cannot write results to '{folder}': {exc}") from exc


def _run(args: argparse.Namespace) -> int:
    from .simulation import simulate

    scenario = _scenario(args)
    if args.plot and not args.out:
        raise InvalidInputError("--plot needs --out DIR to write the figures into")
    if args.out:
        _check_writable(Path(args.out))
    if args.video:
        _check_video_options(args)  # bad input fails before the run
    result = simulate(
        scenario, solver=args.solver, backend=args.backend, progress=not (args.quiet or args.json)
    )
    written = []
    if args.video:
        written.append(_render(args, result, scenario))
    if args.out:
        folder = result.save(args.out)
        # metrics.json in the one output schema (the --json object without "files")
        (folder / "metrics.json").write_text(json.dumps(result.record(), indent=2) + "\n")
        written += [str(folder / "metrics.json"), str(folder / "log.npz")]
        if args.plot:
            from .plots import save_figures

            written += [str(p) for p in save_figures(result, folder, scenario)]
    if args.json:
        print(json.dumps(result.record(written) | {"files": written}))
    else:
        print(f"{result.scenario} ({_used(result.solver, result.backend)}): {scenario.description}")
        print(_format_table(result.metrics))
        for path in written:
            print(f"wrote {path}")
    for reason in result.failures:
        print(f"mmqp: {result.scenario} ({result.solver}) failed: {reason}", file=sys.stderr)
    return EXIT_OK if result.ok else EXIT_FAILED


def _bench(args: argparse.Namespace) -> int:
    from .benchmark import (
        TARGET_ACTIVE_RATIO,
        TARGET_P99_OVER_MEDIAN,
        TARGET_RATIO,
        profile_ticks,
        time_ticks,
    )

    scenario = _scenario(args)
    solvers, backends = _split(args.solvers), _split(args.backends)
    for solver in solvers:
        if solver not in SOLVERS:
            raise UnknownNameError(
                f"solver '{solver}' does not exist. Available solver names: {list(SOLVERS)}"
            )
    if args.repeat < 1:
        raise InvalidInputError(f"--repeat must be an integer >= 1, got {args.repeat}")
    if args.profile is not None and args.profile < 0:
        raise InvalidInputError(f"--profile must be an integer >= 0, got {args.profile}")
    if not args.json:
        print(
            f"{scenario.name}: Controller.step() wall time per tick, one core, dt = {scenario.dt} s,"
            f" {args.repeat} replay(s) pooled; each tick followed by one bare mink.solve_ik"
            " (one frame task, two limits)"
        )
        print(
            f"  {'solver':<14s} {'backend':<9s} {'ticks':>6s} {'median':>9s} {'p99':>9s} "
            f"{'p99.9':>9s} {'max':>9s} {'solve_ik':>9s} {'ratio':>6s}"
        )
    verdicts: list[str] = []
    for solver in solvers:
        for backend in backends if solver != "closed_form" else backends[:1]:
            timing = time_ticks(scenario, solver, backend, args.repeat)
            row: dict[str, object] = {
                "scenario": scenario.name,
                "solver": solver,
                "backend": backend,
            }
            row.update(timing.summary())
            profile = None
            if args.profile is not None:
                profile = profile_ticks(scenario, solver, backend, args.profile)
                row["calls_per_tick"] = profile.calls_per_tick
                row["yardstick_calls_per_tick"] = profile.yardstick_calls_per_tick
                row["calls_ratio"] = profile.ratio
                row["profile"] = [
                    {"function": name, "calls_per_tick": calls, "own_us_per_tick": own}
                    for name, calls, own in profile.top
                ]
            if args.json:
                print(json.dumps(row))
            else:
                shown = backend if solver != "closed_form" else "–"
                print(
                    f"  {solver:<14s} {shown:<9s} {row['ticks']:>6d} {row['tick_us_median']:>7.0f}µs "
                    f"{row['tick_us_p99']:>7.0f}µs {row['tick_us_p999']:>7.0f}µs "
                    f"{row['tick_us_max']:>7.0f}µs "
                    f"{row['yardstick_us_median']:>7.0f}µs {row['ratio']:>6.2f}"
                )
                print(
                    "  "
                    + " " * 25
                    + "stages (median µs, ratio): "
                    + ", ".join(
                        f"{name} {row[name + '_us_median']:.0f} ({row[name + '_ratio']:.2f})"
                        for name in ("observe", "terms", "backend", "guard")
                    )
                )
                if row["active_ticks"]:
                    print(
                        f"  {'':25s}ticks with active dampers: {row['active_ticks']}, median "
                        f"{row['active_us_median']:.0f}µs (ratio {row['active_ratio']:.2f})"
                    )
                if profile is not None:
                    _print_profile(profile)
            verdicts.append(
                _verdict(row, TARGET_RATIO, TARGET_ACTIVE_RATIO, TARGET_P99_OVER_MEDIAN)
            )
    if not args.json:
        targets = ", ".join(f"{name} ≤ {ratio:.2f}" for name, ratio in TARGET_RATIO.items())
        print(
            f"  targets (ratio of medians): {targets} over whole runs, qp ≤ "
            f"{TARGET_ACTIVE_RATIO:.2f} on ticks with active dampers, p99 ≤ "
            f"{TARGET_P99_OVER_MEDIAN:.0f}× the median; the ratio carries across machines, "
            "the microseconds do not"
        )
        for verdict in verdicts:
            print(f"    {verdict}")
    return EXIT_OK


def _verdict(
    row: dict[str, Any], ratios: dict[str, float], active: float, p99_over_median: float
) -> str:
    """One bench row against the targets, e.g. ``qp/daqp: ratio 1.32 > 0.50 (missed) …``."""
    parts = []
    target = ratios.get(str(row["solver"]))
    if target is not None:
        met = "met" if row["ratio"] <= target else "missed"
        parts.append(f"ratio {row['ratio']:.2f} vs ≤ {target:.2f} ({met})")
    if row["solver"] == "qp" and row["active_ticks"]:
        met = "met" if row["active_ratio"] <= active else "missed"
        parts.append(f"active {row['active_ratio']:.2f} vs ≤ {active:.2f} ({met})")
    spread = row["tick_us_p99"] / row["tick_us_median"]
    met = "met" if spread <= p99_over_median else "missed"
    parts.append(f"p99/median {spread:.2f} vs ≤ {p99_over_median:.0f} ({met})")
    name = row["solver"] if row["solver"] == "closed_form" else f"{row['solver']}/{row['backend']}"
    return f"{name}: " + ", ".join(parts)


def _print_profile(profile: CallProfile) -> None:
    """The bench's ``--profile`` lines under a row: the calls a tick and the top functions."""
    pad = "  " + " " * 25
    print(
        f"{pad}calls a tick (cProfile): {profile.calls_per_tick:.0f}, the yardstick's "
        f"{profile.yardstick_calls_per_tick:.0f} (ratio {profile.ratio:.2f})"
    )
    if profile.top:
        print(f"{pad}most own time (µs a tick, inflated by the profiler; calls a tick):")
    for name, calls, own in profile.top:
        print(f"{pad}  {own:6.1f}  {calls:5.2f}  {name}")


def _view(args: argparse.Namespace) -> int:
    from .errors import RenderError
    from .render import NO_DISPLAY_MESSAGE, has_display, view

    if not has_display():  # before the run
        raise RenderError(NO_DISPLAY_MESSAGE)
    scenario = _scenario(args)
    backend = None if args.solver == "closed_form" else args.backend
    if args.json:
        print(json.dumps({"scenario": scenario.name, "solver": args.solver, "backend": backend}))
    else:
        print(f"{scenario.name} ({_used(args.solver, args.backend)}): {scenario.description}")
    view(
        scenario,
        solver=args.solver,
        backend=args.backend,
        progress=not (args.quiet or args.json),
    )
    return EXIT_OK


# ------------------------------------------------------------------------ mmqp sweep
def _add_sweep_parser(sub: argparse._SubParsersAction) -> None:
    sweep = sub.add_parser(
        "sweep",
        help="run a suite of scenes x solvers x a parameter grid on a process pool or Ray",
        description="Run every run of a sweep spec (TOML: scenes, solvers, backends, [grid], "
        "[[generate]], [override], time_limit_s; see docs/sweeps.md) and write one row per run "
        "to DIR/results.parquet and DIR/results.csv, then DIR/summary.md, summary.json and "
        "summary.png. A rerun with the same DIR skips the runs already there. Exit code 1 if a "
        "run raised, died or ran over its time limit.",
    )
    sweep.add_argument("spec", nargs="?", metavar="SPEC", help="the sweep spec TOML file")
    sweep.add_argument(
        "--out", metavar="DIR", default=None, help="output folder (created; resumed if present)"
    )
    sweep.add_argument(
        "--engine",
        default="local",
        choices=("local", "ray"),
        help="local: a process pool; ray: Ray tasks on a local instance or a cluster",
    )
    sweep.add_argument(
        "--workers",
        type=int,
        metavar="N",
        default=None,
        help="parallel runs (default: the CPU count; ray with --address: the cluster's CPUs)",
    )
    sweep.add_argument(
        "--address",
        metavar="ADDR",
        default=None,
        help="ray cluster to connect to, e.g. auto (default: start a local Ray instance)",
    )
    sweep.add_argument(
        "--keep-logs", action="store_true", help="keep each run's log in DIR/logs/<run key>/"
    )
    sweep.add_argument(
        "--retry-errors",
        action="store_true",
        help="on resume, rerun the runs recorded with an error",
    )
    sweep.add_argument(
        "--summary",
        metavar="DIR",
        default=None,
        help="print the summary of the sweep in DIR again (runs nothing)",
    )
    sweep.add_argument("--json", action="store_true", help="print one JSON object")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar")


def _sweep(args: argparse.Namespace) -> int:
    from .sweeps import load_summary, summarize, sweep
    from .sweeps.results import read

    if args.summary is not None:
        if args.spec or args.out:
            raise InvalidInputError("--summary DIR prints a finished sweep: give no SPEC or --out")
        summary = load_summary(args.summary)
        print(
            json.dumps(summary.to_dict()) if args.json else summary.to_text(),
            end="\n" if args.json else "",
        )
        return EXIT_OK
    if not args.spec or not args.out:
        raise InvalidInputError("mmqp sweep needs SPEC and --out DIR (or --summary DIR)")
    before = read(Path(args.out))
    table = sweep(
        args.spec,
        args.out,
        engine=args.engine,
        workers=args.workers,
        address=args.address,
        keep_logs=args.keep_logs,
        retry_errors=args.retry_errors,
        progress=not (args.quiet or args.json),
    )
    rows = table.to_pylist()
    errors = [r for r in rows if r["error"]]
    old = before.to_pylist() if before is not None else []
    kept = sum(1 for r in old if not (args.retry_errors and r.get("error")))
    folder = Path(args.out)
    files = [
        str(folder / n)
        for n in ("results.parquet", "results.csv", "summary.md", "summary.json", "summary.png")
    ]
    summary = summarize(rows)
    if args.json:
        report = {"runs": len(rows), "errors": len(errors), "files": files}
        print(json.dumps(report | summary.to_dict()))
    else:
        ok = sum(1 for r in rows if r["ok"])
        print(
            f"sweep {args.spec}: {len(rows)} runs ({len(rows) - kept} new), {ok} ok, "
            f"{len(errors)} with an error"
        )
        for r in errors[:10]:
            print(f"  {r['run_key']}: {r['error']}")
        print(summary.to_text(), end="")
        for path in files:
            print(f"wrote {path}")
    return EXIT_FAILED if errors else EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns :data:`EXIT_OK`, :data:`EXIT_FAILED` (the run failed),
    :data:`EXIT_BAD_INPUT` or :data:`EXIT_ENVIRONMENT` (something is missing here)."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    args = build_parser().parse_args(argv)
    try:
        if args.command == "list":
            scenarios = list_scenarios()
            if args.json:
                print(json.dumps({"scenarios": scenarios}))
            for name, description in scenarios.items() if not args.json else ():
                print(f"{name:<22s} {description}")
            return EXIT_OK
        if args.command == "bench":
            return _bench(args)
        if args.command == "compare":
            return _compare(args)
        if args.command == "sweep":
            return _sweep(args)
        if args.command == "render":
            path = _render(args)
            backend = None if args.solver == "closed_form" else args.backend
            if args.json:
                print(json.dumps({"video": path, "solver": args.solver, "backend": backend}))
            else:
                print(f"wrote {path} ({_used(args.solver, args.backend)})")
            return EXIT_OK
        if args.command == "view":
            return _view(args)
        return _run(args)
    except (UnknownNameError, ScenarioError, InvalidInputError) as exc:
        print(f"mmqp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MissingDependencyError as exc:  # no display, no renderer, a missing package
        print(f"mmqp: missing: {exc}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    except MmqpError as exc:
        print(f"mmqp: run failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except BrokenPipeError:  # `mmqp run ... | head`: the reader left, nothing is wrong
        sys.stderr.close()
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
