"""The real-time controller: one call per control tick, returning the velocity command."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import mink
import numba
import numpy as np
import numpy.typing as npt

from ._jit import array_in, kernel
from .control.assemble import TickProblem
from .control.backends import check_backend
from .control.proximity import pair_constants, release_fall
from .control.situation import Reference, Situation, observe
from .control.solution import NO_RESIDUALS, Residuals, Solution, Status
from .control.solvers import SOLVERS, QPSolver, make_solver
from .environment.scene import Scene
from .environment.surroundings import Surroundings, check_cloud, check_radius, rekey
from .errors import (
    InvalidInputError,
    as_finite,
    as_points,
    as_vector,
    check_positive,
    unknown_name,
)
from .geometry.rotations import pose_to_vector
from .geometry.unicycle import wheel_speed_matrix
from .params import Params
from .robot import Robot
from .scenario import Scenario
from .tasks.acceleration_limit import brake

#: Relative overshoot of a limit accepted as solver round-off (then clipped to the limit);
#: iterative backends (proxqp at 1e-9) were seen 3e-8 over. Anything larger stops the robot.
LIMIT_RTOL = 1e-6
#: How far a joint may be beyond its range in a ``qp`` tick's q before it is refused [rad].
JOINT_TOLERANCE = 1e-9
#: An excess over an acceleration bound this small [m/s, rad/s] is the rounding of u_prev ± a·dt
#: itself (ulps of u), neither clipped nor reported.
_ROUNDING = 1e-12


@dataclass(frozen=True)
class Command:
    """The output of one tick.

    Attributes:
        u: (nu,) ``[v, ω, q̇_1 … q̇_n]`` in [m/s, rad/s, rad/s …].
        v: Base forward speed in [m/s].
        omega: Base yaw rate in [rad/s].
        qdot: (n,) arm joint speeds in [rad/s].
        wheel_speeds: ``[ω_l, ω_r]`` in [rad/s].
        status: The outcome (:class:`~mmqp.control.solution.Status`, str-valued).
        reason: Why a fallback, retry, refinement or guard clip happened; empty otherwise.
        residuals: The command's lateral velocity [m/s] and QP residuals.
        info: ``situation`` (the tick's :class:`Situation`), ``n_dampers`` (active
            dampers, qp mode) and ``damper_slack`` (largest damper relaxation in [m/s]).
    """

    u: np.ndarray
    v: float
    omega: float
    qdot: np.ndarray
    wheel_speeds: np.ndarray
    status: Status
    reason: str = ""
    residuals: Residuals = NO_RESIDUALS
    info: dict[str, Any] = field(default_factory=dict)


class Stages(NamedTuple):
    """Wall time of each stage of the last tick in [s] (:attr:`Controller.stages`).

    Attributes:
        observe: The state validated, the kinematics, the :class:`Situation` (references,
            zones, every pair's distances, rows and radii).
        terms: The solver's own work besides its QP solves: the QP's terms set and assembled
            (and the fallbacks built), or the closed form's law.
        backend: The QP solves in the backend (0 for the closed form).
        guard: The limit checks of the command.
    """

    observe: float = 0.0
    terms: float = 0.0
    backend: float = 0.0
    guard: float = 0.0


class ControllerState(NamedTuple):
    """What a :class:`Controller` carries from one tick to the next (:attr:`Controller.state`).

    Attributes:
        u: (nu,) the previous command.
        acceleration: (nu,) the acceleration that led to it.
        radii: ``(t, pairs' r_min (n, m), the end effector's r_min (n,))`` of the previous
            tick, or None.
        obstacles: ``(t, (n, 3) positions)`` of the previous tick (for the velocity estimate),
            or None.
        keys: (n + k,) the identity of each row of ``radii`` (the given obstacles, then the
            surroundings' points), or None.
    """

    u: np.ndarray
    acceleration: np.ndarray
    radii: tuple[float, np.ndarray, np.ndarray] | None
    obstacles: tuple[float, np.ndarray] | None
    keys: np.ndarray | None = None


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
        solver: ``"closed_form"``, ``"qp_equivalent"`` or ``"qp"`` (:data:`SOLVERS`).
        backend: qpsolvers backend of the QP solvers (see :func:`mmqp.available_backends`).
        dt: Control period in [s] (the QP's displacement Δq = q̇·dt).
        tasks: Extra mink tasks (costs) for every ``qp`` tick, e.g. ``mink.PostureTask``.
        constraints: Extra mink tasks held as equalities in every ``qp`` tick.
        limits: Extra mink limits for every ``qp`` tick, e.g. ``mink.CollisionAvoidanceLimit``.
        scene: Static scene geometry (:class:`~mmqp.environment.Scene`, an MJCF file's geoms)
            the robot avoids besides the obstacles given to :meth:`step`.
        voxel: Edge in [m] of the cubes a :meth:`step`'s point cloud is downsampled to (none
            if omitted).

    Raises:
        InvalidInputError: extra tasks, constraints or limits for a mode other than ``qp``.
    """

    def __init__(
        self,
        robot: Robot,
        params: Params | None = None,
        reference: Reference | None = None,
        solver: str = "closed_form",
        backend: str = "daqp",
        dt: float = 0.002,
        tasks: Sequence[mink.Task] = (),
        constraints: Sequence[mink.Task] = (),
        limits: Sequence[mink.Limit] = (),
        scene: Scene | None = None,
        voxel: float | None = None,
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
        self._u_prev = np.zeros(robot.nu)
        self._a_prev = np.zeros(robot.nu)
        self._radii: tuple[float, np.ndarray, np.ndarray] | None = None  # t, pairs', ee's r_min
        self._keys: np.ndarray | None = None  # the identity of each row of _radii
        self._observed_keys = np.zeros(0, dtype=np.int64)  # the last observed tick's
        self.surroundings = Surroundings(robot, self.params, scene, voxel)
        self._pair_constants = pair_constants(robot, self.params)  # the pairs' kernel's
        #: Where the last tick's time went (:class:`Stages`, zero before the first tick).
        self.stages = Stages()
        self._solver = make_solver(
            solver, robot, self.params, self.backend, self.dt, tasks, constraints, limits
        )
        u_max = self.params.u_max(robot.n_arm)
        # The guard's limits in one array (one kernel argument): u_max, u_max with the
        # round-off tolerance, and the largest Δu a tick.
        self._limits = np.stack(
            [u_max, u_max * (1.0 + LIMIT_RTOL), self.params.u_dot_max(robot.n_arm) * self.dt]
        )
        self._u_max, self._u_step = self._limits[0], self._limits[2]
        self._wheel_limit_tol = (  # the paper's law has no wheel limit
            self.params.wheel_speed_max * (1.0 + LIMIT_RTOL)
            if solver != "closed_form"
            else math.inf
        )
        base = robot.base  # Robot.wheel_speeds' matrix, the inverse of Eq. (3)
        self._wheel_inv = wheel_speed_matrix(base.wheel_radius, base.wheel_separation)
        lower, upper = robot.joint_range.T
        self._joint_lower, self._joint_upper = lower - JOINT_TOLERANCE, upper + JOINT_TOLERANCE
        self._qp = isinstance(self._solver, QPSolver)  # acceleration and joint limits

    @classmethod
    def from_scenario(
        cls,
        scenario: Scenario,
        robot: Robot | None = None,
        solver: str = "closed_form",
        backend: str = "daqp",
        tasks: Sequence[mink.Task] = (),
        constraints: Sequence[mink.Task] = (),
        limits: Sequence[mink.Limit] = (),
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
        return cls(
            robot,
            scenario.params,
            reference,
            solver,
            backend,
            scenario.dt,
            tasks,
            constraints,
            limits,
            None if scenario.environment is None else Scene(scenario.environment),
            scenario.voxel,
        )

    def _obstacle_velocity(self, t: float, obstacles: np.ndarray) -> np.ndarray:
        """Finite-difference estimate from the previous call when no velocity is given."""
        velocity = np.zeros_like(obstacles)
        if self._previous is not None:
            t_prev, prev = self._previous
            if prev.shape == obstacles.shape and t > t_prev:
                velocity = (obstacles - prev) / (t - t_prev)
        return velocity

    def _observe(
        self,
        q: npt.ArrayLike,
        t: float,
        obstacles_xyz: npt.ArrayLike,
        obstacles_velocity: npt.ArrayLike | None,
        points: npt.ArrayLike | None = None,
        obstacles_radius: npt.ArrayLike | None = None,
        points_velocity: npt.ArrayLike | None = None,
    ) -> tuple[np.ndarray, Situation, float, np.ndarray]:
        """Validated q, the tick's situation, t and the given obstacles (the kinematics
        computed); the keys of the tick's obstacle rows are left in ``_observed_keys``."""
        q = self.robot.update(q)  # validated, and the kinematics computed once for the tick
        t = as_finite(t, "t")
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
        radius = (
            None if obstacles_radius is None else check_radius(obstacles_radius, len(obstacles))
        )
        cloud, cloud_v = (None, None) if points is None else check_cloud(points, points_velocity)
        tick = self.surroundings.reduce(q, obstacles, velocity, radius, cloud, cloud_v)
        reference = self.reference or self._hold(q)
        floor, fall = None, 0.0
        if self._radii is not None:
            t_prev, pairs, ee = self._radii
            # each floor as released() makes it, the fall subtracted in the pairs' kernel
            fall = release_fall(t - t_prev, self.params)
            floor = (pairs, ee)
            if tick.keys is not self._keys:  # (the same keys' array: the same rows)
                floor = rekey(floor, self._keys, tick.keys)
        sit = observe(
            self.robot,
            self.params,
            reference,
            q,
            t,
            tick.xyz,
            tick.velocity,
            self._u_prev,
            floor,
            self._a_prev,
            tick.radius,
            not self._qp,  # the closed forms read the critical pair every tick
            self._pair_constants,
            fall,
        )
        self._observed_keys = tick.keys
        return q, sit, t, obstacles

    @property
    def state(self) -> ControllerState:
        """What the next tick depends on besides its arguments (copies): replay a tick with
        :meth:`restore`."""
        return ControllerState(
            self._u_prev.copy(), self._a_prev.copy(), self._radii, self._previous, self._keys
        )

    def restore(self, state: ControllerState) -> None:
        """Carry on from a :attr:`state` taken earlier (of this controller or one like it)."""
        self._u_prev, self._a_prev = state.u.copy(), state.acceleration.copy()
        self._radii, self._previous, self._keys = state.radii, state.obstacles, state.keys

    def reset(self, u: npt.ArrayLike | None = None) -> None:
        """Forget the previous tick: the previous command becomes ``u`` (nu,) in
        [m/s, rad/s, rad/s …] (rest if omitted), and obstacle velocities are estimated afresh.

        The ``qp`` mode's acceleration limits are measured from this command; a new
        controller starts from rest.

        Raises:
            InvalidInputError: ``u`` of the wrong size, not finite, or above the velocity limits.
        """
        self._previous = self._radii = self._keys = None
        self._a_prev = np.zeros(self.robot.nu)
        if u is None:
            self._u_prev = np.zeros(self.robot.nu)
            return
        u = as_vector(u, self.robot.nu, "u")
        if np.any(np.abs(u) > self._u_max):
            raise InvalidInputError(
                f"u = {u.tolist()} exceeds the velocity limits {self._u_max.tolist()}"
            )
        self._u_prev = u

    def _check_joints(self, q: np.ndarray) -> None:
        """The ``qp`` mode keeps every joint in its range; a q outside it is the caller's error."""
        i = _first_outside(q, self._joint_lower, self._joint_upper)  # widened by JOINT_TOLERANCE
        if i < 0:
            return  # (q is finite, and has n_arm joints after the base: validated)
        low, high = self.robot.joint_range[i].tolist()
        raise InvalidInputError(
            f"q[{3 + i}] (arm joint {i + 1}) = {q.item(3 + i):.6g} rad is outside its range "
            f"[{low:.6g}, {high:.6g}] rad; the qp mode starts inside the joint limits"
        )

    def _hold(self, q: np.ndarray) -> Reference:
        """The reference that holds the end-effector pose and the base pose of q."""
        x0 = pose_to_vector(self.robot.ee_pose(q))
        return Reference(x0, x0, q[:3].copy(), q[:3].copy(), 1.0)

    def step(
        self,
        q: npt.ArrayLike,
        t: float,
        obstacles_xyz: npt.ArrayLike,
        obstacles_velocity: npt.ArrayLike | None = None,
        points: npt.ArrayLike | None = None,
        obstacles_radius: npt.ArrayLike | None = None,
        points_velocity: npt.ArrayLike | None = None,
    ) -> Command:
        """One control tick.

        Args:
            q: (nq,) configuration ``[x, y, θ, q_1 … q_n]`` in [m, rad].
            t: Time in [s] since the start of the reference.
            obstacles_xyz: (n, 3) obstacle centres in [m] (n may be 0).
            obstacles_velocity: (n, 3) obstacle velocities in [m/s]; estimated by finite
                differences of successive calls if omitted.
            points: (p, 3) a point cloud in [m] (e.g. a depth camera's, in the world frame):
                each robot part's nearest point within the influence distance joins the
                tick's obstacles (:class:`~mmqp.environment.Surroundings`).
            obstacles_radius: (n,) radius of each obstacle in [m] (a sphere: distances to its
                surface), or one radius for all; points (0) if omitted.
            points_velocity: (3,) the cloud's velocity in [m/s]; at rest if omitted.

        Raises:
            InvalidInputError: inputs of the wrong shape, not finite, or negative radii.
        """
        if self.reference is None:  # hold the end-effector pose of the first tick
            self.reference = self._hold(self.robot.update(q))
        start = time.perf_counter()
        q, sit, t, obstacles = self._observe(
            q, t, obstacles_xyz, obstacles_velocity, points, obstacles_radius, points_velocity
        )
        if self._qp:
            self._check_joints(q)
        self._previous = (t, obstacles.copy())
        observed = time.perf_counter()
        solution = self._solver.solve(q, sit)
        solved = time.perf_counter()
        command, acceleration = self._guard(solution, sit)
        self.stages = Stages(
            observed - start,
            solved - observed - solution.backend_s,
            solution.backend_s,
            time.perf_counter() - solved,
        )
        self._u_prev, self._a_prev = command.u, acceleration
        if sit.proximity is not None:
            self._radii = (t, sit.proximity.r_min, sit.ee_radii[:, 0])
            self._keys = self._observed_keys
        return command

    def build_problem(
        self,
        q: npt.ArrayLike,
        t: float,
        obstacles_xyz: npt.ArrayLike,
        obstacles_velocity: npt.ArrayLike | None = None,
        points: npt.ArrayLike | None = None,
        obstacles_radius: npt.ArrayLike | None = None,
        points_velocity: npt.ArrayLike | None = None,
    ) -> TickProblem:
        """The ``qp`` tick's primary QP in u, without solving it (nor changing the controller).

        The returned :class:`~mmqp.control.assemble.TickProblem` is a ``qpsolvers.Problem``;
        its ``terms`` name the mink tasks and limits that built it and their rows. Arguments
        as :meth:`step`.

        Raises:
            InvalidInputError: if the controller's mode is not ``qp``.
        """
        if not isinstance(self._solver, QPSolver):
            raise InvalidInputError(
                f"build_problem needs solver='qp' (one QP a tick); this controller's is "
                f"{self.solver!r}"
            )
        q, sit, *_ = self._observe(
            q, t, obstacles_xyz, obstacles_velocity, points, obstacles_radius, points_velocity
        )
        return self._solver.build(q, sit)

    def _guard(self, solution: Solution, sit: Situation) -> tuple[Command, np.ndarray]:
        """Never NaN, never above the limits: round-off is clipped and reported, anything else
        stops. The command, and the acceleration (nu,) from the previous command to it."""
        u, status, reason = np.asarray(solution.u, float), solution.status, solution.reason
        # written by the kernel (cheaper than arrays it returns): u clipped, the acceleration,
        # the wheel speeds
        nu = u.shape[0]
        out = np.empty(2 * nu + 2)
        ok, excess, over, v, omega = _check_limits(  # acceleration limits: the qp mode's only
            u,
            self._u_prev,
            self._limits,
            self._qp,
            self._wheel_inv,
            self._wheel_limit_tol,
            self.dt,
            out,
        )
        if not ok:
            command = self._stop(solution, sit)
            return command, (command.u - self._u_prev) / self.dt
        if excess > 0.0:  # round-off above a limit
            note = f"guard: clipped round-off of {excess:.1e} above a velocity limit"
            reason = f"{reason}; {note}" if reason else note
        if over > _ROUNDING:
            note = f"guard: clipped round-off of {over:.1e} above an acceleration limit"
            reason = f"{reason}; {note}" if reason else note
        if excess > 0.0 or over > _ROUNDING:
            u = out[:nu]
        acceleration, wheels = out[nu : 2 * nu], out[2 * nu :]
        info = {
            "situation": sit,
            "n_dampers": solution.n_dampers,
            "damper_slack": solution.damper_slack,
        }
        # Every field filled by one __dict__ update, not by the frozen __init__'s nine
        # object.__setattr__ calls: 0.8 µs a tick cheaper, the same Command (equal, repr,
        # pickle, still frozen: tests/test_tick_glue.py).
        command = object.__new__(Command)
        command.__dict__.update(
            u=u,
            v=v,
            omega=omega,
            qdot=u[2:].copy(),
            wheel_speeds=wheels,
            status=status,
            reason=reason,
            residuals=solution.residuals,
            info=info,
        )
        return command, acceleration

    def _stop(self, solution: Solution, sit: Situation) -> Command:
        """A stop: braking from the previous command at the acceleration limits (qp mode), or
        zero (the other modes have no acceleration limits)."""
        note = f"{solution.status} command {solution.u} is not finite or exceeds the limits"
        if self._qp:
            u = brake(self._u_prev, self._u_step / self.dt, self.dt)
            note += "; braking at the acceleration limits"
        else:
            u = np.zeros(self.robot.nu)
        return Command(
            u=u,
            v=float(u[0]),
            omega=float(u[1]),
            qdot=u[2:].copy(),
            wheel_speeds=self.robot.wheel_speeds(float(u[0]), float(u[1])),
            status=Status.FALLBACK_STOP,
            reason=f"{solution.reason}; {note}" if solution.reason else note,
            residuals=NO_RESIDUALS,
            info={
                "situation": sit,
                "n_dampers": solution.n_dampers,
                "damper_slack": solution.damper_slack,
            },
        )


def initial_configuration(robot: Robot, scenario: Scenario) -> np.ndarray:
    """q at t = 0: the base at its start pose, the arm at ``[start] arm_q`` if the scenario gives
    it, else by inverse kinematics for the start pose."""
    from .geometry.rotations import vector_to_pose

    if scenario.arm_q is not None:
        return np.concatenate([scenario.base_start, scenario.arm_q])

    seed = robot.home.copy()
    seed[:3] = scenario.base_start
    return robot.inverse_kinematics(vector_to_pose(scenario.ee_start), seed)


@kernel(
    numba.types.Tuple((numba.boolean, *(numba.float64,) * 4))(
        array_in(1),
        array_in(1),
        array_in(2),
        numba.boolean,
        array_in(2),
        numba.float64,
        numba.float64,
        numba.float64[::1],
    )
)
def _check_limits(
    u: np.ndarray,
    u_prev: np.ndarray,
    limits: np.ndarray,
    accelerations: bool,
    wheel_inv: np.ndarray,
    wheel_tol: float,
    dt: float,
    out: np.ndarray,
) -> tuple[bool, float, float, float, float]:  # pragma: no cover (compiled)
    """The guard's check of a command u (nu,): whether it may be sent (finite, within the
    velocity limits u_max (``limits[0]``) to the tolerance ``limits[1]``, with
    ``accelerations`` within one tick's change u_step (``limits[2]``) of ``u_prev`` to
    :data:`LIMIT_RTOL` of that window, and its wheel speeds ``wheel_inv`` (2, 2) · [v, ω]
    within ``wheel_tol`` [rad/s]), the round-off above a velocity limit and above an
    acceleration limit (≤ 0: none), and the command's v and ω (those of u with its round-off
    clipped where the guard clips it). Written into ``out`` (2·nu + 2,): u with the round-off
    clipped, then (only where it may be sent) the command's acceleration
    (command − ``u_prev``)/``dt``, then its wheel speeds [ω_l, ω_r]."""
    nu = u.shape[0]
    u_max, u_max_tol, u_step = limits[0], limits[1], limits[2]
    clipped, acceleration, wheels = out[:nu], out[nu : 2 * nu], out[2 * nu :]
    excess = 0.0
    for i in range(nu):
        if not abs(u[i]) <= u_max_tol[i]:  # also NaN
            return False, 0.0, 0.0, 0.0, 0.0
        excess = max(excess, abs(u[i]) - u_max[i])
        clipped[i] = min(max(u[i], -u_max[i]), u_max[i])
    over = -np.inf
    if accelerations:
        slack = np.inf
        for i in range(nu):
            lower = max(-u_max[i], u_prev[i] - u_step[i])
            upper = min(u_max[i], u_prev[i] + u_step[i])
            slack = min(slack, (upper - lower) * LIMIT_RTOL + 1e-12)
            over = max(over, clipped[i] - upper, lower - clipped[i])
        if over > slack:
            return False, excess, over, 0.0, 0.0
        if over > _ROUNDING:
            for i in range(nu):
                lower = max(-u_max[i], u_prev[i] - u_step[i])
                upper = min(u_max[i], u_prev[i] + u_step[i])
                clipped[i] = min(max(clipped[i], lower), upper)
    else:
        over = 0.0
    sent = clipped if excess > 0.0 or over > _ROUNDING else u  # the guard's command
    v, omega = sent[0], sent[1]
    wheels[0] = wheel_inv[0, 0] * v + wheel_inv[0, 1] * omega
    wheels[1] = wheel_inv[1, 0] * v + wheel_inv[1, 1] * omega
    left, right = abs(wheels[0]), abs(wheels[1])
    if not (left if left >= right else right) <= wheel_tol:  # (Python's max of the two)
        return False, excess, over, v, omega
    for i in range(nu):
        acceleration[i] = (sent[i] - u_prev[i]) / dt
    return True, excess, over, v, omega


@kernel(numba.int64(array_in(1), array_in(1), array_in(1)))
def _first_outside(
    q: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> int:  # pragma: no cover (compiled)
    """The first arm joint i of q (nq,) (q[3 + i]) outside [``lower[i]``, ``upper[i]``] [rad],
    −1 if none."""
    for i in range(lower.shape[0]):
        if not lower[i] <= q[3 + i] <= upper[i]:
            return i
    return -1
