"""Velocity limits in the paper's coordinates: ``|v|``, ``|ω|``, ``|q̇_i|`` and the wheel speeds ``|ω_l|``, ``|ω_r|``."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import mink
import numba
import numpy as np
import numpy.typing as npt

from .._buffers import ReadOnlyViews, read_only
from .._jit import array_in, kernel
from ..geometry.unicycle import wheel_speed_matrix

if TYPE_CHECKING:
    from ..params import Params
    from ..robot import Robot


class UnicycleVelocityLimit(ReadOnlyViews, mink.Limit):
    r"""Box limits on u = S(q)ᵀΔq/dt and on the drive-wheel speeds, as QP inequalities.

    .. math::

        u_{lo} - u_{0} \le S^T \Delta q / dt \le u_{hi} - u_{0}, \qquad
        |M^{-1} [v, \omega]^T + \omega_{w,0}| \le \omega_{wheel}

    with M the wheel matrix of Eq. (3) and u₀ an offset (the part of the command already
    spent by earlier terms of a sum, zero by default). All bounds carry the dt. Rows: always
    2·(nu + 2), the upper bounds first.

    Args:
        n_arm: Number of arm joints.
        v_max: ``|v|`` limit in [m/s].
        omega_max: ``|ω|`` limit in [rad/s].
        qdot_max: ``|q̇_i|`` limit in [rad/s] (scalar or (n_arm,)).
        wheel_radius: R in [m].
        wheel_separation: D in [m].
        wheel_speed_max: ``|ω_l|``, ``|ω_r|`` limit in [rad/s].
    """

    #: Read-only views and the buffers they show (:class:`~mmqp._buffers.ReadOnlyViews`).
    VIEWS: ClassVar[tuple[tuple[str, str], ...]] = (("_G", "_rows"),)

    def __init__(
        self,
        n_arm: int,
        v_max: float,
        omega_max: float,
        qdot_max: npt.ArrayLike,
        wheel_radius: float,
        wheel_separation: float,
        wheel_speed_max: float,
    ) -> None:
        self.n_arm = n_arm
        self.u_max = np.concatenate(
            [[v_max, omega_max], np.broadcast_to(np.asarray(qdot_max, float), (n_arm,))]
        )
        self.wheel_inv = wheel_speed_matrix(wheel_radius, wheel_separation)
        self.wheel_speed_max = float(wheel_speed_max)
        self.offset = np.zeros(n_arm + 2)
        nu = n_arm + 2
        # [Sᵀ; M⁻¹Sᵀ[:2]] with S at θ = 0; only the (x, y) entries of the v-rows change.
        self._P = np.zeros((nu + 2, nu + 1))
        self._P[1, 2] = 1.0
        self._P[2:nu, 3:] = np.eye(n_arm)
        self._P[nu:, 2] = self.wheel_inv[:, 1]
        self._theta = math.nan
        self._rows = np.zeros((2 * (nu + 2), nu + 1))  # [P; −P], written in place
        self._G = read_only(self._rows)
        self._wheel_v = self.wheel_inv[:, 0].copy()  # the wheels' rates per unit v
        self._h: tuple[float, bytes, np.ndarray] | None = None

    @classmethod
    def from_params(cls, robot: Robot, params: Params) -> UnicycleVelocityLimit:
        """The limits of ``params`` on ``robot``'s base and arm."""
        return cls(*limit_arguments(robot, params))

    def set_offset(self, u_offset: npt.ArrayLike) -> None:
        """Velocity u₀ already commanded, subtracted from the budget."""
        self.offset = np.asarray(u_offset, dtype=float).copy()

    def matrix(self, configuration: mink.Configuration) -> np.ndarray:
        """(nu + 2, nv) map from Δq to [u; ω_l; ω_r]·dt (a copy)."""
        self._update(configuration.data.qpos.item(2))
        return self._P.copy()

    def _update(self, theta: float) -> None:
        """The matrix and the stacked rows [P; −P] at heading θ (recomputed when θ changes)."""
        if theta != self._theta:
            if math.isnan(self._theta):  # the first heading: every row
                np.concatenate([self._P, -self._P], out=self._rows)
            # Only the v-rows' (x, y) entries depend on θ: one compiled call writes them.
            _write_heading(self._P, self._rows, math.cos(theta), math.sin(theta), self._wheel_v)
            self._theta = theta

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        """G·Δq ≤ h for the upper and lower bounds (read-only arrays, reused while θ, dt and the
        offset are unchanged)."""
        self._update(configuration.data.qpos.item(2))
        key = self.offset.tobytes()
        if self._h is None or self._h[0] != dt or self._h[1] != key:
            wheel_offset = self.wheel_inv @ self.offset[:2]
            upper = np.concatenate([self.u_max - self.offset, self.wheel_speed_max - wheel_offset])
            lower = np.concatenate(
                [-self.u_max - self.offset, -self.wheel_speed_max - wheel_offset]
            )
            h = dt * np.concatenate([upper, -lower])
            h.setflags(write=False)
            self._h = (dt, key, h)
        return mink.Constraint(self._G, self._h[2])


def limit_arguments(
    robot: Robot, params: Params
) -> tuple[int, float, float, float, float, float, float]:
    """:class:`UnicycleVelocityLimit`'s arguments for ``params`` on ``robot``."""
    return (
        robot.n_arm,
        params.v_max,
        params.omega_max,
        params.qdot_max,
        robot.base.wheel_radius,
        robot.base.wheel_separation,
        params.wheel_speed_max,
    )


@kernel(
    numba.void(numba.float64[:, :], numba.float64[:, :], numba.float64, numba.float64, array_in(1))
)
def _write_heading(
    P: np.ndarray, rows: np.ndarray, c: float, s: float, wheel_v: np.ndarray
) -> None:  # pragma: no cover (compiled)
    """The θ-dependent entries of :class:`UnicycleVelocityLimit`'s matrix ``P`` (nu + 2, nv)
    and of its rows [P; −P], in place: v's row (cos θ, sin θ) and each wheel's, ``wheel_v``
    (2,) its rate per unit v, times that, in the (x, y) columns."""
    nu = P.shape[0] - 2
    for k in range(3):  # v's row, then the two wheels'
        i = 0 if k == 0 else nu + k - 1
        x, y = (c, s) if k == 0 else (wheel_v[k - 1] * c, wheel_v[k - 1] * s)
        P[i, 0], P[i, 1] = x, y
        rows[i, 0], rows[i, 1] = x, y
        rows[nu + 2 + i, 0], rows[nu + 2 + i, 1] = -x, -y
