"""Which (robot part, obstacle) pairs get a velocity damper: all pairs inside the influence distance r."""

from __future__ import annotations

import numpy as np

from ..geometry.distances import PartDistances
from ..robot import Robot
from ..tasks.damper_limit import DamperPair
from .situation import unit


def damper_pairs(
    robot: Robot,
    obstacles: np.ndarray,
    velocities: np.ndarray,
    distances: PartDistances | None,
    influence: float,
) -> list[DamperPair]:
    """Every arm segment and footprint edge closer than ``influence`` [m] to an obstacle.

    Args:
        robot: The robot.
        obstacles: (n, 3) obstacle centres in [m].
        velocities: (n, 3) obstacle velocities in [m/s] (fed forward).
        distances: The tick's distances (``Situation.distances``); None without obstacles.
        influence: The influence distance r in [m].

    Footprint pairs use the footprint at the obstacle's height (the obstacles the footprint
    sees, :func:`~mmqp.control.situation.footprint_sees`) with a horizontal normal.
    """
    if distances is None or distances.nearest_distance >= influence:
        return []  # no pair inside r (every raw distance is at least the nearest one)
    n_seg = distances.n_segments
    pairs = []
    for o, part in zip(*np.nonzero(distances.distance < influence), strict=True):
        point = distances.closest[o, part]
        normal = unit(point - obstacles[o])
        distance = float(distances.distance[o, part])
        if part < n_seg:
            body_id = int(robot.segment_body_ids[part])
        else:
            body_id = robot.base_body_id
            if distances.inside[o]:  # inside the footprint (distance 0): out through this edge
                normal, distance = -normal, 0.0
        pairs.append(DamperPair(body_id, point, normal, distance, velocities[o]))
    return pairs
