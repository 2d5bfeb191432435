"""The constrained controller (the ``qp`` mode): one QP per tick with hard limits and dampers."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mink
import numpy as np

from ..geometry.unicycle import base_map
from ..params import Params
from ..robot import Robot
from ..tasks import ObstacleDamperLimit, PointVelocityTask
from ..tasks.damper_limit import DamperPair
from .backends import solve
from .closed_form import zone1_velocity
from .qp_dense import DenseTickQP
from .qp_equivalent import QPWorkspace, metric_cost, preconditioner
from .situation import Situation

#: Cost of the W metric relative to the tasks: small, so that it only resolves the redundancy
#: (a tracking bias of about METRIC_SCALE²·w of the task).
METRIC_SCALE = 1e-4
#: Cost of the end-effector task when the hold is relaxed.
RELAXED_HOLD_COST = 10.0


@dataclass(slots=True)
class TickSolution:
    """u (or None), the status, the reason of any fallback, and the lateral residual [m/s]."""

    u: np.ndarray | None
    status: str
    reason: str = ""
    lateral_residual: float = 0.0


class ConstrainedQP:
    """Builds and solves the tick's QP for the ``qp`` mode, with its fallback chain.

    Hard: the non-holonomic equality, the ``|v|``, ``|ω|``, ``|q̇_i|``, wheel-speed and
    joint-position limits, and a velocity damper for every pair closer than r; in zone 1 the
    arm is frozen by an equality. Objectives: the end-effector task (target ẋ_d + Ke plus the end-effector
    repulsion a_e·v_rep·d̂_ee), the link repulsion along d̂₀ weighted by a_h, and the W metric;
    with ``avoidance="null_space"`` the end-effector task is a hard equality (the hold).

    Args:
        robot: The robot.
        params: Controller parameters (limits, gains, weights).
        backend: qpsolvers backend.
        xi: Damper speed ξ in [m/s].
    """

    def __init__(self, robot: Robot, params: Params, backend: str, xi: float = 0.5) -> None:
        self.robot, self.params, self.backend = robot, params, backend
        self.ws = QPWorkspace.build(robot, params)
        self.dampers = ObstacleDamperLimit(robot.model, xi)
        self.repulsion = PointVelocityTask(robot.model)
        self.limits: list[mink.Limit] = [self.ws.limit, self.ws.joints, self.dampers]
        self._weights = np.ones(robot.nu)
        self.dense = DenseTickQP(robot, params, xi, METRIC_SCALE) if backend == "daqp" else None

    def solve(
        self, q: np.ndarray, sit: Situation, pairs: list[DamperPair], dt: float
    ) -> TickSolution:
        """The tick's command: with daqp the dense primary QP first, else (or if it fails) the
        mink-built primary QP, then the fallbacks in order."""
        reasons: list[str] = []
        if self.dense is not None:
            u, reason = self.dense.solve(q, sit, pairs, dt)
            if u is not None:
                c, s = math.cos(q[2]), math.sin(q[2])
                return TickSolution(u, "ok", "", abs(c * (s * u[0]) - s * (c * u[0])))
            reasons.append(f"dense QP: {reason}; the mink-built QP was solved instead")
        return self.solve_built(q, sit, pairs, dt, reasons)

    def solve_built(
        self,
        q: np.ndarray,
        sit: Situation,
        pairs: list[DamperPair],
        dt: float,
        reasons: list[str] | None = None,
    ) -> TickSolution:
        """The mink-built primary QP (the reference formulation), else the fallbacks in order."""
        self._prepare(q, sit, pairs)
        reasons = [] if reasons is None else reasons
        solution = self._run(q, self._primary(q, sit, dt), dt, reasons)
        if solution is not None:
            return solution
        return self._run_fallbacks(q, sit, pairs, dt, reasons)

    def fallback(
        self, q: np.ndarray, sit: Situation, pairs: list[DamperPair], dt: float, reason: str
    ) -> TickSolution:
        """Only the fallback chain, for another solver whose QP failed with ``reason``."""
        self._prepare(q, sit, pairs)
        return self._run_fallbacks(q, sit, pairs, dt, [reason])

    def _prepare(self, q: np.ndarray, sit: Situation, pairs: list[DamperPair]) -> None:
        self.ws.update(q)
        self.ws.limit.set_offset(np.zeros(self.robot.n_arm + 2))
        self.ws.joints.set_offset(np.zeros(self.robot.nq))
        self.dampers.set_pairs(pairs, sit.radii.r_min, sit.radii.r)

    def _run_fallbacks(
        self, q: np.ndarray, sit: Situation, pairs: list[DamperPair], dt: float, reasons: list[str]
    ) -> TickSolution:
        """The fallback chain (built only when needed); ends in a stop that always succeeds."""
        solution = self._run(q, self._fallbacks(sit, pairs, dt), dt, reasons)
        if solution is not None:
            return solution
        return TickSolution(np.zeros(self.robot.n_arm + 2), "fallback_stop", "; ".join(reasons))

    def _run(
        self, q: np.ndarray, attempts: list[tuple], dt: float, reasons: list[str]
    ) -> TickSolution | None:
        """The first attempt whose QP solves, or None; failures are appended to ``reasons``."""
        ws, n_arm = self.ws, self.robot.n_arm
        for status, tasks, constraints, limits in attempts:
            problem = mink.build_ik(
                ws.configuration, tasks, dt, damping=0.0, limits=limits, constraints=constraints
            )
            x, note = solve(problem, self.backend, scale=preconditioner(self._weights, dt))
            if x is None:
                reasons.append(f"{status}: {note}")
                continue
            reasons += [note] if note else []
            lateral = float(abs(ws.nonholonomic.compute_jacobian(ws.configuration) @ x)[0]) / dt
            u = base_map(q[2], n_arm).T @ x / dt
            return TickSolution(u, status, "; ".join(reasons), lateral)
        return None

    def _metric(self, sit: Situation) -> mink.DampingTask:
        self._weights = sit.weights
        self.ws.metric.cost = metric_cost(sit.weights, METRIC_SCALE)
        return self.ws.metric

    def _primary(self, q: np.ndarray, sit: Situation, dt: float) -> list[tuple]:
        ws, p = self.ws, self.params
        hard = [ws.nonholonomic]
        if sit.zone == 1:
            ws.velocity.set_target(zone1_velocity(q, sit, p, self.robot.n_arm), dt)
            return [("ok", [ws.velocity, self._metric(sit)], [*hard, ws.arm_freeze], self.limits)]
        target = sit.xdot_d + p.gains * sit.error
        target[:3] += sit.a_e * p.v_rep * sit.d_hat_ee
        ws.ee.set_target(target, dt)
        ws.ee.cost = np.ones(6)
        tasks: list[mink.Task] = [self._metric(sit)]
        if sit.a_h > 0.0:
            self.repulsion.set_point(sit.body_id, sit.p_r, sit.d_hat)
            self.repulsion.set_target(sit.a_v * p.v_rep, dt)
            self.repulsion.set_cost(sit.a_h)
            tasks.append(self.repulsion)
        if p.avoidance == "null_space":
            relaxed = RELAXED_HOLD_COST * np.ones(6)
            return [
                ("ok", tasks, [*hard, ws.ee], self.limits),
                ("hold_relaxed", [*tasks, _with_cost(ws.ee, relaxed)], hard, self.limits),
            ]
        return [("ok", [ws.ee, *tasks], hard, self.limits)]

    def _fallbacks(self, sit: Situation, pairs: list[DamperPair], dt: float) -> list[tuple]:
        ws = self.ws
        hard = [ws.nonholonomic] + ([ws.arm_freeze] if sit.zone == 1 else [])
        retreat = []
        for pair in pairs:
            task = PointVelocityTask(self.robot.model)
            task.set_point(pair.body_id, pair.point, pair.normal)
            task.set_target(self.params.v_rep, dt)
            retreat.append(task)
        return [
            ("fallback_min_motion", [self._metric(sit)], hard, self.limits),
            ("fallback_retreat", [*retreat, self._metric(sit)], hard, [ws.limit, ws.joints]),
        ]


def _with_cost(task: mink.Task, cost: np.ndarray) -> mink.Task:
    task.cost = cost
    return task
