"""The real-time controller: one call per control tick, returning the velocity command."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .control.backends import check_backend
from .control.closed_form import closed_form_velocity, saturate
from .control.dampers import damper_pairs
from .control.qp_constrained import ConstrainedQP
from .control.qp_equivalent import QPWorkspace, solve_equivalent
from .control.situation import Reference, Situation, observe
from .errors import InvalidInputError, as_points, check_positive, unknown_name
from .geometry.rotations import pose_to_vector
from .params import Params
from .robot import Robot
from .scenario import Scenario

SOLVERS = ("closed_form", "qp_equivalent", "qp")
#: Relative overshoot of a limit accepted as solver round-off (then clipped to the limit);
#: iterative backends (proxqp at 1e-9) were seen 3e-8 over. Anything larger stops the robot.
LIMIT_RTOL = 1e-6


@dataclass(frozen=True)
class Command:
    """The output of one tick.

    Attributes:
        u: (nu,) ``[v, ω, q̇_1 … q̇_n]`` in [m/s, rad/s, rad/s …].
        v: Base forward speed in [m/s].
        omega: Base yaw rate in [rad/s].
        qdot: (n,) arm joint speeds in [rad/s].
        wheel_speeds: ``[ω_l, ω_r]`` in [rad/s].
        status: ``"ok"``; ``"saturated"`` (closed form: a component was clipped); ``"stop"``
            (closed form and qp_equivalent: a distance fell below r_min, the command is zero);
            ``"hold_relaxed"`` (qp: the end-effector hold and the dampers could not both be
            met, the hold became a soft task); ``"fallback_min_motion"``,
            ``"fallback_retreat"``, ``"fallback_stop"`` (a QP failed; see ``info["reason"]``).
        info: ``situation`` (the tick's :class:`Situation`), ``reason`` (why a fallback was
            taken, empty otherwise), ``lateral_residual`` (QP non-holonomic residual in [m/s]),
            ``n_dampers`` (active dampers, qp mode).
    """

    u: np.ndarray
    v: float
    omega: float
    qdot: np.ndarray
    wheel_speeds: np.ndarray
    status: str
    info: dict[str, Any] = field(default_factory=dict)


def base_goal_pose(robot: Robot, q_start: np.ndarray, ee_target: np.ndarray) -> np.ndarray:
    """Base pose that puts the end effector, in the posture of q_start, over the target (heading kept)."""
    p_ee = robot.ee_pose(q_start)[:2, 3]
    return np.array([*(ee_target[:2] - (p_ee - q_start[:2])), q_start[2]])


class Controller:
    """Obstacle-avoiding velocity controller for a mobile manipulator.

    Args:
        robot: The robot.
        params: Controller parameters.
        reference: The references to follow; if omitted the end-effector pose at the first
            :meth:`step` is held (target = start, as in the paper's Examples 1 and 2).
        solver: ``"closed_form"``, ``"qp_equivalent"`` or ``"qp"``.
        backend: qpsolvers backend of the QP solvers (see :func:`mmqp.available_backends`).
        dt: Control period in [s] (the QP's displacement Δq = q̇·dt).
    """

    def __init__(
        self,
        robot: Robot,
        params: Params | None = None,
        reference: Reference | None = None,
        solver: str = "closed_form",
        backend: str = "daqp",
        dt: float = 0.002,
    ) -> None:
        if solver not in SOLVERS:
            raise unknown_name("solver", solver, SOLVERS)
        self.robot = robot
        self.params = params or Params()
        self.reference = reference
        self.solver = solver
        self.backend = check_backend(backend)
        self.dt = check_positive(dt, "dt", " s")
        self._previous: tuple[float, np.ndarray] | None = None
        self._qp = ConstrainedQP(robot, self.params, self.backend)
        self._equivalent = QPWorkspace.build(robot, self.params)
        self._u_max = self.params.u_max(robot.n_arm)
        self._u_max_tol = self._u_max * (1.0 + LIMIT_RTOL)
        self._wheel_limit_tol = self.params.wheel_speed_max * (1.0 + LIMIT_RTOL)
        self._limits = list(zip(self._u_max.tolist(), self._u_max_tol.tolist(), strict=True))

    @classmethod
    def from_scenario(
        cls,
        scenario: Scenario,
        robot: Robot | None = None,
        solver: str = "closed_form",
        backend: str = "daqp",
    ) -> Controller:
        """Controller with the scenario's parameters and references (the paper's robot by default)."""
        robot = robot or Robot.mir100_ur10()
        q0 = initial_configuration(robot, scenario)
        reference = Reference(
            scenario.ee_start,
            scenario.ee_target,
            scenario.base_start,
            base_goal_pose(robot, q0, scenario.ee_target),
            scenario.duration,
        )
        return cls(robot, scenario.params, reference, solver, backend, scenario.dt)

    def _obstacle_velocity(self, t: float, obstacles: np.ndarray) -> np.ndarray:
        """Finite-difference estimate from the previous call when no velocity is given."""
        velocity = np.zeros_like(obstacles)
        if self._previous is not None:
            t_prev, prev = self._previous
            if prev.shape == obstacles.shape and t > t_prev:
                velocity = (obstacles - prev) / (t - t_prev)
        return velocity

    def step(
        self,
        q: npt.ArrayLike,
        t: float,
        obstacles_xyz: npt.ArrayLike,
        obstacles_velocity: npt.ArrayLike | None = None,
    ) -> Command:
        """One control tick.

        Args:
            q: (nq,) configuration ``[x, y, θ, q_1 … q_n]`` in [m, rad].
            t: Time in [s] since the start of the reference.
            obstacles_xyz: (n, 3) obstacle centres in [m] (n may be 0).
            obstacles_velocity: (n, 3) obstacle velocities in [m/s]; estimated by finite
                differences of successive calls if omitted.
        """
        q = self.robot.update(q)  # validated, and the kinematics computed once for the tick
        t = float(t)
        if not math.isfinite(t):
            raise InvalidInputError(f"t must be finite, got {t}")
        obstacles = as_points(obstacles_xyz, "obstacles_xyz")
        if obstacles_velocity is None:
            velocity = self._obstacle_velocity(t, obstacles)
        else:
            velocity = as_points(obstacles_velocity, "obstacles_velocity")
            if velocity.shape != obstacles.shape:
                raise InvalidInputError(
                    f"obstacles_velocity must have the shape of obstacles_xyz {obstacles.shape}, "
                    f"got {velocity.shape}"
                )
        self._previous = (t, obstacles.copy())
        if self.reference is None:
            x0 = pose_to_vector(self.robot.ee_pose(q))
            self.reference = Reference(x0, x0, q[:3].copy(), q[:3].copy(), 1.0)
        sit = observe(self.robot, self.params, self.reference, q, t, obstacles, velocity)
        return self._command(q, sit, obstacles, velocity)

    def _solve(
        self, q: np.ndarray, sit: Situation, obstacles: np.ndarray, velocity: np.ndarray
    ) -> tuple[np.ndarray, str, dict[str, Any]]:
        """u, status and info of the selected solver (before the final guard)."""
        info: dict[str, Any] = {"situation": sit, "reason": "", "lateral_residual": 0.0}
        nu, dt = self.robot.nu, self.dt
        if self.solver == "qp":
            pairs = damper_pairs(self.robot, obstacles, velocity, sit.distances, sit.radii.r)
            sol = self._qp.solve(q, sit, pairs, dt)
            info.update(
                reason=sol.reason, lateral_residual=sol.lateral_residual, n_dampers=len(pairs)
            )
            return (np.zeros(nu) if sol.u is None else sol.u), sol.status, info
        if sit.distance < sit.radii.r_min:
            return np.zeros(nu), "stop", info
        if self.solver == "closed_form":
            raw = closed_form_velocity(q, sit, self.params, self.robot.n_arm)
            if not np.all(np.isfinite(raw)):
                info["reason"] = "closed form produced a non-finite velocity"
                return np.zeros(nu), "fallback_stop", info
            u, clipped = saturate(raw, self.params)
            return u, ("saturated" if clipped else "ok"), info
        u_eq, reason = solve_equivalent(
            self._equivalent, q, sit, self.params, self.robot.n_arm, dt, self.backend
        )
        if u_eq is not None:
            info["reason"] = reason
            return u_eq, "ok", info
        pairs = damper_pairs(self.robot, obstacles, velocity, sit.distances, sit.radii.r)
        sol = self._qp.fallback(q, sit, pairs, dt, f"qp_equivalent: {reason}")
        info.update(reason=sol.reason, lateral_residual=sol.lateral_residual)
        return (np.zeros(nu) if sol.u is None else sol.u), sol.status, info

    def _guard(
        self, u: np.ndarray, status: str, info: dict[str, Any]
    ) -> tuple[np.ndarray, str, np.ndarray]:
        """Never NaN, never above the limits: round-off is clipped, anything else stops.

        Returns u, the status and the wheel speeds ``[ω_l, ω_r]`` in [rad/s].
        """
        values = u.tolist()  # a handful of plain floats: cheaper than numpy's reductions
        clip = False
        for x, (limit, limit_tol) in zip(values, self._limits, strict=True):
            if not abs(x) <= limit_tol:  # also NaN
                return self._stop(u, status, info)
            clip = clip or abs(x) > limit
        if clip:  # round-off above a limit
            u = np.minimum(np.maximum(u, -self._u_max), self._u_max)
        wheels = self.robot.wheel_speeds(float(u[0]), float(u[1]))
        left, right = wheels.tolist()
        if self.solver == "closed_form" or max(abs(left), abs(right)) <= self._wheel_limit_tol:
            return u, status, wheels
        return self._stop(u, status, info)

    def _stop(
        self, u: np.ndarray, status: str, info: dict[str, Any]
    ) -> tuple[np.ndarray, str, np.ndarray]:
        info["reason"] = (info["reason"] + "; " if info["reason"] else "") + (
            f"{status} command {u} is not finite or exceeds the limits"
        )
        return np.zeros(self.robot.nu), "fallback_stop", np.zeros(2)

    def _command(
        self, q: np.ndarray, sit: Situation, obstacles: np.ndarray, velocity: np.ndarray
    ) -> Command:
        u, status, info = self._solve(q, sit, obstacles, velocity)
        u, status, wheels = self._guard(u, status, info)
        return Command(
            u=u,
            v=float(u[0]),
            omega=float(u[1]),
            qdot=u[2:].copy(),
            wheel_speeds=wheels,
            status=status,
            info=info,
        )


def initial_configuration(robot: Robot, scenario: Scenario) -> np.ndarray:
    """q at t = 0: the base at its start pose, the arm by inverse kinematics for the start pose."""
    from .geometry.rotations import vector_to_pose

    seed = robot.home.copy()
    seed[:3] = scenario.base_start
    return robot.inverse_kinematics(vector_to_pose(scenario.ee_start), seed)
