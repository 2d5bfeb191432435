"""Obstacle velocity dampers: ḋ ≥ −ξ·(d − r_min)/(r − r_min) for every close (part, obstacle) pair."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

#: The velocity of an obstacle at rest in [m/s] (read-only), shared by the pairs that feed
#: forward none: their n̂ᵀv_o is +0.0 for every finite normal, as numpy's dot gives it, and
#: :meth:`ObstacleDamperLimit.bounds` skips the product.
AT_REST = np.zeros(3)
AT_REST.setflags(write=False)


@dataclass(slots=True)
class DamperPair:
    """One (robot point, obstacle) pair with that obstacle's radii.

    Attributes:
        body_id: Body the point P moves with.
        point: (3,) world point P on the robot in [m].
        normal: (3,) unit vector from the obstacle to P.
        distance: d = ‖P − P_o‖ in [m] (0 for an obstacle inside the footprint).
        obstacle_velocity: (3,) obstacle velocity in [m/s] (fed forward).
        r_min: Stop distance r_min of this pair in [m].
        r: Influence distance r > r_min of this pair in [m].
        obstacle: Index of the obstacle in the tick's obstacle array.
        deceleration: Deceleration a of P along the normal the damper plans with in [m/s²]
            (inf: the plain velocity damper, no braking curve).
        part: Index of the robot part (its column in the tick's proximity pairs).
        exit_time: For an *exit* pair (the base driving out from under an obstacle that comes
            down onto its deck, :func:`~mmqp.control.dampers.exit_pairs`), the time [s] in
            which P must cover its gap, ḋ ≥ (r_min − d)/exit_time: the time until the obstacle
            is r_min above the deck, faded out towards the exit horizon. inf for every other
            pair.
        row: (nv,) n̂ᵀJ_P at the tick's configuration if already known (the proximity pass
            computes it), else None: :meth:`ObstacleDamperLimit.rows` computes it.
        leeway: For an exit pair, how much faster than gap/exit_time P may approach, in
            [m/s] (a crossing exit handing over to the turn exit); 0 for every other pair.
    """

    body_id: int
    point: np.ndarray
    normal: np.ndarray
    distance: float
    obstacle_velocity: np.ndarray
    r_min: float
    r: float
    obstacle: int = 0
    deceleration: float = math.inf
    part: int = 0
    exit_time: float = math.inf
    row: np.ndarray | None = None
    leeway: float = 0.0

    def allowed_approach(self, xi: float) -> float:
        """How fast P may approach the obstacle in [m/s]: the velocity damper's
        ξ·(d − r_min)/(r − r_min) (negative inside r_min: P must move away), and with a finite
        deceleration a, outside r_min, at most √(2·a·(d − r_min)), the speed it can still
        brake from at a before r_min. An exit pair may approach at gap/exit_time (negative
        inside r_min: P must cover the gap before the obstacle is down)."""
        gap = self.distance - self.r_min
        if self.exit_time < math.inf:
            return gap / self.exit_time + self.leeway
        linear = xi * gap / (self.r - self.r_min)
        if gap <= 0.0 or self.deceleration == math.inf:
            return linear
        return min(linear, math.sqrt(2.0 * self.deceleration * gap))


#: The inactive constraint (an immutable pair of Nones, one for every call).
_INACTIVE = mink.Constraint()


class ObstacleDamperLimit(mink.Limit):
    r"""Velocity dampers keeping every pair out of its own r_min, with the dt scaling right.

    With n̂ the unit vector from the obstacle to the robot point P and
    :math:`\dot d = \hat n^T (J_P \Delta q / dt - v_o)`:

    .. math::

        -\hat n^T J_P\,\Delta q \le dt\,\Big(\min\big(\xi\,\frac{d - r_{min}}{r - r_{min}},
            \sqrt{2 a (d - r_{min})}\big) - \hat n^T v_o\Big)

    (:meth:`DamperPair.allowed_approach`: the braking curve only for a pair with a finite
    deceleration a, outside its r_min).

    Unlike mink's ``CollisionAvoidanceLimit`` the right-hand side is a velocity bound times
    dt, so the per-tick approach is at most ξ·dt·(d − r_min)/(r − r_min): no part crosses
    r_min while ξ·dt < r − r_min. One row per pair: the row count is that of the pairs set
    for the tick (:meth:`set_pairs`), none without pairs.

    Args:
        model: MuJoCo model.
        xi: Damper speed ξ in [m/s] (> 0).
    """

    def __init__(self, model: mujoco.MjModel, xi: float = 0.5) -> None:
        if not xi > 0.0:
            raise mink.exceptions.LimitDefinitionError(f"xi must be > 0 m/s, got {xi!r}")
        self.xi = float(xi)
        self.pairs: list[DamperPair] = []
        self._jacp = np.zeros((3, model.nv))

    def set_pairs(self, pairs: list[DamperPair]) -> None:
        """The tick's active pairs (each with r_min < r)."""
        self.pairs = pairs

    def rows(self, configuration: mink.Configuration) -> np.ndarray:
        """(n_pairs, nv) rows n̂ᵀJ_P: the rate of each distance per unit Δq."""
        known = [pair.row for pair in self.pairs if pair.row is not None]
        if known and len(known) == len(self.pairs):  # every row known: one copy of them all
            return np.array(known, dtype=np.float64)
        out = np.empty((len(self.pairs), configuration.model.nv))
        model, data, jacp = configuration.model, configuration.data, self._jacp
        for i, pair in enumerate(self.pairs):
            if pair.row is not None:
                out[i] = pair.row
                continue
            mujoco.mj_jac(model, data, jacp, None, pair.point, pair.body_id)
            np.dot(pair.normal, jacp, out=out[i])
        return out

    def bounds(self) -> np.ndarray:
        """(n_pairs,) the bound on −ḋ of each pair in [m/s]: its allowed approach − n̂ᵀv_o
        (x − 0.0 is x: a pair at :data:`AT_REST` is its allowed approach, bit for bit)."""
        xi = self.xi
        return np.array(
            [
                p.allowed_approach(xi)
                if p.obstacle_velocity is AT_REST
                else p.allowed_approach(xi) - float(p.normal.dot(p.obstacle_velocity))
                for p in self.pairs
            ]
        )

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        """G·Δq ≤ h, one row per pair; inactive when there is no pair."""
        if not self.pairs:
            return _INACTIVE
        G, h = self.rows(configuration), self.bounds()  # new arrays: negated and scaled in place
        np.negative(G, out=G)
        h *= dt
        return mink.Constraint(G, h)
