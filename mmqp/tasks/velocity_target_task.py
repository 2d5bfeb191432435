"""Velocity target in the paper's coordinates: S(q)ᵀ·Δq = u_target·dt (zone 1's base law as a QP)."""

from __future__ import annotations

import math

import mink
import numpy as np
import numpy.typing as npt

from .._buffers import ReadOnlyViews, read_only
from ..geometry.unicycle import base_map
from .velocity_task import VelocityTask


class VelocityTargetTask(ReadOnlyViews, VelocityTask):
    r"""Track a velocity u = [v, ω, q̇] given in the paper's coordinates.

    :math:`S(q)^T \Delta q = u_{target}\,dt`; S has orthonormal columns, so on the
    non-holonomic subspace :math:`S^T\Delta q / dt` is exactly u.

    Args:
        n_arm: Number of arm joints.
        cost: Cost per component (a scalar or (nu,) vector).
    """

    #: Read-only views and the buffers they show (:class:`~mmqp._buffers.ReadOnlyViews`).
    VIEWS = (("_St", "_St_buffer"),)

    def __init__(self, n_arm: int, cost: npt.ArrayLike = 1.0) -> None:
        super().__init__(n_arm + 2, cost)
        self.n_arm = n_arm
        self._St_buffer = base_map(0.0, n_arm).T.copy()  # written in place
        self._St = read_only(self._St_buffer)
        self._theta = 0.0

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """(nu, nv) Jacobian S(q)ᵀ (read-only; rewritten by the next call at another heading)."""
        theta = configuration.data.qpos.item(2)  # (a float, without a numpy scalar)
        if theta != self._theta:
            self._St_buffer[0, 0], self._St_buffer[0, 1] = math.cos(theta), math.sin(theta)
            self._theta = theta
        return self._St
