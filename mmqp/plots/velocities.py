"""Base, arm-joint and end-effector velocities and command accelerations over time, with their limits (Figs. 8–13, 16, 20–21)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..params import Params
from ._common import new_axes

#: Acceleration limits drawn when the parameters have none: v̇ [m/s²], ω̇ [rad/s²], q̈ [rad/s²].
DEFAULT_ACCELERATION_LIMITS = {"v_dot_max": 1.0, "omega_dot_max": 2.0, "qddot_max": 10.0}


def command_accelerations(log: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Accelerations of successive commands, Δu/dt, at the midpoints of the ticks.

    Returns:
        (n − 1,) times in [s] and (n − 1, nu) accelerations ``[v̇, ω̇, q̈ …]`` in
        [m/s², rad/s², rad/s² …]; empty for a log of one tick.
    """
    t, u = np.asarray(log["t"], dtype=float), np.asarray(log["u"], dtype=float)
    dt = np.diff(t)
    return 0.5 * (t[1:] + t[:-1]), np.diff(u, axis=0) / dt[:, None]


def acceleration_limits(params: Params) -> tuple[float, float, float]:
    """``(v̇_max, ω̇_max, q̈_max)`` in [m/s², rad/s², rad/s²]: the parameters' or the defaults."""
    return tuple(  # type: ignore[return-value]
        float(getattr(params, key, default)) for key, default in DEFAULT_ACCELERATION_LIMITS.items()
    )


def _limit_lines(ax: Axes, value: float, label: str, color: str = "gray") -> None:
    ax.axhline(value, ls=":", color=color, label=label)
    ax.axhline(-value, ls=":", color=color)


def plot_velocities(
    log: dict[str, np.ndarray],
    params: Params | None = None,
    axes: Sequence[Axes] | None = None,
) -> Figure:
    """Speeds (top row) and command accelerations Δu/dt (bottom row) with their limits.

    Columns: the base's forward speed v [m/s], its yaw rate ω [rad/s] and the arm joint speeds
    [rad/s] (Figs. 8–10, 16, 20–21); one unit per axis, the limits in the legend.

    Args:
        log: A run's log (``Result.log``).
        params: The run's parameters, for the limit lines (Table 2 defaults if omitted).
        axes: Six axes to draw into (speeds v, ω, arm; then their accelerations); a new
            figure if omitted.
    """
    params = params or Params()
    if axes is None:
        fig, grid = plt.subplots(2, 3, figsize=(14, 6.4), sharex=True)
        axes = list(grid.ravel())
    fig = axes[0].figure  # type: ignore[assignment]
    v_ax, w_ax, arm_ax, vd_ax, wd_ax, armd_ax = axes
    t, u = log["t"], log["u"]
    t_mid, acc = command_accelerations(log)
    v_dot_max, omega_dot_max, qddot_max = acceleration_limits(params)
    v_ax.plot(t, u[:, 0], color="tab:blue", label="v")
    _limit_lines(v_ax, params.v_max, f"±v_max = {params.v_max:.3g} m/s", "tab:blue")
    v_ax.set(ylabel="v [m/s]", title="Base forward speed")
    w_ax.plot(t, u[:, 1], color="tab:orange", label="ω")
    _limit_lines(w_ax, params.omega_max, f"±ω_max = {params.omega_max:.3g} rad/s", "tab:orange")
    w_ax.set(ylabel="ω [rad/s]", title="Base yaw rate")
    vd_ax.plot(t_mid, acc[:, 0], color="tab:blue", label="v̇")
    _limit_lines(vd_ax, v_dot_max, f"±v̇_max = {v_dot_max:.3g} m/s²", "tab:blue")
    vd_ax.set(ylabel="v̇ [m/s²]", title="Base acceleration (Δv/dt)")
    wd_ax.plot(t_mid, acc[:, 1], color="tab:orange", label="ω̇")
    _limit_lines(wd_ax, omega_dot_max, f"±ω̇_max = {omega_dot_max:.3g} rad/s²", "tab:orange")
    wd_ax.set(ylabel="ω̇ [rad/s²]", title="Base yaw acceleration (Δω/dt)")
    for i in range(2, u.shape[1]):
        arm_ax.plot(t, u[:, i], label=f"q̇{i - 1}")
        armd_ax.plot(t_mid, acc[:, i], label=f"q̈{i - 1}")
    _limit_lines(arm_ax, params.qdot_max, f"±q̇_max = {params.qdot_max:.3g} rad/s")
    _limit_lines(armd_ax, qddot_max, f"±q̈_max = {qddot_max:.3g} rad/s²")
    arm_ax.set(ylabel="q̇ [rad/s]", title="Arm joint speeds")
    armd_ax.set(ylabel="q̈ [rad/s²]", title="Arm joint accelerations (Δq̇/dt)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2 if ax in (arm_ax, armd_ax) else 1, loc="upper right")
    for ax in (vd_ax, wd_ax, armd_ax):
        ax.set_xlabel("t [s]")
    fig.tight_layout()
    return fig


def plot_ee_velocity(log: dict[str, np.ndarray], ax: Axes | None = None) -> Figure:
    """The six end-effector velocity components (Figs. 11–13)."""
    fig, ax = new_axes(ax)
    labels = ["ẋ [m/s]", "ẏ [m/s]", "ż [m/s]", "ω_x [rad/s]", "ω_y [rad/s]", "ω_z [rad/s]"]
    for i, label in enumerate(labels):
        ax.plot(log["t"], log["ee_velocity"][:, i], label=label, ls="-" if i < 3 else "--")
    ax.set(xlabel="t [s]", ylabel="[m/s] (solid), [rad/s] (dashed)", title="End-effector velocity")
    ax.legend(ncol=2, fontsize=8)
    ax.grid(alpha=0.3)
    return fig
