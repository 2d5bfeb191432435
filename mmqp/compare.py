"""Solver comparison: run every solver × backend on one scenario and tabulate them side by side."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .control.backends import check_backend
from .controller import SOLVERS
from .errors import unknown_name
from .scenario import Scenario, load_scenario
from .simulation import METRIC_UNITS, Result, simulate

#: Columns of the comparison table, with units.
COLUMNS = {
    "solver": "",
    "backend": "",
    **{
        key: METRIC_UNITS[key]
        for key in (
            "L_effective",
            "delta_L",
            "ee_speed_max",
            "v_max",
            "omega_max",
            "qdot_max",
            "min_distance",
            "final_position_error",
            "path_deviation_max",
        )
    },
    "deviation_from_closed_form": "m",
    "limit_violations": "",
    **{
        key: METRIC_UNITS[key]
        for key in (
            "stop_ticks",
            "fallback_ticks",
            "acc_v_max",
            "acc_omega_max",
            "acc_qdot_max",
            "jerk_rms",
            "chatter_ticks",
            "heading_range",
            "tick_us_median",
            "tick_us_p99",
        )
    },
}


@dataclass(frozen=True)
class Comparison:
    """The runs of one scenario and their table rows (one dict per run, keys of COLUMNS)."""

    scenario: str
    results: tuple[Result, ...]
    rows: tuple[dict[str, float | str], ...]

    def to_markdown(self) -> str:
        """The table as GitHub Markdown (units in the header)."""
        head = [f"{k} [{u}]" if u else k for k, u in COLUMNS.items()]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for row in self.rows:
            cells = (format_value(row[k], 0 if u == "µs" else 4) for k, u in COLUMNS.items())
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines) + "\n"

    def to_csv(self) -> str:
        """The table as CSV (full precision)."""
        out = io.StringIO()
        writer = csv.DictWriter(out, fieldnames=list(COLUMNS))
        writer.writeheader()
        for row in self.rows:
            writer.writerow(row)
        return out.getvalue()


def format_value(value: float | str | None, digits: int = 4) -> str:
    """A table cell: text as is, "–" for None or non-finite, integers and ``|x| >= 100``
    without decimals, ``|x| < 1e-3`` in scientific notation, else ``digits`` decimals."""
    if value is None:
        return "–"
    if isinstance(value, str):
        return value
    if isinstance(value, int):
        return str(value)
    if not np.isfinite(value):
        return "–"
    if abs(value) >= 100 or (float(value).is_integer() and abs(value) >= 1):
        return f"{value:.0f}"
    return f"{value:.2e}" if 0 < abs(value) < 1e-3 else f"{value:.{digits}f}"


def limit_violations(result: Result, scenario: Scenario, rtol: float = 1e-9) -> int:
    """Ticks whose command exceeds a ``|v|``, ``|ω|`` or ``|q̇_i|`` limit by more than ``rtol`` (relative)."""
    p = scenario.params
    u = result.log["u"]
    limits = p.u_max(u.shape[1] - 2)
    return int(np.sum(np.any(np.abs(u) > limits * (1 + rtol), axis=1)))


def path_deviation(result: Result, reference: Result) -> float:
    """Largest tick-by-tick distance [m] between two runs' end-effector positions."""
    a, b = result.log["ee_pose"][:, :3], reference.log["ee_pose"][:, :3]
    n = min(len(a), len(b))
    return float(np.max(np.linalg.norm(a[:n] - b[:n], axis=1)))


def compare(
    scenario: Scenario | str,
    solvers: Sequence[str] = SOLVERS,
    backends: Sequence[str] = ("daqp",),
    progress: bool = False,
) -> Comparison:
    """Run every solver (QP solvers with every backend) on ``scenario`` and tabulate.

    The closed form is always run: it is the reference of ``deviation_from_closed_form``.

    Args:
        scenario: A :class:`Scenario` or a shipped name / TOML path.
        solvers: Any of ``"closed_form"``, ``"qp_equivalent"``, ``"qp"``.
        backends: Installed qpsolvers backends (see :func:`mmqp.available_backends`).
        progress: Progress bars for the runs.

    Raises:
        UnknownNameError: for an unknown solver or backend (the message lists the valid ones).
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    for solver in solvers:
        if solver not in SOLVERS:
            raise unknown_name("solver", solver, SOLVERS)
    for backend in backends:
        check_backend(backend)
    reference = simulate(scenario, progress=progress)
    runs: list[Result] = [reference] if "closed_form" in solvers else []
    for solver in (s for s in solvers if s != "closed_form"):
        runs += [simulate(scenario, solver, backend, progress=progress) for backend in backends]
    rows = []
    for run in runs:
        row: dict[str, float | str] = {
            "solver": run.solver,
            "backend": run.backend if run.solver != "closed_form" else "–",
        }
        row |= {k: run.metrics[k] for k in COLUMNS if k in run.metrics}
        row["deviation_from_closed_form"] = path_deviation(run, reference)
        row["limit_violations"] = limit_violations(run, scenario)
        rows.append(row)
    return Comparison(scenario.name, tuple(runs), tuple(rows))
