"""The paper's closed-form solution stated as QPs over mink tasks (the ``qp_equivalent`` mode)."""

from __future__ import annotations

from dataclasses import dataclass

import mink
import numpy as np
import qpsolvers

from ..geometry.pinv import (
    damping_sq,
    weighted_dls_null_projector,
    weighted_dls_pinv,
)
from ..geometry.unicycle import base_map
from ..params import Params
from ..robot import Robot
from ..tasks import (
    EndEffectorTask,
    JointRoomLimit,
    NonholonomicTask,
    PointVelocityTask,
    UnicycleVelocityLimit,
    VelocityTargetTask,
    build_ik,
    metric_cost,
    set_dt,
)
from .backends import solve
from .closed_form import zone1_velocity
from .situation import Situation


@dataclass
class QPWorkspace:
    """The mink objects of one robot, built once and updated every tick (on the robot's own
    mink configuration)."""

    robot: Robot
    configuration: mink.Configuration
    ee: EndEffectorTask
    ee_position: EndEffectorTask
    ee_hold: EndEffectorTask
    point: PointVelocityTask
    velocity: VelocityTargetTask
    nonholonomic: NonholonomicTask
    metric: mink.DampingTask
    arm_freeze: mink.DofFreezingTask
    limit: UnicycleVelocityLimit
    joints: JointRoomLimit

    @classmethod
    def build(cls, robot: Robot, params: Params) -> QPWorkspace:
        """All tasks and limits for ``robot`` with the limits of ``params``."""
        model = robot.model
        return cls(
            robot=robot,
            configuration=robot.configuration,
            ee=EndEffectorTask(model, robot.ee_site, "pose"),
            ee_position=EndEffectorTask(model, robot.ee_site, "position"),
            ee_hold=EndEffectorTask(model, robot.ee_site, "pose"),
            point=PointVelocityTask(model, along_direction=False),
            velocity=VelocityTargetTask(robot.n_arm),
            nonholonomic=NonholonomicTask(model.nv),
            metric=mink.DampingTask(model, np.ones(model.nv)),
            arm_freeze=mink.DofFreezingTask(model, list(range(3, model.nv))),
            limit=UnicycleVelocityLimit.from_params(robot, params),
            joints=JointRoomLimit(model),
        )

    def update(self, q: np.ndarray) -> None:
        """Move the robot (and so the mink configuration) to q."""
        self.robot.update(q)


#: λ² of the least-squares fallback when a task equality cannot be met within the limits.
LEAST_SQUARES_METRIC = 1e-10


def preconditioner(weights_u: np.ndarray, dt: float) -> np.ndarray:
    """Diagonal variable scaling Δq = dt·W_q^{-1/8}·z handed to the backends.

    dt makes z a velocity; W^{-1/8} balances the Hessian (W spans 1e-5..1e5) against the
    equality rows (J·W^{-1/2} spans the inverse). Measured over 200 random states per
    backend: W^{-1/2} (metric = identity) made daqp report infeasible problems with the
    paper's 1e±5 weights, W^{-1/4} cost quadprog 1e-8; W^{-1/8} keeps every backend within
    1e-8 (daqp, quadprog) to 1e-6 (iterative backends) of the closed form for weights in
    [1e-2, 1e5] (docs/theory.md, "Numerics").
    """
    return dt / metric_cost(weights_u, 1.0) ** 0.25


def weighted_dls_qp(
    ws: QPWorkspace,
    task: mink.Task,
    jac_u: np.ndarray,
    weights: np.ndarray,
    params: Params,
    dt: float,
    backend: str,
    extra_constraints: tuple[mink.Task, ...] = (),
) -> tuple[np.ndarray | None, str, qpsolvers.Problem]:
    r"""Eq. (20) as a QP: the weighted damped least-squares solution of ``task``.

    λ = 0: :math:`\min \|u\|_W^2` s.t. :math:`A u = b` (the task as a hard equality);
    λ > 0: :math:`\min \|A u - b\|^2 + \lambda^2 \|u\|_W^2`. The same λ as the closed form
    (from σ_min of ``jac_u``), the non-holonomic equality and the velocity limits always. When
    the limits make the equality infeasible, the least-squares optimum within the limits
    (λ² = :data:`LEAST_SQUARES_METRIC`) is returned instead, with a note.
    Returns u (or None), the backend's note or failure reason, and the problem.
    """
    lam_sq = damping_sq(jac_u, params.epsilon, params.lambda_max)
    hard = (ws.nonholonomic, *extra_constraints)
    x, note, problem = _solve_dls(ws, task, weights, lam_sq, hard, dt, backend)
    if x is None and lam_sq == 0.0:
        # The equality cannot be met within the limits: the least-squares optimum instead.
        x, relaxed, problem = _solve_dls(ws, task, weights, LEAST_SQUARES_METRIC, hard, dt, backend)
        note = (
            f"{note}; task infeasible within the limits, least-squares optimum"
            if x is not None
            else f"{note}; {relaxed}"
        )
    if x is None:
        return None, note, problem
    return base_map(float(ws.configuration.q[2]), len(weights) - 2).T @ x / dt, note, problem


def _solve_dls(
    ws: QPWorkspace,
    task: mink.Task,
    weights: np.ndarray,
    lam_sq: float,
    hard: tuple[mink.Task, ...],
    dt: float,
    backend: str,
) -> tuple[np.ndarray | None, str, qpsolvers.Problem]:
    """One weighted DLS term; λ = 0 as an equality, λ > 0 with an explicit residual ρ."""
    scale = preconditioner(weights, dt)
    if lam_sq == 0.0:
        ws.metric.cost = metric_cost(weights, 1.0)
        problem = build_ik(
            ws.configuration,
            [ws.metric],
            dt,
            limits=[ws.limit, ws.joints],
            constraints=[task, *hard],
        )
        x, note = solve(problem, backend, scale=scale)
        return x, note, problem
    ws.metric.cost = metric_cost(weights, np.sqrt(lam_sq))
    set_dt([task], dt)
    problem = with_residual(
        build_ik(
            ws.configuration,
            [ws.metric],
            dt,
            limits=[ws.limit, ws.joints],
            constraints=list(hard),
        ),
        task.compute_jacobian(ws.configuration),
        -task.compute_error(ws.configuration),
    )
    n_res = problem.P.shape[0] - scale.size
    x, note = solve(problem, backend, scale=np.concatenate([scale, np.full(n_res, dt)]))
    return (None if x is None else x[: scale.size]), note, problem


def with_residual(
    problem: qpsolvers.Problem, jac: np.ndarray, target: np.ndarray
) -> qpsolvers.Problem:
    r"""Add :math:`\tfrac12\|J\Delta q - t\|^2` through a residual variable ρ = JΔq − t.

    The variable becomes [Δq; ρ] with the equality JΔq − ρ = t and ½ρᵀρ in the cost: the
    same minimiser as adding JᵀJ to the Hessian, without squaring J's condition number (with
    λ²·w down to 1e-11 the normal-equation Hessian was too ill-conditioned for 1e-8).
    """
    n, k = problem.P.shape[0], jac.shape[0]
    P = np.zeros((n + k, n + k))
    P[:n, :n] = problem.P
    P[n:, n:] = np.eye(k)
    rows = np.hstack([jac, -np.eye(k)])
    A = (
        rows
        if problem.A is None
        else np.vstack([np.hstack([problem.A, np.zeros((problem.A.shape[0], k))]), rows])
    )
    b = target if problem.b is None else np.concatenate([problem.b, target])
    G = None if problem.G is None else np.hstack([problem.G, np.zeros((problem.G.shape[0], k))])
    return qpsolvers.Problem(P, np.concatenate([problem.q, np.zeros(k)]), G, problem.h, A, b)


def solve_equivalent(
    ws: QPWorkspace,
    q: np.ndarray,
    sit: Situation,
    params: Params,
    n_arm: int,
    dt: float,
    backend: str,
) -> tuple[np.ndarray | None, str]:
    """The closed-form law of the tick's zone, term by term as QPs within one velocity budget.

    Zone 1: the base law (Eqs. 8–9) as the nearest feasible velocity, arm frozen. Zones 2–3:
    the sum of the terms of Eq. (19) or of the additive variant, each the weighted DLS QP of
    :func:`weighted_dls_qp`, each within the limits left by the terms before it. The null-space
    term is the second level of a cascade: J·Δu = 0 is a hard equality when J is undamped.
    Returns u (or None) and the backends' notes (or the failure reason).
    """
    ws.update(q)
    ws.limit.set_offset(np.zeros(n_arm + 2))
    ws.joints.set_offset(np.zeros(q.size))
    if sit.zone == 1:
        ws.velocity.set_velocity(zone1_velocity(q, sit, params, n_arm))
        # A vanishing metric makes the Hessian positive definite (quadprog requires it; the
        # lateral direction is otherwise only fixed by the equality).
        ws.metric.cost = metric_cost(sit.weights, np.sqrt(LEAST_SQUARES_METRIC))
        problem = build_ik(
            ws.configuration,
            [ws.velocity, ws.metric],
            dt,
            limits=[ws.limit, ws.joints],
            constraints=[ws.nonholonomic, ws.arm_freeze],
        )
        x, note = solve(problem, backend)
        return (None, note) if x is None else (base_map(q[2], n_arm).T @ x / dt, note)
    w = sit.weights
    J = sit.jac_ee
    terms: list[tuple[mink.Task, np.ndarray, tuple[mink.Task, ...]]] = []
    ws.ee.set_velocity(sit.xdot_d + params.gains * sit.error)
    terms.append((ws.ee, J, ()))
    if sit.a_e > 0.0:
        ws.ee_position.set_velocity(sit.ee_repulsion)
        terms.append((ws.ee_position, J[:3], ()))
    if sit.a_h > 0.0:
        terms.append(_repulsion_term(ws, q, sit, params, n_arm, dt))
    u = np.zeros(n_arm + 2)
    notes = []
    for task, jac_u, extra in terms:
        ws.limit.set_offset(u)  # the velocity budget and the joint room left by earlier terms
        ws.joints.set_offset(base_map(q[2], n_arm) @ u * dt)
        du, note, _ = weighted_dls_qp(ws, task, jac_u, w, params, dt, backend, extra)
        if du is None:
            return None, note
        notes += [note] if note else []
        u = u + du
    return u, "; ".join(notes)


def _repulsion_term(
    ws: QPWorkspace,
    q: np.ndarray,
    sit: Situation,
    params: Params,
    n_arm: int,
    dt: float,
) -> tuple[mink.Task, np.ndarray, tuple[mink.Task, ...]]:
    """The link-repulsion term: (J_0p)_W* target (additive) or (J_0p N)_W* target (Eq. 19)."""
    ws.point.set_point(sit.body_id, sit.p_r)
    ws.point.set_projector(None)
    x0 = sit.repulsion
    if params.avoidance == "additive":
        ws.point.set_velocity(sit.a_h * x0)
        return ws.point, sit.jac_pr, ()
    J, w = sit.jac_ee, sit.weights
    J_star = weighted_dls_pinv(J, w, params.epsilon, params.lambda_max)
    N_u = weighted_dls_null_projector(J, w, params.epsilon, params.lambda_max)
    S = base_map(q[2], n_arm)
    ws.point.set_projector(S @ N_u @ S.T)
    ws.point.set_velocity(sit.a_h * (x0 - sit.jac_pr @ J_star @ sit.xdot_d))
    undamped = damping_sq(J, params.epsilon, params.lambda_max) == 0.0
    ws.ee_hold.set_velocity(np.zeros(6))  # level 1 kept: J·Δu = 0
    return ws.point, sit.jac_pr @ N_u, (ws.ee_hold,) if undamped else ()
