"""Closed-loop simulation on a uniform clock: the controller, exact integration, logs and metrics."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from .control.solution import Status
from .controller import Controller, initial_configuration
from .errors import InvalidInputError
from .geometry.rotations import pose_to_vector
from .motion import motion_metrics
from .robot import Robot
from .scenario import Scenario, load_scenario
from .verdict import verdict

ZONE_NAMES = {1: "base only", 2: "base priority", 3: "equal weights"}

#: Unit of every entry of :attr:`Result.metrics` ("" for counts and codes).
METRIC_UNITS = {
    "L_planned": "m",
    "L_effective": "m",
    "delta_L": "m",
    "ee_speed_max": "m/s",
    "v_max": "m/s",
    "omega_max": "rad/s",
    "qdot_max": "rad/s",
    "path_deviation_max": "m",
    "min_distance": "m",
    "min_margin_to_r_min": "m",
    "damper_slack_max": "m/s",
    "final_position_error": "m",
    "stop_ticks": "",
    "saturated_ticks": "",
    "fallback_ticks": "",
    "lateral_residual_max": "m/s",
    "ticks": "",
    "tick_us_median": "µs",
    "tick_us_p99": "µs",
    "zone_sequence": "",
    "acc_v_max": "m/s²",
    "acc_omega_max": "rad/s²",
    "acc_qdot_max": "rad/s²",
    "jerk_rms": "1/s",
    "chatter_ticks": "",
    "heading_range": "deg",
}


@dataclass(frozen=True)
class Result:
    """A run: its scenario name, solver, metrics (SI units), per-tick log arrays and verdict.

    Attributes:
        failures: Why the run failed, one reason with its figures per entry; empty if it
            succeeded.
    """

    scenario: str
    solver: str
    backend: str
    metrics: dict[str, float]
    log: dict[str, np.ndarray]
    failures: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """Whether the run succeeded (no failure)."""
        return not self.failures

    def save(self, folder: str | Path) -> Path:
        """Write ``metrics.json`` and ``log.npz`` into ``folder`` (created); returns it."""
        folder = Path(folder)
        try:
            folder.mkdir(parents=True, exist_ok=True)
            payload = {
                "scenario": self.scenario,
                "solver": self.solver,
                "backend": self.backend,
                "metrics": json_safe(self.metrics),
                "ok": self.ok,
                "failures": list(self.failures),
            }
            (folder / "metrics.json").write_text(json.dumps(payload, indent=2) + "\n")
            np.savez_compressed(folder / "log.npz", **self.log)  # type: ignore[arg-type]
        except OSError as exc:
            raise InvalidInputError(f"cannot write results to '{folder}': {exc}") from exc
        return folder


#: Integer codes of :attr:`Command.status` in ``log["status"]``.
STATUS_CODES = {status.value: status.code for status in Status}


def json_safe(metrics: dict[str, float]) -> dict[str, float | None]:
    """Metrics with non-finite values (e.g. min_distance without obstacles: inf) as None."""
    return {k: (float(v) if np.isfinite(v) else None) for k, v in metrics.items()}


def simulate(
    scenario: Scenario | str | Path,
    solver: str = "closed_form",
    backend: str = "daqp",
    robot: Robot | None = None,
    progress: bool = False,
) -> Result:
    """Run a scenario closed-loop and return its metrics and log.

    The obstacles, the references and the integration share one uniform clock
    t_k = k·dt, k = 0 … round(T/dt); the state advances with :meth:`Robot.integrate`.

    Args:
        scenario: A :class:`Scenario`, a shipped scenario name or a TOML path.
        solver: ``"closed_form"``, ``"qp_equivalent"`` or ``"qp"``.
        backend: QP backend name (QP solvers).
        robot: The robot; the paper's MiR100 + UR10 if omitted.
        progress: Show a progress bar.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    controller = Controller.from_scenario(scenario, robot, solver=solver, backend=backend)
    robot = controller.robot
    q = initial_configuration(robot, scenario)
    n = scenario.ticks - 1  # t = 0 … T + settle
    log: dict[str, list[Any]] = {
        k: []
        for k in (
            "t",
            "q",
            "u",
            "ee_pose",
            "base_pose",
            "min_distance",
            "ee_distance",
            "r_min",
            "r",
            "r_m",
            "a_v",
            "a_h",
            "a_e",
            "zone",
            "status",
            "obstacles",
            "p_r",
            "ee_velocity",
            "tick_us",
            "lateral_residual",
            "margin",
            "obstacle_r_min",
            "damper_slack",
        )
    }
    for k in tqdm(
        range(n + 1), disable=not progress, desc=scenario.name, unit="tick", mininterval=0.5
    ):
        t = k * scenario.dt
        obstacles, velocities = scenario.obstacle_state(t)
        start = time.perf_counter()
        cmd = controller.step(q, t, obstacles, velocities)
        log["tick_us"].append((time.perf_counter() - start) * 1e6)
        sit = cmd.info["situation"]
        log["t"].append(t)
        log["q"].append(q)
        log["u"].append(cmd.u)
        log["ee_pose"].append(pose_to_vector(sit.T_ee))
        log["base_pose"].append(q[:3])
        log["min_distance"].append(sit.distance)
        log["ee_distance"].append(sit.distance_ee)
        log["r_min"].append(sit.radii.r_min)
        log["r"].append(sit.radii.r)
        log["r_m"].append(sit.radii.r_m)
        log["a_v"].append(sit.a_v)
        log["a_h"].append(sit.a_h)
        log["a_e"].append(sit.a_e)
        log["zone"].append(sit.zone)
        log["status"].append(cmd.status.code)
        log["obstacles"].append(obstacles)
        log["p_r"].append(sit.p_r)
        log["ee_velocity"].append(sit.jac_ee @ cmd.u)
        log["lateral_residual"].append(cmd.residuals.lateral)
        log["margin"].append(sit.obstacle_margin)
        log["obstacle_r_min"].append(sit.obstacle_r_min)
        log["damper_slack"].append(cmd.info.get("damper_slack", 0.0))
        if k < n:
            q = robot.integrate(q, cmd.u, scenario.dt)
    arrays = {key: np.asarray(value) for key, value in log.items()}
    n_obstacles = len(scenario.obstacles)
    for key in ("margin", "obstacle_r_min"):  # (ticks, n_obstacles), also without obstacles
        arrays[key] = arrays[key].reshape(len(arrays["t"]), n_obstacles)
    metrics = compute_metrics(scenario, arrays)
    failures = verdict(scenario, arrays, metrics, robot)
    return Result(scenario.name, solver, backend, metrics, arrays, failures)


def segment_deviation(points: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(n,) distance in [m] of each point from the segment start–end (the planned tool path)."""
    line = end - start
    length_sq = float(line @ line)
    s = (
        np.zeros(len(points))
        if length_sq == 0.0
        else np.clip((points - start) @ line / length_sq, 0, 1)
    )
    return np.linalg.norm(points - (start + s[:, None] * line), axis=1)


def compute_metrics(scenario: Scenario, log: dict[str, np.ndarray]) -> dict[str, float]:
    """The paper's table metrics (Tables 4–6, 8, 10), run statistics and the motion-quality
    metrics (:func:`mmqp.motion.motion_metrics`), SI units.

    ``min_margin_to_r_min`` is the least, over ticks and obstacles, of an obstacle's distance
    minus its own r_min (``log["margin"]``; inf without obstacles); ``damper_slack_max`` the
    largest damper relaxation of any tick in [m/s] (0 for the closed form).
    """
    position = log["ee_pose"][:, :3]
    u = log["u"]
    planned = float(np.linalg.norm(scenario.ee_target[:3] - scenario.ee_start[:3]))
    effective = float(np.sum(np.linalg.norm(np.diff(position, axis=0), axis=1)))
    zones = log["zone"]
    order = [int(z) for i, z in enumerate(zones) if i == 0 or z != zones[i - 1]]
    has_obstacles = log["obstacles"].ndim == 3 and log["obstacles"].shape[1] > 0
    d_min = float(np.min(log["min_distance"])) if has_obstacles else float("inf")
    margin = float(np.min(log["margin"])) if log["margin"].size else float("inf")
    line = segment_deviation(position, scenario.ee_start[:3], scenario.ee_target[:3])
    return {
        "L_planned": planned,
        "L_effective": effective,
        "delta_L": effective - planned,
        "ee_speed_max": float(np.max(np.linalg.norm(log["ee_velocity"][:, :3], axis=1))),
        "v_max": float(np.max(np.abs(u[:, 0]))),
        "omega_max": float(np.max(np.abs(u[:, 1]))),
        "qdot_max": float(np.max(np.abs(u[:, 2:]))),
        "path_deviation_max": float(np.max(line)),
        "min_distance": d_min,
        "min_margin_to_r_min": margin,
        "damper_slack_max": float(np.max(log["damper_slack"])),
        "final_position_error": float(np.linalg.norm(position[-1] - scenario.ee_target[:3])),
        "stop_ticks": int(np.sum(log["status"] == STATUS_CODES["stop"])),
        "saturated_ticks": int(np.sum(log["status"] == STATUS_CODES["saturated"])),
        "fallback_ticks": int(np.sum(log["status"] >= STATUS_CODES["hold_relaxed"])),
        "lateral_residual_max": float(np.max(np.abs(log["lateral_residual"]))),
        "ticks": len(log["t"]),
        "tick_us_median": float(np.median(log["tick_us"])),
        "tick_us_p99": float(np.percentile(log["tick_us"], 99)),
        "zone_sequence": float("".join(str(z) for z in order)) if order else 0.0,
        **motion_metrics(u, log["base_pose"][:, 2], scenario.dt, scenario.params),
    }
