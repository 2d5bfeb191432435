"""The ``mmqp`` command line: list the scenarios, run one, print its metrics and write its outputs."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .benchmark import BUDGET_RATIO, time_ticks
from .control.backends import available_backends
from .controller import SOLVERS
from .errors import InvalidInputError, MmqpError, RenderError, ScenarioError, UnknownNameError
from .scenario import Scenario, list_scenarios, load_scenario
from .simulation import METRIC_UNITS, Result, json_safe, simulate

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (also used to generate the CLI reference)."""
    parser = argparse.ArgumentParser(
        prog="mmqp",
        description="Reactive obstacle avoidance for non-holonomic mobile manipulators.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the shipped scenarios with one-line descriptions")
    run = sub.add_parser("run", help="simulate a scenario and print its metrics")
    run.add_argument("scenario", help="shipped scenario name (see `mmqp list`) or a TOML path")
    run.add_argument(
        "--solver",
        default="closed_form",
        choices=SOLVERS,
        help="tick solver: the paper's closed form, the same as QPs, or the "
        "constrained QP controller",
    )
    run.add_argument(
        "--backend",
        default="daqp",
        help=f"QP backend of the QP solvers, one of {available_backends()}",
    )
    run.add_argument(
        "--dt", type=float, default=None, help="control period in s (default: the scenario's)"
    )
    run.add_argument("--out", default=None, help="folder for metrics.json, log.npz and plots")
    run.add_argument("--plot", action="store_true", help="write the PNG figures into --out")
    run.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    run.add_argument("--video", default=None, help="also render the run to this .mp4 (or .gif)")
    _video_options(run)
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    render = sub.add_parser("render", help="simulate a scenario and render it to a video file")
    render.add_argument("scenario", help="shipped scenario name or a TOML path")
    render.add_argument("video", help="output .mp4 (or .gif) file")
    render.add_argument("--solver", default="closed_form", choices=SOLVERS, help="tick solver")
    render.add_argument("--backend", default="daqp", help="QP backend of the QP solvers")
    render.add_argument("--dt", type=float, default=None, help="control period in s")
    _video_options(render)
    render.add_argument("--quiet", action="store_true", help="no progress bar")
    render.add_argument("--json", action="store_true", help="print one JSON object")
    view = sub.add_parser("view", help="replay a scenario in MuJoCo's interactive viewer")
    view.add_argument("scenario", help="shipped scenario name or a TOML path")
    view.add_argument("--solver", default="closed_form", choices=SOLVERS, help="tick solver")
    view.add_argument("--backend", default="daqp", help="QP backend of the QP solvers")
    compare = sub.add_parser("compare", help="run several solvers and backends on one scenario")
    compare.add_argument("scenario", help="shipped scenario name or a TOML path")
    compare.add_argument("--solvers", default=",".join(SOLVERS), help="comma-separated solvers")
    compare.add_argument("--backends", default="daqp", help="comma-separated QP backends")
    compare.add_argument("--dt", type=float, default=None, help="control period in s")
    compare.add_argument(
        "--out", default=None, help="folder for compare.md, compare.csv and compare.png"
    )
    compare.add_argument("--json", action="store_true", help="print one JSON object per run")
    compare.add_argument("--quiet", action="store_true", help="no progress bar")
    bench = sub.add_parser(
        "bench",
        help="time the controller tick (median and p99) per solver and backend, beside a bare "
        "mink.solve_ik",
        description="Time Controller.step over a closed-loop run of the scenario; each tick is "
        "followed by one bare mink.solve_ik (one frame task, two limits), the yardstick of the "
        f"tick budget (100 µs where that solve takes 80: a ratio of {BUDGET_RATIO:.2f}).",
    )
    bench.add_argument(
        "scenario",
        nargs="?",
        default="example1_equal",
        help="scenario to run closed-loop (default example1_equal)",
    )
    bench.add_argument("--solvers", default=",".join(SOLVERS), help="comma-separated solvers")
    bench.add_argument("--backends", default="daqp", help="comma-separated QP backends")
    bench.add_argument("--dt", type=float, default=None, help="control period in s")
    bench.add_argument(
        "--repeat",
        type=int,
        default=3,
        help="replays of the closed-loop run per solver and backend, their ticks pooled "
        "(default 3)",
    )
    bench.add_argument("--json", action="store_true", help="print one JSON object per run")
    return parser


def _video_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--fps", type=float, default=30.0, help="video frame rate (default 30)")
    parser.add_argument("--size", default="640x480", help="video WIDTHxHEIGHT (default 640x480)")
    parser.add_argument(
        "--camera",
        default="auto",
        choices=("auto", "fixed", "track"),
        help="fixed view, or a camera tracking the base (auto: track long runs)",
    )


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise InvalidInputError(f"--size must be WIDTHxHEIGHT, e.g. 640x480, got {text!r}") from exc
    return width, height


def _check_video_options(args: argparse.Namespace) -> None:
    """--size, --fps and the output path, checked before a long simulation."""
    from .render.video import check_size, check_video_path
    from .robot import Robot

    width, height = _size(args.size)
    check_size(Robot.mir100_ur10().model, width, height)
    if not args.fps > 0:
        raise InvalidInputError(f"--fps must be > 0, got {args.fps}")
    check_video_path(Path(args.video))


def _split(text: str) -> list[str]:
    return [name.strip() for name in text.split(",") if name.strip()]


def _scenario(args: argparse.Namespace) -> Scenario:
    scenario = load_scenario(args.scenario)
    return scenario.with_dt(args.dt) if getattr(args, "dt", None) is not None else scenario


def _render(
    args: argparse.Namespace, result: Result | None = None, scenario: Scenario | None = None
) -> str:
    from .render import render_video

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
        (folder / "compare.csv").write_text(table.to_csv())
        fig = plot_comparison(table.results)
        fig.savefig(folder / "compare.png", dpi=110, bbox_inches="tight")
        written = [str(folder / n) for n in ("compare.md", "compare.csv", "compare.png")]
    if args.json:
        for row in table.rows:
            print(
                json.dumps(
                    {
                        "scenario": scenario.name,
                        **{
                            k: (v if isinstance(v, str) or np.isfinite(v) else None)
                            for k, v in row.items()
                        },
                    }
                )
            )
    else:
        print(f"{scenario.name}: {scenario.description}")
        print(table.to_markdown(), end="")
        for path in written:
            print(f"wrote {path}")
    return EXIT_OK


def _format_table(metrics: dict[str, float]) -> str:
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
    scenario = load_scenario(args.scenario)
    if args.dt is not None:
        scenario = scenario.with_dt(args.dt)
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
        written += [str(folder / "metrics.json"), str(folder / "log.npz")]
        if args.plot:
            from .plots import save_figures

            written += [str(p) for p in save_figures(result, folder, scenario)]
    if args.json:
        print(
            json.dumps(
                {
                    "scenario": result.scenario,
                    "solver": result.solver,
                    "backend": result.backend,
                    **json_safe(result.metrics),
                    "ok": result.ok,
                    "failures": list(result.failures),
                    "files": written,
                }
            )
        )
    else:
        print(f"{result.scenario} ({result.solver}): {scenario.description}")
        print(_format_table(result.metrics))
        for path in written:
            print(f"wrote {path}")
    for reason in result.failures:
        print(f"mmqp: {result.scenario} ({result.solver}) failed: {reason}", file=sys.stderr)
    return EXIT_OK if result.ok else EXIT_FAILED


def _bench(args: argparse.Namespace) -> int:
    scenario = _scenario(args)
    solvers, backends = _split(args.solvers), _split(args.backends)
    for solver in solvers:
        if solver not in SOLVERS:
            raise UnknownNameError(
                f"solver '{solver}' does not exist. Available solver names: {list(SOLVERS)}"
            )
    if args.repeat < 1:
        raise InvalidInputError(f"--repeat must be an integer >= 1, got {args.repeat}")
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
    for solver in solvers:
        for backend in backends if solver != "closed_form" else backends[:1]:
            timing = time_ticks(scenario, solver, backend, args.repeat)
            row = {"scenario": scenario.name, "solver": solver, "backend": backend}
            row.update(timing.summary())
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
    if not args.json:
        print(
            f"  budget: ratio ≤ {BUDGET_RATIO:.2f} (a tick under 100 µs where the bare solve_ik "
            "takes 80 µs); the ratio carries across machines, the microseconds do not"
        )
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns 0 on success, 1 for a failed run, 2 for bad input."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    args = build_parser().parse_args(argv)
    try:
        if args.command == "list":
            for name, description in list_scenarios().items():
                print(f"{name:<22s} {description}")
            return EXIT_OK
        if args.command == "bench":
            return _bench(args)
        if args.command == "compare":
            return _compare(args)
        if args.command == "render":
            path = _render(args)
            print(json.dumps({"video": path}) if args.json else f"wrote {path}")
            return EXIT_OK
        if args.command == "view":
            from .render import view

            view(_scenario(args), solver=args.solver, backend=args.backend)
            return EXIT_OK
        return _run(args)
    except (UnknownNameError, ScenarioError, InvalidInputError) as exc:
        print(f"mmqp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RenderError as exc:
        print(f"mmqp: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except MmqpError as exc:
        print(f"mmqp: run failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except BrokenPipeError:  # `mmqp run ... | head`: the reader left, nothing is wrong
        sys.stderr.close()
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
