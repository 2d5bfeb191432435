"""Reference trajectories: the quintic time law, the straight end-effector line, the base path of Eqs. (4)–(5)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from .._jit import array_in, kernel
from .gains import cpython_hypot, libm_square
from .rotations import zyz_matrix_from_trig


@kernel(numba.types.UniTuple(numba.float64, 2)(numba.float64, numba.float64))
def quintic(t: float, duration: float) -> tuple[float, float]:  # pragma: no cover (compiled)
    """Quintic time law s(t) = 10τ³ − 15τ⁴ + 6τ⁵, τ = t/T clipped to [0, 1], and ds/dt.

    Zero velocity and acceleration at both ends. Compiled (also called from the tick's
    kernels), with CPython's bits: the powers are libm's ``pow``, as ``**`` in CPython.

    Args:
        t: Time in [s].
        duration: Duration T in [s].

    Returns:
        ``(s, s_dot)`` with s_dot in [1/s].
    """
    tau = t / duration
    tau = 0.0 if 0.0 > tau else (1.0 if 1.0 < tau else tau)  # min(max(τ, 0), 1), NaN kept
    s = tau**3.0 * (10.0 - 15.0 * tau + 6.0 * libm_square(tau))
    s_dot = 30.0 * libm_square(tau) * libm_square(1.0 - tau) / duration
    return s, s_dot


class EEReference(NamedTuple):
    """End-effector reference at one instant (world frame).

    Attributes:
        position: (3,) desired position P_d in [m].
        rotation: (3, 3) desired orientation.
        velocity: (6,) desired twist ẋ_d: linear [m/s], then angular velocity [rad/s].
    """

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray


def ee_reference(x_start: np.ndarray, x_goal: np.ndarray, t: float, duration: float) -> EEReference:
    """Straight line from start to goal, ZYZ angles interpolated, timed by the quintic law.

    Args:
        x_start: (6,) start pose ``[x, y, z, α, β, γ]`` in [m, rad].
        x_goal: (6,) goal pose ``[x, y, z, α, β, γ]`` in [m, rad].
        t: Time in [s].
        duration: Duration T in [s].
    """
    s, s_dot = quintic(t, duration)
    x_start, x_goal = np.asarray(x_start, dtype=float), np.asarray(x_goal, dtype=float)
    position, rotation, velocity = np.empty(3), np.empty((3, 3)), np.empty(6)
    ee_reference_into(x_start, x_goal, s, s_dot, position, rotation, velocity)
    return EEReference(position, rotation, velocity)


@kernel(
    numba.void(
        array_in(1),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64[::1],
        numba.float64[:, ::1],
        numba.float64[::1],
    )
)
def ee_reference_into(
    x_start: np.ndarray,
    x_goal: np.ndarray,
    s: float,
    s_dot: float,
    position: np.ndarray,
    rotation: np.ndarray,
    velocity: np.ndarray,
) -> None:  # pragma: no cover (compiled)
    """:func:`ee_reference` at the time law's s and ṡ [1/s] (:func:`quintic`), written into
    ``position`` (3,), ``rotation`` (3, 3) and ``velocity`` (6,) (compiled: also called from
    the tick's kernels).

    Raises:
        ValueError: a pose that is not of shape (6,).
    """
    if x_start.shape[0] != 6 or x_goal.shape[0] != 6:
        raise ValueError("the start and goal poses must have shape (6,)")
    for i in range(3):
        position[i] = x_start[i] + s * (x_goal[i] - x_start[i])
        velocity[i] = s_dot * (x_goal[i] - x_start[i])
    a0, b0, g0 = x_start[3], x_start[4], x_start[5]
    a1, b1, g1 = x_goal[3], x_goal[4], x_goal[5]
    rate_a, rate_b, rate_g = s_dot * (a1 - a0), s_dot * (b1 - b0), s_dot * (g1 - g0)
    alpha, beta, gamma = a0 + s * (a1 - a0), b0 + s * (b1 - b0), g0 + s * (g1 - g0)
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    cg, sg = math.cos(gamma), math.sin(gamma)
    rotation[:, :] = zyz_matrix_from_trig(ca, sa, cb, sb, cg, sg)
    # Angular velocity ω = E·[α̇, β̇, γ̇] (zyz_rate_matrix), not the angle rates.
    velocity[3] = -sa * rate_b + ca * sb * rate_g
    velocity[4] = ca * rate_b + sa * sb * rate_g
    velocity[5] = rate_a + cb * rate_g


class BaseReference(NamedTuple):
    """Base reference at one instant: pose ``[x, y, θ]`` in [m, rad], v_r in [m/s], ω_r in [rad/s]."""

    pose: np.ndarray
    v: float
    omega: float


def base_path_point(pose_i: np.ndarray, pose_f: np.ndarray, k: float, s: float) -> np.ndarray:
    """Eq. (4): the (3, 2) array of [x, y] and its first and second s-derivatives at s."""
    return np.array(_base_path_point(pose_i, pose_f, float(k), float(s))).reshape(3, 2)


@kernel(
    numba.types.UniTuple(numba.float64, 6)(array_in(1), array_in(1), numba.float64, numba.float64)
)
def _base_path_point(
    pose_i: np.ndarray, pose_f: np.ndarray, k: float, s: float
) -> tuple[float, float, float, float, float, float]:  # pragma: no cover (compiled)
    """:func:`base_path_point` in plain floats: ``(x, y, x', y', x'', y'')`` (compiled, with
    CPython's bits: the cubes are libm's ``pow``, as ``**`` in CPython)."""
    xi, yi, thi = pose_i[0], pose_i[1], pose_i[2]
    xf, yf, thf = pose_f[0], pose_f[1], pose_f[2]
    # Eq. (5): the coefficients α, β per axis.
    ax, bx = k * math.cos(thf) - 3.0 * xf, k * math.cos(thi) + 3.0 * xi
    ay, by = k * math.sin(thf) - 3.0 * yf, k * math.sin(thi) + 3.0 * yi
    # Basis -(s-1)^3, s^3, s^2(s-1), s(s-1)^2 and its first and second derivatives.
    r = s - 1.0
    p0, p1, p2, p3 = -(r**3.0), s**3.0, s * s * r, s * r * r
    d0, d1, d2, d3 = -3.0 * r * r, 3.0 * s * s, 3.0 * s * s - 2.0 * s, 3.0 * s * s - 4.0 * s + 1.0
    c0, c1, c2, c3 = -6.0 * r, 6.0 * s, 6.0 * s - 2.0, 6.0 * s - 4.0
    return (
        p0 * xi + p1 * xf + p2 * ax + p3 * bx, p0 * yi + p1 * yf + p2 * ay + p3 * by,
        d0 * xi + d1 * xf + d2 * ax + d3 * bx, d0 * yi + d1 * yf + d2 * ay + d3 * by,
        c0 * xi + c1 * xf + c2 * ax + c3 * bx, c0 * yi + c1 * yf + c2 * ay + c3 * by,
    )  # fmt: skip


def base_reference(
    pose_i: np.ndarray, pose_f: np.ndarray, k: float, t: float, duration: float
) -> BaseReference:
    """Base reference on the path of Eqs. (4)–(5), heading tangent to the path.

    v_r = √(ẋ_b² + ẏ_b²) and ω_r = θ̇_b; at the ends, where the path speed vanishes, the
    heading is the tangent's limit, taken from the path's s-derivative.

    Args:
        pose_i: (3,) start pose ``[x, y, θ]`` in [m, rad].
        pose_f: (3,) final pose ``[x, y, θ]`` in [m, rad].
        k: Curvature parameter k in [m].
        t: Time in [s].
        duration: Duration T in [s].
    """
    return base_reference_at(pose_i, pose_f, k, *quintic(t, duration))


def base_reference_at(
    pose_i: np.ndarray, pose_f: np.ndarray, k: float, s: float, s_dot: float
) -> BaseReference:
    """:func:`base_reference` at the time law's s and ṡ [1/s] (:func:`quintic`), for a tick
    that has them already."""
    pose = np.empty(3)
    v_r, omega_r = base_reference_into(pose_i, pose_f, float(k), s, s_dot, pose)
    return BaseReference(pose, v_r, omega_r)


@kernel(
    numba.types.UniTuple(numba.float64, 2)(
        array_in(1), array_in(1), numba.float64, numba.float64, numba.float64, numba.float64[::1]
    )
)
def base_reference_into(
    pose_i: np.ndarray, pose_f: np.ndarray, k: float, s: float, s_dot: float, pose: np.ndarray
) -> tuple[float, float]:  # pragma: no cover (compiled)
    """:func:`base_reference_at` written into ``pose`` (3,), returning v_r [m/s] and ω_r
    [rad/s] (compiled: also called from the tick's kernels; CPython's bits, its hypot
    included)."""
    x, y, dx, dy, ddx, ddy = _base_path_point(pose_i, pose_f, k, s)
    speed_s = cpython_hypot(dx, dy)  # |dp/ds| in [m]
    if speed_s > 1e-12:
        theta = math.atan2(dy, dx)
        curvature = (dx * ddy - dy * ddx) / speed_s**3.0  # [1/m]
    else:  # straight-in-place: keep the start or end heading
        theta = pose_i[2] if s < 0.5 else pose_f[2]
        curvature = 0.0
    v_r = speed_s * s_dot
    pose[0], pose[1], pose[2] = x, y, theta
    return v_r, curvature * v_r
