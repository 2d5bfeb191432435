"""Which (robot part, obstacle) pairs get a velocity damper in the qp mode: the braking-aware set."""

from __future__ import annotations

import numpy as np

from ..tasks.damper_limit import DamperPair
from .situation import Situation

#: Least deceleration a braking damper plans with [m/s²]. Where a point can barely move along
#: the normal (the base's side beside its centre), the robot can neither approach nor escape
#: there; the floor keeps a slowly approaching obstacle far away from making the QP infeasible.
BRAKING_FLOOR = 0.1
#: Distance the qp mode's dampers keep beyond each pair's r_min [m]: a tick's motion is
#: linearised, and a rotating part closes in by its second-order term (µm per tick) too.
DAMPER_BUFFER = 1e-3
#: Largest deceleration along a pair's normal [m/s²] below which no command moves its point
#: along that normal.
MOVABLE = 1e-9


def braking_pairs(sit: Situation, xi: float, share: float, dt: float) -> list[DamperPair]:
    """The qp mode's dampers: every (part, obstacle) pair whose braking-aware bound can bind.

    Each pair carries its own radii (its obstacle's speed relative to the threatened point,
    :class:`~mmqp.control.proximity.Proximity`), both moved out by :data:`DAMPER_BUFFER`,
    and plans with ``share`` of the largest
    deceleration of its point along the normal. A pair is left out only when no command
    within the acceleration limits of the previous one can reach its bound, so leaving it out
    changes nothing (the dampers switch on and off without a jump). The same point reached
    through two parts (a joint shared by two segments) gets one damper.

    Args:
        sit: The tick's situation (with :attr:`~Situation.proximity`).
        xi: Damper speed ξ in [m/s].
        share: Share of the deceleration the braking curve uses, in (0, 1].
        dt: Control period in [s].
    """
    prox = sit.proximity
    if prox is None:
        return []
    r_min = prox.r_min + DAMPER_BUFFER
    gap = prox.distance - r_min
    decel = np.maximum(share * prox.deceleration, BRAKING_FLOOR)
    linear = xi * gap / (prox.r - prox.r_min)  # the band r − r_min of the pair
    braking = np.sqrt(2.0 * decel * np.maximum(gap, 0.0))
    allowed = np.where(gap > 0.0, np.minimum(linear, braking), linear)  # allowed_approach
    feed = np.einsum("nmi,ni->nm", prox.normal, sit.velocities)
    bound = allowed - feed  # on −(rows·u)
    reach = -(prox.rows @ sit.u_prev) + prox.deceleration * dt  # the most −(rows·u) can be
    # A pair no command can move along its normal (an obstacle over the deck: the base cannot
    # rise) carries no damper: its bound would hold or fail whatever the command. Its margin
    # is still measured and judged.
    reach[prox.deceleration <= MOVABLE] = -np.inf
    pairs: list[DamperPair] = []
    seen: list[tuple[int, list[float]]] = []  # each pair's obstacle and point, as plain floats
    for o, part in zip(*np.nonzero(reach >= bound - 1e-9), strict=True):
        point = prox.point[o, part]
        xyz = point.tolist()
        if any(k == o and _close(other, xyz) for k, other in seen):
            continue
        seen.append((int(o), xyz))
        pairs.append(
            DamperPair(
                int(prox.body[part]),
                point,
                prox.normal[o, part],
                float(prox.distance[o, part]),
                sit.velocities[o],
                float(r_min[o, part]),
                float(prox.r[o, part] + DAMPER_BUFFER),
                int(o),
                float(decel[o, part]),
                int(part),
            )
        )
    return pairs


def _close(a: list[float], b: list[float]) -> bool:
    """``np.allclose(a, b, atol=1e-9)`` for two 3-vectors of plain floats (no arrays in the tick)."""
    return all(abs(x - y) <= 1e-9 + 1e-5 * abs(y) for x, y in zip(a, b, strict=True))
