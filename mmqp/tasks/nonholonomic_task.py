"""The wheels' non-holonomic constraint as a task: −sin θ·Δx + cos θ·Δy = 0 (Eq. 2)."""

from __future__ import annotations

import math

import mink
import numpy as np


class NonholonomicTask(mink.Task):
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

    def __init__(self, nv: int, x_dof: int = 0, y_dof: int = 1, yaw_dof: int = 2) -> None:
        super().__init__(cost=np.ones(1), gain=1.0)
        self.nv = nv
        self.x_dof, self.y_dof, self.yaw_dof = x_dof, y_dof, yaw_dof

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        """Zero: the constraint has no reference to chase."""
        return np.zeros(1)

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """(1, nv) Pfaffian row at the current heading."""
        theta = float(configuration.data.qpos[self.yaw_dof])
        jac = np.zeros((1, self.nv))
        jac[0, self.x_dof] = -math.sin(theta)
        jac[0, self.y_dof] = math.cos(theta)
        return jac
