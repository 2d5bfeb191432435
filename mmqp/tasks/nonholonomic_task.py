"""The wheels' non-holonomic constraint as a task: −sin θ·Δx + cos θ·Δy = 0 (Eq. 2)."""

from __future__ import annotations

import math

import mink
import numpy as np

from .._buffers import ReadOnlyViews, read_only


class NonholonomicTask(ReadOnlyViews, mink.Task):
    r"""Pfaffian constraint of a differential-drive base: zero lateral velocity.

    :math:`A(q)\,\Delta q = 0` with :math:`A = [-\sin\theta,\ \cos\theta,\ 0, \dots, 0]`; meant
    to be passed to ``mink.build_ik(..., constraints=[...])`` as a hard equality.

    Args:
        nv: Number of velocity coordinates.
        x_dof: Index of the base's slide-x coordinate.
        y_dof: Index of the base's slide-y coordinate.
        yaw_dof: Index of the base's yaw coordinate (qpos and qvel indices coincide in a
            chain of 1-DoF joints).
    """

    #: Read-only views and the buffers they show (:class:`~mmqp._buffers.ReadOnlyViews`).
    VIEWS = (("_jac", "_jac_buffer"),)

    def __init__(self, nv: int, x_dof: int = 0, y_dof: int = 1, yaw_dof: int = 2) -> None:
        super().__init__(cost=np.ones(1), gain=1.0)
        self.nv = nv
        self.x_dof, self.y_dof, self.yaw_dof = x_dof, y_dof, yaw_dof
        self._jac_buffer = np.zeros((1, nv))  # written in place
        self._jac_buffer[0, y_dof] = 1.0  # θ = 0
        self._jac = read_only(self._jac_buffer)
        self._theta = 0.0
        self._error = np.zeros(1)
        self._error.setflags(write=False)

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        """Zero: the constraint has no reference to chase (a read-only buffer)."""
        return self._error

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """(1, nv) Pfaffian row at the current heading (read-only; valid until the next call)."""
        theta = configuration.data.qpos.item(self.yaw_dof)  # (a float, without a numpy scalar)
        if theta != self._theta:  # one read-only buffer, rewritten when the heading changes
            self._jac_buffer[0, self.x_dof] = -math.sin(theta)
            self._jac_buffer[0, self.y_dof] = math.cos(theta)
            self._theta = theta
        return self._jac
