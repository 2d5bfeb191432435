"""The verdict on a run: why it failed (entries into r_min, target missed, stalls, stops), with figures.

A pure function of the scenario, the log and the metrics, the same for every solver. The
reasons, in this order:

- ``entered r_min of obstacle 2 at t = 6.9 s by 13 mm``: one per obstacle whose distance to
  the robot fell below its own r_min (``log["margin"] < 0``), at its deepest entry; obstacles
  are numbered from 0 as in the scenario, followed by their name if the scenario gives one
  (``obstacle 2 ("person")``).
- ``self-collision: the arm's collision geoms overlapped by 64 mm``: two of the robot's own
  parts (``min_self_distance`` < 0).
- ``did not reach the target: final error 0.81 m > 0.01 m``: the final end-effector position
  error exceeds the scenario's ``goal_tolerance``.
- ``stalled: no progress towards the target for 5.0 s``: see :func:`stalled_seconds`.
- ``fallback_stop for 120 ticks``: ticks whose status is ``fallback_stop``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .control.solution import Status
from .geometry.trajectories import quintic
from .scenario import Scenario

#: Length of the window without progress that counts as a stall [s].
STALL_WINDOW = 5.0
#: Least decrease of the distance to the target over the window that counts as progress [m]
#: (or half the distance's excess over the goal tolerance, if that is less: see
#: :func:`stalled_seconds`).
STALL_PROGRESS = 0.01


def obstacle_label(scenario: Scenario, index: int) -> str:
    """``obstacle 2``, or ``obstacle 2 ("person")`` if the scenario names it (not the
    parser's default name ``obstacle 3`` for index 2)."""
    if index == len(scenario.obstacles) and scenario.has_surroundings:
        return "the surroundings (scene or point cloud)"
    name = scenario.obstacles[index].name if index < len(scenario.obstacles) else ""
    if not name or name == f"obstacle {index + 1}":
        return f"obstacle {index}"
    return f'obstacle {index} ("{name}")'


def _millimetres(depth: float) -> str:
    mm = depth * 1e3
    return f"{mm:.0f}" if mm >= 1.0 else f"{mm:.2g}"


def entries_into_r_min(scenario: Scenario, log: dict[str, np.ndarray]) -> list[str]:
    """One reason per obstacle that entered its r_min, at its deepest entry."""
    margin = log["margin"]  # (ticks, n_obstacles) [m]
    reasons = []
    for j in range(margin.shape[1] if margin.ndim == 2 else 0):
        k = int(np.argmin(margin[:, j]))
        if margin[k, j] < 0.0:
            reasons.append(
                f"entered r_min of {obstacle_label(scenario, j)} at t = {log['t'][k]:.1f} s "
                f"by {_millimetres(-float(margin[k, j]))} mm"
            )
    return reasons


def stalled_seconds(scenario: Scenario, log: dict[str, np.ndarray]) -> float:
    """Longest stretch in [s] without progress towards the target (0 if none).

    A window of :data:`STALL_WINDOW` s, from tick k to tick k + W, is stalled when, at its end,
    the end effector is farther from the target than its reference by more than the goal
    tolerance (it lags; a robot that follows a slow reference is not stalled), and its
    closest approach to the target so far, F = min over ticks ≤ k of the distance d, beyond
    the tolerance at k, improved over the window by at most :data:`STALL_PROGRESS` m, or by
    at most half its excess over the tolerance where that is less:
    ``F_k − F_{k+W} ≤ min(0.01 m, (F_k − tol)/2)``. A tool converging on its target from 2 cm
    (its error halving in 0.7 s at k_ep = 1/s) is not stalled, one held 2 cm away is, and a
    tool that has been within the tolerance never stalls afterwards (pushed away again, the
    final error says whether it came back). Overlapping stalled windows make one stretch.
    """
    dt, tol = scenario.dt, scenario.goal_tolerance
    w = round(STALL_WINDOW / dt)
    d = np.linalg.norm(log["ee_pose"][:, :3] - scenario.ee_target[:3], axis=1)
    if len(d) <= w:
        return 0.0
    closest = np.minimum.accumulate(d)  # F: the closest approach so far
    start, end = np.arange(len(d) - w), np.arange(w, len(d))
    excess = closest[start] - tol
    stalled = (excess > 0.0) & (
        closest[start] - closest[end] <= np.minimum(STALL_PROGRESS, 0.5 * excess)
    )
    # Where the window made no progress: whether it lags its reference, the reference line's
    # distance to the target (1 − s(t))·L at its end, s the quintic time law.
    length = float(np.linalg.norm(scenario.ee_target[:3] - scenario.ee_start[:3]))
    ends = end[stalled]
    d_ref = [(1.0 - quintic(t, scenario.duration)[0]) * length for t in log["t"][ends].tolist()]
    stalled[stalled] = d[ends] > np.array(d_ref, dtype=float) + tol
    if not stalled.any():
        return 0.0
    longest = run = 0
    for flag in stalled:
        run = run + 1 if flag else 0
        longest = max(longest, run)
    return (longest - 1) * dt + w * dt


def verdict(
    scenario: Scenario,
    log: dict[str, np.ndarray],
    metrics: dict[str, float],
    robot: Any = None,
) -> tuple[str, ...]:
    """Why a run failed, one reason with its figures per entry; empty if it succeeded.

    Args:
        scenario: The scenario run (obstacle names, target, ``goal_tolerance`` [m], dt [s]).
        log: The run's log (:attr:`Result.log`): ``t``, ``ee_pose``, ``margin``, ``status``.
        metrics: Its metrics (``final_position_error`` [m], ``min_self_distance`` [m]).
        robot: The robot; no reason needs it today (accepted for reasons about its parts).
    """
    del robot
    reasons = entries_into_r_min(scenario, log)
    self_distance = float(metrics.get("min_self_distance", np.inf))
    if self_distance < 0.0:
        reasons.append(
            f"self-collision: the arm's collision geoms overlapped by "
            f"{_millimetres(-self_distance)} mm"
        )
    error, tol = float(metrics["final_position_error"]), scenario.goal_tolerance
    if not error <= tol:
        reasons.append(f"did not reach the target: final error {error:.3g} m > {tol:g} m")
    stall = stalled_seconds(scenario, log)
    if stall > 0.0:
        reasons.append(f"stalled: no progress towards the target for {stall:.1f} s")
    stops = int(np.sum(log["status"] == Status.FALLBACK_STOP.code))
    if stops:
        reasons.append(f"fallback_stop for {stops} ticks")
    return tuple(reasons)
