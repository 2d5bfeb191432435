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


@kernel(numba.types.UniTuple(numba.int64, 4)(numba.int64, numba.int64))
def form_offsets(n: int, k: int) -> tuple[int, int, int, int]:  # pragma: no cover (compiled)
    """Where f, M, the upper and the lower bounds start in :func:`fill_daqp_form_of_rows`'s
    buffer for n variables and k rows of M (H first; the lower bounds, n + k, last)."""
    return n * n, n * n + n, n * n + n + k * n, n * n + 2 * n + k * n + k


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
        numba.float64[::1],
        numba.int32[::1],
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
    work: np.ndarray,
    sense: np.ndarray,
) -> int:  # pragma: no cover (compiled)
    """:func:`daqp_form` of :func:`~mmqp.control.map_to_u.map_to_u`'s problem in one call,
    written as :func:`fill_daqp_form` does into ``sense`` (n + k,) and ``work``, one buffer
    (one kernel argument) laid out by :func:`form_views` for k rows; M needs
    k ≥ ``len(R) − r``. Returns M's number of rows."""
    n = D.shape[0]
    k = sense.size - n
    at_f, at_M, at_bu, at_bl = form_offsets(n, k)
    H = work[:at_f].reshape((n, n))
    M = work[at_M:at_bu].reshape((k, n))
    P, c, A, b, _, G, h = map_to_u(R, v, r, m, mu, S, dt, vanishing)
    return fill_daqp_form(
        P, c, G, h, A, b, D, H, work[at_f:at_M], M, work[at_bu:at_bl], work[at_bl:], sense
    )


def form_views(n: int, k: int) -> tuple[np.ndarray, ...]:
    """``(work, sense, H, f, M, bupper, blower)`` for :func:`fill_daqp_form_of_rows` with n
    variables and up to k rows of M: the buffer ``work``, the senses, and the views of
    ``work`` the kernel writes (:func:`form_offsets`)."""
    at_f, at_M, at_bu, at_bl = form_offsets(n, k)
    work = np.empty(at_bl + n + k)
    H, M = work[:at_f].reshape(n, n), work[at_M:at_bu].reshape(k, n)
    return (
        work,
        np.empty(n + k, dtype=np.int32),
        H,
        work[at_f:at_M],
        M,
        work[at_bu:at_bl],
        work[at_bl:],
    )
