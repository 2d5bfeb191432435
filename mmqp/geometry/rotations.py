"""Rotations in the paper's conventions: ZYZ Euler angles and the orientation error of Eq. (18)."""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

from .._jit import array_in, kernel


def rot_z(angle: float) -> np.ndarray:
    """Rotation matrix about z by ``angle`` in [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle: float) -> np.ndarray:
    """Rotation matrix about y by ``angle`` in [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def zyz_to_matrix(angles: npt.ArrayLike) -> np.ndarray:
    """Rotation matrix ``Rz(α)·Ry(β)·Rz(γ)`` of the ZYZ angles ``[α, β, γ]`` in [rad]."""
    alpha, beta, gamma = np.asarray(angles, dtype=float).tolist()
    return zyz_matrix_from_trig(
        math.cos(alpha),
        math.sin(alpha),
        math.cos(beta),
        math.sin(beta),
        math.cos(gamma),
        math.sin(gamma),
    )


@kernel(numba.float64[:, ::1](*[numba.float64] * 6))
def zyz_matrix_from_trig(
    ca: float, sa: float, cb: float, sb: float, cg: float, sg: float
) -> np.ndarray:  # pragma: no cover (compiled)
    """:func:`zyz_to_matrix` from the cosines and sines of α, β, γ (for callers that need them
    too; compiled, also called from the kernels)."""
    R = np.empty((3, 3))
    R[0, 0], R[0, 1], R[0, 2] = ca * cb * cg - sa * sg, -ca * cb * sg - sa * cg, ca * sb
    R[1, 0], R[1, 1], R[1, 2] = sa * cb * cg + ca * sg, -sa * cb * sg + ca * cg, sa * sb
    R[2, 0], R[2, 1], R[2, 2] = -sb * cg, sb * sg, cb
    return R


def matrix_to_zyz(rotation: npt.ArrayLike) -> np.ndarray:
    """ZYZ angles ``[α, β, γ]`` in [rad] of a rotation matrix, with β in [0, π].

    At the singularities β = 0 and β = π only α ± γ is defined; γ is then set to 0.
    """
    return np.array(zyz_angles(np.asarray(rotation, dtype=float)))


@kernel(numba.types.UniTuple(numba.float64, 3)(array_in(2)))
def zyz_angles(R: np.ndarray) -> tuple[float, float, float]:  # pragma: no cover (compiled)
    """:func:`matrix_to_zyz` of a (3, 3) float array as three floats (compiled: libm's atan2
    and hypot, as numpy's)."""
    planar = math.hypot(R[0, 2], R[1, 2])
    beta = math.atan2(planar, R[2, 2])
    if planar > 1e-9:
        return math.atan2(R[1, 2], R[0, 2]), beta, math.atan2(R[2, 1], -R[2, 0])
    if R[2, 2] > 0:  # β = 0: R = Rz(α + γ)
        return math.atan2(R[1, 0], R[0, 0]), beta, 0.0
    return math.atan2(-R[1, 0], -R[0, 0]), beta, 0.0  # β = π: R = Rz(α − γ)·diag(-1, 1, -1)


def zyz_rate_matrix(angles: npt.ArrayLike) -> np.ndarray:
    """Matrix E with ω = E·[α̇, β̇, γ̇]: world angular velocity of ZYZ angle rates."""
    alpha, beta, _ = np.asarray(angles, dtype=float).tolist()
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    return np.array([[0.0, -sa, ca * sb], [0.0, ca, sa * sb], [1.0, 0.0, cb]])


def pose_to_vector(T_world_frame: npt.ArrayLike) -> np.ndarray:
    """``[x, y, z, α, β, γ]`` (m, rad; ZYZ) of a 4×4 homogeneous transform."""
    vector = np.empty(6)
    pose_to_vector_into(np.asarray(T_world_frame, dtype=float), vector)
    return vector


@kernel(numba.void(array_in(2), numba.float64[::1]))
def pose_to_vector_into(T: np.ndarray, vector: np.ndarray) -> None:  # pragma: no cover (compiled)
    """:func:`pose_to_vector` of a float array written into ``vector`` (6,), in one compiled
    call (an array a kernel returns costs more than one made before the call; the simulator's
    loop writes every tick's into the same)."""
    vector[0], vector[1], vector[2] = T[0, 3], T[1, 3], T[2, 3]
    vector[3], vector[4], vector[5] = zyz_angles(T[:3, :3])


def vector_to_pose(x: npt.ArrayLike) -> np.ndarray:
    """4×4 homogeneous transform of ``[x, y, z, α, β, γ]`` (m, rad; ZYZ)."""
    x = np.asarray(x, dtype=float)
    T = np.eye(4)
    T[:3, :3] = zyz_to_matrix(x[3:6])
    T[:3, 3] = x[:3]
    return T


def orientation_error(R_world_frame: npt.ArrayLike, R_world_desired: npt.ArrayLike) -> np.ndarray:
    r"""Eq. (18): :math:`e_r = \tfrac12 (i \times i_d + j \times j_d + k \times k_d)`.

    Args:
        R_world_frame: Current frame orientation; its columns are i, j, k.
        R_world_desired: Desired orientation; its columns are i_d, j_d, k_d.

    Returns:
        The (3,) error vector in the world frame, zero when both agree.
    """
    R = np.asarray(R_world_frame, dtype=float)
    R_d = np.asarray(R_world_desired, dtype=float)
    return np.array(orientation_error_of(R, R_d))


@kernel(numba.types.UniTuple(numba.float64, 3)(array_in(2), array_in(2)))
def orientation_error_of(
    R: np.ndarray, R_d: np.ndarray
) -> tuple[float, float, float]:  # pragma: no cover (compiled)
    """:func:`orientation_error` of two (3, 3) float arrays as three floats (compiled, also
    called from the kernels)."""

    # Σ_k a_k × b_k = vee(B·Aᵀ − A·Bᵀ) for the columns a_k of A = R and b_k of B = R_d, with
    # (B·Aᵀ)_ij = (row i of R_d)·(row j of R).
    def dot(i: int, j: int) -> float:  # (row i of R_d)·(row j of R)
        return R_d[i, 0] * R[j, 0] + R_d[i, 1] * R[j, 1] + R_d[i, 2] * R[j, 2]

    return (
        0.5 * (dot(2, 1) - dot(1, 2)),
        0.5 * (dot(0, 2) - dot(2, 0)),
        0.5 * (dot(1, 0) - dot(0, 1)),
    )
