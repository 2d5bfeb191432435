"""A sweep's summary: success rate, entries into r_min and metric quantiles per solver and group."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..compare import format_value
from ..errors import InvalidInputError
from . import results

#: The metrics summarised, with the quantile reported beside the median: the 5th percentile
#: for the margin (its bad tail is low), the 95th for the others (theirs is high).
MAIN_METRICS = {
    "min_margin_to_r_min": ("m", 5),
    "delta_L": ("m", 95),
    "final_position_error": ("m", 95),
    "path_deviation_max": ("m", 95),
    "wall_s": ("s", 95),
}
FILES_FAMILY = "(files)"


@dataclass(frozen=True)
class Group:
    """The statistics of the runs sharing one value of ``by`` and one solver/backend.

    Attributes:
        by: The grouping column ("" for the solver alone), e.g. ``family`` or ``grid_v_rep``.
        value: Its value in this group.
        method: ``solver/backend``.
        runs: Runs in the group.
        ok: Runs that succeeded (no failure, no error).
        errors: Runs that raised, died or ran out of time.
        r_min_entries: Runs whose distance went below r_min (``min_margin_to_r_min`` < 0).
        stats: Metric → (median, quantile) over the runs where it is finite.
    """

    by: str
    value: Any
    method: str
    runs: int
    ok: int
    errors: int
    r_min_entries: int
    stats: dict[str, tuple[float, float]]

    @property
    def success_rate(self) -> float:
        """ok / runs, in [0, 1]."""
        return self.ok / self.runs if self.runs else float("nan")


@dataclass(frozen=True)
class Throughput:
    """How fast a sweep's runs went, from their start times and wall times.

    The sweep's time is the time during which runs were in flight, from the first run's
    start to the last one's end: the engine's own start and stop (Ray's ~6 s a sweep) are
    outside it. A time with no run in flight longer than the median run (a sweep resumed
    later) is a pause and not counted; shorter ones (the engine between two runs) are.

    Attributes:
        runs: Runs with a start time.
        sweep_s: The sweep's time in [s].
        runs_s: The runs' wall times summed, in [s].
    """

    runs: int
    sweep_s: float
    runs_s: float

    @property
    def runs_per_min(self) -> float:
        """Runs per minute of the sweep's time."""
        return 60.0 * self.runs / self.sweep_s if self.sweep_s > 0 else float("nan")

    @property
    def in_flight(self) -> float:
        """Runs in flight on average: the runs' time over the sweep's."""
        return self.runs_s / self.sweep_s if self.sweep_s > 0 else float("nan")

    def to_text(self) -> str:
        return (
            f"Throughput: {self.runs} runs in {self.sweep_s:.1f} s of runs in flight, "
            f"{self.runs_per_min:.1f} runs/min, {self.in_flight:.2f} in flight on average "
            "(the engine's start and stop excluded)."
        )


def throughput(rows: Sequence[dict[str, Any]]) -> Throughput | None:
    """The :class:`Throughput` of the rows that have ``started_at`` and ``wall_s``; None if
    none has (a table written before the column existed)."""
    spans = sorted(
        (float(r["started_at"]), float(r["started_at"]) + float(r["wall_s"]))
        for r in rows
        if r.get("started_at") is not None and r.get("wall_s") is not None
    )
    if not spans:
        return None
    pause = float(np.median([end - start for start, end in spans]))
    sweep_s, (first, last) = 0.0, spans[0]
    for start, end in spans[1:]:
        if start > last + pause:  # nothing in flight for longer than a run: a pause
            sweep_s += last - first
            first = start
        last = max(last, end)
    sweep_s += last - first
    return Throughput(len(spans), sweep_s, sum(end - start for start, end in spans))


@dataclass(frozen=True)
class SweepSummary:
    """The summary of a results table: groups per grouping column, the margins per method,
    and the throughput (None without start times)."""

    groups: tuple[Group, ...]
    margins: dict[str, np.ndarray]  #: method → finite min_margin_to_r_min values [m]
    throughput: Throughput | None = None

    def groupings(self) -> list[str]:
        """The grouping columns present, in order ("" first: by solver alone)."""
        return list(dict.fromkeys(g.by for g in self.groups))

    def to_text(self) -> str:
        """The summary as Markdown tables, one per grouping."""
        parts = []
        for by in self.groupings():
            head = ["solver/backend", *([by] if by else [])]
            head += ["runs", "success", "errors", "entries r_min"]
            head += [f"{k} [{u}] median / p{q}" for k, (u, q) in MAIN_METRICS.items()]
            title = "By solver" if not by else f"By {by} and solver"
            lines = [f"### {title}", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
            for g in (g for g in self.groups if g.by == by):
                cells = [g.method, *([_label(g.value)] if by else [])]
                cells += [str(g.runs), f"{100 * g.success_rate:.1f} %", str(g.errors)]
                cells.append(str(g.r_min_entries))
                for key in MAIN_METRICS:
                    median, tail = g.stats.get(key, (float("nan"),) * 2)
                    cells.append(f"{format_value(median)} / {format_value(tail)}")
                lines.append("| " + " | ".join(cells) + " |")
            parts.append("\n".join(lines))
        if self.throughput is not None:
            parts.append(self.throughput.to_text())
        return "\n\n".join(parts) + "\n"

    def to_dict(self) -> dict[str, Any]:
        """The groups as JSON-ready dicts (non-finite numbers as None)."""
        out = []
        for g in self.groups:
            stats = {
                f"{k}_{name}": _finite(v)
                for k, (median, tail) in g.stats.items()
                for name, v in (("median", median), (f"p{MAIN_METRICS[k][1]}", tail))
            }
            out.append(
                {
                    "by": g.by,
                    "value": g.value,
                    "method": g.method,
                    "runs": g.runs,
                    "ok": g.ok,
                    "success_rate": _finite(g.success_rate),
                    "errors": g.errors,
                    "r_min_entries": g.r_min_entries,
                    **stats,
                }
            )
        speed = self.throughput
        return {
            "groups": out,
            "throughput": None
            if speed is None
            else {
                "runs": speed.runs,
                "sweep_s": speed.sweep_s,
                "runs_s": speed.runs_s,
                "runs_per_min": _finite(speed.runs_per_min),
                "in_flight": _finite(speed.in_flight),
            },
        }


def _label(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "true" if value else "false"
    return format_value(value) if isinstance(value, float) else str(value)


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def summarize(rows: Sequence[dict[str, Any]]) -> SweepSummary:
    """The summary of a table's rows (``table.to_pylist()``).

    Groupings: the solver alone; the family and the solver (if a scene was generated); the
    avoidable flag and the solver (if any row has one); each grid column and the solver.
    """
    if not rows:
        return SweepSummary((), {})
    columns = list(rows[0])
    groupings = [""]
    if any(r.get("family") for r in rows):
        groupings.append("family")
    if any(r.get("avoidable") is not None for r in rows):
        groupings.append("avoidable")
    groupings += [c for c in columns if c.startswith("grid_")]
    groups = []
    for by in groupings:
        buckets: dict[tuple[Any, str], list[dict[str, Any]]] = {}
        for r in rows:
            value = (r.get(by) or FILES_FAMILY) if by == "family" else r.get(by) if by else None
            buckets.setdefault((value, _method(r)), []).append(r)
        for (value, method), members in sorted(buckets.items(), key=_order):
            groups.append(_group(by, value, method, members))
    margins: dict[str, list[float]] = {}
    for r in rows:
        margin = r.get("min_margin_to_r_min")
        if margin is not None and np.isfinite(margin):
            margins.setdefault(_method(r), []).append(float(margin))
    margin_arrays = {k: np.array(v) for k, v in margins.items()}
    return SweepSummary(tuple(groups), margin_arrays, throughput(rows))


def _method(row: dict[str, Any]) -> str:
    return f"{row['solver']}/{row['backend']}"


def _order(item: tuple[tuple[Any, str], Any]) -> tuple[str, str]:
    (value, method), _ = item
    return (_label(value), method)


def _group(by: str, value: Any, method: str, members: list[dict[str, Any]]) -> Group:
    stats = {}
    for key, (_, q) in MAIN_METRICS.items():
        values = np.array([r[key] for r in members if r.get(key) is not None], dtype=float)
        values = values[np.isfinite(values)]
        if values.size:
            stats[key] = (float(np.median(values)), float(np.percentile(values, q)))
    margin = [r.get("min_margin_to_r_min") for r in members]
    return Group(
        by=by,
        value=value,
        method=method,
        runs=len(members),
        ok=sum(1 for r in members if r.get("ok") and not r.get("error")),
        errors=sum(1 for r in members if r.get("error")),
        r_min_entries=sum(1 for m in margin if m is not None and m < 0),
        stats=stats,
    )


def load_summary(folder: str | Path) -> SweepSummary:
    """The summary of the results table in ``folder`` (a sweep's ``--out``).

    Raises:
        InvalidInputError: if ``folder`` has no results.parquet.
    """
    table = results.read(Path(folder))
    if table is None:
        raise InvalidInputError(f"'{folder}' holds no sweep results ({results.PARQUET})")
    return summarize(table.to_pylist())


def write_summary(folder: Path, table: Any) -> list[Path]:
    """Write ``folder``/summary.md, summary.json and summary.png for ``table``; their paths."""
    from .figure import plot_summary

    summary = summarize(table.to_pylist())
    paths = [folder / "summary.md", folder / "summary.json", folder / "summary.png"]
    paths[0].write_text(summary.to_text())
    paths[1].write_text(json.dumps(summary.to_dict(), indent=2) + "\n")
    fig = plot_summary(summary)
    try:
        fig.savefig(paths[2], dpi=110, bbox_inches="tight")
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)
    return paths
