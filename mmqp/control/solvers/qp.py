"""The ``qp`` mode: the tick's terms as mink tasks and limits, assembled in u and solved by any backend."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import NamedTuple

import mink
import numba
import numpy as np
import qpsolvers

from ..._jit import array_in, kernel
from ...geometry.gains import cosine_step, repulsion_gain
from ...geometry.pinv import dls_damping_sq, least_singular_sq, least_singular_sq_above
from ...params import Params
from ...robot import Robot
from ...tasks import (
    AccelerationLimit,
    BrakingJointLimit,
    EndEffectorTask,
    MetricTask,
    NonholonomicTask,
    ObstacleDamperLimit,
    PointVelocityTask,
    VelocityTargetTask,
    clik_target,
)
from ...tasks.self_collision_limit import self_collision_limits
from ..assemble import TickProblem, assemble
from ..backends import solve
from ..closed_form import zone1_velocity
from ..dampers import (
    base_braking_pairs,
    base_exits,
    braking_pairs,
    damper_bounds,
    lateral_exits,
    path_exits,
    reverse_allowance,
    squeeze_pairs,
)
from ..proximity import Proximity
from ..situation import Situation, zone_weights
from ..solution import Residuals, Solution, Status

#: Cost of the W metric relative to the tasks: small, so that it only resolves the redundancy
#: (a tracking bias of about METRIC_SCALE²·w of the task).
METRIC_SCALE = 1e-4
#: Cost of the end-effector task when the hold is relaxed.
RELAXED_HOLD_COST = 10.0
#: Exponent of the preconditioner u = W^PRECONDITIONER·z (see ``qp_equivalent.preconditioner``).
PRECONDITIONER = -0.125
#: Largest cost of the end-effector hold while zone 1 blends in (null_space mode).
HOLD_BLEND_COST = 1e3
#: Cost of the arm's rest in zone 1 at full share (soft, so that an arm still moving brakes
#: within its acceleration limits and a damper may still move it).
ARM_REST_COST = 30.0
#: Cost of each damper's slack: a slack of 1 mm/s costs as much as 1 m/s of task error.
SLACK_COST = 1e3
#: Cost of an exit damper's slack when every damper is relaxed (``dampers_relaxed``): a
#: hundredth of a braking damper's, so that the least violation goes to the exits (which
#: anticipate) before the braking dampers (which keep their pairs out of r_min). With one cost
#: for both, an arm exit met late by a slow obstacle head-on took a braking damper's slack
#: to 0.43 m/s (`head_on-0003` of the stress suite, 21 mm into r_min).
EXIT_SLACK_COST = SLACK_COST / 100.0
#: Backend of the relaxed QP when the tick's own backend fails on it, and the exact backend
#: that checks an iterative backend's "no solution" before the tick falls back further.
RELAXED_BACKEND = "quadprog"
#: Active-set backends, exact at these sizes: their "no solution" is taken as it is.
EXACT_BACKENDS = ("daqp", "quadprog")
#: Time over which a command's acceleration may swing from 0 to its limit [s]: a jerk limit
#: wherever it leaves room. On a tick whose QP it makes infeasible it is widened to one tick
#: (an acceleration may swing by :data:`WINDOW_SWING` of its limit, never from one side's
#: limit to the other's); if that is still infeasible the dampers are relaxed within that
#: window, and only if even that fails is it released; each is reported.
JERK_TIME = 0.02
#: Whether each pair's braking plan leaves to the other pairs closing in the arm joints they
#: need the other way (:func:`~mmqp.control.dampers.damper_bounds`). Planned alone, every pair
#: counts on ``braking_share`` of every joint; two pairs that pull a joint apart (the upper
#: arm and the elbow against one crossing obstacle) each counted on it, together asked more
#: than the acceleration limits give, were relaxed, and the elbow entered r_min.
SHARED_BRAKING = True
#: Share of its limit by which an acceleration may swing in the one-tick jerk window: below 1,
#: so that no fallback tick reverses an acceleration from above half its limit on one side to
#: above half on the other (a chatter tick, :func:`~mmqp.motion.chatter_mask`).
WINDOW_SWING = 0.9
#: Cost of the change of the command from the previous tick, in the metric W like the metric
#: itself and ten times its scale: a calm tie-break well below the tasks that keeps the
#: metric's steady state (null-space motion decays by 1/101 a tick, ~0.2 s at 500 Hz).
SMOOTHING_SCALE = 10.0 * METRIC_SCALE


#: Cost of the base's yaw rate outside zone 1 [m/rad], times min(1, √(w_mp/w_a)) and faded
#: by the tool's lag (:data:`LAG_SCALE`): the base turns when the tasks need it, not to shave
#: the last part of an unreachable demand; where W gives the base priority it turns freely
#: (the dampers are hard and override the cost).
ROTATION_COST = 1.0
#: Lag of the end effector behind its reference at which the yaw cost is halved [m]: the base
#: turning is "needed" when the tool falls behind (e.g. around an obstacle), not while it tracks.
LAG_SCALE = 0.1
#: Speed of the end effector's reference [m/s] below which the yaw cost fades out while
#: nothing is near (:func:`repulsion`'s ``yaw_rest``: the share 1 − rest·clear,
#: rest = 1/(1 + (‖ẋ_d‖/this)²)).
#: A moving reference or a repulsion may ask more than the tool can follow (a demand the base
#: should not spin to shave); a reference at rest with nothing near only asks the tool to
#: close its error, which the base's yaw then serves at the task's rate (a base turned away
#: during an escape closed the last centimetres at a fifth of it, and the tool ended 1–6 cm
#: short).
YAW_REST_SPEED = 0.05
#: Margin (distance − r_min) of the nearest obstacle [m] from which the yaw cost may fade
#: while the reference rests (a smooth step from 0 there): within it the braking dampers plan
#: with the base as it turns, and the cost keeps its turning calm.
YAW_CLEAR_MARGIN = 0.5
#: Whether that margin is each obstacle's own, scaled by a smooth step of its speed over
#: :data:`YAW_CLEAR_SPEED` (at least :data:`YAW_CLEAR_LEAST`): what the base's turn changes
#: is each part's lever against an obstacle's approach, which for an obstacle at rest is
#: the robot's own motion, the dampers' to hold. A load hanging 0.3 m from a stretched arm
#: kept the yaw cost at half its weight, the base turned at a third of what the tool's error
#: asked, and the tool ended 4–7 cm short (stress suite down_onto_deck-0011, seed 0).
YAW_CLEAR_BY_SPEED = True
#: Obstacle speed [m/s] from which its whole :data:`YAW_CLEAR_MARGIN` counts.
YAW_CLEAR_SPEED = 0.1
#: Least margin [m] over which the yaw cost fades near an obstacle at rest.
YAW_CLEAR_LEAST = 0.01


#: Singular value of the arm's (6 × n_arm) end-effector Jacobian below which its joint
#: velocities are damped (the variable damping of Eq. (12), for the arm alone) [m/rad and
#: rad/rad mixed, as the Jacobian], and the largest damping λ: a cost λ·q̇_i on every arm joint
#: against the end-effector task's residual (λ²·‖q̇‖² beside ‖J·u − ẋ*‖², damped least
#: squares). Near a singularity of the arm (a UR's straight elbow: σ ≈ 0.24·abs(q₃)) the first-
#: order model promises motion the arm cannot make; undamped, the elbow swung through it and
#: back at its acceleration limits (±1.5 rad/s, 3 Hz) while the base, which can move the tool
#: there, stood; damped, the base takes that direction over. Above ε (0.35 at the home pose)
#: the tick is unchanged.
ARM_SINGULAR_EPSILON = 0.1
ARM_SINGULAR_DAMPING = 0.1


def arm_damping(jac_ee: np.ndarray) -> float:
    """λ of the arm's singularity damping [m/rad]: √ of Eq. (12)'s λ² with
    :data:`ARM_SINGULAR_EPSILON` and :data:`ARM_SINGULAR_DAMPING`, σ_min that of the arm's
    columns of ``jac_ee`` (6, nu) (0 when σ_min ≥ ε, at once where that is beyond doubt)."""
    arm = jac_ee[:, 2:]
    if least_singular_sq_above(arm, ARM_SINGULAR_EPSILON**2):
        return 0.0
    sigma = math.sqrt(least_singular_sq(arm))
    return math.sqrt(dls_damping_sq(sigma, ARM_SINGULAR_EPSILON, ARM_SINGULAR_DAMPING))


#: Whether the base gets crossing exits (:func:`~mmqp.control.dampers.crossing_exits`).
CROSSING_EXITS = True
#: Whether the arm's parts get path exits (:func:`~mmqp.control.dampers.path_exits`).
PATH_EXITS = True
#: Whether the base brakes alone for what it adds to an arm part's approach
#: (:func:`~mmqp.control.dampers.base_braking_pairs`).
BASE_BRAKING = True
#: The limits whose rows are dampers, given a slack each when the tick's QP fails: against
#: the obstacles and between the robot's own parts.
DAMPER_LIMITS = ("ObstacleDamperLimit", "SelfCollisionLimit")


def damper_rows(problem: TickProblem) -> np.ndarray:
    """The rows of G that are dampers (:data:`DAMPER_LIMITS`), in order."""
    spans = [
        np.arange(t.rows.start, t.rows.stop)
        for t in problem.terms
        if t.kind == "inequality" and t.name in DAMPER_LIMITS and t.rows is not None
    ]
    return np.concatenate(spans) if spans else np.zeros(0, dtype=int)


def yaw_ratio(weights: np.ndarray) -> float:
    """√(w_mp/w_a) of W's diagonal (nu,): how much W prefers the arm to the base (w_a the
    arm's mean: numpy's own sum over its count, as ``np.mean``, without its Python layer)."""
    return math.sqrt(float(weights[1]) / (float(np.add.reduce(weights[2:])) / (weights.size - 2)))


class Attempt(NamedTuple):
    """One QP of the tick: the status it earns, its costs, equalities and limits."""

    status: Status
    tasks: tuple[mink.Task, ...]
    constraints: tuple[mink.Task, ...]
    limits: tuple[mink.Limit, ...]


def blended_weights(sit: Situation, params: Params, n_arm: int) -> np.ndarray:
    """W's diagonal between zone 3's and zone 2's, geometric in zone 2's share."""
    share = sit.blend_priority
    if not params.zones or share == 0.0:
        return zone_weights(3, n_arm, params)
    if share == 1.0:
        return zone_weights(2, n_arm, params)
    (w_mp3, w_a3), (w_mp2, w_a2) = (params.w_mp, params.w_a), (params.zone2_w_mp, params.zone2_w_a)
    w_mp = math.exp((1.0 - share) * math.log(w_mp3) + share * math.log(w_mp2))
    w_a = math.exp((1.0 - share) * math.log(w_a3) + share * math.log(w_a2))
    return np.array([w_mp, w_mp] + [w_a] * n_arm)


@kernel(
    numba.float64(array_in(1), array_in(1), array_in(1), array_in(2), array_in(2), numba.boolean)
)
def _least_clear_step(
    distance: np.ndarray,
    r_min: np.ndarray,
    ee_distance: np.ndarray,
    ee_radii: np.ndarray,
    velocities: np.ndarray,
    by_speed: bool,
) -> float:  # pragma: no cover (compiled)
    """:func:`repulsion`'s least, over the n (≥ 1) obstacles, of the smooth step of each one's
    margin [m] (the least of its part's, ``distance`` − ``r_min``, and the tool's,
    ``ee_distance`` − ``ee_radii[:, 0]``) over its width: :data:`YAW_CLEAR_MARGIN`, with
    ``by_speed`` times the smooth step of its speed (``velocities`` (n, 3) [m/s]) over
    :data:`YAW_CLEAR_SPEED`, at least :data:`YAW_CLEAR_LEAST`. Python's min, max and
    :func:`~mmqp.control.situation.smooth_step`, written out (the same bits)."""
    least = 0.0
    for o in range(distance.shape[0]):
        a, b = distance[o] - r_min[o], ee_distance[o] - ee_radii[o, 0]
        margin = b if b < a else a
        width = YAW_CLEAR_MARGIN
        if by_speed:
            vx, vy, vz = velocities[o, 0], velocities[o, 1], velocities[o, 2]
            x = math.sqrt(vx * vx + vy * vy + vz * vz) / YAW_CLEAR_SPEED
            x = 0.0 if 0.0 > x else x
            x = 1.0 if 1.0 < x else x
            width = YAW_CLEAR_MARGIN * (x * x * (3.0 - 2.0 * x))
            width = YAW_CLEAR_LEAST if YAW_CLEAR_LEAST > width else width
        x = margin / width
        x = 0.0 if 0.0 > x else x
        x = 1.0 if 1.0 < x else x
        step = x * x * (3.0 - 2.0 * x)
        if o == 0 or step < least:
            least = step
    return least


class Repulsion(NamedTuple):
    """The tick's repulsion (:func:`repulsion`): the link repulsion's pairs and gains, the end
    effector's repulsion and the yaw's rest fade.

    Attributes:
        pairs: (k,) int64 index o·m + part (of the (n, m) pairs) of every pair inside its own
            r with a_h > 0, in row order.
        gains: (k, 2) each of those pairs' a_v and a_h: a_h = (1 − a_e of its obstacle)·the
            raised cosine of d (0 when the end effector is within r_m, as the paper's a_h,
            and continuous).
        ee: Σ_o a_e,o·v_rep·d̂_o over the obstacles (x, y, z) in [m/s], each with its own
            radii, capped at v_rep (continuous in the obstacles: no nearest-obstacle switch).
        yaw_rest: rest·clear in [0, 1]: the share of the yaw cost that fades while the end
            effector's reference is at rest (:data:`YAW_REST_SPEED`) and nothing is near:
            clear = (1 − the largest a_e and a_h) times the least, over the obstacles, of the
            smooth step of its margin over :data:`YAW_CLEAR_MARGIN` (with
            :data:`YAW_CLEAR_BY_SPEED`, times the smooth step of its speed over
            :data:`YAW_CLEAR_SPEED`, at least :data:`YAW_CLEAR_LEAST`). Continuous: a_e and
            a_h vanish at each pair's r, the steps at 0 margin and 0 speed.
    """

    pairs: np.ndarray
    gains: np.ndarray
    ee: tuple[float, float, float]
    yaw_rest: float


#: The pairs' arrays of a tick without obstacles (no pairs).
_NO_PAIRS = np.zeros((0, 0))


def repulsion(sit: Situation, v_rep: float) -> Repulsion:
    """The tick's :class:`Repulsion` at the repulsive speed ``v_rep`` [m/s], each obstacle's
    a_e (0 beyond its r for the end effector) computed once for the end-effector repulsion,
    the pairs' a_h and the yaw's rest fade: one compiled pass over the pairs."""
    prox = sit.proximity
    distance, r_min, r_m, r = (
        (_NO_PAIRS,) * 4 if prox is None else (prox.distance, prox.r_min, prox.r_m, prox.r)
    )
    pairs, gains, x, y, z, rest = _repulsion_pass(
        distance,
        r_min,
        r_m,
        r,
        sit.ee_distance,
        sit.ee_radii,
        sit.ee_normal,
        sit.obstacle_distance,
        sit.obstacle_r_min,
        sit.velocities,
        sit.xdot_d,
        v_rep,
        YAW_CLEAR_BY_SPEED,
    )
    return Repulsion(pairs, gains, (x, y, z), rest)


def _norm_sq(vector: np.ndarray) -> float:
    """‖v‖² of the first three entries of a float64 ``vector``, as plain floats: the terms
    summed in numpy's order for ``v[:3] @ v[:3]`` (the same bits, checked on 3·10⁵ random
    vectors), without its slices and call."""
    x, y, z = vector[:3].tolist()
    return x * x + y * y + z * z


#: YAW_REST_SPEED² [m²/s²] as CPython computes it (a kernel's constant square is x·x, not pow).
_YAW_REST_SPEED_SQ = YAW_REST_SPEED**2


@kernel(
    numba.types.Tuple((numba.int64[::1], numba.float64[:, ::1], *(numba.float64,) * 4))(
        *(array_in(2),) * 4,
        array_in(1),
        array_in(2),
        array_in(2),
        array_in(1),
        array_in(1),
        array_in(2),
        array_in(1),
        numba.float64,
        numba.boolean,
    )
)
def _repulsion_pass(
    distance: np.ndarray,
    r_min: np.ndarray,
    r_m: np.ndarray,
    r: np.ndarray,
    ee_distance: np.ndarray,
    ee_radii: np.ndarray,
    ee_normal: np.ndarray,
    obstacle_distance: np.ndarray,
    obstacle_r_min: np.ndarray,
    velocities: np.ndarray,
    xdot_d: np.ndarray,
    v_rep: float,
    by_speed: bool,
) -> tuple[np.ndarray, np.ndarray, float, float, float, float]:  # pragma: no cover (compiled)
    """:func:`repulsion`'s pass: the pairs' (n, m) ``distance`` [m] and radii, each obstacle's
    ``ee_distance`` (n,), ``ee_radii`` (n, 3) and ``ee_normal`` (n, 3) for the end effector,
    its least margin's ``obstacle_distance`` and ``obstacle_r_min`` (n,), its ``velocities``
    (n, 3) [m/s], the reference twist ``xdot_d`` (6,) and v_rep [m/s]; returns the pairs, their
    gains, the end-effector repulsion (x, y, z) and the yaw rest of :class:`Repulsion`. Python's
    max and the sums in its order, written out (the same bits as its Python form)."""
    n, m = distance.shape[0], distance.shape[1]
    n_ee = ee_distance.shape[0]
    a_e = np.zeros(n_ee)
    within = np.zeros(n_ee, dtype=np.bool_)
    x = y = z = 0.0  # the end-effector repulsion, summed over the obstacles in order
    for o in range(n_ee):
        d, r_o = ee_distance[o], ee_radii[o, 2]
        if d < r_o:  # a_e > 0 there
            within[o] = True
            a_e[o] = cosine_step(d, ee_radii[o, 1], r_o)
            k = a_e[o] * v_rep
            x, y, z = x + k * ee_normal[o, 0], y + k * ee_normal[o, 1], z + k * ee_normal[o, 2]
    norm = math.sqrt(x * x + y * y + z * z)
    if norm > v_rep:
        scale = v_rep / norm
        x, y, z = x * scale, y * scale, z * scale
    pairs = np.empty(n * m, dtype=np.int64)
    gains = np.empty((n * m, 2))
    k = 0
    for o in range(n):
        for part in range(m):
            d, r_p = distance[o, part], r[o, part]
            if d < r_p:
                a_h = (1.0 - a_e[o]) * cosine_step(d, r_m[o, part], r_p)
                if a_h > 0.0:
                    pairs[k] = o * m + part
                    gains[k, 0] = repulsion_gain(d, r_min[o, part], r_p)
                    gains[k, 1] = a_h
                    k += 1
    # the nearest gain, as Python's max over every a_h, then every obstacle's a_e within r
    near, found = 0.0, False
    for i in range(k):
        if not found or gains[i, 1] > near:
            near, found = gains[i, 1], True
    for o in range(n_ee):
        if within[o] and (not found or a_e[o] > near):
            near, found = a_e[o], True
    v0, v1, v2 = xdot_d[0], xdot_d[1], xdot_d[2]
    rest = _YAW_REST_SPEED_SQ / (_YAW_REST_SPEED_SQ + (v0 * v0 + v1 * v1 + v2 * v2))
    clear = 1.0 - near if found else 1.0
    if n_ee:  # every obstacle's least margin, the tool's included
        clear *= _least_clear_step(
            obstacle_distance, obstacle_r_min, ee_distance, ee_radii, velocities, by_speed
        )
    return pairs[:k].copy(), gains[:k].copy(), x, y, z, rest * clear


class QPSolver:
    r"""The constrained controller: one QP per tick with hard limits and dampers.

    The terms, each a mink object of :mod:`mmqp.tasks` (or mink's own):

    - costs: the end-effector task (target ẋ_d + Ke + the end-effector repulsion summed over
      the obstacles), the link repulsion of every pair inside its own r weighted by its a_h,
      the W metric (×:data:`METRIC_SCALE`), the change of the command in W
      (×:data:`SMOOTHING_SCALE`);
      towards zone 1 the base law of Eq. (8) as a velocity target and the arm at rest,
      blended in over ±``zone_blend`` (:func:`~mmqp.control.situation.zone_blend`);
    - equalities: the non-holonomic constraint; with ``avoidance="null_space"`` the
      end-effector task (the hold) outside the blend;
    - limits: ``|v|``, ``|ω|``, ``|q̇_i|`` and the wheel speeds tightened to the acceleration
      limits around the previous command (:class:`~mmqp.tasks.AccelerationLimit`), the joint
      positions with room to brake (:class:`~mmqp.tasks.BrakingJointLimit`), and a
      braking-aware damper for every (part, obstacle) pair that can bind
      (:func:`~mmqp.control.dampers.braking_pairs`), and the exit dampers: the base out from
      under an obstacle coming down onto its deck (:func:`~mmqp.control.dampers.exit_pairs`)
      and out of a moving obstacle's path (:func:`~mmqp.control.dampers.crossing_exits`), a
      part out of a squeeze (:func:`~mmqp.control.dampers.squeeze_pairs`), an arm part
      out of a moving obstacle's path (:func:`~mmqp.control.dampers.path_exits`), and the
      base's own share of an arm part's approach within what the base alone can brake
      (:func:`~mmqp.control.dampers.base_braking_pairs`, relaxed as the exits are);
    - the user's extra tasks, constraints and limits, in every tick.

    They are assembled in u by :func:`~mmqp.control.assemble.assemble` for every backend. If
    the primary QP fails: the hold relaxed (null_space), then the exit dampers alone relaxed by
    their own heavily weighted slacks, every braking damper held (``exits_relaxed``), then
    every damper relaxed (``dampers_relaxed``, an exit's slack at :data:`EXIT_SLACK_COST`),
    then a braking stop at the acceleration limits; each is reported.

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
        self.metric = MetricTask(model)
        self.zone1 = VelocityTargetTask(robot.n_arm)
        self.arm_rest = VelocityTargetTask(robot.n_arm)
        self.arm_rest.set_velocity(np.zeros(robot.nu))
        self._arm_mask = np.r_[0.0, 0.0, np.ones(robot.n_arm)]
        self.smooth = VelocityTargetTask(robot.n_arm)
        self.calm = VelocityTargetTask(robot.n_arm)
        self.calm.set_velocity(np.zeros(robot.nu))
        self.singular = VelocityTargetTask(robot.n_arm)
        self.singular.set_velocity(np.zeros(robot.nu))
        self._yaw_mask = np.r_[0.0, 1.0, np.zeros(robot.n_arm)]
        self.nonholonomic = NonholonomicTask(model.nv)
        self.motion = AccelerationLimit.from_params(robot, params)
        self.motion.jerk_time = JERK_TIME
        decel = np.r_[np.ones(3), np.full(robot.n_arm, params.braking_share * params.qddot_max)]
        self.joints = BrakingJointLimit(model, decel)
        self.dampers = ObstacleDamperLimit(model, xi)
        self.user_tasks, self.user_constraints = tuple(tasks), tuple(constraints)
        # The self-collision dampers (on by default) ride with the user's limits: every
        # attempt, the fallbacks' included, keeps them.
        self.self_collision = self_collision_limits(model, params, robot.n_arm, xi)
        self.user_limits = (*self.self_collision, *limits)
        # The terms every tick's primary QP has, in order (the same objects every tick).
        self._limits = (self.motion, self.joints, self.dampers, *self.user_limits)
        self._hard = (self.nonholonomic, *self.user_constraints)
        self._repulsion: list[PointVelocityTask] = []
        self._weights: np.ndarray | None = None
        self._share = math.nan  # the zone-2 share W was last blended for (NaN: none yet)
        self._yaw_cost = ROTATION_COST
        self._scale = np.ones(robot.nu)
        #: The last tick's reverse allowance v_rev in [m/s], before any fallback opened it.
        self.allowance = float(self.motion.u_max[0])
        self._backend_s = 0.0  # the tick's time in the backend's solves so far [s]

    # ----------------------------------------------------------------- the terms
    def _set_metric(self, weights: np.ndarray) -> None:
        """The metric's weights and the preconditioner (set again only when they change)."""
        # (np.array_equal of two (nu,) float arrays, as plain lists)
        if self._weights is None or weights.tolist() != self._weights.tolist():
            self.metric._assign_weights(weights, METRIC_SCALE)
            self.smooth._assign_cost(SMOOTHING_SCALE * np.sqrt(weights))
            self._yaw_cost = ROTATION_COST * min(1.0, yaw_ratio(weights))
            self._scale = weights**PRECONDITIONER
            self._weights = weights

    def _set_common(self, q: np.ndarray, sit: Situation) -> None:
        """The terms every attempt shares: the metric, the previous command, the dampers."""
        robot, params, motion, dt = self.robot, self.params, self.motion, self.dt
        if sit.blend_priority != self._share:  # W depends on the zone-2 share alone
            self._set_metric(blended_weights(sit, params, robot.n_arm))
            self._share = sit.blend_priority
        u_prev, u_max, u_dot_max = sit.u_prev, motion.u_max, motion.u_dot_max
        # The situation's u_prev and a_prev are its own (nu,) float64 arrays, never written
        # in place: the terms keep them as they are.
        motion._assign_previous(u_prev, sit.a_prev)
        for limit in self.self_collision:
            limit._assign_previous(u_prev)
        motion.jerk_on = True
        self.smooth._assign_velocity(u_prev)
        xi, prox, share = self.dampers.xi, sit.proximity, params.braking_share
        bounds = (
            None
            if prox is None
            else damper_bounds(
                prox, sit.velocities, xi, share, u_prev, u_max, dt, u_dot_max, SHARED_BRAKING
            )
        )
        pairs = [] if bounds is None else braking_pairs(sit, bounds)
        exits = base_exits(sit, q, robot, params, u_max, xi, dt, JERK_TIME, CROSSING_EXITS)
        # Both kinds' points in one Jacobian pass (each builder looked up by name: tests swap them).
        found = lateral_exits(sit, q, robot, u_max, xi, dt, paths=PATH_EXITS)
        lateral = squeeze_pairs(sit, q, robot, u_max, xi, dt, found)
        if PATH_EXITS:
            lateral += path_exits(sit, q, robot, u_max, u_dot_max, share, xi, dt, found)
        # The base reverses only as far as an obstacle or the tool's lag asks (continuously).
        x, y, theta = q[:3].tolist()
        self.allowance = reverse_allowance(sit, bounds, xi, u_max, exits, (x, y, theta))
        motion.reverse_max = self.allowance
        base = (
            base_braking_pairs(sit, len(robot.segment_specs), share, motion, dt)  # its box:
            if BASE_BRAKING and prox is not None  # this tick's, the allowance in it
            else []
        )
        self.dampers.set_pairs(pairs + exits + lateral + base)

    def primary(self, q: np.ndarray, sit: Situation) -> list[Attempt]:
        """The tick's QP (with null_space, also the relaxed hold), its terms set for ``sit``."""
        p = self.params
        self._set_common(q, sit)
        limits, hard = self._limits, self._hard
        share = sit.blend_base
        lag = _norm_sq(sit.error)  # the end effector's lag behind its reference
        fade = LAG_SCALE**2 / (LAG_SCALE**2 + lag)
        rep = repulsion(sit, p.v_rep)
        fade *= 1.0 - rep.yaw_rest
        self.calm._assign_cost(self._yaw_mask * (self._yaw_cost * (1.0 - share) * fade))
        costs: tuple[mink.Task, ...] = (
            *self._repulsion_tasks(sit.proximity, rep),
            self.metric,
            self.smooth,
            *((self.calm,) if share < 1.0 else ()),
            *self.user_tasks,
        )
        if share > 0.0:
            self.zone1._assign_velocity(
                zone1_velocity(q, sit, p, self.robot.n_arm, repulsion=False)
            )
            self.zone1._assign_cost(share)
            self.arm_rest._assign_cost(self._arm_mask * (ARM_REST_COST * share / (1.001 - share)))
            costs = (self.zone1, self.arm_rest, *costs)
        if share == 1.0:
            return [Attempt(Status.OK, costs, hard, limits)]
        target = clik_target(sit.xdot_d, p.gains, sit.error, rep.ee)
        self.ee._assign_velocity(target)
        damping = arm_damping(sit.jac_ee)
        if damping > 0.0:
            self.singular._assign_cost(self._arm_mask * damping)
            costs = (*costs, self.singular)
        if p.avoidance == "null_space" and share == 0.0:
            self.ee_relaxed._assign_velocity(target)
            return [
                Attempt(Status.OK, costs, (*hard, self.ee), limits),
                Attempt(Status.HOLD_RELAXED, (self.ee_relaxed, *costs), hard, limits),
            ]
        if p.avoidance == "null_space":
            self.ee._assign_cost(min(HOLD_BLEND_COST, (1.0 - share) / share))
        else:
            self.ee._assign_cost(1.0 - share)
        return [Attempt(Status.OK, (self.ee, *costs), hard, limits)]

    def _repulsion_tasks(self, prox: Proximity | None, rep: Repulsion) -> list[PointVelocityTask]:
        """One task per pair of ``rep`` (:func:`repulsion`, pairs of ``prox``), moving its point
        along the normal at a_v·v_rep."""
        k = rep.pairs.shape[0]
        if not k or prox is None:  # (no pairs without obstacles)
            return []
        while len(self._repulsion) < k:
            self._repulsion.append(PointVelocityTask(self.robot.model, along_direction=True))
        v_rep, m = self.params.v_rep, prox.distance.shape[1]
        body, point, normal = prox.body, prox.point, prox.normal
        pairs = zip(self._repulsion, rep.pairs.tolist(), rep.gains.tolist(), strict=False)
        for task, index, (a_v, a_h) in pairs:
            o, part = divmod(index, m)  # the point and normal: views, not rewritten
            task._assign_point(body.item(part), point[o, part], normal[o, part])
            task._assign_velocity(np.array([a_v * v_rep]))
            task._assign_cost(a_h)
        return self._repulsion[:k]

    # ----------------------------------------------------------------- build and solve
    def assemble(self, q: np.ndarray, attempt: Attempt) -> TickProblem:
        """The QP in u of one attempt (the kinematics at q already computed)."""
        S = self.robot.map_at(q.item(2)).copy()  # the robot reuses its buffer
        return assemble(
            self.configuration,
            S,
            self.dt,
            attempt.tasks,
            attempt.constraints,
            attempt.limits,
            self._scale,
            (self.nonholonomic,),  # its row S(θ) annihilates: computed once, for the residuals
        )

    def build(self, q: np.ndarray, sit: Situation) -> TickProblem:
        """The tick's primary QP in u, without solving it."""
        return self.assemble(q, self.primary(q, sit)[0])

    def solve(self, q: np.ndarray, sit: Situation) -> Solution:
        """The tick's command: the primary QP, else the fallbacks in order, else a braking stop."""
        self._backend_s = 0.0
        solution = self._first(q, self.primary(q, sit), [])
        solution.backend_s = self._backend_s
        return solution

    def solve_fallbacks(self, q: np.ndarray, sit: Situation, reason: str) -> Solution:
        """Only the fallback chain, for another solver whose QP failed with ``reason``: the
        dampers relaxed, then a stop (zero: that solver has no acceleration limits)."""
        self._backend_s = 0.0
        self._set_common(q, sit)
        attempt = Attempt(Status.DAMPERS_RELAXED, (self.metric,), self._hard, self._limits)
        return self._first(q, [], [reason], self.assemble(q, attempt), braking=False)

    def _first(
        self,
        q: np.ndarray,
        attempts: list[Attempt],
        reasons: list[str],
        last: TickProblem | None = None,
        braking: bool = True,
    ) -> Solution:
        """The first attempt that solves, else the last one with its dampers relaxed, else a
        braking stop (or, without ``braking``, for a mode without acceleration limits, zero)."""
        n_dampers = len(self.dampers.pairs)
        for attempt in attempts:
            last = self.assemble(q, attempt)
            u, note = self._solve(last)
            # The retries below move only the acceleration limit's bounds: the same problem
            # with that limit's right-hand side replaced (no new assembly).
            if u is None and self.motion.reverse_max < self.motion.u_max[0]:
                # The reverse allowance is a comfort bound: it never costs a damper its hold.
                reasons.append(f"{attempt.status} QP: {note}; the reverse allowance opened")
                self.motion.reverse_max = float(self.motion.u_max[0])
                last = self._with_motion(last)
                u, note = self._solve(last)
            if u is None and self.motion.jerk_on:
                # A jerk window of one tick: the acceleration may swing by WINDOW_SWING of its
                # limit, no more.
                reasons.append(f"{attempt.status} QP: {note}; the jerk limit widened to one tick")
                self.motion.jerk_time = self.dt / WINDOW_SWING
                last = self._with_motion(last)
                u, note = self._solve(last)
                self.motion.jerk_time = JERK_TIME
            if u is not None:
                return self._solved(last, u, note, attempt.status, reasons, n_dampers)
            reasons.append(f"{attempt.status} QP: {note}")
        if attempts and last is not None:
            # The dampers relaxed within a one-tick jerk window (the slacks absorb the
            # dampers, and the window is never empty): an acceleration never swings from one
            # side's limit to the other's, the slack takes what the window does not allow.
            self.motion.jerk_on, self.motion.jerk_time = True, self.dt / WINDOW_SWING
            last = self._with_motion(last)
            self.motion.jerk_time = JERK_TIME
        rows = np.zeros(0, dtype=int) if last is None else damper_rows(last)
        if last is not None and rows.size:
            solution = self._relaxed_in_order(last, rows, reasons)
            if solution is not None:
                return solution
        if attempts and last is not None:
            # Infeasible within the window even so (a hard limit that is not a damper, e.g. a
            # joint's braking room): the jerk limit released, the acceleration limits kept.
            reasons.append("the jerk limit released")
            self.motion.jerk_on = False
            last = self._with_motion(last)
            u, note = self._solve(last)
            if u is not None:
                return self._solved(last, u, note, attempts[-1].status, reasons, n_dampers)
            reasons.append(f"{attempts[-1].status} QP: {note}")
            solution = self._relaxed_in_order(last, rows, reasons) if rows.size else None
            if solution is not None:
                return solution
        if braking:
            reasons.append("braking at the acceleration limits")
            u = self.motion.brake(self.dt)
        else:
            u = np.zeros(self.robot.nu)
        return Solution(u, Status.FALLBACK_STOP, "; ".join(reasons), Residuals(), n_dampers)

    def _solved(
        self,
        problem: TickProblem,
        u: np.ndarray,
        note: str,
        status: Status,
        reasons: list[str],
        n_dampers: int,
    ) -> Solution:
        """The solution of ``problem`` with its status, the reasons so far and its residuals."""
        if note:
            reasons.append(note)
        return Solution(u, status, "; ".join(reasons), self.residuals(problem, u), n_dampers)

    def _with_motion(self, problem: TickProblem) -> TickProblem:
        """``problem`` with the acceleration limit's bounds as the limit now sets them."""
        h = self.motion.compute_qp_inequalities(self.configuration, self.dt).h
        assert h is not None
        return problem.with_bounds(self.motion, h)

    def _solve(self, problem: TickProblem) -> tuple[np.ndarray | None, str]:
        """The tick's backend on ``problem``; if an iterative one (osqp, proxqp, clarabel)
        finds no solution — it may stop at its iteration limit or tolerances on a feasible
        QP — the exact :data:`RELAXED_BACKEND` checks it before the tick falls back."""
        return self._checked(problem, problem.scale, self.backend not in EXACT_BACKENDS)

    def _checked(
        self, problem: qpsolvers.Problem, scale: np.ndarray | None, check: bool
    ) -> tuple[np.ndarray | None, str]:
        """The tick's backend on ``problem``; with ``check``, a "no solution" is checked by
        :data:`RELAXED_BACKEND` (reported in the note)."""
        start = time.perf_counter()
        x, note = solve(problem, self.backend, scale)
        if x is None and check and self.backend != RELAXED_BACKEND:
            x, second = solve(problem, RELAXED_BACKEND, scale)
            note = (
                f"{self.backend}: {note}; {RELAXED_BACKEND} solved it"
                if x is not None
                else f"{note}; {RELAXED_BACKEND}: {second}"
            )
        self._backend_s += time.perf_counter() - start
        return x, note

    def _relaxed_in_order(
        self, problem: TickProblem, rows: np.ndarray, reasons: list[str]
    ) -> Solution | None:
        """The exit dampers relaxed alone, every other damper held; else every damper relaxed.

        An exit pair (a finite :attr:`~mmqp.tasks.damper_limit.DamperPair.exit_time`: the
        base out of a lane, from under a load, a part out of a squeeze) asks a rate that
        anticipates; a braking damper (and a self-collision row) is what keeps its pair out of
        r_min. When the dampers cannot all hold, the exits give way first, so that an exit the
        limits cannot meet never costs another pair its hold.
        """
        exits = self._exit_rows(problem)
        if exits.size:
            solution = self._relaxed(problem, exits, reasons, Status.EXITS_RELAXED)
            if solution is not None or exits.size == rows.size:
                return solution  # every row an exit: nothing else to relax
        return self._relaxed(problem, rows, reasons, cheap=exits)

    def _exit_rows(self, problem: TickProblem) -> np.ndarray:
        """The rows of G of the tick's exit pairs (one row per pair of :attr:`dampers`)."""
        term = next((t for t in problem.terms if t.term is self.dampers), None)
        if term is None or term.rows is None:
            return np.zeros(0, dtype=int)
        assert term.rows.stop - term.rows.start == len(self.dampers.pairs)
        exits = [k for k, pair in enumerate(self.dampers.pairs) if pair.exit_time < math.inf]
        return term.rows.start + np.asarray(exits, dtype=int)

    def _relaxed(
        self,
        problem: TickProblem,
        rows: np.ndarray,
        reasons: list[str],
        status: Status = Status.DAMPERS_RELAXED,
        cheap: np.ndarray | None = None,
    ) -> Solution | None:
        """The problem with one slack s_i ≥ 0 per damper row of G (``rows``, G_i u − s_i ≤ h_i),
        each costing :data:`SLACK_COST`, those of the rows in ``cheap`` (exits)
        :data:`EXIT_SLACK_COST`; None if even that fails."""
        assert problem.G is not None and problem.h is not None
        n, k = problem.P.shape[0], rows.size
        costs = np.full(k, SLACK_COST)
        if cheap is not None and cheap.size:
            costs[np.isin(rows, cheap)] = EXIT_SLACK_COST
        P = np.zeros((n + k, n + k))
        P[:n, :n] = problem.P
        P[n:, n:] = np.diag(costs**2)
        c = np.concatenate([problem.q, np.zeros(k)])
        m = problem.G.shape[0]
        G = np.zeros((m + k, n + k))
        G[:m, :n] = problem.G
        G[rows, n + np.arange(k)] = -1.0
        G[m + np.arange(k), n + np.arange(k)] = -1.0  # s ≥ 0
        h = np.concatenate([problem.h, np.zeros(k)])
        A = None if problem.A is None else np.hstack([problem.A, np.zeros((problem.A.shape[0], k))])
        relaxed = qpsolvers.Problem(P, c, G, h, A, problem.b)
        scale = np.concatenate([problem.scale, 1.0 / costs])
        # Checked for every backend: daqp was seen to declare these problems infeasible (slacks
        # of order 1 m/s with the metric at 1e-8 in the Hessian) where quadprog solves them.
        x, note = self._checked(relaxed, scale, check=True)
        if x is None:
            reasons.append(f"{status} QP: {note}")
            return None
        u, slack = x[:n], float(np.max(x[n:], initial=0.0))
        reasons += [note] if note else []
        if status is Status.EXITS_RELAXED:
            reasons.append(f"exit dampers relaxed by up to {slack:.3g} m/s, every other held")
        else:
            reasons.append(f"dampers relaxed by up to {slack:.3g} m/s")
        return Solution(
            u,
            status,
            "; ".join(reasons),
            self.residuals(problem, u),
            k,
            max(slack, 0.0),
        )

    def residuals(self, problem: TickProblem, u: np.ndarray) -> Residuals:
        """The command's lateral velocity (the Pfaffian row times S(θ)·u) and QP residuals."""
        rows = self.nonholonomic.compute_jacobian(self.configuration)
        return Residuals(*problem.residuals(u, rows))
