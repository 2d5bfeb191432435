"""daqp's form of a QP, preconditioned, in one compiled call: bounds from single-entry rows, unit rows."""

from __future__ import annotations

import math

import numba
import numpy as np

from .._jit import array_in, kernel
from .map_to_u import map_to_u

INF = 1e30  # daqp's "no bound"
EQUALITY = 5  # daqp's sense flag of an equality row


_OUT = (
    numba.float64[:, ::1],
    numba.float64[::1],
    numba.float64[:, ::1],
    numba.float64[::1],
    numba.float64[::1],
    numba.int32[::1],
)


@kernel(
    numba.int64(
        array_in(2),
        array_in(1),
        array_in(2),
        array_in(1),
        array_in(2),
        array_in(1),
        array_in(1),
        *_OUT,
    )
)
def fill_daqp_form(
    P: np.ndarray,
    c: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    D: np.ndarray,
    H: np.ndarray,
    f: np.ndarray,
    M: np.ndarray,
    bu: np.ndarray,
    bl: np.ndarray,
    sense: np.ndarray,
) -> int:  # pragma: no cover (compiled)
    """:func:`daqp_form` written into ``H`` (n, n), ``f`` (n,), ``M`` (≥ m + k, n) and the
    bounds and senses (≥ n + m + k,); returns the number of rows of M written (then the
    first n + rows entries of the bounds and senses are daqp's)."""
    n = D.shape[0]
    largest = 0.0
    for i in range(n):
        for j in range(n):
            H[i, j] = P[i, j] * D[i] * D[j]
        largest = max(largest, H[i, i])
        f[i] = c[i] * D[i]
    scale = 1.0 / largest if largest > 0.0 else 1.0
    for i in range(n):
        f[i] *= scale
        for j in range(n):
            H[i, j] *= scale
    m, k = G.shape[0], A.shape[0]
    for j in range(n + m + k):
        sense[j] = 0
    for j in range(n):
        bu[j] = INF
        bl[j] = -INF
    rows = 0
    for i in range(m):
        count, col, norm_sq = 0, 0, 0.0
        for j in range(n):
            g = G[i, j] * D[j]
            if g != 0.0:
                count += 1
                col = j
                norm_sq += g * g
        if count == 1:  # a bound on z[col]
            bound = h[i] / (G[i, col] * D[col])
            if G[i, col] > 0.0:
                bu[col] = min(bu[col], bound)
            else:
                bl[col] = max(bl[col], bound)
            continue
        norm = math.sqrt(norm_sq) if norm_sq > 0.0 else 1.0
        for j in range(n):
            M[rows, j] = G[i, j] * D[j] / norm
        bu[n + rows] = h[i] / norm
        bl[n + rows] = -INF
        rows += 1
    for i in range(k):
        norm_sq = 0.0
        for j in range(n):
            norm_sq += (A[i, j] * D[j]) ** 2
        norm = math.sqrt(norm_sq) if norm_sq > 0.0 else 1.0
        for j in range(n):
            M[rows, j] = A[i, j] * D[j] / norm
        bu[n + rows] = b[i] / norm
        bl[n + rows] = b[i] / norm
        sense[n + rows] = EQUALITY
        rows += 1
    return rows


@kernel(
    numba.types.Tuple(
        (
            numba.float64[:, :],
            numba.float64[:],
            numba.float64[:, :],
            numba.float64[:],
            numba.float64[:],
            numba.int32[:],
        )
    )(array_in(2), array_in(1), array_in(2), array_in(1), array_in(2), array_in(1), array_in(1))
)
def daqp_form(
    P: np.ndarray,
    c: np.ndarray,
    G: np.ndarray,
    h: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    D: np.ndarray,
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]:  # pragma: no cover (compiled)
    r"""``(H, f, M, bupper, blower, sense)`` of :math:`\min \tfrac12 x^TPx + c^Tx`,
    :math:`Gx \le h`, :math:`Ax = b` in the variable z, x = D·z.

    The objective is divided by its largest diagonal entry; a row of G with one nonzero
    entry becomes a bound on that variable (the first n entries of the bounds); every other
    row, and every equality (sense :data:`EQUALITY`), is divided by its norm.
    """
    n = D.shape[0]
    m, k = G.shape[0], A.shape[0]
    H = np.empty((n, n))
    f = np.empty(n)
    M = np.empty((m + k, n))
    bu = np.empty(n + m + k)
    bl = np.empty(n + m + k)
    sense = np.empty(n + m + k, dtype=np.int32)
    rows = fill_daqp_form(P, c, G, h, A, b, D, H, f, M, bu, bl, sense)
    return (
        H,
        f,
        M[:rows].copy(),
        bu[: n + rows].copy(),
        bl[: n + rows].copy(),
        sense[: n + rows].copy(),
    )


@kernel(
    numba.int64(
        array_in(2),
        array_in(1),
        numba.int64,
        numba.int64,
        numba.float64,
        array_in(2),
        numba.float64,
        numba.float64,
        array_in(1),
        *_OUT,
    )
)
def fill_daqp_form_of_rows(
    R: np.ndarray,
    v: np.ndarray,
    r: int,
    m: int,
    mu: float,
    S: np.ndarray,
    dt: float,
    vanishing: float,
    D: np.ndarray,
    H: np.ndarray,
    f: np.ndarray,
    M: np.ndarray,
    bu: np.ndarray,
    bl: np.ndarray,
    sense: np.ndarray,
) -> int:  # pragma: no cover (compiled)
    """:func:`daqp_form` of :func:`~mmqp.control.map_to_u.map_to_u`'s problem in one call,
    written into buffers as :func:`fill_daqp_form` does (M needs ``len(R) − r`` rows, the
    bounds and senses n more); returns M's number of rows."""
    P, c, A, b, _, G, h = map_to_u(R, v, r, m, mu, S, dt, vanishing)
    return fill_daqp_form(P, c, G, h, A, b, D, H, f, M, bu, bl, sense)
