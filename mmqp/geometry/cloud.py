"""Point clouds: each robot part's nearest cloud point in one compiled pass, and voxel downsampling."""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from .._jit import array_in, kernel
from .distances import outline_nearest, segment_offset


class CloudNearest(NamedTuple):
    """Each robot part's nearest cloud point within the cut-off.

    Attributes:
        point: (m,) index into the cloud of each part's nearest point, −1 where none lies
            within the cut-off; the parts are the arm segments, then the base prism, then the
            end effector.
        distance: (m,) that distance in [m] (signed for the base: negative inside it; +inf
            where there is none).
    """

    point: np.ndarray
    distance: np.ndarray


def nearest_cloud_points(
    points: np.ndarray,
    segments: np.ndarray,
    outline: np.ndarray,
    base_pose: tuple[float, float, float],
    height: float,
    p_ee: np.ndarray,
    cutoff: float,
) -> CloudNearest:
    """Each part's nearest point of a cloud, the first on a tie (one pass over the points).

    Args:
        points: (n, 3) float64 cloud points in [m].
        segments: (n_seg, 2, 3) float64 arm segment endpoints in [m].
        outline: (n_edge ≥ 3, 2, 2) closed CCW outline edges of the base in its frame in [m].
        base_pose: ``(x, y, θ)`` of the base in [m, rad].
        height: The base prism's top (the deck) in [m].
        p_ee: (3,) end-effector position in [m].
        cutoff: Distance in [m] beyond which a point is not seen.
    """
    x, y, theta = base_pose
    points = np.ascontiguousarray(points, dtype=np.float64)
    index, distance = _nearest(points, segments, outline, x, y, theta, height, p_ee, cutoff)
    return CloudNearest(index, distance)


@numba.njit(cache=True, nogil=True, inline="always")
def _prism_signed(
    px: float, py: float, pz: float, world: np.ndarray, height: float
) -> float:  # pragma: no cover (compiled)
    """Signed distance of a point to the prism of the world-frame CCW outline ``world``
    (n_edge, 2, 2) from z = 0 to ``height`` (as :func:`~mmqp.geometry.distances.prism_distances`)."""
    inside, best = outline_nearest(px, py, world)[:2]
    zc = min(max(pz, 0.0), height)
    if not inside:
        return np.sqrt(best * best + (pz - zc) * (pz - zc))
    if pz > height:
        return pz - height
    return -min(best, height - zc)


@numba.njit(cache=True, nogil=True, inline="always")
def _part_value(
    part: int,
    px: float,
    py: float,
    pz: float,
    segments: np.ndarray,
    world: np.ndarray,
    height: float,
    p_ee: np.ndarray,
) -> float:  # pragma: no cover (compiled)
    """Part ``part``'s distance to a point: squared for the arm segments (parts 0…n_seg − 1)
    and the end effector (the last part), signed for the base prism (part n_seg)."""
    n_seg = segments.shape[0]
    if part == n_seg:
        return _prism_signed(px, py, pz, world, height)
    if part > n_seg:
        ex, ey, ez = px - p_ee[0], py - p_ee[1], pz - p_ee[2]
        return ex * ex + ey * ey + ez * ez
    ax, ay, az = segments[part, 0, 0], segments[part, 0, 1], segments[part, 0, 2]
    lx, ly, lz = segments[part, 1, 0] - ax, segments[part, 1, 1] - ay, segments[part, 1, 2] - az
    gx, gy, gz = segment_offset(px, py, pz, ax, ay, az, lx, ly, lz)[1:]
    return gx * gx + gy * gy + gz * gz


@numba.njit(cache=True, nogil=True, inline="always")
def _outside_box(
    px: float,
    py: float,
    pz: float,
    x: float,
    y: float,
    c: float,
    s: float,
    flo: np.ndarray,
    fhi: np.ndarray,
    height: float,
    best: float,
) -> bool:  # pragma: no cover (compiled)
    """Whether a point is farther from the base prism than ``best`` (signed) by the prism's
    box in the base frame (footprint box ``flo``–``fhi``, z from 0 to ``height``): outside the
    footprint's box or above the deck the signed distance is at least the distance to it."""
    wx, wy = px - x, py - y
    bx, by = c * wx + s * wy, -s * wx + c * wy
    gx = max(flo[0] - bx, 0.0, bx - fhi[0])
    gy = max(flo[1] - by, 0.0, by - fhi[1])
    if gx > 0.0 or gy > 0.0:
        gz = max(-pz, 0.0, pz - height)
        gap = gx * gx + gy * gy + gz * gz
    elif pz > height:
        gap = (pz - height) * (pz - height)
    else:
        return False
    return best <= 0.0 or gap > (best + 1e-9) * (best + 1e-9)  # a nanometre for rounding


#: Points per cell of the grid a cloud is sorted into, on average over the cells its box
#: spans: fewer cells cost a bound per part each, more points per cell a distance each.
POINTS_PER_CELL = 32


@kernel(
    numba.types.Tuple((numba.int64[:], numba.float64[:]))(
        numba.types.Array(numba.float64, 2, "C", readonly=True),
        array_in(3),
        array_in(3),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        array_in(1),
        numba.float64,
    ),
)
def _nearest(
    points: np.ndarray,
    segments: np.ndarray,
    outline: np.ndarray,
    x: float,
    y: float,
    theta: float,
    height: float,
    p_ee: np.ndarray,
    cutoff: float,
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover (compiled)
    """The arrays of :class:`CloudNearest`: those of a scan over every point, bit for bit.

    The points within a box around the robot (grown by the cut-off) are sorted into a grid of
    cubes; a part measures the points of a cube only if a lower bound of its distance to the
    cube (its distance to the centre less the half-diagonal: every part's distance is
    1-Lipschitz) does not exceed its best so far, starting at the cube of least bound.
    """
    n_seg, n_edge = segments.shape[0], outline.shape[0]
    m = n_seg + 2
    c, s = np.cos(theta), np.sin(theta)
    world = np.empty((n_edge, 2, 2))
    lo = np.array([p_ee[0], p_ee[1], min(p_ee[2], 0.0)])
    hi = np.array([p_ee[0], p_ee[1], max(p_ee[2], height)])
    flo, fhi = np.array([np.inf, np.inf]), np.array([-np.inf, -np.inf])  # footprint's box
    for j in range(n_edge):
        for k in range(2):
            bx, by = outline[j, k, 0], outline[j, k, 1]
            flo[0], flo[1] = min(flo[0], bx), min(flo[1], by)
            fhi[0], fhi[1] = max(fhi[0], bx), max(fhi[1], by)
            wx, wy = c * bx - s * by + x, s * bx + c * by + y
            world[j, k, 0], world[j, k, 1] = wx, wy
            lo[0], lo[1] = min(lo[0], wx), min(lo[1], wy)
            hi[0], hi[1] = max(hi[0], wx), max(hi[1], wy)
    for j in range(n_seg):
        for k in range(2):
            for i in range(3):
                lo[i] = min(lo[i], segments[j, k, i])
                hi[i] = max(hi[i], segments[j, k, i])
    lo0, lo1, lo2 = lo[0] - cutoff, lo[1] - cutoff, lo[2] - cutoff
    hi0, hi1, hi2 = hi[0] + cutoff, hi[1] + cutoff, hi[2] + cutoff
    # The points near the robot (the others are farther from every part than the cut-off),
    # in the cloud's order, and their box.
    near = np.empty(points.shape[0], dtype=np.int64)
    n_near = 0
    c0, c1, c2 = np.inf, np.inf, np.inf
    e0, e1, e2 = -np.inf, -np.inf, -np.inf
    for p in range(points.shape[0]):
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        if px < lo0 or px > hi0 or py < lo1 or py > hi1 or pz < lo2 or pz > hi2:
            continue
        near[n_near] = p
        n_near += 1
        c0, c1, c2 = min(c0, px), min(c1, py), min(c2, pz)
        e0, e1, e2 = max(e0, px), max(e1, py), max(e2, pz)
    index = np.full(m, -1, dtype=np.int64)
    distance = np.full(m, np.inf)
    if n_near == 0:
        return index, distance
    # The grid: the finest cube edge h = (largest extent)/k for which the cells number at
    # most n_near / POINTS_PER_CELL.
    extent = max(e0 - c0, e1 - c1, e2 - c2)
    target = max(n_near // POINTS_PER_CELL, 1)
    h = extent
    for k in range(2, 1025):
        edge = extent / k
        if edge <= 0.0:
            break
        cells = (int((e0 - c0) / edge) + 1) * (int((e1 - c1) / edge) + 1)
        if cells * (int((e2 - c2) / edge) + 1) > target:
            break
        h = edge
    inv = 1.0 / h if h > 0.0 else 0.0
    d0, d1, d2 = int((e0 - c0) * inv) + 1, int((e1 - c1) * inv) + 1, int((e2 - c2) * inv) + 1
    n_cells = d0 * d1 * d2
    cell = np.empty(n_near, dtype=np.int64)
    start = np.zeros(n_cells + 1, dtype=np.int64)
    for a in range(n_near):
        p = near[a]
        k0 = min(int((points[p, 0] - c0) * inv), d0 - 1)
        k1 = min(int((points[p, 1] - c1) * inv), d1 - 1)
        k2 = min(int((points[p, 2] - c2) * inv), d2 - 1)
        key = (k0 * d1 + k1) * d2 + k2
        cell[a] = key
        start[key + 1] += 1
    for k in range(n_cells):
        start[k + 1] += start[k]
    order = np.empty(n_near, dtype=np.int64)  # the points cell by cell, in the cloud's order
    xyz = np.empty((n_near, 3))
    fill = start[:-1].copy()
    for a in range(n_near):
        p, slot = near[a], fill[cell[a]]
        order[slot] = p
        xyz[slot, 0], xyz[slot, 1], xyz[slot, 2] = points[p, 0], points[p, 1], points[p, 2]
        fill[cell[a]] += 1
    filled = np.empty(n_cells, dtype=np.int64)
    centre = np.empty((n_cells, 3))
    n_filled = 0
    for key in range(n_cells):
        if start[key + 1] > start[key]:
            filled[n_filled] = key
            centre[n_filled, 0] = c0 + (key // (d1 * d2) + 0.5) * h
            centre[n_filled, 1] = c1 + ((key // d2) % d1 + 0.5) * h
            centre[n_filled, 2] = c2 + (key % d2 + 0.5) * h
            n_filled += 1
    # A part's distance to a point of a cube is at least its distance to the cube's centre
    # less the half-diagonal (less a nanometre for rounding); the base's, below the floor,
    # also less the depth there (its signed distance steps there, at the side faces).
    slack = 0.5 * np.sqrt(3.0) * h + 1e-9
    below = max(-c2, 0.0)
    bound = np.empty(n_filled)
    for part in range(m):
        squared = part != n_seg
        best = cutoff * cutoff if squared else cutoff
        found = -1
        first = 0
        for f in range(n_filled):
            v = _part_value(
                part, centre[f, 0], centre[f, 1], centre[f, 2], segments, world, height, p_ee
            )
            bound[f] = (np.sqrt(v) if squared else v - below) - slack
            if bound[f] < bound[first]:
                first = f
        for r in range(n_filled + 1):
            f = first if r == 0 else r - 1
            if r > 0 and f == first:
                continue
            b = bound[f]
            if (b > 0.0 and b * b > best) if squared else b > best:
                continue
            key = filled[f]
            for a in range(start[key], start[key + 1]):
                px, py, pz = xyz[a, 0], xyz[a, 1], xyz[a, 2]
                if not squared and _outside_box(px, py, pz, x, y, c, s, flo, fhi, height, best):
                    continue
                d = _part_value(part, px, py, pz, segments, world, height, p_ee)
                if d < best or (d == best and found >= 0 and order[a] < found):
                    best, found = d, order[a]
        if found >= 0:
            index[part] = found
            distance[part] = np.sqrt(best) if squared else best
    return index, distance


def voxel_downsample(points: np.ndarray, voxel: float) -> np.ndarray:
    """(k, c) the mean of the rows in each occupied cube of edge ``voxel`` [m].

    Args:
        points: (n, c ≥ 3) float64 rows whose first three columns are positions in [m] (the
            others, e.g. velocities, are averaged alike).
        voxel: The cube's edge in [m] (> 0).
    """
    if not len(points):
        return points
    cells = np.floor(points[:, :3] / voxel).astype(np.int64)
    cells -= cells.min(axis=0)
    span = cells.max(axis=0) + 1
    key = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
    _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    out = np.empty((len(counts), points.shape[1]))
    for i in range(points.shape[1]):
        out[:, i] = np.bincount(inverse, weights=points[:, i]) / counts
    return out
