"""Top view of a run: planned and actual paths, obstacles, footprints and zones (Figs. 17–18)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..geometry.footprint import BaseGeometry

#: Length in [m] of the arrow showing where a moving obstacle went last.
ARROW_M = 0.3


def plot_top_view(
    log: dict[str, np.ndarray],
    ax: Axes | None = None,
    every_s: float = 2.0,
    target_xy: np.ndarray | None = None,
    zone_radii: tuple[float, ...] = (),
    base: BaseGeometry | None = None,
    scene_outlines: Sequence[np.ndarray] = (),
    pointed: bool = True,
) -> Figure:
    """Top view: planned and actual paths, footprints every ``every_s`` s (Figs. 17–18).

    Each obstacle is drawn with its track, its start, an arrow along its last motion and,
    where it ends, a disc of the largest r_min it had; the zone boundaries are circles
    around the target; ``scene_outlines`` ((k, 2) polygons in [m], e.g.
    :meth:`~mmqp.environment.Scene.outlines_xy`) in grey; the footprints pointed (Fig. 2b) or
    rectangles (Fig. 2a, ``pointed=False``).
    """
    base = base or BaseGeometry()
    if ax is None:
        fig, ax = plt.subplots(figsize=(10, 5))
    else:
        fig = ax.figure  # type: ignore[assignment]
    ee, pose = log["ee_pose"], log["base_pose"]
    ax.plot(
        [ee[0, 0], ee[-1, 0] if target_xy is None else target_xy[0]],
        [ee[0, 1], ee[-1, 1] if target_xy is None else target_xy[1]],
        "k--",
        lw=1,
        label="planned end-effector path",
    )
    ax.plot(ee[:, 0], ee[:, 1], color="tab:blue", label="end effector")
    ax.plot(pose[:, 0], pose[:, 1], color="tab:green", label="base centre")
    outline = base.outline(pointed=pointed)
    step = (
        max(1, round(every_s / max(float(log["t"][1] - log["t"][0]), 1e-9)))
        if len(log["t"]) > 1
        else 1
    )
    for k in range(0, len(pose), step):
        c, s = np.cos(pose[k, 2]), np.sin(pose[k, 2])
        world = outline @ np.array([[c, s], [-s, c]]) + pose[k, :2]
        ax.fill(
            world[:, 0],
            world[:, 1],
            fill=False,
            ec="tab:green",
            alpha=0.4,
            label=f"base footprint every {every_s:g} s" if k == 0 else None,
        )
    for i, polygon in enumerate(scene_outlines):
        ax.fill(
            polygon[:, 0],
            polygon[:, 1],
            color="0.55",
            alpha=0.5,
            label="scene geometry" if i == 0 else None,
        )
    _plot_obstacles(ax, log)
    if target_xy is not None:
        ax.plot(*target_xy[:2], "k*", ms=12, label="target")
        for i, radius in enumerate(zone_radii):
            ax.add_patch(
                plt.Circle(
                    tuple(target_xy[:2]),
                    radius,
                    fill=False,
                    ls=":",
                    color="gray",
                    label="zone boundaries d_t = " + ", ".join(f"{r:g}" for r in zone_radii) + " m"
                    if i == 0
                    else None,
                )
            )
    ax.set(xlabel="x [m]", ylabel="y [m]", title="Top view", aspect="equal")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)
    ax.grid(alpha=0.3)
    return fig


def _plot_obstacles(ax: Axes, log: dict[str, np.ndarray]) -> None:
    """Each obstacle's track, an arrow along its last motion, and its r_min disc at the end."""
    obstacles = log["obstacles"]
    if obstacles.ndim != 3:
        return
    r_min = log.get("obstacle_r_min")
    for j in range(obstacles.shape[1]):
        track = obstacles[:, j, :2]
        first = j == 0
        ax.plot(
            track[:, 0],
            track[:, 1],
            color="tab:red",
            lw=1,
            alpha=0.6,
            label="obstacle tracks" if first else None,
        )
        ax.plot(*track[0], "o", color="tab:red", ms=3, label="obstacle start" if first else None)
        away = np.linalg.norm(track - track[-1], axis=1)
        if away.max() > 1e-6:  # moved: an arrow over its last ARROW_M of travel
            tail = track[np.flatnonzero(away >= min(ARROW_M, away.max()))[-1]]
            ax.annotate(
                "",
                xy=tuple(track[-1]),
                xytext=tuple(tail),
                arrowprops={"arrowstyle": "-|>", "color": "tab:red", "lw": 1.2},
            )
        radius = float(np.max(r_min[:, j])) if r_min is not None and r_min.size else 0.0
        ax.add_patch(
            plt.Circle(
                tuple(track[-1]),
                radius,
                color="tab:red",
                alpha=0.3,
                label="obstacle's r_min at the end (largest)" if first else None,
            )
        )
        ax.annotate(str(j), tuple(track[-1]), textcoords="offset points", xytext=(4, 4), fontsize=7)
