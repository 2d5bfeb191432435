"""Which (robot part, obstacle) pairs get a velocity damper: all pairs inside the influence distance r."""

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
