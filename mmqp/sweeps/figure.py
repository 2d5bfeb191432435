"""The sweep's figure: success rate by family and solver, and the distribution of the minimum margin."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from .summary import SweepSummary


def plot_summary(summary: SweepSummary) -> Figure:
    """Two panels: success rate [%] per family (files as one) and solver/backend; the
    histogram of each solver's minimum margin to r_min [m] (< 0: the robot entered r_min).
    Each solver/backend has one colour in both panels.

    Args:
        summary: From :func:`mmqp.sweeps.summarize` (only drawn, nothing computed).
    """
    fig, (bars, hist) = plt.subplots(1, 2, figsize=(12, 4))
    by_family = [g for g in summary.groups if g.by == "family"] or [
        g for g in summary.groups if g.by == ""
    ]
    families = list(dict.fromkeys(str(g.value) if g.by else "all" for g in by_family))
    methods = list(dict.fromkeys(g.method for g in by_family))
    # One colour per solver/backend in both panels.
    methods += [m for m in summary.margins if m not in methods]
    colour = {m: f"C{i}" for i, m in enumerate(methods)}
    width = 0.8 / max(1, len(methods))
    x = np.arange(len(families))
    for i, method in enumerate(methods):
        rate = {
            str(g.value) if g.by else "all": g.success_rate for g in by_family if g.method == method
        }
        heights = [100 * rate.get(f, np.nan) for f in families]
        offset = (i - (len(methods) - 1) / 2) * width
        bars.bar(x + offset, heights, width, label=method, color=colour[method])
    tilted = len(families) > 4
    bars.set_xticks(x, families, rotation=40 if tilted else 0, ha="right" if tilted else "center")
    bars.set(ylabel="success [%]", ylim=(0, 105), title="Success by family and solver")
    every = np.concatenate([m for m in summary.margins.values()] or [np.zeros(0)])
    if every.size:
        edges = np.histogram_bin_edges(every, bins=min(40, max(5, every.size // 3)))
        for method, margins in summary.margins.items():
            hist.hist(margins, bins=edges, alpha=0.5, label=method, color=colour[method])
    hist.axvline(0.0, color="red", lw=1, label="r_min")
    hist.set(xlabel="min margin to r_min [m]", ylabel="runs", title="Minimum margin")
    for ax in (bars, hist):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
