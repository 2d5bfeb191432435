"""The paper's controller in closed form: Eqs. (7)–(9) in zone 1, Eqs. (17)–(20) in zones 2–3."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from .._jit import array_in, kernel
from ..geometry.pinv import (
    _UNKNOWN,
    _weighted_dls_pinv_qr,
    dls_pinv,
    weighted_dls_null_projector,
    weighted_dls_pinv,
)
from ..geometry.unicycle import kanayama_into
from ..params import Params
from .situation import Situation

#: Smallest lever arm ``|p_x·d̂_y − p_y·d̂_x|`` of Eq. (9) in [m]; below it the sign is kept
#: and the magnitude is raised to this value, so that ω stays finite (then saturated).
LEVER_MIN = 0.05


def rotation_lever(p_r_base: Sequence[float], d_hat_base: Sequence[float]) -> float:
    r"""Denominator of Eq. (9), generalised to any footprint edge: :math:`p_x\hat d_y - p_y\hat d_x`.

    For P_r inside a pointed edge, :math:`\hat d` is the inward edge normal and this equals the
    printed :math:`p_y\cos\alpha_{mp} - p_x\sin\alpha_{mp}` (left edge). Guarded: a magnitude
    below :data:`LEVER_MIN` becomes ±LEVER_MIN (+ at exactly 0).
    """
    lever = float(p_r_base[0] * d_hat_base[1] - p_r_base[1] * d_hat_base[0])
    if abs(lever) < LEVER_MIN:
        return LEVER_MIN if lever >= 0.0 else -LEVER_MIN
    return lever


def to_base_frame(
    q: np.ndarray, p_world: np.ndarray, d_world: np.ndarray
) -> tuple[tuple[float, float], tuple[float, float]]:
    """Planar P_r − P_mp [m] and d̂ (renormalised) in the base frame of pose q[:3], as plain
    floats (two planar vectors)."""
    (x, y, theta), (p_x, p_y), (d_x, d_y) = (
        q[:3].tolist(),
        p_world[:2].tolist(),
        d_world[:2].tolist(),
    )
    c, s = math.cos(theta), math.sin(theta)
    p = (c * (p_x - x) + s * (p_y - y), -s * (p_x - x) + c * (p_y - y))
    e_x, e_y = c * d_x + s * d_y, -s * d_x + c * d_y
    norm = math.hypot(e_x, e_y)
    return p, ((e_x / norm, e_y / norm) if norm > 1e-12 else (e_x, e_y))


def base_point_jacobian(theta: float, p_base: Sequence[float]) -> np.ndarray:
    """Eq. (6): the 2×2 J₀ mapping [v, ω] to the planar velocity of a base point p (base frame)."""
    c, s = np.cos(theta), np.sin(theta)
    p_x, p_y = p_base
    return np.array([[c, -p_y * c - p_x * s], [s, p_x * c - p_y * s]])


def base_repulsion(q: np.ndarray, sit: Situation, params: Params) -> tuple[float, float]:
    """The repulsive (v, ω) of zone 1 in [m/s, rad/s]: Eq. (9) (rotation only, default) or
    Eq. (7).

    Eq. (7) is ``J₀⁻¹·ẋ₀`` with J₀ of Eq. (6), inverted with the damped inverse of Eq. (12)
    (J₀ is singular for a point on the wheel axis).
    """
    critical = sit.critical
    p, d = to_base_frame(q, critical.p_r, critical.d_hat)
    if params.base_avoidance == "rotation":
        return 0.0, critical.a_v * params.v_rep / rotation_lever(p, d)
    J0 = base_point_jacobian(float(q[2]), p)
    d_hat = critical.d_hat[:2]
    x0 = critical.a_v * params.v_rep * d_hat / max(float(np.linalg.norm(d_hat)), 1e-12)
    dv, domega = (dls_pinv(J0, params.epsilon, params.lambda_max) @ x0).tolist()
    return dv, domega


def zone1_velocity(
    q: np.ndarray, sit: Situation, params: Params, n_arm: int, repulsion: bool = True
) -> np.ndarray:
    """Zone 1: Kanayama tracking (Eq. 8) plus the base's repulsion (Eq. 9 or 7, unless
    ``repulsion`` is False); arm frozen."""
    ref = sit.base_ref
    u = np.zeros(2 + n_arm)
    kanayama_into(
        q, ref.pose, ref.v, ref.omega, params.k_x, params.k_y, params.k_theta,
        params.kanayama == "paper", u,
    )  # fmt: skip
    if repulsion and sit.critical.a_v > 0.0:
        dv, domega = base_repulsion(q, sit, params)
        u[0] += dv
        u[1] += domega
    return u


def clik_velocity(sit: Situation, params: Params) -> np.ndarray:
    """Zones 2–3: the CLIK law with repulsion, Eq. (19) or its additive variant.

    ``null_space``: :math:`u = J_W^*(\\dot x_d + Ke) + J_{p,W}^* a_e v_{rep}\\hat d_{ee}
    + a_h (J_{0p}N)_W^*(a_v v_{rep}\\hat d_0 - J_{0p}J_W^*\\dot x_d)`, N = I − J_W^* J
    (formed by :func:`~mmqp.geometry.pinv.weighted_dls_null_projector`, accurate in the
    weighted frame where its damped inverse amplifies errors);
    ``additive``: the last term is :math:`a_h (J_{0p})_W^* a_v v_{rep}\\hat d_0`.

    Where every inverse the tick needs is undamped (the additive law away from a
    singularity: nearly every tick), u comes from one compiled call (:func:`clik_undamped`,
    the same bits); otherwise each inverse from
    :func:`~mmqp.geometry.pinv.weighted_dls_pinv`.
    """
    J = sit.jac_ee
    critical = sit.critical
    a_e, a_h = critical.a_e, critical.a_h
    additive = params.avoidance != "null_space"
    J_0p = sit.jac_pr if a_h > 0.0 else J  # (a_h > 0 implies d < r, hence a_v > 0)
    u = np.empty(J.shape[1])
    if (additive or not a_h > 0.0) and clik_undamped(
        J, sit.weights, params.epsilon * params.epsilon, sit.xdot_d, params.gains, sit.error,
        sit.v_rep, a_e, critical.d_hat_ee, a_h, critical.a_v, critical.d_hat, J_0p, u,
    ):  # fmt: skip
        return u
    eps, lam, w = params.epsilon, params.lambda_max, sit.weights
    J_star = weighted_dls_pinv(J, w, eps, lam)
    # ndarray.dot: the same BLAS gemv as @ (the same bits), ~1 µs cheaper to call on 8 × 6
    u = J_star.dot(sit.xdot_d + params.gains * sit.error)
    if a_e > 0.0:
        u += weighted_dls_pinv(J[:3], w, eps, lam).dot(sit.ee_repulsion)
    if a_h > 0.0:
        x0 = sit.repulsion
        if additive:
            u += (a_h * weighted_dls_pinv(J_0p, w, eps, lam)).dot(x0)
        else:
            N = weighted_dls_null_projector(J, w, eps, lam, pinv=J_star)
            JN = J_0p @ N
            u += a_h * weighted_dls_pinv(JN, w, eps, lam) @ (x0 - J_0p @ J_star @ sit.xdot_d)
    return u


@kernel(
    numba.boolean(
        array_in(2),
        array_in(1),
        numba.float64,
        array_in(1),
        array_in(1),
        array_in(1),
        numba.float64,
        numba.float64,
        array_in(1),
        numba.float64,
        numba.float64,
        array_in(1),
        array_in(2),
        numba.float64[::1],
    )
)
def clik_undamped(
    jac: np.ndarray,
    weights: np.ndarray,
    eps_sq: float,
    xdot_d: np.ndarray,
    gains: np.ndarray,
    error: np.ndarray,
    v_rep: float,
    a_e: float,
    d_hat_ee: np.ndarray,
    a_h: float,
    a_v: float,
    d_hat: np.ndarray,
    jac_point: np.ndarray,
    u: np.ndarray,
) -> bool:  # pragma: no cover (compiled)
    """The additive CLIK law (:func:`clik_velocity`) written into ``u`` (m,) where each of its
    inverses is undamped beyond doubt, in one compiled call; False (``u`` unspecified) where
    one is not (then compute it term by term).

    The law of J ``jac`` (k, m), W's (m,) diagonal ``weights``, ``xdot_d``, ``gains`` and
    ``error`` (k,), v_rep [m/s], a_e and d̂_ee (3,), a_h (0: no homogeneous term), a_v, d̂_0
    (3,) and J_0p ``jac_point`` (3, m; not read if a_h = 0). Each inverse is
    :func:`~mmqp.geometry.pinv.weighted_dls_pinv`'s where its λ² = 0 is beyond doubt
    (σ_min ≥ ε, ``eps_sq`` = ε²): the same bits; each product a BLAS gemv (numba's np.dot,
    which calls scipy's BLAS where ``ndarray.dot`` calls numpy's: the same bits with the
    numpy 2.4 / scipy 1.17 wheels, a dot product's rounding apart with others), each sum and
    scaling in numpy's order."""
    k, m = jac.shape
    if not (
        3 <= k <= m
        and u.shape[0] == m
        and xdot_d.shape[0] == k
        and gains.shape[0] == k
        and error.shape[0] == k
        and d_hat_ee.shape[0] == 3
        and d_hat.shape[0] == 3
        and (not a_h > 0.0 or jac_point.shape == (3, m))
    ):
        return False
    pinv = np.empty((m, k))
    if not _weighted_dls_pinv_qr(jac, weights, _UNKNOWN, eps_sq, pinv):
        return False
    pinv_p = np.empty((m, 3))
    if a_e > 0.0 and not _weighted_dls_pinv_qr(jac[:3], weights, _UNKNOWN, eps_sq, pinv_p):
        return False
    pinv_point = np.empty((m, 3))
    if a_h > 0.0 and not _weighted_dls_pinv_qr(jac_point, weights, _UNKNOWN, eps_sq, pinv_point):
        return False
    target = np.empty(k)
    for i in range(k):
        target[i] = xdot_d[i] + gains[i] * error[i]
    np.dot(pinv, target, u)
    if a_e > 0.0:
        gain = a_e * v_rep
        repulsion = np.empty(3)  # the end effector's, a_e·v_rep·d̂_ee
        for i in range(3):
            repulsion[i] = gain * d_hat_ee[i]
        term = np.dot(pinv_p, repulsion)
        for j in range(m):
            u[j] += term[j]
    if a_h > 0.0:
        gain = a_v * v_rep
        repulsion = np.empty(3)  # the critical point's, ẋ₀ = a_v·v_rep·d̂₀
        for i in range(3):
            repulsion[i] = gain * d_hat[i]
        for j in range(m):
            for i in range(3):
                pinv_point[j, i] *= a_h
        term = np.dot(pinv_point, repulsion)
        for j in range(m):
            u[j] += term[j]
    return True


def saturate(u: np.ndarray, params: Params) -> tuple[np.ndarray, bool]:
    """The paper's saturation: per-component clipping of v, ω and every q̇_i; and whether it
    clipped (:func:`clip_to_limits`)."""
    clipped = np.empty(u.size)
    changed, _ = clip_to_limits(u, params.u_max(u.size - 2), clipped)
    return clipped, changed


@kernel(numba.types.UniTuple(numba.boolean, 2)(array_in(1), array_in(1), numba.float64[::1]))
def clip_to_limits(
    u: np.ndarray, limits: np.ndarray, out: np.ndarray
) -> tuple[bool, bool]:  # pragma: no cover (compiled)
    """u (n,) clipped to ±``limits`` (n,) as ``np.clip`` does (NaN kept), written into ``out``
    (n,) (u itself, or a buffer: a returned array costs more), whether that changed it (NaN
    counts as changed) and whether every entry of u is finite, in one compiled call."""
    changed, finite = False, True
    for i in range(u.shape[0]):
        x, m = u[i], limits[i]
        out[i] = m if x > m else (-m if x < -m else x)
        changed = changed or not out[i] == x
        finite = finite and math.isfinite(x)
    return changed, finite


def closed_form_velocity(q: np.ndarray, sit: Situation, params: Params, n_arm: int) -> np.ndarray:
    """Unsaturated u = [v, ω, q̇] of the paper's law for the tick's zone."""
    if sit.zone == 1:
        return zone1_velocity(q, sit, params, n_arm)
    return clik_velocity(sit, params)
