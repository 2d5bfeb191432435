"""Overlay of several runs of one scenario: end-effector paths and velocity profiles."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure


def plot_comparison(results: Sequence[Any]) -> Figure:
    """Top-view tool paths, tool speed and base (v, ω) of several runs, one colour per run.

    Runs that coincide stay visible: the first run is drawn widest and lowest, each next
    one narrower on top (the closed form dashed). The obstacles' tracks are in the path panel.

    Args:
        results: :class:`~mmqp.simulation.Result` objects of the same scenario.
    """
    fig, axes = plt.subplots(2, 2, figsize=(12, 7))
    path, speed, v_ax, w_ax = axes.ravel()
    if results:
        _plot_obstacle_tracks(path, results[0].log)
    count = len(results)
    for i, result in enumerate(results):
        label = (
            result.solver
            if result.solver == "closed_form"
            else f"{result.solver} ({result.backend})"
        )
        log = result.log
        ee = log["ee_pose"]
        # Runs that agree draw on top of each other: the first widest and lowest, each next
        # one narrower and above it, so every run stays visible.
        style = {
            "ls": "--" if result.solver == "closed_form" else "-",
            "lw": 1.0 + 2.5 * (count - 1 - i) / max(count - 1, 1),
            "zorder": 2 + i,
            "color": f"C{i}",
            "label": label,
        }
        path.plot(ee[:, 0], ee[:, 1], **style)
        speed.plot(log["t"], np.linalg.norm(log["ee_velocity"][:, :3], axis=1), **style)
        v_ax.plot(log["t"], log["u"][:, 0], **style)
        w_ax.plot(log["t"], log["u"][:, 1], **style)
    path.set(xlabel="x [m]", ylabel="y [m]", title="End-effector path (top view)")
    path.set_aspect("equal", adjustable="datalim")
    speed.set(xlabel="t [s]", ylabel="‖ẋ_p‖ [m/s]", title="End-effector speed")
    v_ax.set(xlabel="t [s]", ylabel="v [m/s]", title="Base forward speed")
    w_ax.set(xlabel="t [s]", ylabel="ω [rad/s]", title="Base yaw rate")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    path.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _plot_obstacle_tracks(ax: Axes, log: dict[str, np.ndarray]) -> None:
    """The obstacles' tracks (shared by the runs of one scenario), ending in a dot."""
    obstacles = log["obstacles"]
    for j in range(obstacles.shape[1] if obstacles.ndim == 3 else 0):
        track = obstacles[:, j, :2]
        label = "obstacles (track, end)" if j == 0 else None
        ax.plot(track[:, 0], track[:, 1], color="tab:red", lw=1, alpha=0.5, label=label)
        ax.plot(*track[-1], "o", color="tab:red", ms=4, alpha=0.7)
