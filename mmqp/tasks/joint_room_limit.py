"""Joint-position limits with an offset: the room left after the displacement already commanded."""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import numpy.typing as npt


class JointRoomLimit(mink.ConfigurationLimit):
    r"""mink's ``ConfigurationLimit`` minus a displacement Δq₀ already spent this tick.

    .. math::

        g\,(q_{min} - q) \le \Delta q_0 + \Delta q \le g\,(q_{max} - q)

    on the limited joints (g the gain, 0.95 by default). With Δq₀ = 0 (the default) this is
    mink's limit; a sum of terms solved one after the other (``qp_equivalent``) sets Δq₀ to the
    sum so far, so that the total, not each term, stays within the room.

    Args:
        model: MuJoCo model.
        gain: Fraction g of the remaining range one tick may use, in (0, 1].
    """

    def __init__(self, model: mujoco.MjModel, gain: float = 0.95) -> None:
        super().__init__(model, gain=gain)
        self.offset = np.zeros(model.nv)

    def set_offset(self, delta_q: npt.ArrayLike) -> None:
        """Displacement Δq₀ in [rad] (or [m]) already commanded this tick, (nv,)."""
        self.offset = np.asarray(delta_q, dtype=float).copy()

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        """G·Δq ≤ h of mink's limit with h shifted by ∓ the offset on the limited joints."""
        constraint = super().compute_qp_inequalities(configuration, dt)
        if constraint.G is None or constraint.h is None or self.projection_matrix is None:
            return constraint
        spent = self.projection_matrix @ self.offset
        k = spent.size
        h = np.asarray(constraint.h, dtype=float).copy()
        h[:k] -= spent  # upper rows:  Δq ≤ g(q_max − q) − Δq₀
        h[k : 2 * k] += spent  # lower rows: −Δq ≤ g(q − q_min) + Δq₀
        return mink.Constraint(G=constraint.G, h=h)
