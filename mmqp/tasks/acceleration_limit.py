"""Acceleration limits on the command relative to the previous one, as the velocity limits tightened."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import mink
import numba
import numpy as np
import numpy.typing as npt

from .._buffers import read_only
from .._jit import array_in, kernel
from .velocity_limit import UnicycleVelocityLimit, _write_heading, limit_arguments

if TYPE_CHECKING:
    from ..params import Params
    from ..robot import Robot

#: Share of v's deceleration limit at which a reverse motion faster than the allowed one
#: brakes towards it (the allowance may fall at any rate; the command follows at this one).
REVERSE_EASE = 0.25
#: Share of a component's acceleration limit by which its acceleration may differ from the
#: least change the box allows, where the jerk window misses the box (a velocity bound
#: reached faster than the jerk limit eases into it): never across to the other side's limit.
BOX_END_SHARE = 0.1


class AccelerationLimit(UnicycleVelocityLimit):
    r"""The velocity limits tightened to what the acceleration limits allow from the previous command.

    .. math::

        \max(-u_{max},\ u_{prev} - \dot u_{max} dt) \le S^T \Delta q / dt
            \le \min(u_{max},\ u_{prev} + \dot u_{max} dt)

    and the wheel speeds as in :class:`UnicycleVelocityLimit` (the wheels' accelerations
    follow from those of v and ω, Eq. 3). Feasible whenever the previous command was within
    the velocity limits (it is itself a solution). The lower bound of v is also
    −:attr:`reverse_max`; a reverse motion faster than that brakes towards it at
    :data:`REVERSE_EASE` of v's deceleration limit (the bound is allowed to move, the command
    follows it gently). Rows: 2·(nu + 2), as the parent's.

    The other arguments are those of :class:`UnicycleVelocityLimit`.

    Args:
        u_dot_max: (nu,) ``[v̇_max, ω̇_max, q̈_max …]`` in [m/s², rad/s², rad/s² …].
    """

    #: Read-only views and the buffers they show (:class:`~mmqp._buffers.ReadOnlyViews`).
    VIEWS = (*UnicycleVelocityLimit.VIEWS, ("_h_out", "_h_buffer"))

    def __init__(
        self,
        n_arm: int,
        v_max: float,
        omega_max: float,
        qdot_max: npt.ArrayLike,
        wheel_radius: float,
        wheel_separation: float,
        wheel_speed_max: float,
        u_dot_max: npt.ArrayLike,
    ) -> None:
        super().__init__(
            n_arm, v_max, omega_max, qdot_max, wheel_radius, wheel_separation, wheel_speed_max
        )
        self.u_dot_max = np.broadcast_to(np.asarray(u_dot_max, float), (n_arm + 2,)).copy()
        if not (np.all(np.isfinite(self.u_dot_max)) and np.all(self.u_dot_max > 0.0)):
            raise mink.exceptions.LimitDefinitionError(
                f"u_dot_max must be finite and > 0, got {self.u_dot_max}"
            )
        self.previous = np.zeros(n_arm + 2)
        self.previous_acceleration = np.zeros(n_arm + 2)
        #: The most the base may reverse, −v ≤ reverse_max [m/s] (inf: as fast as v_max; 0:
        #: forward only). A reverse motion already faster brakes towards it gently.
        self.reverse_max = np.inf
        #: Time over which an acceleration may go from 0 to its limit [s] (a jerk limit of
        #: u̇_max/jerk_time), applied where it leaves room (0: off).
        self.jerk_time = 0.0
        #: Whether the QP's rows use the jerk limit (a tick that fails with it retries without).
        self.jerk_on = True
        self._h_buffer = np.zeros(2 * (n_arm + 4))  # h, written in place by the kernel
        self._h_out = read_only(self._h_buffer)
        #: The constraint of those views, made once (its arrays are rewritten in place).
        self._constraint: mink.Constraint | None = None

    @classmethod
    def from_params(cls, robot: Robot, params: Params) -> AccelerationLimit:
        """The velocity and acceleration limits of ``params`` on ``robot``."""
        return cls(*limit_arguments(robot, params), params.u_dot_max(robot.n_arm))

    def set_previous(
        self, u_prev: npt.ArrayLike, acceleration: npt.ArrayLike | None = None
    ) -> None:
        """The previous command u_prev (nu,) the accelerations are measured from, and the
        acceleration that led to it (nu,) for the jerk limit (zero if omitted)."""
        nu = self.n_arm + 2
        self.previous = np.asarray(u_prev, dtype=float).reshape(nu)
        self.previous_acceleration = (
            np.zeros(nu) if acceleration is None else np.asarray(acceleration, float).reshape(nu)
        )

    def _assign_previous(self, u_prev: np.ndarray, acceleration: np.ndarray) -> None:
        """:meth:`set_previous` for the controller's own values, taken without its conversions:
        (nu,) float64 arrays the caller does not change afterwards (kept, not copied). Values
        from outside mmqp go through :meth:`set_previous`."""
        self.previous, self.previous_acceleration = u_prev, acceleration

    def brake(self, dt: float) -> np.ndarray:
        """(nu,) the braking command from the previous one (:func:`brake`)."""
        return brake(self.previous, self.u_dot_max, dt)

    def bounds(self, dt: float, jerk: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(nu,) lower and upper bounds of u in [m/s, rad/s …] for the period dt [s].

        With ``jerk`` and a :attr:`jerk_time`, each component's acceleration a also stays within
        j·dt of the previous one (the jerk limit j = u̇_max/jerk_time), and no larger than lets
        it ramp down to 0 before the velocity bound U: a·dt + a²/(2j) ≤ U − u_prev (the same
        towards the lower and the reverse bound), so a velocity reaches its bound without a
        jump of its acceleration. Where the two leave an empty interval (the bound moved
        faster than that), the jerk limit alone holds, and where that is empty too (a velocity
        bound reached faster than the jerk limit eases into it), the end of the box nearest the
        jerk window, as wide as the window but at most :data:`BOX_END_SHARE` of the box's
        acceleration range: the acceleration changes about as little as the box allows,
        never across to the other side's limit. A reverse faster than :attr:`reverse_max`
        eases towards it at :data:`REVERSE_EASE` of v's deceleration limit, its acceleration
        ramping there at the jerk limit, and never past −v_max.
        """
        box = acceleration_box(*self.box_arguments(dt, jerk))  # one (2, nu) array: one boxing
        return box[0], box[1]

    def box_arguments(
        self, dt: float, jerk: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float, float]:
        """:func:`acceleration_box`'s arguments for :meth:`bounds`: the previous command and
        acceleration, the limits, the reverse allowance, the jerk time (0: no jerk limit) and
        dt (for a kernel that needs the box: it computes it without a call of its own)."""
        jerk_time = self.jerk_time if jerk and self.jerk_time > 0.0 else 0.0
        return (
            self.previous,
            self.previous_acceleration,
            self.u_dot_max,
            self.u_max,
            float(self.reverse_max),
            float(jerk_time),
            float(dt),
        )

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        """G·Δq ≤ h: the tightened upper bounds, the wheels, then the lower bounds (read-only
        arrays, rewritten by the next call; the same constraint object every call)."""
        theta = configuration.data.qpos.item(2)  # (a float, without a numpy scalar)
        if math.isnan(self._theta):  # the first heading: every row
            self._update(theta)
        turned = theta != self._theta  # (the rows' heading entries written with h)
        c, s = (math.cos(theta), math.sin(theta)) if turned else (1.0, 0.0)
        _inequalities(
            *self.box_arguments(dt, self.jerk_on),
            self.wheel_speed_max,
            self._P,
            self._rows,
            c,
            s,
            self._wheel_v,
            turned,
            self._h_buffer,
        )
        self._theta = theta
        constraint = self._constraint
        if constraint is None or constraint.h is not self._h_out:  # (a copy makes new views)
            constraint = self._constraint = mink.Constraint(self._G, self._h_out)
        return constraint


def brake(u_prev: np.ndarray, u_dot_max: np.ndarray, dt: float) -> np.ndarray:
    """(nu,) the braking command from ``u_prev``: every component scaled down by the same
    factor, the most the acceleration limits ``u_dot_max`` allow in one period dt [s] (a
    controlled, category-2 stop that keeps the direction of motion)."""
    moving = np.abs(u_prev) > 0.0
    if not moving.any():
        return np.zeros_like(u_prev)
    ratio = float(np.min(u_dot_max[moving] * dt / np.abs(u_prev[moving])))
    return u_prev * max(0.0, 1.0 - ratio)


@kernel(
    numba.float64[:, :](
        array_in(1),
        array_in(1),
        array_in(1),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64,
    )
)
def acceleration_box(
    previous: np.ndarray,
    acceleration: np.ndarray,
    u_dot_max: np.ndarray,
    u_max: np.ndarray,
    reverse_max: float,
    jerk_time: float,
    dt: float,
) -> np.ndarray:  # pragma: no cover
    """:meth:`AccelerationLimit.bounds` per component (``jerk_time`` 0: no jerk limit), (2, nu):
    the lower bounds, then the upper."""
    nu = previous.size
    box = np.empty((2, nu))
    lower, upper = box[0], box[1]
    for i in range(nu):
        u, step = previous[i], u_dot_max[i] * dt
        top, bottom = u_max[i], -u_max[i]
        if i == 0 and reverse_max < u_max[0]:
            ease = -u - REVERSE_EASE * step
            if jerk_time > 0.0:  # the easing never asks v's acceleration to change faster than j
                rise = acceleration[0] + u_dot_max[0] / jerk_time * dt
                ease = max(ease, -(u + rise * dt))
            bottom = -min(max(reverse_max, ease), u_max[0])  # never past the velocity limit
        up = min(top, u + step)
        lo = min(max(bottom, u - step), up)
        if jerk_time <= 0.0:
            lower[i], upper[i] = lo, up
            continue
        j = u_dot_max[i] / jerk_time  # the jerk limit [unit/s³]
        centre, reach = u + acceleration[i] * dt, j * dt * dt
        jerk_up, jerk_lo = min(up, centre + reach), max(lo, centre - reach)
        a_up = j * (math.sqrt(dt * dt + 2.0 * max(top - u, 0.0) / j) - dt)  # ramps down to 0 at U
        a_down = j * (math.sqrt(dt * dt + 2.0 * max(u - bottom, 0.0) / j) - dt)
        tight_up, tight_lo = min(jerk_up, u + a_up * dt), max(jerk_lo, u - a_down * dt)
        # The ramp-down to a bound gives way first (a velocity already too fast to land on its
        # bound smoothly), then the jerk limit (a bound moving faster than it), then the box
        # but for its end nearest the jerk window.
        if tight_lo <= tight_up:
            lower[i], upper[i] = tight_lo, tight_up
        elif jerk_lo <= jerk_up:
            lower[i], upper[i] = jerk_lo, jerk_up
        elif centre + reach < lo:  # the window lies below the box: the box's end nearest it
            lower[i], upper[i] = lo, min(up, lo + min(2.0 * reach, BOX_END_SHARE * step))
        else:  # above it
            lower[i], upper[i] = max(lo, up - min(2.0 * reach, BOX_END_SHARE * step)), up
    return box


@kernel(
    numba.void(
        array_in(1),
        array_in(1),
        array_in(1),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64[:, :],
        numba.float64[:, :],
        numba.float64,
        numba.float64,
        array_in(1),
        numba.boolean,
        numba.float64[::1],
    )
)
def _inequalities(
    previous: np.ndarray,
    acceleration: np.ndarray,
    u_dot_max: np.ndarray,
    u_max: np.ndarray,
    reverse_max: float,
    jerk_time: float,
    dt: float,
    wheel_speed_max: float,
    P: np.ndarray,
    rows: np.ndarray,
    c: float,
    s: float,
    wheel_v: np.ndarray,
    turned: bool,
    h: np.ndarray,
) -> None:  # pragma: no cover (compiled)
    """h of :meth:`AccelerationLimit.compute_qp_inequalities`, written into ``h``
    (2·(nu + 2),): dt·[upper, wheels, −lower, wheels];
    with ``turned``, the heading (cos θ, sin θ) = (c, s) first written into its matrix ``P`` and
    rows (:func:`~mmqp.tasks.velocity_limit._write_heading`)."""
    if turned:
        _write_heading(P, rows, c, s, wheel_v)
    box = acceleration_box(previous, acceleration, u_dot_max, u_max, reverse_max, jerk_time, dt)
    lower, upper = box[0], box[1]
    nu = previous.size
    for i in range(nu):
        h[i] = dt * upper[i]
        h[nu + 2 + i] = -dt * lower[i]
    for i in range(2):
        h[nu + i] = dt * wheel_speed_max
        h[2 * nu + 2 + i] = dt * wheel_speed_max
