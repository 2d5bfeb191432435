"""Which (robot part, obstacle) pairs get a velocity damper: the paper's inside r, the qp mode's braking-aware set."""

from __future__ import annotations

import numpy as np

from ..robot import Robot
from ..tasks.damper_limit import DamperPair
from .situation import Situation, unit


def damper_pairs(robot: Robot, sit: Situation) -> list[DamperPair]:
    """Every arm segment and footprint edge closer than the influence distance r to an obstacle.

    Each pair carries the tick's radii (``sit.radii``) and its obstacle's velocity (fed
    forward). Footprint pairs use the footprint at the obstacle's height (the obstacles the
    footprint sees, :func:`~mmqp.control.situation.footprint_sees`) with a horizontal normal;
    an obstacle inside the footprint is at distance 0 and pushed out through the nearest edge.
    """
    distances, r_min, r = sit.distances, sit.radii.r_min, sit.radii.r
    if distances is None or distances.nearest_distance >= r:
        return []  # no pair inside r (every raw distance is at least the nearest one)
    n_seg = distances.n_segments
    pairs = []
    for o, part in zip(*np.nonzero(distances.distance < r), strict=True):
        point = distances.closest[o, part]
        normal = unit(point - sit.obstacles[o])
        distance = float(distances.distance[o, part])
        if part < n_seg:
            body_id = int(robot.segment_body_ids[part])
        else:
            body_id = robot.base_body_id
            if distances.inside[o]:  # inside the footprint (distance 0): out through this edge
                normal, distance = -normal, 0.0
        pairs.append(
            DamperPair(body_id, point, normal, distance, sit.velocities[o], r_min, r, int(o))
        )
    return pairs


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
    for o, part in zip(*np.nonzero(reach >= bound - 1e-9), strict=True):
        point = prox.point[o, part]
        if any(p.obstacle == o and np.allclose(p.point, point, atol=1e-9) for p in pairs):
            continue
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
