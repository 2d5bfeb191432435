"""Minimum robot–obstacle distance over time with r, r_m and r_min (Figs. 7, 15, 19)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ._common import new_axes, shade_stops


def plot_distance(log: dict[str, np.ndarray], ax: Axes | None = None) -> Figure:
    """Minimum robot–obstacle distance, the whole curve, with r, r_m and r_min (Figs. 7, 15, 19).

    The radii's legend entries give their values in [m] (their range if they vary with the
    obstacle speed); the legend sits outside the data, right of the axes.
    """
    fig, ax = new_axes(ax)
    t = log["t"]
    ax.plot(t, log["min_distance"], label="min distance d", color="k")
    for key, name, color in (
        ("r", "r", "tab:green"),
        ("r_m", "r_m", "tab:orange"),
        ("r_min", "r_min", "tab:red"),
    ):
        values = np.asarray(log[key], dtype=float)
        low, high = float(np.min(values)), float(np.max(values))
        text = f"{low:.3f} m" if np.isclose(low, high) else f"{low:.3f}–{high:.3f} m"
        ax.plot(t, values, "--", label=f"{name} = {text}", color=color)
    shade_stops(ax, log)
    finite = np.asarray(log["min_distance"], dtype=float)
    finite = finite[np.isfinite(finite)]
    top = max(float(np.max(log["r"])), float(np.max(finite)) if finite.size else 0.0)
    ax.set_ylim(0, 1.05 * top)
    ax.set(xlabel="t [s]", ylabel="distance [m]", title="Minimum robot-obstacle distance")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.grid(alpha=0.3)
    return fig
