"""Point-cloud sources for scenarios: a sampled shape carried along an obstacle's timing law."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

#: Cloud shapes a scenario may name (``[[clouds]] shape``).
CLOUD_SHAPES = ("person",)


@functools.lru_cache(maxsize=16)
def person_points(n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) points on a standing person's surface [m], feet at the origin (read-only).

    The torso and legs a vertical cylinder of radius 0.2 m from 0 to 1.45 m, the head a
    sphere of radius 0.12 m centred 1.6 m up: what a depth camera sees of a person, sampled
    uniformly over the surface (deterministic for a seed).
    """
    rng = np.random.default_rng(seed)
    body_area, head_area = 2 * np.pi * 0.2 * 1.45, 4 * np.pi * 0.12**2
    n_head = max(1, round(n * head_area / (body_area + head_area)))
    n_body = n - n_head
    angle = rng.uniform(0.0, 2 * np.pi, n_body)
    body = np.c_[0.2 * np.cos(angle), 0.2 * np.sin(angle), rng.uniform(0.0, 1.45, n_body)]
    direction = rng.normal(size=(n_head, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    head = 0.12 * direction + [0.0, 0.0, 1.6]
    points = np.vstack([body, head])
    points.setflags(write=False)
    return points


@dataclass(frozen=True)
class CloudSource:
    """A shape's points carried by a reference point moving piecewise-linearly.

    Attributes:
        waypoints: (k, 3) positions of the shape's origin in [m].
        times: (k,) increasing times in [s].
        shape: One of :data:`CLOUD_SHAPES`.
        n_points: How many points the shape is sampled with.
        name: Label.
    """

    waypoints: np.ndarray
    times: np.ndarray
    shape: str = "person"
    n_points: int = 2000
    name: str = ""

    def origin(self, t: float) -> np.ndarray:
        """(3,) the origin at t [s] (held at the ends)."""
        return np.array([np.interp(t, self.times, self.waypoints[:, i]) for i in range(3)])

    def velocity(self, t: float) -> np.ndarray:
        """(3,) velocity in [m/s] at t [s] (zero outside the waypoint times)."""
        if len(self.times) < 2 or t < self.times[0] or t >= self.times[-1]:
            return np.zeros(3)
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        return (self.waypoints[k + 1] - self.waypoints[k]) / (self.times[k + 1] - self.times[k])

    def points(self, t: float) -> np.ndarray:
        """(n_points, 3) the cloud at t [s] in [m]."""
        return person_points(self.n_points) + self.origin(t)
