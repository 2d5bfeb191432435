"""Joint-position limits with an offset: the room left after the displacement already commanded."""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import numpy.typing as npt

#: The inactive constraint (an immutable pair of Nones, one for every call).
_INACTIVE = mink.Constraint()


class JointRoomLimit(mink.ConfigurationLimit):
    r"""mink's ``ConfigurationLimit`` minus a displacement Δq₀ already spent this tick.

    .. math::

        g\,(q_{min} - q) \le \Delta q_0 + \Delta q \le g\,(q_{max} - q)

    on the limited joints (g the gain, 0.95 by default). With Δq₀ = 0 (the default) this is
    mink's limit, row for row (to rounding: g·q_max − g·q for mink's g·(q_max − q)); a sum of terms solved one after the other (``qp_equivalent``)
    sets Δq₀ to the sum so far, so that the total, not each term, stays within the room.
    Rows: 2 per limited joint, the upper bounds first (as mink's).

    Args:
        model: MuJoCo model (1-DoF joints: hinges and slides).
        gain: Fraction g of the remaining range one tick may use, in (0, 1].
    """

    def __init__(self, model: mujoco.MjModel, gain: float = 0.95) -> None:
        super().__init__(model, gain=gain)
        if len(self._ball_qposadr) or model.nq != model.nv:
            raise mink.exceptions.LimitDefinitionError(
                "JointRoomLimit handles 1-DoF joints only (no ball or free joint)"
            )
        self.offset = np.zeros(model.nv)
        self._spent = False  # whether the offset is nonzero on a limited joint
        if self.projection_matrix is not None:
            self._G = np.concatenate([self.projection_matrix, -self.projection_matrix])
            self._G.setflags(write=False)
            self._g_upper = self.gain * self.upper[self.indices]
            self._g_lower = self.gain * self.lower[self.indices]
            first = int(self.indices[0])
            contiguous = np.array_equal(self.indices, np.arange(first, first + self.indices.size))
            self._rows = slice(first, first + self.indices.size) if contiguous else self.indices

    def set_offset(self, delta_q: npt.ArrayLike) -> None:
        """Displacement Δq₀ in [rad] (or [m]) already commanded this tick, (nv,)."""
        self.offset = np.asarray(delta_q, dtype=float).copy()
        self._spent = self.projection_matrix is not None and bool(self.offset[self.indices].any())

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        """``[P; −P]·Δq ≤ [g(q_max − q) − Δq₀; g(q − q_min) + Δq₀]`` on the limited joints
        (G is one read-only array)."""
        if self.projection_matrix is None:
            return _INACTIVE
        gq = self.gain * configuration.data.qpos[self._rows]
        if not self._spent:
            k = gq.size
            h = np.empty(2 * k)
            np.subtract(self._g_upper, gq, out=h[:k])
            np.subtract(gq, self._g_lower, out=h[k:])
            return mink.Constraint(self._G, h)
        spent = self.offset[self.indices]
        h = np.concatenate([self._g_upper - gq - spent, gq - self._g_lower + spent])
        return mink.Constraint(self._G, h)
