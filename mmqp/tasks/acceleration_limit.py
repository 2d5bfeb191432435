"""Acceleration limits on the command relative to the previous one, as the velocity limits tightened."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mink
import numpy as np
import numpy.typing as npt

from .velocity_limit import UnicycleVelocityLimit, limit_arguments

if TYPE_CHECKING:
    from ..params import Params
    from ..robot import Robot


class AccelerationLimit(UnicycleVelocityLimit):
    r"""The velocity limits tightened to what the acceleration limits allow from the previous command.

    .. math::

        \max(-u_{max},\ u_{prev} - \dot u_{max} dt) \le S^T \Delta q / dt
            \le \min(u_{max},\ u_{prev} + \dot u_{max} dt)

    and the wheel speeds as in :class:`UnicycleVelocityLimit` (the wheels' accelerations
    follow from those of v and ω, Eq. 3). Feasible whenever the previous command was within
    the velocity limits (it is itself a solution). With :attr:`forward_only` the lower bound of
    v is also 0, or as close to it as the previous command allows. Rows: 2·(nu + 2), as the
    parent's.

    The other arguments are those of :class:`UnicycleVelocityLimit`.

    Args:
        u_dot_max: (nu,) ``[v̇_max, ω̇_max, q̈_max …]`` in [m/s², rad/s², rad/s² …].
    """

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
        #: Whether v may not become negative (a reverse motion already under way brakes to 0).
        self.forward_only = False
        #: Time over which an acceleration may go from 0 to its limit [s] (a jerk limit of
        #: u̇_max/jerk_time), applied where it leaves room (0: off).
        self.jerk_time = 0.0
        #: Whether the QP's rows use the jerk limit (a tick that fails with it retries without).
        self.jerk_on = True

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

    def brake(self, dt: float) -> np.ndarray:
        """(nu,) the braking command from the previous one (:func:`brake`)."""
        return brake(self.previous, self.u_dot_max, dt)

    def bounds(self, dt: float, jerk: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(nu,) lower and upper bounds of u in [m/s, rad/s …] for the period dt [s].

        With ``jerk`` and a :attr:`jerk_time`, each component's acceleration also stays within
        u̇_max·dt/jerk_time of the previous one, where that leaves a non-empty interval (near a
        velocity bound or the forward-only bound it does not: there the plain box holds).
        """
        step = self.u_dot_max * dt
        upper = np.minimum(self.u_max, self.previous + step)
        lower = np.maximum(-self.u_max, self.previous - step)
        if self.forward_only:
            lower[0] = min(max(lower[0], 0.0), upper[0])
        upper = np.maximum(upper, lower)
        if jerk and self.jerk_time > 0.0:
            centre = self.previous + self.previous_acceleration * dt
            reach = step * (dt / self.jerk_time)
            tight_lower = np.maximum(lower, centre - reach)
            tight_upper = np.minimum(upper, centre + reach)
            room = tight_lower <= tight_upper
            lower = np.where(room, tight_lower, lower)
            upper = np.where(room, tight_upper, upper)
        return lower, upper

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        """G·Δq ≤ h: the tightened upper bounds, the wheels, then the lower bounds."""
        self._update(float(configuration.data.qpos[2]))
        lower, upper = self.bounds(dt, self.jerk_on)
        wheel = np.full(2, self.wheel_speed_max)
        h = dt * np.concatenate([upper, wheel, -lower, wheel])
        return mink.Constraint(G=self._G, h=h)


def brake(u_prev: np.ndarray, u_dot_max: np.ndarray, dt: float) -> np.ndarray:
    """(nu,) the braking command from ``u_prev``: every component scaled down by the same
    factor, the most the acceleration limits ``u_dot_max`` allow in one period dt [s] (a
    controlled, category-2 stop that keeps the direction of motion)."""
    moving = np.abs(u_prev) > 0.0
    if not moving.any():
        return np.zeros_like(u_prev)
    ratio = float(np.min(u_dot_max[moving] * dt / np.abs(u_prev[moving])))
    return u_prev * max(0.0, 1.0 - ratio)
