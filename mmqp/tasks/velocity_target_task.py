"""Velocity target in the paper's coordinates: S(q)ᵀ·Δq = u_target·dt (zone 1's base law as a QP)."""

from __future__ import annotations

import mink
import numpy as np
import numpy.typing as npt

from ..geometry.unicycle import base_map
from .velocity_task import VelocityTask


class VelocityTargetTask(VelocityTask):
    r"""Track a velocity u = [v, ω, q̇] given in the paper's coordinates.

    :math:`S(q)^T \Delta q = u_{target}\,dt`; S has orthonormal columns, so on the
    non-holonomic subspace :math:`S^T\Delta q / dt` is exactly u.

    Args:
        n_arm: Number of arm joints.
        cost: Cost per component (a scalar or (nu,) vector).
    """

    def __init__(self, n_arm: int, cost: npt.ArrayLike = 1.0) -> None:
        super().__init__(n_arm + 2, cost)
        self.n_arm = n_arm

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """(nu, nv) Jacobian S(q)ᵀ."""
        return base_map(float(configuration.data.qpos[2]), self.n_arm).T
