"""The stacked terms of a tick, from Δq to u = [v, ω, q̇] through S(θ), in one compiled call."""

from __future__ import annotations

import numba
import numpy as np

from .._jit import array_in, kernel


@kernel(
    numba.types.Tuple(
        (
            numba.float64[:, :],
            numba.float64[:],
            numba.float64[:, :],
            numba.float64[:],
            numba.boolean[:],
            numba.float64[:, :],
            numba.float64[:],
        )
    )(
        array_in(2),
        array_in(1),
        numba.float64,
        array_in(2),
        array_in(1),
        array_in(2),
        array_in(1),
        array_in(2),
        numba.float64,
        numba.float64,
    )
)
def map_to_u(
    W: np.ndarray,
    E: np.ndarray,
    mu: float,
    Aq: np.ndarray,
    bq: np.ndarray,
    Gq: np.ndarray,
    hq: np.ndarray,
    S: np.ndarray,
    dt: float,
    vanishing: float,
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]:  # pragma: no cover (compiled)
    r"""The QP in u of mink's stacked QP in Δq, with Δq = S·u·dt, the objective divided by dt².

    ``½‖W Δq − E‖² + ½ μ‖Δq‖²`` becomes ``P = (WS)ᵀ(WS) + μI``, ``c = −(WS)ᵀE/dt``;
    ``Aq Δq = bq`` becomes ``A = Aq S``, ``b = bq/dt``, without the rows S annihilates
    (``max|A_i| ≤ vanishing·max|Aq_i|`` and ``|b_i| ≤ vanishing``; ``kept`` marks the others);
    ``Gq Δq ≤ hq`` becomes ``G = Gq S``, ``h = hq/dt``.

    Returns:
        ``(P, c, A, b, kept, G, h)``.
    """
    nv, nu = S.shape
    r = W.shape[0]
    WS = np.zeros((r, nu))
    for i in range(r):
        for k in range(nv):
            w = W[i, k]
            if w != 0.0:
                for j in range(nu):
                    WS[i, j] += w * S[k, j]
    P = np.zeros((nu, nu))
    c = np.zeros(nu)
    for i in range(nu):
        for j in range(i, nu):
            s = 0.0
            for k in range(r):
                s += WS[k, i] * WS[k, j]
            P[i, j] = s
            P[j, i] = s
        P[i, i] += mu
        s = 0.0
        for k in range(r):
            s += E[k] * WS[k, i]
        c[i] = -s / dt
    m = Aq.shape[0]
    A_all = np.zeros((m, nu))
    kept = np.zeros(m, dtype=np.bool_)
    n_kept = 0
    for i in range(m):
        before, after = 0.0, 0.0
        for k in range(nv):
            a = Aq[i, k]
            before = max(before, abs(a))
            if a != 0.0:
                for j in range(nu):
                    A_all[i, j] += a * S[k, j]
        for j in range(nu):
            after = max(after, abs(A_all[i, j]))
        kept[i] = after > vanishing * before or abs(bq[i]) / dt > vanishing
        n_kept += kept[i]
    A = np.empty((n_kept, nu))
    b = np.empty(n_kept)
    row = 0
    for i in range(m):
        if kept[i]:
            A[row] = A_all[i]
            b[row] = bq[i] / dt
            row += 1
    g = Gq.shape[0]
    G = np.zeros((g, nu))
    h = np.empty(g)
    for i in range(g):
        for k in range(nv):
            a = Gq[i, k]
            if a != 0.0:
                for j in range(nu):
                    G[i, j] += a * S[k, j]
        h[i] = hq[i] / dt
    return P, c, A, b, kept, G, h


@kernel(
    numba.types.UniTuple(numba.float64, 2)(
        array_in(2), array_in(1), array_in(2), array_in(1), array_in(1)
    )
)
def residuals(
    A: np.ndarray, b: np.ndarray, G: np.ndarray, h: np.ndarray, u: np.ndarray
) -> tuple[float, float]:  # pragma: no cover (compiled)
    """``(max |A u − b|, max(G u − h, 0))``, 0 for an empty block."""
    equality, inequality = 0.0, 0.0
    for i in range(A.shape[0]):
        s = -b[i]
        for j in range(u.size):
            s += A[i, j] * u[j]
        equality = max(equality, abs(s))
    for i in range(G.shape[0]):
        s = -h[i]
        for j in range(u.size):
            s += G[i, j] * u[j]
        inequality = max(inequality, s)
    return equality, inequality
