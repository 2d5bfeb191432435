"""Lower bounds on the distance between convex robot parts and oriented boxes or planes, compiled."""

from __future__ import annotations

import numba
import numpy as np

from .._jit import array_in, kernel


@kernel(
    numba.float64[:, :](
        array_in(3),
        array_in(1, numba.int64),
        array_in(2),
        array_in(3),
        array_in(2),
        array_in(1, numba.boolean),
    )
)
def box_gaps(
    vertices: np.ndarray,
    counts: np.ndarray,
    centres: np.ndarray,
    rotations: np.ndarray,
    half: np.ndarray,
    planes: np.ndarray,
) -> np.ndarray:  # pragma: no cover (compiled)
    """(P, G) a lower bound in [m] on the distance from each part to each box or plane.

    A part is the convex hull of its vertices. Against a box, the bound is the distance
    between the part's bounding box in the box's frame and the box (≤ the true distance: each
    contains its set); against a plane, the least height of a vertex above it (the exact
    signed distance of a convex hull).

    Args:
        vertices: (P, V, 3) each part's vertices in [m] (the first ``counts[p]`` used).
        counts: (P,) int64 how many vertices each part has (≥ 1).
        centres: (G, 3) each box's centre (a plane's origin) in [m].
        rotations: (G, 3, 3) each box's rotation, world from box (a plane's normal: its z).
        half: (G, 3) each box's half extents in [m].
        planes: (G,) bool whether each entry is a plane.
    """
    n_part, n_box = vertices.shape[0], centres.shape[0]
    out = np.empty((n_part, n_box))
    lo = np.empty(3)
    hi = np.empty(3)
    for g in range(n_box):
        for p in range(n_part):
            for i in range(3):
                lo[i], hi[i] = np.inf, -np.inf
            for v in range(counts[p]):
                for i in range(3):  # the vertex in the box's frame: Rᵀ(v − c)
                    a = 0.0
                    for k in range(3):
                        a += rotations[g, k, i] * (vertices[p, v, k] - centres[g, k])
                    lo[i], hi[i] = min(lo[i], a), max(hi[i], a)
            if planes[g]:
                out[p, g] = lo[2]
                continue
            gap = 0.0
            for i in range(3):
                s = max(lo[i] - half[g, i], -half[g, i] - hi[i], 0.0)
                gap += s * s
            out[p, g] = np.sqrt(gap)
    return out


@kernel(
    numba.types.Tuple((numba.float64[:, :], numba.float64[:, :], numba.float64[:]))(array_in(3))
)
def segment_frames(
    segments: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover (compiled)
    """Each segment as a capsule's pose: (n, 3) midpoints [m], (n, 9) row-major rotations
    whose z axis runs along the segment, (n,) half lengths [m] (compiled: callable from the
    other kernels).

    Args:
        segments: (n, 2, 3) endpoints in [m].
    """
    n = segments.shape[0]
    centre = np.empty((n, 3))
    mat = np.empty((n, 9))
    half = np.empty(n)
    for j in range(n):
        z = np.empty(3)
        for i in range(3):
            centre[j, i] = 0.5 * (segments[j, 0, i] + segments[j, 1, i])
            z[i] = segments[j, 1, i] - segments[j, 0, i]
        length = np.sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2])
        half[j] = max(0.5 * length, 1e-9)
        if length > 1e-12:
            z /= length
        else:
            z[0], z[1], z[2] = 0.0, 0.0, 1.0
        a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        dot = a[0] * z[0] + a[1] * z[1] + a[2] * z[2]
        x = a - dot * z
        x /= np.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
        y = np.array(
            [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]]
        )
        for i in range(3):  # columns x, y, z
            mat[j, 3 * i + 0] = x[i]
            mat[j, 3 * i + 1] = y[i]
            mat[j, 3 * i + 2] = z[i]
    return centre, mat, half
