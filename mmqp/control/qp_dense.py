"""The ``qp`` mode's tick QP assembled directly in u = [v, ω, q̇] and solved by daqp (the fast path)."""

from __future__ import annotations

import math
from typing import NamedTuple

import daqp
import numba
import numpy as np

from .._jit import array_in, kernel
from ..geometry.unicycle import wheel_matrix
from ..params import Params
from ..robot import Robot
from ..tasks.damper_limit import DamperPair
from .backends import unit_rows
from .closed_form import zone1_velocity
from .situation import Situation

#: daqp's exit flag for an optimal solution.
_OPTIMAL = 1
#: daqp's sense flag of an equality row.
_EQUALITY = 5
#: daqp's primal feasibility tolerance in the scaled problem (unit rows; its default is 1e-6).
PRIMAL_TOL = 1e-9
_INF = 1e30  # daqp's "no bound"


@kernel(
    numba.types.Tuple((numba.float64[:, :], numba.float64[:]))(
        array_in(2),
        array_in(1),
        numba.boolean,
        array_in(1),
        numba.float64,
        numba.float64,
        array_in(1),
        array_in(1),
    ),
)
def least_squares_objective(
    J: np.ndarray,
    b: np.ndarray,
    use_J: bool,
    row: np.ndarray,
    weight: float,
    value: float,
    D: np.ndarray,
    metric: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover (compiled)
    r"""H and f of :math:`\tfrac12\|J u - b\|^2 + \tfrac12 w^2 (r^T u - c)^2 + \tfrac12 z^T M z`
    in z = u / D, both divided by H's largest diagonal entry (``use_J`` False drops the first
    term; ``metric`` is diag M). Compiled: a microsecond for the nine numpy calls it replaces."""
    n = D.shape[0]
    H = np.zeros((n, n))
    f = np.zeros(n)
    w2 = weight * weight
    for i in range(n):
        ri = row[i] * D[i]
        for j in range(i, n):
            h = w2 * ri * row[j] * D[j]
            if use_J:
                s = 0.0
                for k in range(J.shape[0]):
                    s += J[k, i] * J[k, j]
                h += s * D[i] * D[j]
            H[i, j] = h
            H[j, i] = h
        g = -w2 * value * ri
        if use_J:
            s = 0.0
            for k in range(J.shape[0]):
                s += b[k] * J[k, i]
            g -= s * D[i]
        f[i] = g
        H[i, i] += metric[i]
    largest = 0.0
    for i in range(n):
        largest = max(largest, H[i, i])
    for i in range(n):
        f[i] /= largest
        for j in range(n):
            H[i, j] /= largest
    return H, f


class _Scaling(NamedTuple):
    """The part of the problem fixed by the weights, in the preconditioned variable z, u = D·z."""

    D: np.ndarray  # (n,) W^{-1/8}
    metric: np.ndarray  # (n,) the diagonal of the metric (and zone 1's identity) in z
    hessian: np.ndarray  # (n, n) that diagonal as a matrix
    wheel_rows: np.ndarray  # (2, n) unit rows of the wheel speeds in z
    upper: np.ndarray  # (n + 2,) box (u_max / D) and wheel bounds
    lower: np.ndarray  # (n + 2,) −upper
    sense: np.ndarray  # (n + 2,) zeros: all inequalities
    joint_room: np.ndarray  # (n − 2,) joint_gain / D of the arm variables


class DenseTickQP:
    r"""The primary QP of :class:`~mmqp.control.qp_constrained.ConstrainedQP`, in u, for daqp.

    With :math:`\Delta q = S(\theta)\,u\,dt` the Pfaffian equality :math:`A(q)\Delta q = 0`
    holds identically (:math:`A S = 0`), so the QP over Δq with that equality is the QP over
    u without it: the same minimiser, one variable and one equality fewer. Every term carries
    the same dt² and is divided by it:

    .. math::

        \min_u \tfrac12\|J u - b\|^2 + \tfrac12 a_h^2 (\hat d_0^T J_{0p} u - a_v v_{rep})^2
            + \tfrac12 s^2 \|u\|_W^2

    (s = ``METRIC_SCALE``) subject to the box ``|u| ≤ u_max`` intersected with the joint-position
    room ``0.95·(q_max − q)/dt`` (mink's ``ConfigurationLimit``), the wheel speeds, and one
    damper row :math:`-\hat n^T J_P u \le \xi (d - r_{min})/(r - r_{min}) - \hat n^T v_o` per
    pair. With ``avoidance = "null_space"`` the end-effector rows are equalities (the hold);
    in zone 1 the variables are [v, ω] only (the arm frozen) and the objective is
    ``½‖u − u_zone1‖² + ½ s²‖u‖²_W``. As for the mink-built problem (``backends.scaled``) the
    variable is preconditioned, u = W^{-1/8}·z, the rows have unit norm and the Hessian a unit
    largest diagonal entry.

    :meth:`solve` returns ``(None, reason)`` unless daqp reports an optimum (feasible to
    :data:`PRIMAL_TOL` in the scaled problem, daqp's own test); the caller then builds the same
    problem with mink (the reference formulation) and its fallbacks.

    Args:
        robot: The robot.
        params: Controller parameters.
        xi: Damper speed ξ in [m/s].
        metric_scale: s, the cost of the W metric relative to the tasks.
        joint_gain: Fraction of the remaining joint range one tick may use (mink's 0.95).
    """

    def __init__(
        self,
        robot: Robot,
        params: Params,
        xi: float,
        metric_scale: float,
        joint_gain: float = 0.95,
    ) -> None:
        self.robot, self.params, self.xi = robot, params, float(xi)
        self.metric_sq = float(metric_scale) ** 2
        self.joint_gain = float(joint_gain)
        self.u_max = params.u_max(robot.n_arm)
        self.wheel_inv = np.linalg.inv(
            wheel_matrix(robot.base.wheel_radius, robot.base.wheel_separation)
        )
        self.lower_q, self.upper_q = robot.joint_range[:, 0], robot.joint_range[:, 1]
        self._far: tuple[float, list[tuple[float, float]]] = (float("nan"), [])
        self.settings = {"iter_limit": 1000, "primal_tol": PRIMAL_TOL}
        self._scalings: dict[tuple[bytes, bool], _Scaling] = {}
        self._last: tuple[np.ndarray, bool, _Scaling] | None = None
        self._no_row = np.zeros(robot.nu)  # the repulsion row when a_h = 0 (weight 0)

    def _scaling(self, weights: np.ndarray, zone1: bool) -> _Scaling:
        """The cached :class:`_Scaling` of these weights (zone 1: the [v, ω] block only)."""
        last = self._last
        if last is not None and last[0] is weights and last[1] == zone1:
            return last[2]  # the zone's weights are one cached array: no hashing needed
        key = (weights.tobytes(), zone1)
        if key not in self._scalings:
            n = 2 if zone1 else weights.size
            D = weights[:n] ** -0.125
            diag = self.metric_sq * weights[:n] * D**2 + (D**2 if zone1 else 0.0)
            rows = np.zeros((2, n))
            rows[:, :2] = self.wheel_inv * D[None, :2]
            norms = np.linalg.norm(rows, axis=1)
            upper = np.concatenate([self.u_max[:n] / D, self.params.wheel_speed_max / norms])
            self._scalings[key] = _Scaling(
                D,
                diag,
                np.diag(diag),
                rows / norms[:, None],
                upper,
                -upper,
                np.zeros(upper.size, dtype=np.int32),
                self.joint_gain / D[2:],
            )
        self._last = (weights, zone1, self._scalings[key])
        return self._last[2]

    def solve(
        self, q: np.ndarray, sit: Situation, pairs: list[DamperPair], dt: float
    ) -> tuple[np.ndarray | None, str]:
        """u in [m/s, rad/s, rad/s …] of the tick's primary QP, or ``(None, reason)``."""
        p = self.params
        zone1 = sit.zone == 1
        sc = self._scaling(sit.weights, zone1)
        D = sc.D
        equality: tuple[np.ndarray, np.ndarray] | None = None
        if zone1:
            H = sc.hessian
            f = -D * zone1_velocity(q, sit, p, self.robot.n_arm)[:2]
            factor = 1.0 / float(np.maximum.reduce(sc.metric))
            H, f = H * factor, f * factor
        else:
            b = sit.xdot_d + p.gains * sit.error  # the end-effector target
            if sit.a_e > 0.0:
                b[:3] += sit.a_e * p.v_rep * sit.d_hat_ee
            hold = p.avoidance == "null_space"  # the end-effector rows as equalities
            if hold:
                equality = (sit.jac_ee * D, b)
            if sit.a_h > 0.0:  # the repulsion row, weighted by a_h
                row, value = sit.d_hat @ sit.jac_pr, sit.a_v * p.v_rep
            else:
                row, value = self._no_row, 0.0
            H, f = least_squares_objective(
                sit.jac_ee, b, not hold, row, sit.a_h, value, D, sc.metric
            )
        A, upper, lower, sense = self._constraints(q, sit, pairs, sc, dt, equality)
        try:
            z, _, exitflag, _ = daqp.solve(H, f, A, upper, lower, sense, **self.settings)
        except Exception as exc:  # the loop never raises: report, and let the caller fall back
            return None, f"daqp raised {type(exc).__name__}: {exc}"
        if exitflag != _OPTIMAL:
            return None, f"daqp exit flag {exitflag}"
        u = D * z
        if not math.isfinite(float(u @ u)):  # feasible to PRIMAL_TOL by daqp's own test
            return None, "daqp returned a non-finite point"
        if D.size == self.robot.nu:
            return u, ""
        full = np.zeros(self.robot.nu)  # zone 1: the arm is frozen
        full[: D.size] = u
        return full, ""

    def _constraints(
        self,
        q: np.ndarray,
        sit: Situation,
        pairs: list[DamperPair],
        sc: _Scaling,
        dt: float,
        equality: tuple[np.ndarray, np.ndarray] | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """daqp's (A, bupper, blower, sense) in z: the box first, then wheel, damper, equality rows."""
        n, n_pairs = sc.D.size, len(pairs)
        near_limit = n > 2 and self._near_joint_limit(q, dt)
        if not n_pairs and equality is None and not near_limit:
            return sc.wheel_rows, sc.upper, sc.lower, sc.sense  # daqp copies its inputs
        n_eq = 0 if equality is None else equality[0].shape[0]
        m = 2 + n_pairs + n_eq
        A = np.empty((m, n))
        upper = np.empty(n + m)
        upper[: n + 2] = sc.upper
        lower = -upper
        if near_limit:  # the arm: also the joint-position room of this tick
            room = sc.joint_room / dt
            np.minimum(upper[2:n], room * (self.upper_q - q[3:]), out=upper[2:n])
            np.maximum(lower[2:n], room * (self.lower_q - q[3:]), out=lower[2:n])
        A[:2] = sc.wheel_rows
        if n_pairs:
            rows = np.empty((n_pairs, self.robot.nu))  # n̂ᵀJ_P in u
            for i, pair in enumerate(pairs):
                rows[i] = pair.normal @ self.robot.jacobian_u(q, pair.body_id, pair.point)
            rows = rows[:, :n] * -sc.D
            r_min, span = sit.radii.r_min, sit.radii.r - sit.radii.r_min
            bound = np.array(
                [
                    self.xi * (pair.distance - r_min) / span - pair.normal @ pair.obstacle_velocity
                    for pair in pairs
                ]
            )
            A[2 : 2 + n_pairs], upper[n + 2 : n + 2 + n_pairs] = unit_rows(rows, bound)
            lower[n + 2 : n + 2 + n_pairs] = -_INF
        sense = np.zeros(n + m, dtype=np.int32)
        if equality is not None:
            A[m - n_eq :], upper[n + m - n_eq :] = unit_rows(*equality)
            lower[n + m - n_eq :] = upper[n + m - n_eq :]
            sense[n + m - n_eq :] = _EQUALITY
        return A, upper, lower, sense

    def _near_joint_limit(self, q: np.ndarray, dt: float) -> bool:
        """Whether a joint is close enough to its limit for the room to bind at ``|q̇| ≤ q̇_max``."""
        if self._far[0] != dt:  # inside [lower + m, upper − m], m = q̇_max·dt/gain, it cannot
            margin = self.u_max[2:] * dt / self.joint_gain
            lows, highs = (self.lower_q + margin).tolist(), (self.upper_q - margin).tolist()
            self._far = (dt, list(zip(lows, highs, strict=True)))
        return not all(
            lo <= x <= hi for x, (lo, hi) in zip(q[3:].tolist(), self._far[1], strict=True)
        )
