"""The ``qp`` mode: the tick's terms as mink tasks and limits, assembled in u and solved by any backend."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import mink
import numpy as np

from ...params import Params
from ...robot import Robot
from ...tasks import (
    DamperPair,
    EndEffectorTask,
    JointRoomLimit,
    MetricTask,
    NonholonomicTask,
    ObstacleDamperLimit,
    PointVelocityTask,
    UnicycleVelocityLimit,
    VelocityTargetTask,
    clik_target,
)
from ..assemble import TickProblem, assemble
from ..backends import solve
from ..closed_form import zone1_velocity
from ..dampers import damper_pairs
from ..situation import Situation
from ..solution import Residuals, Solution, Status

#: Cost of the W metric relative to the tasks: small, so that it only resolves the redundancy
#: (a tracking bias of about METRIC_SCALE²·w of the task).
METRIC_SCALE = 1e-4
#: Cost of the end-effector task when the hold is relaxed.
RELAXED_HOLD_COST = 10.0
#: Exponent of the preconditioner u = W^PRECONDITIONER·z (see ``qp_equivalent.preconditioner``).
PRECONDITIONER = -0.125


class Attempt(NamedTuple):
    """One QP of the tick: the status it earns, its costs, equalities and limits."""

    status: Status
    tasks: tuple[mink.Task, ...]
    constraints: tuple[mink.Task, ...]
    limits: tuple[mink.Limit, ...]


class QPSolver:
    r"""The constrained controller: one QP per tick with hard limits and dampers.

    The terms, each a mink object of :mod:`mmqp.tasks` (or mink's own):

    - costs: the end-effector task (target ẋ_d + Ke + a_e·v_rep·d̂_ee), the link repulsion
      along d̂₀ weighted by a_h, the W metric (×:data:`METRIC_SCALE`); in zone 1 the base
      law of Eqs. (8)–(9) as a velocity target instead of the end-effector task;
    - equalities: the non-holonomic constraint; in zone 1 the arm frozen (mink's
      ``DofFreezingTask``); with ``avoidance="null_space"`` the end-effector task (the hold);
    - limits: ``|v|``, ``|ω|``, ``|q̇_i|`` and the wheel speeds, the joint positions (mink's
      ``ConfigurationLimit``, as :class:`~mmqp.tasks.JointRoomLimit`), one velocity damper per (part, obstacle) pair closer than r;
    - the user's extra tasks, constraints and limits, in every tick.

    They are assembled in u by :func:`~mmqp.control.assemble.assemble` for every backend. If
    the primary QP fails: the hold relaxed (null_space), then the least motion within every
    constraint, then retreat tasks instead of the dampers, then a stop; each is reported.

    Args:
        robot: The robot.
        params: Controller parameters.
        backend: qpsolvers backend.
        dt: Control period in [s].
        tasks: Extra mink tasks (costs), e.g. ``mink.PostureTask``.
        constraints: Extra mink tasks held as equalities.
        limits: Extra mink limits, e.g. ``mink.CollisionAvoidanceLimit``.
        xi: Damper speed ξ in [m/s].
    """

    name = "qp"

    def __init__(
        self,
        robot: Robot,
        params: Params,
        backend: str = "daqp",
        dt: float = 0.002,
        tasks: Sequence[mink.Task] = (),
        constraints: Sequence[mink.Task] = (),
        limits: Sequence[mink.Limit] = (),
        xi: float = 0.5,
    ) -> None:
        model = robot.model
        self.robot, self.params, self.backend, self.dt = robot, params, backend, dt
        self.configuration = robot.configuration
        self.ee = EndEffectorTask(model, robot.ee_site)
        self.ee_relaxed = EndEffectorTask(model, robot.ee_site, cost=RELAXED_HOLD_COST)
        self.repulsion = PointVelocityTask(model, along_direction=True)
        self.metric = MetricTask(model)
        self.zone1 = VelocityTargetTask(robot.n_arm)
        self.nonholonomic = NonholonomicTask(model.nv)
        self.arm_freeze = mink.DofFreezingTask(model, list(range(3, model.nv)))
        self.velocity = UnicycleVelocityLimit.from_params(robot, params)
        self.joints = JointRoomLimit(model)
        self.dampers = ObstacleDamperLimit(model, xi)
        self.user_tasks, self.user_constraints = tuple(tasks), tuple(constraints)
        self.user_limits = tuple(limits)
        self._retreat: list[PointVelocityTask] = []
        self._weights: np.ndarray | None = None
        self._scale = np.ones(robot.nu)

    # ----------------------------------------------------------------- the terms
    def _set_metric(self, weights: np.ndarray) -> None:
        """The metric's weights and the preconditioner (set again only when the zone's change)."""
        if weights is not self._weights:
            self.metric.set_weights(weights, METRIC_SCALE)
            self._scale = weights**PRECONDITIONER
            self._weights = weights

    def primary(self, q: np.ndarray, sit: Situation) -> list[Attempt]:
        """The tick's QP (with null_space, also the relaxed hold), its terms set for ``sit``."""
        p = self.params
        self._set_metric(sit.weights)
        self.dampers.set_pairs(damper_pairs(self.robot, sit))
        limits = (self.velocity, self.joints, self.dampers, *self.user_limits)
        if sit.zone == 1:
            self.zone1.set_velocity(zone1_velocity(q, sit, p, self.robot.n_arm))
            tasks = (self.zone1, self.metric, *self.user_tasks)
            hard = (self.nonholonomic, self.arm_freeze, *self.user_constraints)
            return [Attempt(Status.OK, tasks, hard, limits)]
        target = clik_target(sit.xdot_d, p.gains, sit.error, sit.ee_repulsion)
        self.ee.set_velocity(target)
        costs: tuple[mink.Task, ...] = (self.metric, *self.user_tasks)
        if sit.a_h > 0.0:
            self.repulsion.set_point(sit.body_id, sit.p_r, sit.d_hat)
            self.repulsion.set_velocity(sit.a_v * p.v_rep)
            self.repulsion.set_cost(sit.a_h)
            costs = (self.repulsion, *costs)
        hard = (self.nonholonomic, *self.user_constraints)
        if p.avoidance == "null_space":
            self.ee_relaxed.set_velocity(target)
            return [
                Attempt(Status.OK, costs, (*hard, self.ee), limits),
                Attempt(Status.HOLD_RELAXED, (self.ee_relaxed, *costs), hard, limits),
            ]
        return [Attempt(Status.OK, (self.ee, *costs), hard, limits)]

    def fallbacks(self, sit: Situation) -> list[Attempt]:
        """The degraded QPs, in order: the least motion, then retreat instead of the dampers."""
        hard = (self.nonholonomic, *((self.arm_freeze,) if sit.zone == 1 else ()))
        hard = (*hard, *self.user_constraints)
        retreat = self._retreat_tasks(self.dampers.pairs)
        return [
            Attempt(
                Status.FALLBACK_MIN_MOTION,
                (self.metric,),
                hard,
                (self.velocity, self.joints, self.dampers, *self.user_limits),
            ),
            Attempt(
                Status.FALLBACK_RETREAT,
                (*retreat, self.metric),
                hard,
                (self.velocity, self.joints, *self.user_limits),
            ),
        ]

    def _retreat_tasks(self, pairs: list[DamperPair]) -> list[PointVelocityTask]:
        """One task per pair moving its point away from the obstacle at v_rep."""
        while len(self._retreat) < len(pairs):
            self._retreat.append(PointVelocityTask(self.robot.model, along_direction=True))
        for task, pair in zip(self._retreat, pairs, strict=False):
            task.set_point(pair.body_id, pair.point, pair.normal)
            task.set_velocity(self.params.v_rep)
        return self._retreat[: len(pairs)]

    # ----------------------------------------------------------------- build and solve
    def assemble(self, q: np.ndarray, attempt: Attempt) -> TickProblem:
        """The QP in u of one attempt (the kinematics at q already computed)."""
        S = self.robot.map_at(float(q[2])).copy()  # the robot reuses its buffer
        return assemble(
            self.configuration,
            S,
            self.dt,
            attempt.tasks,
            attempt.constraints,
            attempt.limits,
            self._scale,
        )

    def build(self, q: np.ndarray, sit: Situation) -> TickProblem:
        """The tick's primary QP in u, without solving it."""
        return self.assemble(q, self.primary(q, sit)[0])

    def solve(self, q: np.ndarray, sit: Situation) -> Solution:
        """The tick's command: the primary QP, else the fallbacks in order, else a stop."""
        return self._first(q, self.primary(q, sit), sit, [])

    def solve_fallbacks(self, q: np.ndarray, sit: Situation, reason: str) -> Solution:
        """Only the fallback chain, for another solver whose QP failed with ``reason``."""
        self._set_metric(sit.weights)
        self.dampers.set_pairs(damper_pairs(self.robot, sit))
        return self._first(q, self.fallbacks(sit), None, [reason])

    def _first(
        self, q: np.ndarray, attempts: list[Attempt], sit: Situation | None, reasons: list[str]
    ) -> Solution:
        """The first attempt that solves; the fallbacks are built only if ``sit`` is given and
        every attempt failed."""
        for attempt in attempts:
            problem = self.assemble(q, attempt)
            u, note = solve(problem, self.backend, problem.scale)
            if u is not None:
                reasons += [note] if note else []
                return Solution(
                    u,
                    attempt.status,
                    "; ".join(reasons),
                    self.residuals(problem, u),
                    len(self.dampers.pairs),
                )
            reasons.append(f"{attempt.status} QP: {note}")
        if sit is not None:
            return self._first(q, self.fallbacks(sit), None, reasons)
        n_dampers = len(self.dampers.pairs)
        u = np.zeros(self.robot.nu)
        return Solution(u, Status.FALLBACK_STOP, "; ".join(reasons), Residuals(), n_dampers)

    def residuals(self, problem: TickProblem, u: np.ndarray) -> Residuals:
        """The command's lateral velocity (the Pfaffian row times S(θ)·u) and QP residuals."""
        row = self.nonholonomic.compute_jacobian(self.configuration)[0]
        return Residuals(*problem.residuals(u, row))
