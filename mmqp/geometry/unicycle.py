"""The differential-drive base: Eqs. (2), (3) and (8) of the paper, and its exact integration."""

from __future__ import annotations

import math

import numba
import numpy as np

from .._jit import array_in, kernel
from ..errors import InvalidInputError
from .gains import libm_square


def base_map(theta: float, n_arm: int) -> np.ndarray:
    """Eq. (2) extended by the arm: S(q), (3 + n, 2 + n), with q̇ = S(q)·u, u = [v, ω, q̇_arm].

    Args:
        theta: Base heading θ_b in [rad].
        n_arm: Number of arm joints n.
    """
    S = np.zeros((3 + n_arm, 2 + n_arm))
    S[0, 0] = np.cos(theta)
    S[1, 0] = np.sin(theta)
    S[2, 1] = 1.0
    S[3:, 2:] = np.eye(n_arm)
    return S


def wheel_matrix(wheel_radius: float, wheel_separation: float) -> np.ndarray:
    """Eq. (3): the 2×2 matrix with [v, ω] = M·[ω_l, ω_r].

    Args:
        wheel_radius: R in [m].
        wheel_separation: D, distance between the drive wheels, in [m].
    """
    R, D = wheel_radius, wheel_separation
    return np.array([[R / 2.0, R / 2.0], [-R / D, R / D]])


def wheel_speed_matrix(wheel_radius: float, wheel_separation: float) -> np.ndarray:
    """The inverse of Eq. (3): the 2×2 matrix with [ω_l, ω_r] = M⁻¹·[v, ω].

    Args:
        wheel_radius: R in [m].
        wheel_separation: D, distance between the drive wheels, in [m].
    """
    R, D = wheel_radius, wheel_separation
    return np.array([[1.0 / R, -0.5 * D / R], [1.0 / R, 0.5 * D / R]])


def integrate_base(pose: np.ndarray, v: float, omega: float, dt: float) -> np.ndarray:
    """Exact unicycle step: an arc of radius v/ω, or a straight line as ω → 0.

    Args:
        pose: (3,) ``[x, y, θ]`` in [m, rad].
        v: Forward speed in [m/s].
        omega: Yaw rate in [rad/s].
        dt: Step in [s] (negative integrates backwards).

    Raises:
        InvalidInputError: a pose entry, v, ω or dt that is not finite.
    """
    x, y, theta = pose.tolist() if isinstance(pose, np.ndarray) else pose  # plain floats
    values = (x, y, theta, v, omega, dt)
    if not all(math.isfinite(value) for value in values):
        raise InvalidInputError(
            f"integrate_base needs a finite pose, v, omega and dt, got pose = {[x, y, theta]}, "
            f"v = {v}, omega = {omega}, dt = {dt}"
        )
    return np.array(base_step(x, y, theta, v, omega, dt))


@kernel(numba.types.UniTuple(numba.float64, 3)(*(numba.float64,) * 6))
def base_step(
    x: float, y: float, theta: float, v: float, omega: float, dt: float
) -> tuple[float, float, float]:  # pragma: no cover (compiled)
    """:func:`integrate_base` of plain floats: the pose ``(x, y, θ)`` [m, m, rad] after the
    step. Compiled (also called from :meth:`~mmqp.robot.Robot.integrate`'s kernel): libm's
    sin and cos, which CPython's ``math`` calls too, and the series' square as CPython's
    ``** 2`` (:func:`~mmqp.geometry.gains.libm_square`), so the floats are Python's."""
    dtheta = omega * dt
    # sin(Δθ/2)/(Δθ/2) is the chord factor; its series keeps the ω → 0 limit exact.
    half = 0.5 * dtheta
    chord = 1.0 - libm_square(half) / 6.0 if abs(half) < 1e-4 else math.sin(half) / half
    heading = theta + half
    dist = v * dt * chord
    return x + dist * math.cos(heading), y + dist * math.sin(heading), theta + dtheta


def kanayama(
    pose: np.ndarray,
    pose_ref: np.ndarray,
    v_ref: float,
    omega_ref: float,
    k_x: float,
    k_y: float,
    k_theta: float,
    form: str = "paper",
) -> tuple[float, float]:
    """Eq. (8): Kanayama's tracking law, errors in the robot's local frame.

    ``form="paper"`` is Eq. (8) as printed, ω = ω_r + v_r·k_y·e_y + k_θ·sin e_θ;
    ``form="original"`` is Kanayama's, ω = ω_r + v_r·(k_y·e_y + k_θ·sin e_θ).

    Args:
        pose: (3,) actual base pose ``[x, y, θ]`` in [m, rad].
        pose_ref: (3,) reference pose in [m, rad].
        v_ref: Reference forward speed v_r in [m/s].
        omega_ref: Reference yaw rate ω_r in [rad/s].
        k_x: Gain in [1/s].
        k_y: Gain in [rad/m²].
        k_theta: Gain in [rad/s] (paper form) or [rad/m] (original form).
        form: ``"paper"`` or ``"original"``.

    Returns:
        ``(v_f, ω_f)`` in [m/s] and [rad/s].
    """
    if form not in ("paper", "original"):
        raise ValueError(f"form must be 'paper' or 'original', got {form!r}")
    pose, pose_ref = np.asarray(pose, dtype=float), np.asarray(pose_ref, dtype=float)
    if pose.shape != (3,) or pose_ref.shape != (3,):
        raise ValueError(f"poses must be (3,), got {pose.shape} and {pose_ref.shape}")
    out = np.empty(2)
    kanayama_into(
        pose, pose_ref, v_ref, omega_ref,
        k_x, k_y, k_theta, form == "paper", out,
    )  # fmt: skip
    v, omega = out.tolist()
    return v, omega


@kernel(
    numba.void(array_in(1), array_in(1), *(numba.float64,) * 5, numba.boolean, numba.float64[::1])
)
def kanayama_into(
    pose: np.ndarray,
    pose_ref: np.ndarray,
    v_ref: float,
    omega_ref: float,
    k_x: float,
    k_y: float,
    k_theta: float,
    paper: bool,
    out: np.ndarray,
) -> None:  # pragma: no cover (compiled)
    """:func:`kanayama` (``paper``: its paper form) of the poses' first three entries,
    ``(v_f, ω_f)`` written into ``out[0]``, ``out[1]`` (the tick's zone-1 command: one
    compiled call; libm's sin, cos and atan2, which CPython's ``math`` calls too)."""
    x, y, theta = pose[0], pose[1], pose[2]
    c, s = math.cos(theta), math.sin(theta)
    dx, dy = pose_ref[0] - x, pose_ref[1] - y
    e_x, e_y = c * dx + s * dy, -s * dx + c * dy
    e_theta = math.atan2(math.sin(pose_ref[2] - theta), math.cos(pose_ref[2] - theta))
    out[0] = v_ref * math.cos(e_theta) + k_x * e_x
    if paper:
        out[1] = omega_ref + v_ref * k_y * e_y + k_theta * math.sin(e_theta)
    else:
        out[1] = omega_ref + v_ref * (k_y * e_y + k_theta * math.sin(e_theta))
