"""The results table of a sweep: one row per run, kept as DIR/results.parquet and DIR/results.csv."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import InvalidInputError, MmqpError
from ..simulation import METRIC_UNITS
from .engines import Outcome
from .spec import RunTask

PARQUET, CSV = "results.parquet", "results.csv"
#: The naming columns, before the grid columns, the metrics and the verdict.
NAME_COLUMNS = ("run_key", "scene", "family", "avoidable", "target_blocked", "solver", "backend")
VERDICT_COLUMNS = ("ok", "failures", "wall_s", "error", "started_at")
#: Wall-clock columns: they differ from run to run; every other column is reproducible.
TIMING_COLUMNS = ("tick_us_median", "tick_us_p99", "wall_s", "started_at")


def pyarrow() -> Any:
    """The pyarrow module, or an error saying how to install it."""
    try:
        import pyarrow as pa
    except ImportError as exc:
        raise MmqpError("sweeps write Parquet: pip install 'mmqp[sweep]' (pyarrow)") from exc
    return pa


def row(task: RunTask, outcome: Outcome) -> dict[str, Any]:
    """The table row of a run: run key, its labels, every metric, ok, failures, wall_s, error
    and started_at."""
    return {
        "run_key": task.key,
        **task.labels,
        **{k: outcome["metrics"].get(k) for k in METRIC_UNITS},
        **{k: outcome[k] for k in VERDICT_COLUMNS},
    }


def schema(grid_types: dict[str, type]) -> Any:
    """The table's Arrow schema; ``grid_types`` maps each grid column to bool, float or str."""
    pa = pyarrow()
    arrow = {bool: pa.bool_(), float: pa.float64(), str: pa.string()}
    fields = [
        ("run_key", pa.string()),
        ("scene", pa.string()),
        ("family", pa.string()),
        ("avoidable", pa.bool_()),
        ("target_blocked", pa.bool_()),
        ("solver", pa.string()),
        ("backend", pa.string()),
        *((name, arrow[kind]) for name, kind in grid_types.items()),
        *((key, pa.float64()) for key in METRIC_UNITS),
        ("ok", pa.bool_()),
        ("failures", pa.string()),
        ("wall_s", pa.float64()),
        ("error", pa.string()),
        ("started_at", pa.float64()),  # [s] since the epoch, UTC, on the worker's clock
    ]
    return pa.schema(fields)


def read(folder: Path) -> Any | None:
    """The table in ``folder``/results.parquet, or None if there is none yet."""
    path = folder / PARQUET
    if not path.is_file():
        return None
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path)
    except Exception as exc:  # a truncated or foreign file: say which
        raise InvalidInputError(f"cannot read sweep results '{path}': {exc}") from exc


def table(previous: Any | None, rows: Sequence[dict[str, Any]], schema_: Any) -> Any:
    """The previous table (if any) followed by ``rows``, columns unified (missing ones null)."""
    pa = pyarrow()
    new = pa.Table.from_pylist(list(rows), schema=schema_)
    if previous is None:
        return new
    return pa.concat_tables([previous, new], promote_options="permissive")


def write(folder: Path, table_: Any) -> None:
    """Write the table to results.parquet and results.csv, each replaced atomically."""
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    for name, writer in ((PARQUET, pq.write_table), (CSV, pcsv.write_csv)):
        path = folder / name
        temporary = path.with_suffix(path.suffix + ".tmp")
        try:
            writer(table_, str(temporary))
            os.replace(temporary, path)
        except OSError as exc:
            raise InvalidInputError(f"cannot write sweep results to '{path}': {exc}") from exc
