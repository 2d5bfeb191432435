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
        numba.int64,
        numba.int64,
        numba.float64,
        array_in(2),
        numba.float64,
        numba.float64,
    )
)
def map_to_u(
    R: np.ndarray,
    v: np.ndarray,
    r: int,
    m: int,
    mu: float,
    S: np.ndarray,
    dt: float,
    vanishing: float,
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray
]:  # pragma: no cover (compiled)
    r"""The QP in u of mink's stacked QP in Δq, with Δq = S·u·dt, the objective divided by dt².

    ``R`` stacks the rows of every term and ``v`` their right-hand sides, then the tasks'
    costs: the first ``r`` rows are the tasks' Jacobian rows and errors ``α e`` (weighted by
    ``weights = v[len(R):]``, each row's cost), the next ``m`` the equalities ``R Δq = −v``
    (mink's errors as they are), the rest the inequalities ``R Δq ≤ v`` (mink's h).
    ``½‖w(W Δq − E)‖² + ½ μ‖Δq‖²`` becomes ``P = (wWS)ᵀ(wWS) + μI``, ``c = −(wWS)ᵀ(wE)/dt``;
    the equalities ``A = Aq S``, ``b = bq/dt`` without the rows S annihilates
    (``max|A_i| ≤ vanishing·max|Aq_i|`` and ``|b_i|/dt ≤ vanishing``; ``kept`` marks the
    others); the inequalities ``G = Gq S``, ``h = hq/dt``.

    Returns:
        ``(P, c, A, b, kept, G, h)``.
    """
    nv, nu = S.shape
    total = R.shape[0]
    weights = v[total:]
    RS = np.zeros((total, nu))  # every row mapped to u
    for i in range(total):
        wi = weights[i] if i < r else 1.0
        for k in range(nv):
            a = R[i, k] * wi
            if a != 0.0:
                for j in range(nu):
                    RS[i, j] += a * S[k, j]
    P = np.zeros((nu, nu))
    c = np.zeros(nu)
    for i in range(nu):
        for j in range(i, nu):
            s = 0.0
            for k in range(r):
                s += RS[k, i] * RS[k, j]
            P[i, j] = s
            P[j, i] = s
        P[i, i] += mu
        s = 0.0
        for k in range(r):
            s += weights[k] * v[k] * RS[k, i]
        c[i] = s / dt
    kept = np.zeros(m, dtype=np.bool_)
    n_kept = 0
    for i in range(m):
        row = r + i
        before, after = 0.0, 0.0
        for k in range(nv):
            before = max(before, abs(R[row, k]))
        for j in range(nu):
            after = max(after, abs(RS[row, j]))
        kept[i] = after > vanishing * before or abs(v[row]) / dt > vanishing
        n_kept += kept[i]
    A = np.empty((n_kept, nu))
    b = np.empty(n_kept)
    out = 0
    for i in range(m):
        if kept[i]:
            A[out] = RS[r + i]
            b[out] = -v[r + i] / dt
            out += 1
    g = total - r - m
    G = RS[r + m :].copy()
    h = np.empty(g)
    for i in range(g):
        h[i] = v[r + m + i] / dt
    return P, c, A, b, kept, G, h


@kernel(
    numba.types.UniTuple(numba.float64, 3)(
        array_in(2),
        array_in(1),
        numba.int64,
        numba.int64,
        array_in(2),
        numba.float64,
        array_in(2),
        array_in(1),
    )
)
def row_residuals(
    R: np.ndarray,
    v: np.ndarray,
    r: int,
    m: int,
    S: np.ndarray,
    dt: float,
    annihilated: np.ndarray,
    u: np.ndarray,
) -> tuple[float, float, float]:  # pragma: no cover (compiled)
    """``(|a·S u|, max |A u − b|, max(G u − h, 0))`` of u against the rows of :func:`map_to_u`
    (the same stacks) and ``annihilated`` (k ≥ 1, nv), the rows of the equalities ``A Δq = 0``
    left out of them as S annihilates them, a its first (the Pfaffian row): the lateral
    velocity [m/s] and the equality (these rows included) and inequality residuals, in u's
    units (rows divided by dt)."""
    nv = S.shape[0]
    qdot = np.zeros(nv)  # S·u
    for k in range(nv):
        for j in range(u.size):
            qdot[k] += S[k, j] * u[j]
    lateral, equality, inequality = 0.0, 0.0, 0.0
    for i in range(annihilated.shape[0]):
        s = 0.0
        for k in range(nv):
            s += annihilated[i, k] * qdot[k]
        if i == 0:
            lateral = s
        equality = max(equality, abs(s))
    for i in range(r, R.shape[0]):
        s = v[i] / dt if i < r + m else -v[i] / dt  # rows R·Δq = −v or ≤ v, Δq = S u dt
        for k in range(nv):
            s += R[i, k] * qdot[k]
        if i < r + m:
            equality = max(equality, abs(s))
        else:
            inequality = max(inequality, s)
    return abs(lateral), equality, inequality
