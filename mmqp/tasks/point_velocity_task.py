"""Repulsive-velocity task: the velocity of a body-fixed point P_r (Eqs. 6, 13), along d̂ or in full."""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import numpy.typing as npt

from .velocity_task import VelocityTask


class PointVelocityTask(VelocityTask):
    r"""Velocity of a point rigidly attached to a body: :math:`J_0(q)\,\Delta q = \dot x_0\,dt`.

    ``along_direction=True``: one row, :math:`\hat d^T J_0 \Delta q = s\,dt` (the repulsion
    a_v·v_rep along d̂₀; the target is the scalar s); otherwise three rows. An optional
    ``projector`` N (nv × nv) gives the Jacobian :math:`J_0 N` of the null-space term of
    Eq. (17).

    Args:
        model: MuJoCo model.
        along_direction: One row along a unit direction, or the three world components.
        cost: Cost per row in [s/m].
    """

    def __init__(
        self, model: mujoco.MjModel, along_direction: bool = True, cost: npt.ArrayLike = 1.0
    ) -> None:
        super().__init__(1 if along_direction else 3, cost)
        self.along_direction = along_direction
        self.body_id: int | None = None
        self.point = np.zeros(3)
        self.direction = np.array([0.0, 0.0, 1.0])
        self.projector: np.ndarray | None = None
        self._jacp = np.zeros((3, model.nv))

    def set_point(
        self, body_id: int, p_world: npt.ArrayLike, direction: npt.ArrayLike | None = None
    ) -> None:
        """The point P in [m] (world), the body it moves with, and (one-row task) its unit direction."""
        if self.along_direction and direction is None:
            raise ValueError("a one-row PointVelocityTask needs a direction")
        self.body_id = int(body_id)
        self.point = np.asarray(p_world, dtype=float).copy()
        if direction is not None:
            self.direction = np.asarray(direction, dtype=float).copy()

    def _assign_point(self, body_id: int, p_world: np.ndarray, direction: np.ndarray) -> None:
        """:meth:`set_point` for the controller's own values, taken without its checks and
        copies: an int body id and (3,) float64 arrays the caller does not change afterwards
        (kept, not copied). Values from outside mmqp go through :meth:`set_point`."""
        self.body_id, self.point, self.direction = body_id, p_world, direction

    def set_projector(self, projector: np.ndarray | None) -> None:
        """Right factor N of the Jacobian (nv × nv), or None."""
        self.projector = projector

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """(rows, nv) Jacobian of the point's velocity (times N if set)."""
        if self.body_id is None:
            raise mink.exceptions.TargetNotSet(f"{type(self).__name__} point")
        mujoco.mj_jac(
            configuration.model, configuration.data, self._jacp, None, self.point, self.body_id
        )
        # ndarray.dot: the same BLAS product as ``@`` on these shapes, bit for bit, without
        # matmul's ufunc machinery (~0.6 µs a call)
        jac = self._jacp if self.projector is None else self._jacp.dot(self.projector)
        if self.along_direction:
            return self.direction.dot(jac)[None, :]
        return jac.copy()
