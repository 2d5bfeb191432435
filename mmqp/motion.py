"""Motion-quality metrics of a run: command accelerations, jerk, chatter and heading range.

Computed from the successive commands ``u_k = [v, ω, q̇]`` of a log alone, identically for
every solver. The robot is at rest before the first tick (``u_{-1} = 0``), so the first
command's jump from rest counts as an acceleration. See docs/stress.md, "Motion-quality
metrics", for the definitions.
"""

from __future__ import annotations

import numpy as np

from .params import Params

#: Defaults of the acceleration limits until :class:`Params` carries them
#: ([m/s², rad/s², rad/s²]).
_DEFAULT_LIMITS = {"v_dot_max": 1.0, "omega_dot_max": 2.0, "qddot_max": 10.0}


def acceleration_limits(params: Params, n_arm: int) -> np.ndarray:
    """(n_arm + 2,) acceleration limits ``[v̇_max, ω̇_max, q̈_max …]`` in [m/s², rad/s², rad/s² …]."""
    v_dot, omega_dot, qddot = (getattr(params, k, d) for k, d in _DEFAULT_LIMITS.items())
    return np.concatenate([[v_dot, omega_dot], np.full(n_arm, qddot)])


def command_accelerations(u: np.ndarray, dt: float) -> np.ndarray:
    """(ticks, nu) ``(u_k − u_{k−1}) / dt`` in [m/s², rad/s², …], from rest before tick 0."""
    u = np.asarray(u, dtype=float)
    return np.diff(u, axis=0, prepend=np.zeros((1, u.shape[1]))) / dt


def chatter_mask(acc: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """(ticks,) ticks k where some component's acceleration reverses from k − 1 to k with a
    magnitude above half its limit on both sides (k = 0 never chatters)."""
    strong = np.abs(acc) > 0.5 * limits
    reverses = np.sign(acc[1:]) * np.sign(acc[:-1]) < 0
    mask = np.any(reverses & strong[1:] & strong[:-1], axis=1)
    return np.concatenate([[False], mask])


def motion_metrics(u: np.ndarray, base_heading: np.ndarray, dt: float, params: Params) -> dict:
    """The motion-quality metrics of a run.

    Args:
        u: (ticks, nu) commands ``[v, ω, q̇]`` in [m/s, rad/s, rad/s …].
        base_heading: (ticks,) base heading θ in [rad] (wrapped or not).
        dt: Control period in [s].
        params: The run's parameters (acceleration limits ``v_dot_max``, ``omega_dot_max``,
            ``qddot_max``; 1.0, 2.0 and 10.0 where absent).

    Returns:
        ``acc_v_max`` [m/s²], ``acc_omega_max`` [rad/s²], ``acc_qdot_max`` [rad/s²] (largest
        ``|Δu|/dt``); ``jerk_rms`` [1/s] (RMS over ticks and components of ``Δ²u/dt²``, each
        component divided by its acceleration limit); ``chatter_ticks`` (see
        :func:`chatter_mask`); ``heading_range`` [deg] (max − min of the unwrapped heading).
    """
    u = np.asarray(u, dtype=float)
    limits = acceleration_limits(params, u.shape[1] - 2)
    acc = command_accelerations(u, dt)
    jerk = np.diff(acc, axis=0) / dt / limits  # (ticks − 1, nu), [1/s]
    heading = np.degrees(np.unwrap(np.asarray(base_heading, dtype=float)))
    return {
        "acc_v_max": float(np.max(np.abs(acc[:, 0]))),
        "acc_omega_max": float(np.max(np.abs(acc[:, 1]))),
        "acc_qdot_max": float(np.max(np.abs(acc[:, 2:]))) if u.shape[1] > 2 else 0.0,
        "jerk_rms": float(np.sqrt(np.mean(jerk**2))) if jerk.size else 0.0,
        "chatter_ticks": int(np.sum(chatter_mask(acc, limits))),
        "heading_range": float(np.ptp(heading)),
    }
