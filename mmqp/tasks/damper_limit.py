"""Obstacle velocity dampers: ḋ ≥ −ξ·(d − r_min)/(r − r_min) for every close (part, obstacle) pair."""

from __future__ import annotations

from dataclasses import dataclass

import mink
import mujoco
import numpy as np


@dataclass(slots=True)
class DamperPair:
    """One (robot point, obstacle) pair.

    Attributes:
        body_id: Body the point P moves with.
        point: (3,) world point P on the robot in [m].
        normal: (3,) unit vector from the obstacle to P.
        distance: d = ‖P − P_o‖ in [m].
        obstacle_velocity: (3,) obstacle velocity in [m/s] (fed forward).
    """

    body_id: int
    point: np.ndarray
    normal: np.ndarray
    distance: float
    obstacle_velocity: np.ndarray


class ObstacleDamperLimit(mink.Limit):
    r"""Velocity dampers keeping every pair out of r_min, with the dt scaling right.

    With n̂ the unit vector from the obstacle to the robot point P and
    :math:`\dot d = \hat n^T (J_P \Delta q / dt - v_o)`:

    .. math::

        -\hat n^T J_P\,\Delta q \le dt\,\Big(\xi\,\frac{d - r_{min}}{r - r_{min}}
            - \hat n^T v_o\Big).

    Unlike mink's ``CollisionAvoidanceLimit`` the right-hand side is a velocity bound times
    dt, so the per-tick approach is at most ξ·dt·(d − r_min)/(r − r_min): no part crosses
    r_min while ξ·dt < r − r_min.

    Args:
        model: MuJoCo model.
        xi: Damper speed ξ in [m/s].
    """

    def __init__(self, model: mujoco.MjModel, xi: float = 0.5) -> None:
        self.xi = float(xi)
        self.pairs: list[DamperPair] = []
        self.r_min = 0.1
        self.r = 4.0 / 3.0 * 0.1
        self._jacp = np.zeros((3, model.nv))

    def set_pairs(self, pairs: list[DamperPair], r_min: float, r: float) -> None:
        """The active pairs and the radii r_min < r in [m]."""
        self.pairs, self.r_min, self.r = pairs, float(r_min), float(r)

    def rows(self, configuration: mink.Configuration) -> np.ndarray:
        """(n_pairs, nv) rows n̂ᵀJ_P: the rate of each distance per unit Δq."""
        out = np.zeros((len(self.pairs), configuration.model.nv))
        for i, pair in enumerate(self.pairs):
            mujoco.mj_jac(
                configuration.model, configuration.data, self._jacp, None, pair.point, pair.body_id
            )
            out[i] = pair.normal @ self._jacp
        return out

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        """G·Δq ≤ h, one row per pair; inactive when there is no pair."""
        if not self.pairs:
            return mink.Constraint()
        G = -self.rows(configuration)
        margin = np.array([(p.distance - self.r_min) / (self.r - self.r_min) for p in self.pairs])
        feed = np.array([p.normal @ p.obstacle_velocity for p in self.pairs])
        return mink.Constraint(G=G, h=dt * (self.xi * margin - feed))
