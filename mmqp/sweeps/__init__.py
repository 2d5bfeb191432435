"""Sweeps: suites of scenes × solvers × a parameter grid on a process pool or a Ray cluster.

:func:`sweep` runs a spec and returns the results table; :func:`load_spec` reads a spec;
:func:`summarize` / :func:`load_summary` compute the summary; :func:`plot_summary` draws it.
pyarrow (``pip install 'mmqp[sweep]'``) writes the table; Ray (``'mmqp[ray]'``) is the cluster
engine. Neither is imported before a sweep needs it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .engines import ENGINES, run, run_task
from .runner import sweep
from .spec import RunTask, SweepSpec, expand, load_spec
from .summary import SweepSummary, Throughput, load_summary, summarize

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def plot_summary(summary: SweepSummary) -> Figure:
    """The summary figure (see :func:`mmqp.sweeps.figure.plot_summary`); imports matplotlib."""
    from .figure import plot_summary as plot

    return plot(summary)


__all__ = [
    "ENGINES",
    "RunTask",
    "SweepSpec",
    "SweepSummary",
    "Throughput",
    "expand",
    "load_spec",
    "load_summary",
    "plot_summary",
    "run",
    "run_task",
    "summarize",
    "sweep",
]
