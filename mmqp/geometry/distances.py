"""Obstacle distances: point–segment (Eqs. 14–16 of the paper), vectorised over all pairs."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class SegmentDistances(NamedTuple):
    """Distances from every obstacle to every segment.

    Attributes:
        distance: (n_obstacles, n_segments) distances ``|d_o|`` in [m].
        closest: (n_obstacles, n_segments, dim) closest points P_r on the segments.
        fraction: (n_obstacles, n_segments) position x of P_r along the segment, in [0, 1].
    """

    distance: np.ndarray
    closest: np.ndarray
    fraction: np.ndarray


def point_segment_distances(points: np.ndarray, segments: np.ndarray) -> SegmentDistances:
    r"""Eqs. (14)–(16): distance from points P_o to segments, and the closest points P_r.

    With :math:`d_l` the segment vector, :math:`d_p = P_o - P_{prox}` and
    :math:`d_d = P_o - P_{dist}`, :math:`\cos\alpha \ge 0, \cos\beta \ge 0` gives the
    orthogonal case :math:`x = d_p\cos\alpha / d_l` (Eq. 15), :math:`\cos\beta < 0` the distal
    end :math:`x = 1` (Eq. 14) and :math:`\cos\alpha < 0` the proximal end :math:`x = 0`
    (Eq. 16). Those three cases are exactly the projection clamped to [0, 1].

    Args:
        points: (n_obstacles, dim) obstacle centres in [m] (dim = 2 or 3).
        segments: (n_segments, 2, dim) proximal and distal endpoints in [m].

    Returns:
        The distances, closest points and fractions; a zero-length segment is a point.
    """
    return _project(points, segments)[0]


def point_polygon_distances(
    points: np.ndarray, edges: np.ndarray
) -> tuple[SegmentDistances, np.ndarray]:
    """Planar distances to the edges of a convex counter-clockwise polygon, and insideness.

    :func:`point_segment_distances` and :func:`point_in_polygon` in one pass: the offsets
    P − (edge start) of the distances are those of the inside test.

    Args:
        points: (n, 2) points in [m].
        edges: (n_edge, 2, 2) closed-polygon edges (:func:`polygon_edges`), CCW.

    Returns:
        The distances to every edge, and (n,) whether each point lies inside (or on) it.
    """
    result, d_p, link = _project(points, edges)
    return result, _left_of_every_edge(d_p, link)


def _project(
    points: np.ndarray, segments: np.ndarray
) -> tuple[SegmentDistances, np.ndarray, np.ndarray]:
    """The distances, with the offsets d_p = P − P_prox (n_obs, n_seg, dim) and the segment
    vectors d_l (n_seg, dim) they came from."""
    prox = segments[:, 0, :]  # (n_seg, dim)
    link = segments[:, 1, :] - prox  # d_l, (n_seg, dim)
    length_sq = (link * link).sum(axis=1)
    safe = length_sq + (length_sq == 0.0)  # a point segment: link = 0, so the fraction is 0
    d_p = points[:, None, :] - prox[None, :, :]  # (n_obs, n_seg, dim)
    fraction = np.minimum(np.maximum((d_p * link).sum(axis=2) / safe, 0.0), 1.0)
    closest = prox + fraction[..., None] * link
    gap = closest - points[:, None, :]
    distance = np.sqrt((gap * gap).sum(axis=2))
    return SegmentDistances(distance, closest, fraction), d_p, link


def _left_of_every_edge(offsets: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(n_p,) whether each point is left of (or on) every edge: ``offsets`` (n_p, n_e, 2) are
    P − (edge start), ``edges`` (n_e, 2) the edge vectors."""
    cross = edges[:, 0] * offsets[..., 1] - edges[:, 1] * offsets[..., 0]
    return (cross >= 0.0).all(axis=1)


def polygon_edges(vertices: np.ndarray) -> np.ndarray:
    """(n, 2, dim) closed-polygon edges of (n, dim) vertices given in order."""
    return np.stack([vertices, np.concatenate([vertices[1:], vertices[:1]])], axis=1)


def point_in_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """(n_points,) bool: whether planar points lie inside a convex polygon (vertices CCW)."""
    edges = np.concatenate([vertices[1:], vertices[:1]]) - vertices  # (n_v, 2)
    return _left_of_every_edge(points[:, None, :] - vertices[None, :, :], edges)
