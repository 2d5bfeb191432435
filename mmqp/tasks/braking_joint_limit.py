"""Joint-position limits a joint moving at speed can still brake for (the room and √(2·a·room))."""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import numpy.typing as npt

from .joint_room_limit import JointRoomLimit


class BrakingJointLimit(JointRoomLimit):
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

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        """The room, each bound also capped at dt·√(2·a·room)."""
        constraint = super().compute_qp_inequalities(configuration, dt)
        if constraint.h is None:
            return constraint
        q = configuration.data.qpos[self.indices]
        room = np.concatenate([self.upper[self.indices] - q, q - self.lower[self.indices]])
        decel = np.concatenate([self.deceleration, self.deceleration])
        brake = dt * np.sqrt(2.0 * decel * np.maximum(room, 0.0))
        return mink.Constraint(G=constraint.G, h=np.minimum(constraint.h, brake))
