"""Obstacle distances: point–segment (Eqs. 14–16 of the paper), vectorised, and the tick's compiled pass."""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from .._jit import array_in, kernel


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


class PartDistances(NamedTuple):
    """Distances from every obstacle to every part of a robot (:func:`part_distances`).

    Attributes:
        distance: (n_obstacles, n_segments + n_edges) in [m]: to the arm segments (3-D), then
            to the footprint edges (planar; +inf where the footprint does not see the obstacle).
            An obstacle inside the footprint keeps its distances to the edges here.
        closest: (n_obstacles, n_segments + n_edges, 3) the closest points P_r on the parts;
            on a footprint edge at the obstacle's height.
        inside: (n_obstacles,) whether an obstacle the footprint sees lies inside (or on) it.
        n_segments: Number of arm-segment columns.
        nearest: Flat index into ``distance`` of the nearest part, an obstacle inside the
            footprint being at distance 0 from it (the first on a tie: within an obstacle's
            row the arm before the footprint); −1 without points.
        nearest_distance: That distance in [m] (0 inside the footprint; +inf without points).
    """

    distance: np.ndarray
    closest: np.ndarray
    inside: np.ndarray
    n_segments: int
    nearest: int
    nearest_distance: float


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


def part_distances(
    points: np.ndarray,
    segments: np.ndarray,
    outline: np.ndarray,
    base_pose: np.ndarray,
    footprint_sees: np.ndarray | None = None,
) -> PartDistances:
    """Every point's distance to a robot's arm segments and footprint edges, in one pass.

    The arm segments are measured in 3-D (Eqs. 14–16); the footprint edges in the horizontal
    plane, as the faces of a vertical prism: the closest point on an edge is taken at the
    point's height. The numbers are those of :func:`point_segment_distances` and
    :func:`point_polygon_distances` (on the footprint placed at the base pose); this is the
    control tick's version, compiled (numba): a microsecond where the numpy passes take tens.

    Args:
        points: (n, 3) obstacle centres in [m].
        segments: (n_seg, 2, 3) arm segment endpoints in [m].
        outline: (n_edge, 2, 2) closed CCW footprint edges in the base frame
            (:func:`polygon_edges` of :meth:`BaseGeometry.outline`) in [m]; n_edge may be 0.
        base_pose: (3,) ``[x, y, θ]`` of the base in [m, rad].
        footprint_sees: (n,) whether the footprint sees each point (all if None); the footprint
            distances of the others are +inf and they are never inside.
    """
    points, segments, outline = (np.asarray(a, dtype=float) for a in (points, segments, outline))
    x, y, theta = np.asarray(base_pose, dtype=float).reshape(3).tolist()
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {points.shape}")
    if segments.ndim != 3 or segments.shape[1:] != (2, 3):
        raise ValueError(f"segments must have shape (n_seg, 2, 3), got {segments.shape}")
    if outline.ndim != 3 or outline.shape[1:] != (2, 2):
        raise ValueError(f"outline must have shape (n_edge, 2, 2), got {outline.shape}")
    sees = np.ones(len(points), dtype=bool) if footprint_sees is None else footprint_sees
    sees = np.asarray(sees, dtype=bool)
    if sees.shape != (len(points),):
        raise ValueError(f"footprint_sees must have shape ({len(points)},), got {sees.shape}")
    ends = np.arange(2 * len(segments)).reshape(-1, 2)
    return distances_to_parts(points, segments.reshape(-1, 3), ends, outline, x, y, theta, sees)


def distances_to_parts(
    points: np.ndarray,
    sites: np.ndarray,
    segment_sites: np.ndarray,
    outline: np.ndarray,
    x: float,
    y: float,
    theta: float,
    sees: np.ndarray,
) -> PartDistances:
    """:func:`part_distances` without its checks, for the control tick.

    Args:
        points: (n, 3) float64 obstacle centres in [m].
        sites: (n_site, 3) float64 site positions in [m] (the model's ``site_xpos``).
        segment_sites: (n_seg, 2) int64 indices into ``sites`` of each segment's two ends,
            each in range (unchecked).
        outline, x, y, theta, sees: As for :func:`part_distances` (``sees`` a bool array).
    """
    distance, closest, inside, nearest, nearest_distance = _part_distances(
        points, sites, segment_sites, outline, x, y, theta, sees
    )
    n_seg = len(segment_sites)
    return PartDistances(distance, closest, inside, n_seg, nearest, nearest_distance)


@numba.njit(cache=True, nogil=True, inline="always")
def segment_offset(
    px: float,
    py: float,
    pz: float,
    ax: float,
    ay: float,
    az: float,
    lx: float,
    ly: float,
    lz: float,
) -> tuple[float, float, float, float]:  # pragma: no cover (compiled)
    """Point P against the segment from A along L, in [m]: the fraction t ∈ [0, 1] of its
    closest point A + t·L (0 for a segment of length 0) and the offset P − (A + t·L)."""
    dx, dy, dz = px - ax, py - ay, pz - az
    length_sq = lx * lx + ly * ly + lz * lz
    t = (dx * lx + dy * ly + dz * lz) / length_sq if length_sq > 0.0 else 0.0
    t = min(max(t, 0.0), 1.0)
    return t, dx - t * lx, dy - t * ly, dz - t * lz


#: numba's type of :func:`_part_distances`' result (and of the kernels that return it).
PART_DISTANCES_TYPE = numba.types.Tuple(
    (numba.float64[:, :], numba.float64[:, :, :], numba.boolean[:], numba.int64, numba.float64)
)


@numba.njit(cache=True, nogil=True)
def part_distances_into(
    points: np.ndarray,
    sites: np.ndarray,
    segment_sites: np.ndarray,
    outline: np.ndarray,
    x: float,
    y: float,
    theta: float,
    sees: np.ndarray,
    radius: np.ndarray,
    distance: np.ndarray,
    closest: np.ndarray,
    inside: np.ndarray,
) -> tuple[int, float]:  # pragma: no cover (compiled)
    """:func:`_part_distances` written into ``distance`` (n, m), ``closest`` (n, m, 3) and
    ``inside`` (n,), m the segments and the edges: returns ``nearest`` and
    ``nearest_distance``. With ``radius`` (n,) (empty: points) the distances are to the
    spheres' surfaces, as :func:`~mmqp.geometry.spheres.with_radius` takes them (compiled:
    called from the tick's kernels): :func:`segment_distances_into`, then
    :func:`edge_distances_into`."""
    n_seg = segment_sites.shape[0]
    segment_distances_into(
        points, sites, segment_sites, radius, distance[:, :n_seg], closest[:, :n_seg]
    )
    return edge_distances_into(
        points, outline, x, y, theta, sees, radius, distance[:, :n_seg], distance[:, n_seg:],
        closest[:, n_seg:], inside,
    )  # fmt: skip


@numba.njit(cache=True, nogil=True)
def segment_distances_into(
    points: np.ndarray,
    sites: np.ndarray,
    segment_sites: np.ndarray,
    radius: np.ndarray,
    distance: np.ndarray,
    closest: np.ndarray,
) -> None:  # pragma: no cover (compiled)
    """The arm segments' columns of :func:`part_distances_into`: ``distance`` (n, n_seg) in
    [m] (to the spheres' surfaces with ``radius`` (n,); empty: points) and ``closest``
    (n, n_seg, 3)."""
    for i in range(points.shape[0]):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        for j in range(segment_sites.shape[0]):
            a, b = sites[segment_sites[j, 0]], sites[segment_sites[j, 1]]
            ax, ay, az = a[0], a[1], a[2]
            lx, ly, lz = b[0] - ax, b[1] - ay, b[2] - az
            t, gx, gy, gz = segment_offset(px, py, pz, ax, ay, az, lx, ly, lz)  # P − P_r
            closest[i, j, 0] = ax + t * lx
            closest[i, j, 1] = ay + t * ly
            closest[i, j, 2] = az + t * lz
            distance[i, j] = np.sqrt(gx * gx + gy * gy + gz * gz)
            if radius.size:  # a sphere: its surface's
                distance[i, j] -= radius[i]


@numba.njit(cache=True, nogil=True)
def edge_distances_into(
    points: np.ndarray,
    outline: np.ndarray,
    x: float,
    y: float,
    theta: float,
    sees: np.ndarray,
    radius: np.ndarray,
    segment_distance: np.ndarray,
    distance: np.ndarray,
    closest: np.ndarray,
    inside: np.ndarray,
) -> tuple[int, float]:  # pragma: no cover (compiled)
    """The footprint edges' columns of :func:`part_distances_into` written into ``distance``
    (n, n_edge), ``closest`` (n, n_edge, 3) and ``inside`` (n,), and its ``nearest`` and
    ``nearest_distance`` over those and the segments' ``segment_distance`` (n, n_seg) given
    (:func:`segment_distances_into`'s, to the surfaces with ``radius`` likewise)."""
    n, n_seg, n_edge = points.shape[0], segment_distance.shape[1], outline.shape[0]
    m = n_seg + n_edge
    parts = np.empty((n_edge, 2, 3))  # the edges placed at the pose, z = 0
    c, s = np.cos(theta), np.sin(theta)
    for j in range(n_edge):
        for k in range(2):
            bx, by = outline[j, k, 0], outline[j, k, 1]
            parts[j, k, 0] = c * bx - s * by + x
            parts[j, k, 1] = s * bx + c * by + y
            parts[j, k, 2] = 0.0
    best, nearest = np.inf, -1
    for i in range(n):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        is_inside = sees[i] and n_edge > 0
        for j in range(n_edge):
            ax, ay, az = parts[j, 0, 0], parts[j, 0, 1], parts[j, 0, 2]
            lx, ly, lz = parts[j, 1, 0] - ax, parts[j, 1, 1] - ay, parts[j, 1, 2] - az
            t, gx, gy, _ = segment_offset(px, py, pz, ax, ay, az, lx, ly, lz)  # P − P_r
            # planar: P_r at the point's height
            closest[i, j, 0] = ax + t * lx
            closest[i, j, 1] = ay + t * ly
            closest[i, j, 2] = pz
            if lx * (py - ay) - ly * (px - ax) < 0.0:  # right of a CCW edge: outside
                is_inside = False
            distance[i, j] = np.sqrt(gx * gx + gy * gy) if sees[i] else np.inf
        inside[i] = is_inside
        for j in range(n_seg):  # the arm before the footprint on a tie
            if segment_distance[i, j] < best:
                best, nearest = segment_distance[i, j], i * m + j
        for j in range(n_edge):
            effective = 0.0 if is_inside else distance[i, j]
            if radius.size:  # a sphere: its surface's (0 − radius inside the footprint)
                distance[i, j] -= radius[i]
                effective -= radius[i]
            if effective < best:
                best, nearest = effective, i * m + n_seg + j
    return nearest, best


@kernel(
    PART_DISTANCES_TYPE(
        array_in(2),
        array_in(2),
        array_in(2, numba.int64),
        array_in(3),
        numba.float64,
        numba.float64,
        numba.float64,
        array_in(1, numba.boolean),
    ),
)
def _part_distances(
    points: np.ndarray,
    sites: np.ndarray,
    segment_sites: np.ndarray,
    outline: np.ndarray,
    x: float,
    y: float,
    theta: float,
    sees: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float]:  # pragma: no cover (compiled)
    """The arrays of :class:`PartDistances`, its ``nearest`` and ``nearest_distance``."""
    n, m = points.shape[0], segment_sites.shape[0] + outline.shape[0]
    distance = np.empty((n, m))
    closest = np.empty((n, m, 3))
    inside = np.empty(n, dtype=np.bool_)
    nearest, best = part_distances_into(
        points, sites, segment_sites, outline, x, y, theta, sees, points[:0, 0], distance,
        closest, inside,
    )  # fmt: skip
    return distance, closest, inside, nearest, best


def nearest_to_point(point: np.ndarray, obstacles: np.ndarray) -> tuple[float, np.ndarray]:
    """Distance in [m] from ``point`` (3,) to the nearest of ``obstacles`` (n ≥ 1, 3), and the
    unit vector from that obstacle to ``point`` (+z if they coincide); the first on a tie.

    A loop over plain floats: for the handful of obstacles of a tick it is cheaper than numpy
    and than a compiled kernel's call."""
    px, py, pz = point.tolist()
    best, best_d = (0.0, 0.0, 1.0), math.inf
    for ox, oy, oz in obstacles.tolist():
        dx, dy, dz = px - ox, py - oy, pz - oz
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        if d < best_d:
            best_d, best = d, (dx, dy, dz)
    if best_d <= 1e-12:
        return best_d, np.array([0.0, 0.0, 1.0])
    return best_d, np.array(best) / best_d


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
    step = fraction[..., None] * link
    closest = prox + step
    gap = d_p - step  # P − P_r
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


class PrismDistances(NamedTuple):
    """Signed distances from points to a vertical prism (the base as a 3-D body).

    Attributes:
        distance: (n,) signed distance in [m]: positive outside, minus the depth of
            penetration inside (through the side faces or the top; never the floor).
        closest: (n, 3) the closest point on the prism's surface (inside: on the face the
            point is nearest to).
        normal: (n, 3) unit vector along which moving the prism increases the distance: from
            the point to the surface outside, from the surface to the point inside (continuous
            across the surface).
    """

    distance: np.ndarray
    closest: np.ndarray
    normal: np.ndarray


def prism_distances(
    points: np.ndarray, outline: np.ndarray, x: float, y: float, theta: float, height: float
) -> PrismDistances:
    """Signed distances from (n, 3) points to the prism of a convex CCW outline from z = 0 to h.

    Args:
        points: (n, 3) float64 points in [m].
        outline: (n_edge, 2, 2) closed CCW outline edges in the base frame in [m]
            (:func:`polygon_edges`), n_edge ≥ 3.
        x, y, theta: The base pose in [m, rad].
        height: h, the prism's top (the deck) in [m].
    """
    return PrismDistances(*_prism_distances(points, outline, x, y, theta, height))


@numba.njit(cache=True, nogil=True, inline="always")
def outline_nearest(
    px: float, py: float, edges: np.ndarray
) -> tuple[bool, float, float, float, float, float]:  # pragma: no cover (compiled)
    """A planar point against a closed CCW outline ``edges`` (n_edge, 2, 2), in the outline's
    frame: whether it is inside, its distance to the boundary, the nearest boundary point and
    the direction of the edge it lies on (the first on a tie)."""
    inside = True
    best, bx, by, ex, ey = np.inf, 0.0, 0.0, 0.0, 0.0
    for j in range(edges.shape[0]):
        ax, ay = edges[j, 0, 0], edges[j, 0, 1]
        lx, ly = edges[j, 1, 0] - ax, edges[j, 1, 1] - ay
        dx, dy = px - ax, py - ay
        if lx * dy - ly * dx < 0.0:
            inside = False
        length_sq = lx * lx + ly * ly
        t = (dx * lx + dy * ly) / length_sq if length_sq > 0.0 else 0.0
        t = min(max(t, 0.0), 1.0)
        gx, gy = dx - t * lx, dy - t * ly
        d = np.sqrt(gx * gx + gy * gy)
        if d < best:
            best, bx, by, ex, ey = d, ax + t * lx, ay + t * ly, lx, ly
    return inside, best, bx, by, ex, ey


@numba.njit(cache=True, nogil=True)
def prism_distances_into(
    points: np.ndarray,
    outline: np.ndarray,
    x: float,
    y: float,
    theta: float,
    height: float,
    distance: np.ndarray,
    closest: np.ndarray,
    normal: np.ndarray,
) -> None:  # pragma: no cover (compiled)
    """:func:`_prism_distances` written into ``distance`` (n,), ``closest`` (n, 3) and
    ``normal`` (n, 3) (compiled: called from the tick's kernels)."""
    n = points.shape[0]
    c, s = np.cos(theta), np.sin(theta)
    for i in range(n):
        wx, wy, z = points[i, 0] - x, points[i, 1] - y, points[i, 2]
        px, py = c * wx + s * wy, -s * wx + c * wy  # in the base frame
        inside, best, bx, by, ex, ey = outline_nearest(px, py, outline)
        zc = min(max(z, 0.0), height)
        if not inside:  # the nearest point of the side faces, at the clamped height
            cx, cy, cz = bx, by, zc
            gx, gy, gz = cx - px, cy - py, cz - z
            d = np.sqrt(gx * gx + gy * gy + gz * gz)
            if d > 1e-12:
                nx, ny, nz = gx / d, gy / d, gz / d
            else:  # on the surface: the inward normal of the nearest edge
                norm = np.sqrt(ex * ex + ey * ey)
                nx, ny, nz = -ey / norm, ex / norm, 0.0
            sign = 1.0
        elif z > height:  # above the deck: the top face
            cx, cy, cz = px, py, height
            d, nx, ny, nz, sign = z - height, 0.0, 0.0, -1.0, 1.0
        else:  # inside: out through the nearest side face or the top, whichever is nearer
            sign = -1.0
            if height - zc < best:
                cx, cy, cz = px, py, height
                d, nx, ny, nz = height - zc, 0.0, 0.0, -1.0
            else:
                cx, cy, cz = bx, by, zc
                d = best
                norm = np.sqrt(ex * ex + ey * ey)
                nx, ny, nz = -ey / norm, ex / norm, 0.0  # inward edge normal (CCW)
        distance[i] = sign * d
        closest[i, 0] = c * cx - s * cy + x
        closest[i, 1] = s * cx + c * cy + y
        closest[i, 2] = cz
        normal[i, 0] = c * nx - s * ny
        normal[i, 1] = s * nx + c * ny
        normal[i, 2] = nz


@kernel(
    numba.types.Tuple((numba.float64[:], numba.float64[:, :], numba.float64[:, :]))(
        array_in(2), array_in(3), numba.float64, numba.float64, numba.float64, numba.float64
    ),
)
def _prism_distances(
    points: np.ndarray, outline: np.ndarray, x: float, y: float, theta: float, height: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover (compiled)
    """The arrays of :class:`PrismDistances`."""
    n = points.shape[0]
    distance, closest, normal = np.empty(n), np.empty((n, 3)), np.empty((n, 3))
    prism_distances_into(points, outline, x, y, theta, height, distance, closest, normal)
    return distance, closest, normal
