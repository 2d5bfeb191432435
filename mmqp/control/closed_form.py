"""The paper's controller in closed form: Eqs. (7)–(9) in zone 1, Eqs. (17)–(20) in zones 2–3."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from .._jit import array_in, kernel
from ..geometry.pinv import (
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
    """
    eps, lam = params.epsilon, params.lambda_max
    w = sit.weights
    J = sit.jac_ee
    J_star = weighted_dls_pinv(J, w, eps, lam)
    u = J_star @ (sit.xdot_d + params.gains * sit.error)
    critical = sit.critical
    if critical.a_e > 0.0:
        J_p_star = weighted_dls_pinv(J[:3], w, eps, lam)
        u += J_p_star @ sit.ee_repulsion
    a_h = critical.a_h
    if a_h > 0.0:  # a_h > 0 implies d < r, hence a_v > 0
        x0 = sit.repulsion
        J_0p = sit.jac_pr
        if params.avoidance == "null_space":
            JN = J_0p @ weighted_dls_null_projector(J, w, eps, lam, pinv=J_star)
            u += a_h * weighted_dls_pinv(JN, w, eps, lam) @ (x0 - J_0p @ J_star @ sit.xdot_d)
        else:
            u += a_h * weighted_dls_pinv(J_0p, w, eps, lam) @ x0
    return u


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
