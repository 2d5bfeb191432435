"""Spherical obstacles: a point with a radius, every distance measured to its surface."""

from __future__ import annotations

import numpy as np

from .distances import PartDistances


def with_radius(distances: PartDistances, radius: np.ndarray) -> PartDistances:
    """``distances`` to spheres of ``radius`` (n,) [m] about the same centres.

    Every distance is the centre's less the radius (negative: the surface overlaps the part);
    the closest points on the parts are unchanged. The nearest pair is chosen again on the
    surface distances (an obstacle inside the footprint counting as 0 − radius).
    """
    distance = distances.distance - radius[:, None]
    effective = distances.distance.copy()  # (n, m); 0 for the footprint columns of insiders
    effective[distances.inside, distances.n_segments :] = 0.0
    effective -= radius[:, None]
    if not effective.size:
        return distances._replace(distance=distance)
    nearest = int(np.argmin(effective))  # the first on a tie, as the kernel's
    return distances._replace(
        distance=distance, nearest=nearest, nearest_distance=float(effective.flat[nearest])
    )
