"""``mmqp.sweep``: expand a spec, skip the runs already in DIR, run the rest and keep the table."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from ..errors import InvalidInputError
from ..params import Params
from . import results
from .engines import check_engine, run
from .spec import SCENARIO_KEYS, SweepSpec, expand, load_spec

#: Seconds between two rewrites of the results files while a sweep runs.
FLUSH_INTERVAL_S = 5.0


def sweep(
    spec: str | Path | SweepSpec,
    out: str | Path,
    engine: str = "local",
    workers: int | None = None,
    address: str | None = None,
    keep_logs: bool = False,
    retry_errors: bool = False,
    progress: bool = False,
    summary: bool = True,
) -> Any:
    """Run every run of a sweep spec and return the results table (a ``pyarrow.Table``).

    Rows are written to ``out``/results.parquet and ``out``/results.csv as runs finish (the
    files are rewritten at most every few seconds, and at the end); a rerun with the same
    ``out`` skips the run keys already there. The runs go to the engine longest first (by
    ticks), so that the last ones are short and the workers finish together; the table keeps
    the spec's order. ``table.to_pandas()`` gives a DataFrame where pandas is installed.

    Args:
        spec: A spec TOML path (see docs/sweeps.md) or a :class:`SweepSpec`.
        out: Output folder (created).
        engine: ``"local"`` (a process pool) or ``"ray"``.
        workers: Parallel runs; default the CPU count (Ray with an address: the cluster's).
        address: Ray cluster address (``"auto"`` on a node of a running cluster).
        keep_logs: Keep each run's ``metrics.json`` and ``log.npz`` in ``out``/logs/<run key>/.
        retry_errors: Also rerun the runs recorded with an error (raised, died, timed out).
        progress: Show a progress bar with the ETA.
        summary: Also write ``out``/summary.md and ``out``/summary.png at the end.

    Raises:
        InvalidInputError: for a bad spec, an unwritable ``out`` or an unreadable old table.
        UnknownNameError: for an unknown scene, solver or backend.
    """
    check_engine(engine, workers, address)
    spec = spec if isinstance(spec, SweepSpec) else load_spec(spec)
    folder = Path(out)
    _prepare(folder, spec)
    tasks = expand(spec, folder / "logs" if keep_logs else None)
    schema = results.schema(_grid_types(spec))
    previous = results.read(folder)
    if previous is not None and retry_errors and "error" in previous.column_names:
        import pyarrow.compute as pc

        previous = previous.filter(pc.equal(pc.fill_null(previous["error"], ""), ""))
    done = set(previous["run_key"].to_pylist()) if previous is not None else set()
    # Longest first (by ticks; ties in the spec's order), so that the runs left at the end
    # are short and the workers finish together.
    todo = sorted((task for task in tasks if task.key not in done), key=lambda t: -t.scenario.ticks)
    rows: list[dict[str, Any]] = []
    last = time.perf_counter()
    bar = tqdm(total=len(todo), disable=not (progress and todo), desc="sweep", unit="run")
    try:
        outcomes = run(todo, engine, workers, spec.time_limit_s, address) if todo else iter(())
        for task, outcome in outcomes:
            rows.append(results.row(task, outcome))
            bar.update()
            if outcome["error"]:
                bar.set_postfix(errors=sum(1 for r in rows if r["error"]))
            if time.perf_counter() - last > FLUSH_INTERVAL_S:
                results.write(folder, results.table(previous, rows, schema))
                last = time.perf_counter()
    finally:
        bar.close()
        order = {task.key: i for i, task in enumerate(tasks)}
        rows.sort(key=lambda r: order[r["run_key"]])  # the spec's order, whatever the engine's
        table = results.table(previous, rows, schema)
        if rows or previous is None:
            results.write(folder, table)
    if summary:
        from .summary import write_summary

        write_summary(folder, table)
    return table


def _prepare(folder: Path, spec: SweepSpec) -> None:
    """Create ``folder`` and keep a copy of the spec there (``spec.toml``)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if spec.path.is_file():
            (folder / "spec.toml").write_bytes(spec.path.read_bytes())
    except OSError as exc:
        raise InvalidInputError(f"cannot write sweep results to '{folder}': {exc}") from exc


def _grid_types(spec: SweepSpec) -> dict[str, type]:
    """Each grid column's type: the parameter's (bool, str or float)."""
    kinds = {f.name: f.type for f in Params.__dataclass_fields__.values()}
    out: dict[str, type] = {}
    for key in spec.grid:
        kind = "float" if key in SCENARIO_KEYS else kinds[key]
        name = getattr(kind, "__name__", kind)  # a str under postponed annotations
        out[f"grid_{key}"] = {"bool": bool, "str": str}.get(str(name), float)
    return out
