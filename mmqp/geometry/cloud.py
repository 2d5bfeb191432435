"""Point clouds: each robot part's nearest cloud point in one compiled pass, and voxel downsampling."""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from .._jit import array_in, kernel
from .distances import outline_nearest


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


@numba.njit(cache=True, nogil=True)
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
    """The arrays of :class:`CloudNearest`; squared distances, and a box around the robot
    (grown by the cut-off) skips the points far from every part at a few comparisons each."""
    n_seg, n_edge = segments.shape[0], outline.shape[0]
    m = n_seg + 2
    best = np.full(m, cutoff * cutoff)  # squared, except the base's (signed)
    best[n_seg] = cutoff
    index = np.full(m, -1, dtype=np.int64)
    c, s = np.cos(theta), np.sin(theta)
    world = np.empty((n_edge, 2, 2))
    lo = np.array([p_ee[0], p_ee[1], min(p_ee[2], 0.0)])
    hi = np.array([p_ee[0], p_ee[1], max(p_ee[2], height)])
    blo = np.array([np.inf, np.inf])
    bhi = np.array([-np.inf, -np.inf])
    for j in range(n_edge):
        for k in range(2):
            bx, by = outline[j, k, 0], outline[j, k, 1]
            wx, wy = c * bx - s * by + x, s * bx + c * by + y
            world[j, k, 0], world[j, k, 1] = wx, wy
            blo[0], blo[1] = min(blo[0], wx), min(blo[1], wy)
            bhi[0], bhi[1] = max(bhi[0], wx), max(bhi[1], wy)
    for i in range(2):
        lo[i], hi[i] = min(lo[i], blo[i]), max(hi[i], bhi[i])
    for j in range(n_seg):
        for k in range(2):
            for i in range(3):
                lo[i] = min(lo[i], segments[j, k, i])
                hi[i] = max(hi[i], segments[j, k, i])
    for i in range(3):
        lo[i] -= cutoff
        hi[i] += cutoff
    # Each segment's box, grown by its best distance so far: a point outside it is skipped
    # at three comparisons (the best shrinks fast, so most points are).
    box = np.empty((n_seg, 2, 3))
    for j in range(n_seg):
        for i in range(3):
            box[j, 0, i] = min(segments[j, 0, i], segments[j, 1, i]) - cutoff
            box[j, 1, i] = max(segments[j, 0, i], segments[j, 1, i]) + cutoff
    # The cloud's own box: a part whose grown box misses it sees no point (one cheap pass).
    clo = np.full(3, np.inf)
    chi = np.full(3, -np.inf)
    for p in range(points.shape[0]):
        for i in range(3):
            clo[i] = min(clo[i], points[p, i])
            chi[i] = max(chi[i], points[p, i])
    active = np.empty(n_seg, dtype=np.int64)
    n_active = 0
    for j in range(n_seg):
        if (
            box[j, 0, 0] <= chi[0]
            and box[j, 1, 0] >= clo[0]
            and box[j, 0, 1] <= chi[1]
            and box[j, 1, 1] >= clo[1]
            and box[j, 0, 2] <= chi[2]
            and box[j, 1, 2] >= clo[2]
        ):
            active[n_active] = j
            n_active += 1
    for p in range(points.shape[0]):
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        if px < lo[0] or px > hi[0] or py < lo[1] or py > hi[1] or pz < lo[2] or pz > hi[2]:
            continue
        for a in range(n_active):
            j = active[a]
            if (
                px < box[j, 0, 0]
                or px > box[j, 1, 0]
                or py < box[j, 0, 1]
                or py > box[j, 1, 1]
                or pz < box[j, 0, 2]
                or pz > box[j, 1, 2]
            ):
                continue
            ax, ay, az = segments[j, 0, 0], segments[j, 0, 1], segments[j, 0, 2]
            lx, ly, lz = segments[j, 1, 0] - ax, segments[j, 1, 1] - ay, segments[j, 1, 2] - az
            dx, dy, dz = px - ax, py - ay, pz - az
            length_sq = lx * lx + ly * ly + lz * lz
            t = (dx * lx + dy * ly + dz * lz) / length_sq if length_sq > 0.0 else 0.0
            t = min(max(t, 0.0), 1.0)
            gx, gy, gz = dx - t * lx, dy - t * ly, dz - t * lz
            d2 = gx * gx + gy * gy + gz * gz
            if d2 < best[j]:
                best[j], index[j] = d2, p
                grow = np.sqrt(d2)
                for i in range(3):
                    box[j, 0, i] = min(segments[j, 0, i], segments[j, 1, i]) - grow
                    box[j, 1, i] = max(segments[j, 0, i], segments[j, 1, i]) + grow
        ex, ey, ez = px - p_ee[0], py - p_ee[1], pz - p_ee[2]
        d2 = ex * ex + ey * ey + ez * ez
        if d2 < best[n_seg + 1]:
            best[n_seg + 1], index[n_seg + 1] = d2, p
        grow = max(float(best[n_seg]), 0.0)  # the base's box, grown by its best distance so far
        if (
            px >= blo[0] - grow
            and px <= bhi[0] + grow
            and py >= blo[1] - grow
            and py <= bhi[1] + grow
            and pz <= height + grow
        ):
            d = _prism_signed(px, py, pz, world, height)
            if d < best[n_seg]:
                best[n_seg], index[n_seg] = d, p
    distance = np.full(m, np.inf)
    for j in range(m):
        if index[j] >= 0:
            distance[j] = best[j] if j == n_seg else np.sqrt(best[j])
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
