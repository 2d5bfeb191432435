"""The whole figure set of a run, written as PNG files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt

from ..params import Params
from .distance import plot_distance
from .gains import plot_gains
from .top_view import plot_top_view
from .velocities import plot_ee_velocity, plot_velocities


def save_figures(result: Any, folder: str | Path, scenario: Any | None = None) -> list[Path]:
    """Write the figure set of a :class:`~mmqp.simulation.Result` as PNG files; returns the paths.

    Args:
        result: The run.
        folder: Output folder (created).
        scenario: The run's :class:`~mmqp.scenario.Scenario`, for limits, target and zones.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    log = result.log
    params, target = Params(), None
    radii: tuple[float, ...] = ()
    outlines: list[Any] = []
    if scenario is not None and getattr(scenario, "environment", None) is not None:
        from ..environment.scene import Scene

        outlines = Scene(scenario.environment).outlines_xy()
    if scenario is not None:
        params, target = scenario.params, scenario.ee_target[:2]
        if params.zones:
            radii = (params.zone1_distance, params.zone2_distance)
    figures = {
        "distance.png": plot_distance(log),
        "velocities.png": plot_velocities(log, params),
        "ee_velocity.png": plot_ee_velocity(log),
        "gains.png": plot_gains(log),
        "top_view.png": plot_top_view(
            log,
            target_xy=target,
            zone_radii=radii,
            scene_outlines=outlines,
            pointed=params.pointed,
        ),
    }
    paths = []
    for name, fig in figures.items():
        path = folder / name
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)
    return paths
