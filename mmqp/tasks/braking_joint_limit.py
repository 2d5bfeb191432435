"""Joint-position limits a joint moving at speed can still brake for (the room and √(2·a·room))."""

from __future__ import annotations

import math

import mink
import mujoco
import numba
import numpy as np
import numpy.typing as npt

from .._buffers import ReadOnlyViews, read_only
from .._jit import array_in, kernel
from .joint_room_limit import JointRoomLimit


class BrakingJointLimit(ReadOnlyViews, JointRoomLimit):
    r"""Joint-position limits a joint can still brake for: :class:`JointRoomLimit` and

    .. math::

        |\dot q_i| \le \sqrt{2\,a\,\rho_i}

    towards a limit at the room ρ_i = q_max − q (or q − q_min), with a the deceleration it
    plans with: a joint moving towards its limit starts slowing in time for an acceleration
    limit (the room alone allows full speed until one tick before the limit). Rows as the
    parent's.

    Args:
        model: MuJoCo model (1-DoF joints).
        deceleration: a in [rad/s²] (or [m/s²]) per dof (nv,) or a scalar.
        gain: As :class:`JointRoomLimit`.
    """

    #: Read-only views and the buffers they show (:class:`~mmqp._buffers.ReadOnlyViews`).
    VIEWS = (("_h", "_h_buffer"),)

    def __init__(
        self, model: mujoco.MjModel, deceleration: npt.ArrayLike, gain: float = 0.95
    ) -> None:
        super().__init__(model, gain=gain)
        decel = np.broadcast_to(np.asarray(deceleration, float), (model.nv,))
        if not np.all(decel > 0.0):
            raise mink.exceptions.LimitDefinitionError(
                f"deceleration must be > 0, got {deceleration!r}"
            )
        self.deceleration = decel[self.indices] if self.projection_matrix is not None else decel
        if self.projection_matrix is not None:  # the limited joints' bounds, as the rows take them
            # (4, k), one kernel argument: g·q_max, g·q_min, q_max, q_min.
            self._bounds = np.stack(
                [self._g_upper, self._g_lower, self.upper[self.indices], self.lower[self.indices]]
            )
            self._h_buffer = np.empty(2 * self.indices.size)  # h, written in place
            self._h = read_only(self._h_buffer)
        #: The constraint of G and that view, made once (h is rewritten in place).
        self._constraint: mink.Constraint | None = None

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        """The room, each bound also capped at dt·√(2·a·room) (without an offset: read-only
        arrays, h rewritten by the next call; the same constraint object every call)."""
        if self.projection_matrix is not None and not self._spent:
            q = configuration.data.qpos[self._rows]
            _capped_room(
                q,
                self._bounds,
                self.gain,
                self.deceleration,
                float(dt),
                self._h_buffer,
            )
            constraint = self._constraint
            if constraint is None or constraint.h is not self._h:  # (a copy makes new views)
                constraint = self._constraint = mink.Constraint(self._G, self._h)
            return constraint
        constraint = super().compute_qp_inequalities(configuration, dt)
        if constraint.h is None:
            return constraint
        q = configuration.data.qpos[self.indices]
        room = np.concatenate([self.upper[self.indices] - q, q - self.lower[self.indices]])
        decel = np.concatenate([self.deceleration, self.deceleration])
        brake = dt * np.sqrt(2.0 * decel * np.maximum(room, 0.0))
        return mink.Constraint(G=constraint.G, h=np.minimum(constraint.h, brake))


@kernel(
    numba.void(
        array_in(1),
        array_in(2),
        numba.float64,
        array_in(1),
        numba.float64,
        numba.float64[::1],
    )
)
def _capped_room(
    q: np.ndarray,
    bounds: np.ndarray,
    gain: float,
    deceleration: np.ndarray,
    dt: float,
    h: np.ndarray,
) -> None:  # pragma: no cover (compiled)
    """h without an offset, written into ``h`` (2k,): [g·q_max − g·q; g·q − g·q_min]
    (``bounds`` (4, k): g·q_max, g·q_min, q_max, q_min), each capped at dt·√(2·a·room) with
    room = q_max − q or q − q_min."""
    k = q.size
    for i in range(k):
        up = bounds[0, i] - gain * q[i]
        down = gain * q[i] - bounds[1, i]
        room_up = max(bounds[2, i] - q[i], 0.0)
        room_down = max(q[i] - bounds[3, i], 0.0)
        h[i] = min(up, dt * math.sqrt(2.0 * deceleration[i] * room_up))
        h[k + i] = min(down, dt * math.sqrt(2.0 * deceleration[i] * room_down))
