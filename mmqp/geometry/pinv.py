"""Damped least-squares inverses: Eq. (12) and its weighted form Eq. (20)."""

from __future__ import annotations

import math

import numba
import numpy as np

from .._jit import array_in, kernel
from ..errors import all_finite

try:  # numpy's own LAPACK gufuncs behind np.linalg.svd: the same routines, the same bits
    from numpy.linalg import _umath_linalg
except ImportError:  # pragma: no cover (a numpy without them: np.linalg.svd throughout)
    _umath_linalg = None  # type: ignore[assignment]


def _svd(a: np.ndarray, full: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``np.linalg.svd(a, full_matrices=full)`` of a float64 matrix without its dispatch,
    type checks and error state (~5 µs of ~17 a call on 6 × 8); a matrix that is not finite,
    or one LAPACK does not factor, goes through np.linalg.svd and raises as it does."""
    if _umath_linalg is not None and a.dtype == np.float64 and all_finite(a):
        gufunc = _umath_linalg.svd_f if full else _umath_linalg.svd_s
        U, sigma, Vt = gufunc(a, signature="d->ddd")
        if all_finite(sigma):
            return U, sigma, Vt
    return np.linalg.svd(a, full_matrices=full)


def _singular_values(a: np.ndarray) -> np.ndarray:
    """``np.linalg.svd(a, compute_uv=False)`` as :func:`_svd` does it."""
    if _umath_linalg is not None and a.dtype == np.float64 and all_finite(a):
        sigma = _umath_linalg.svd(a, signature="d->d")
        if all_finite(sigma):
            return sigma
    return np.linalg.svd(a, compute_uv=False)


def dls_damping_sq(sigma_min: float, epsilon: float, lambda_max: float) -> float:
    r"""λ² of Eq. (12): :math:`(1 - (\sigma_{min}/\epsilon)^2)\lambda_{max}^2` if σ_min < ε, else 0."""
    if sigma_min >= epsilon:
        return 0.0
    return float((1.0 - (sigma_min / epsilon) ** 2) * lambda_max**2)


def damping_sq(jac: np.ndarray, epsilon: float, lambda_max: float) -> float:
    """λ² of Eq. (12) for a (k, m) matrix: :func:`dls_damping_sq` of its σ_min
    (:func:`smallest_singular_value`). 0 at once where σ_min ≥ ε is beyond doubt
    (:func:`least_singular_sq_above`, a Cholesky factor and no SVD: the same 0 the SVD's σ_min
    gives, by a margin millions of times its rounding); away from a singularity, every tick."""
    k, m = jac.shape
    if k <= m and jac.dtype == np.float64 and least_singular_sq_above(jac, epsilon * epsilon):
        return 0.0
    return dls_damping_sq(smallest_singular_value(jac), epsilon, lambda_max)


def dls_pinv(jac: np.ndarray, epsilon: float, lambda_max: float) -> np.ndarray:
    r"""Eq. (12): :math:`J^* = J^T (J J^T + \lambda^2 I)^{-1}`, λ from J's smallest singular value.

    Args:
        jac: (k, m) matrix with k ≤ m.
        epsilon: Singular-value threshold ε below which damping starts.
        lambda_max: Largest damping factor λ_max.

    Returns:
        The (m, k) damped pseudo-inverse.
    """
    return weighted_dls_pinv(jac, np.ones(jac.shape[1]), epsilon, lambda_max)


def weighted_dls_pinv(
    jac: np.ndarray,
    weights: np.ndarray,
    epsilon: float,
    lambda_max: float,
    lam_sq: float | None = None,
) -> np.ndarray:
    r"""Eq. (20): :math:`J_W^* = W^{-1} J^T (J W^{-1} J^T + \lambda^2 I)^{-1}`.

    The paper prints :math:`J W^T J^T` inside the bracket; the weighted minimum-norm solution
    of :math:`\min \|u\|_W^2` s.t. :math:`J u = \dot x` (refs. [53, 54]) has :math:`W^{-1}`
    there, which is what the paper's own discussion of large weights requires (a large w_j
    makes u_j small). σ_min is the smallest singular value of J itself (as in the authors'
    reference code): damping answers a kinematic singularity, not a large weight.

    Args:
        jac: (k, m) matrix with k ≤ m.
        weights: (m,) positive diagonal of W.
        epsilon: Singular-value threshold ε.
        lambda_max: Largest damping factor λ_max.
        lam_sq: λ² of ``jac`` if already known (:func:`dls_damping_sq` of its σ_min).

    Returns:
        The (m, k) weighted damped pseudo-inverse.
    """
    # Computed from one Householder QR of [(J W^{-1/2})ᵀ; λI] (_weighted_dls_pinv_qr): the same
    # matrix as the normal-equation form, without squaring the condition number (which
    # matters with weights of 1e±5). With W = diag(1e-5, 1e-5, 1e5 …) (cond(J W^{-1/2}) ≈
    # 3e5) it is 7e-16 off the exact inverse where the SVD form below was 7e-11 off. That
    # form, J_W* = W^{-1/2} V Σ(Σ² + λ²)⁻¹ Uᵀ of the SVD J·W^{-1/2} = U Σ Vᵀ, remains for a
    # rank-deficient J undamped (its 1/σ zeroed: the pseudo-inverse).
    k, m = jac.shape
    qr = jac.dtype == np.float64 and weights.dtype == np.float64 and k <= m
    if qr:
        pinv = np.empty((m, k))
        # λ² = 0 decided in the same call where damping_sq's precheck can
        if lam_sq is None and _weighted_dls_pinv_qr(
            jac, weights, _UNKNOWN, epsilon * epsilon, pinv
        ):
            return pinv
    if lam_sq is None:
        lam_sq = damping_sq(jac, epsilon, lambda_max)
    # (not formed: not finite, or rank-deficient and undamped)
    if qr and _weighted_dls_pinv_qr(jac, weights, lam_sq, 0.0, pinv):
        return pinv
    w_inv_sqrt = 1.0 / np.sqrt(weights)
    U, sigma, Vt = _svd(jac * w_inv_sqrt[None, :])
    if lam_sq > 0.0:
        gain = sigma / (sigma**2 + lam_sq)
    elif sigma.size and sigma[-1] > 0.0:  # σ descending: every 1/σ is finite (full rank)
        gain = 1.0 / sigma
    else:
        gain = _safe_inverse(sigma)
    return (w_inv_sqrt[:, None] * Vt.T) @ (gain[:, None] * U.T)


@kernel(numba.boolean(array_in(2), numba.float64))
def least_singular_sq_above(matrix: np.ndarray, bound: float) -> bool:  # pragma: no cover
    """Whether σ_min² of a (k, m) matrix is beyond doubt at least ``bound`` (≥ 0): the smaller
    Gram matrix less (bound + 1e-8·(bound + its trace))·I has a Cholesky factor. That margin
    is millions of times the rounding of the Gram matrix, of its factor and of
    :func:`least_singular_sq`'s eigenvalue, so True implies ``least_singular_sq(matrix) ≥
    bound``; False tells nothing (then compute it). A fraction of least_singular_sq's time
    (no LAPACK call), for the qp mode's tick, where the arm is rarely near a singularity."""
    k, m = matrix.shape
    n = min(k, m)
    gram = np.empty((n, n))  # its lower triangle, then the factor's
    trace = 0.0
    for i in range(n):
        for j in range(i + 1):
            acc = 0.0
            if k <= m:
                for c in range(m):
                    acc += matrix[i, c] * matrix[j, c]
            else:
                for c in range(k):
                    acc += matrix[c, i] * matrix[c, j]
            gram[i, j] = acc
        trace += gram[i, i]
    shift = bound + 1e-8 * (bound + trace)
    for j in range(n):
        d = gram[j, j] - shift
        for c in range(j):
            d -= gram[j, c] * gram[j, c]
        if not d > 0.0:  # not positive definite (or not finite)
            return False
        d = math.sqrt(d)
        gram[j, j] = d
        for i in range(j + 1, n):
            acc = gram[i, j]
            for c in range(j):
                acc -= gram[i, c] * gram[j, c]
            gram[i, j] = acc / d
    return True


@kernel(
    numba.void(
        numba.float64[:, ::1], numba.float64, numba.int64, numba.float64[:, ::1], numba.int64
    )
)
def _reflect(
    V: np.ndarray, beta: float, c: int, X: np.ndarray, first: int
) -> None:  # pragma: no cover (compiled)
    """Householder reflector c, I − β·v·vᵀ with v = V[c:, c], applied in place to the columns
    ``first`` … of X (rows c … : the others are untouched by it)."""
    for j in range(first, X.shape[1]):
        dot = 0.0
        for r in range(c, X.shape[0]):
            dot += V[r, c] * X[r, j]
        dot *= beta
        for r in range(c, X.shape[0]):
            X[r, j] -= dot * V[r, c]


#: λ² not known yet for :func:`_weighted_dls_pinv_qr`.
_UNKNOWN = -1.0


@kernel(
    numba.boolean(array_in(2), array_in(1), numba.float64, numba.float64, numba.float64[:, ::1])
)
def _weighted_dls_pinv_qr(
    jac: np.ndarray, weights: np.ndarray, lam_sq: float, bound: float, out: np.ndarray
) -> bool:  # pragma: no cover (compiled)
    r""":func:`weighted_dls_pinv` of a (k, m) ``jac`` (k ≤ m) and the (m,) diagonal of W from
    one Householder QR, written into ``out`` (m, k) (a returned array costs more); False
    where it cannot be formed so (``weights`` of another size, an entry of ``jac`` not
    finite, or undamped and rank-deficient: the SVD's cases), ``out`` then unspecified.
    ``lam_sq`` :data:`_UNKNOWN`: λ² = 0 where :func:`least_singular_sq_above` of ``jac`` and
    ``bound`` (ε²) holds (:func:`damping_sq`'s precheck), else False (then compute λ²).

    With :math:`A = J W^{-1/2}` and :math:`M = [A^T; \lambda I_k] = QR` ((m + k) × k; Aᵀ
    alone when λ = 0): :math:`M^T M = A A^T + \lambda^2 I = R^T R` and :math:`A^T R^{-1} =
    Q_1`, the first m rows of Q, so :math:`J_W^* = W^{-1/2} Q_1 R^{-T}` — the damped inverse
    with the condition number of A, not squared (as the SVD form), in one compiled call
    instead of LAPACK's SVD (agrees with it to ~1e-15 relative)."""
    k, m = jac.shape
    if weights.shape[0] != m:
        return False
    for i in range(k):
        for j in range(m):
            if not math.isfinite(jac[i, j]):
                return False
    if lam_sq == _UNKNOWN:
        if not least_singular_sq_above(jac, bound):
            return False
        lam_sq = 0.0
    w_inv_sqrt = np.empty(m)
    for j in range(m):
        w_inv_sqrt[j] = 1.0 / math.sqrt(weights[j])  # IEEE's sqrt and quotient: numpy's bits
    rows = m + k if lam_sq > 0.0 else m
    M = np.zeros((rows, k))
    for i in range(k):
        for j in range(m):
            M[j, i] = jac[i, j] * w_inv_sqrt[j]
    if lam_sq > 0.0:
        lam = math.sqrt(lam_sq)
        for i in range(k):
            M[m + i, i] = lam
    V = np.zeros((rows, k))  # the reflectors, below and on the diagonal
    beta = np.zeros(k)
    scale = 0.0  # the largest |R_jj|
    for c in range(k):
        norm = 0.0
        for r in range(c, rows):
            norm += M[r, c] * M[r, c]
        norm = math.sqrt(norm)
        alpha = -norm if M[c, c] >= 0.0 else norm  # R_cc, of the sign that avoids cancelling
        for r in range(c, rows):
            V[r, c] = M[r, c]
        V[c, c] -= alpha
        v_sq = 0.0
        for r in range(c, rows):
            v_sq += V[r, c] * V[r, c]
        beta[c] = 2.0 / v_sq if v_sq > 0.0 else 0.0
        _reflect(V, beta[c], c, M, c)
        if beta[c] == 0.0:  # the column is zero below its diagonal: R_cc = M_cc as it is
            alpha = M[c, c]
        M[c, c] = alpha
        scale = max(scale, abs(alpha))
    for c in range(k):  # a rank-deficient A (λ = 0): the SVD zeroes its 1/σ instead
        if not abs(M[c, c]) > 1e-13 * scale:
            return False
    Q = np.zeros((rows, k))  # Q₁ (and the rows below it): H_0 … H_{k−1} applied to [I; 0]
    for i in range(k):
        Q[i, i] = 1.0
    for c in range(k - 1, -1, -1):
        _reflect(V, beta[c], c, Q, 0)
    # X Rᵀ = Q₁, row by row (back substitution), then W^{-1/2} X
    for r in range(m):
        for j in range(k - 1, -1, -1):
            acc = Q[r, j]
            for i in range(j + 1, k):
                acc -= out[r, i] * M[j, i]
            out[r, j] = acc / M[j, j]
        for j in range(k):
            out[r, j] *= w_inv_sqrt[r]
    return True


def _safe_inverse(sigma: np.ndarray) -> np.ndarray:
    """1/σ, with exact zeros mapped to 0 (undamped and rank-deficient: the pseudo-inverse)."""
    return np.divide(1.0, sigma, out=np.zeros_like(sigma), where=sigma > 0.0)


def smallest_singular_value(jac: np.ndarray) -> float:
    """σ_min of a (k, m) matrix, k ≤ m (0 when k > m, i.e. rank-deficient by shape)."""
    if jac.shape[0] > jac.shape[1]:
        return 0.0
    return float(_singular_values(jac)[-1])


@kernel(numba.float64(array_in(2)))
def least_singular_sq(matrix: np.ndarray) -> float:  # pragma: no cover (compiled)
    """σ_min² of a (k, m) matrix over its min(k, m) singular values: the least eigenvalue of
    the smaller Gram matrix (at least 0). One compiled call (~3 µs for 6 × 6, a third of
    numpy's SVD), for the qp mode's tick. The Gram matrix squares the condition number, so
    σ_min is good to ~1e-8·σ_max here, enough for the arm's damping threshold (0.1); Eq. (12)'s
    own σ_min (ε = 1e-3, the closed form's tests at 1e-12) keeps
    :func:`smallest_singular_value`'s SVD."""
    a = np.ascontiguousarray(matrix)
    gram = a @ a.T if a.shape[0] <= a.shape[1] else a.T @ a
    return max(np.linalg.eigvalsh(gram)[0], 0.0)


def weighted_dls_null_projector(
    jac: np.ndarray,
    weights: np.ndarray,
    epsilon: float,
    lambda_max: float,
    lam_sq: float | None = None,
    pinv: np.ndarray | None = None,
) -> np.ndarray:
    r"""N = I − J_W*·J of Eq. (19), accurate in the weighted frame where (J_0p N)_W* acts.

    The damped inverse of J_0p·N sees N as :math:`W^{1/2} N W^{-1/2}` and amplifies its
    errors by up to 1/λ_max² = 1e6. I − J*·J in float64 is accurate entry by entry (1e-15),
    but that frame multiplies entry (i, j) by sqrt(w_i/w_j), up to 1e5: 3e-11 there, 2e-5 in
    u with a stretched arm and base-priority weights. Damped (λ > 0), N is therefore formed
    from the SVD :math:`J W^{-1/2} = U \Sigma V^T` (V square) as
    :math:`W^{1/2} N W^{-1/2} = V \mathrm{diag}(\lambda^2/(\sigma_i^2 + \lambda^2), 1, \dots)
    V^T`: at most 3e-13 off in that frame (the SVD's own backward error). Undamped (λ = 0), it
    stays I − J*·J as in the closed form: J·J* = I to rounding there, so J_0p·N stays O(eps)
    for a point whose velocity is a combination of the end effector's (J_0p = C·J, a wrist
    link), which the SVD form does not guarantee (4e-9 instead of 1e-11 off in u).

    Args:
        jac: (k, m) matrix with k ≤ m (J of the end-effector task).
        weights: (m,) positive diagonal of W.
        epsilon: Singular-value threshold ε of Eq. (12).
        lambda_max: Largest damping factor λ_max.
        lam_sq: λ² of ``jac`` if already known (:func:`dls_damping_sq` of its σ_min).
        pinv: :func:`weighted_dls_pinv` of the same arguments if already known (used
            undamped).

    Returns:
        The (m, m) matrix N, with J_W* as in :func:`weighted_dls_pinv`.
    """
    if lam_sq is None:
        lam_sq = damping_sq(jac, epsilon, lambda_max)
    if lam_sq == 0.0:
        if pinv is None:
            pinv = weighted_dls_pinv(jac, weights, epsilon, lambda_max, lam_sq)
        return np.eye(weights.size) - pinv @ jac
    w_sqrt = np.sqrt(weights)
    _, sigma, Vt = _svd(jac / w_sqrt[None, :], full=True)
    kept = np.ones(weights.size)  # the part of each right-singular direction N keeps
    kept[: sigma.size] = lam_sq / (sigma**2 + lam_sq)
    return ((Vt.T * kept[None, :]) / w_sqrt[:, None]) @ (Vt * w_sqrt[None, :])
