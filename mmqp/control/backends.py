"""QP backends: which are installed, their tolerances in one table, and a solve call that never raises."""

from __future__ import annotations

import math
import threading
import warnings
from typing import Any

import daqp
import numpy as np
import qpsolvers
import quadprog

from ..errors import unknown_name
from .daqp_form import daqp_form

#: Per-backend options. The iterative solvers (osqp, proxqp, clarabel, piqp) stop at 1e-9 to
#: 1e-10; :func:`refine` then solves the KKT system of their active set exactly, which is what
#: makes every backend agree with the closed form to 1e-8–1e-6 for weights in [1e-2, 1e5]
#: (docs/theory.md, "Numerics"; daqp and quadprog are exact
#: active-set solvers already).
TOLERANCES: dict[str, dict[str, Any]] = {
    "daqp": {"primal_tol": 1e-10},  # default 1e-6: equality residuals of 7e-10 were accepted
    "quadprog": {},
    "osqp": {
        "eps_abs": 1e-9,
        "eps_rel": 1e-9,
        # Off: osqp 1.x prints "Polishing not needed" on stdout for every solve without an
        # active set, whatever `verbose` says (osqp/osqp#785); :func:`refine` polishes anyway.
        "polishing": False,
        "max_iter": 100_000,
        "verbose": False,
    },
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0, "verbose": False},
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "verbose": False},
    "piqp": {"eps_abs": 1e-9, "eps_rel": 1e-9, "verbose": False},
    "highs": {},
}


def available_backends() -> list[str]:
    """Names of the installed qpsolvers backends mmqp can use (daqp first)."""
    installed = set(qpsolvers.available_solvers)
    return [name for name in TOLERANCES if name in installed]


def check_backend(name: str) -> str:
    """Return ``name`` if installed, else raise listing the installed ones."""
    if name not in available_backends():
        raise unknown_name("QP backend", name, available_backends())
    return name


def scaled(problem: qpsolvers.Problem, scale: np.ndarray) -> qpsolvers.Problem:
    """The same QP in the variable z with x = diag(scale)·z (a diagonal preconditioner).

    The objective is also divided by its largest diagonal entry, which leaves the minimiser
    unchanged and keeps the Hessian of order one for solvers with absolute thresholds.
    """
    D = np.asarray(scale, dtype=float)
    P = problem.P * D[:, None] * D[None, :]
    factor = 1.0 / max(float(np.max(np.abs(np.diag(P)))), 1e-300)
    G, h = problem.G, problem.h
    if G is not None and h is not None:
        G, h = unit_rows(G * D[None, :], h)
    A, b = problem.A, problem.b
    if A is not None and b is not None:
        A, b = unit_rows(A * D[None, :], b)
    return qpsolvers.Problem(P * factor, problem.q * D * factor, G, h, A, b)


def equilibrated(problem: qpsolvers.Problem, scale: np.ndarray) -> np.ndarray:
    """``scale`` corrected so that the scaled Hessian diag(scale)·P·diag(scale) has a unit
    diagonal (Jacobi; variables without curvature keep their scale).

    A term the preconditioner does not know of, such as zone 1's arm freeze (a cost 1e9 times
    the base's), would otherwise leave the other variables' objective of order 1e-8 once
    :func:`scaled` divides by the largest diagonal entry: under the absolute thresholds of
    the iterative solvers, whose points then looked optimal on a wrong active set. The exact
    active-set solvers (daqp, quadprog) keep the plain preconditioner: at the paper's extreme
    weights (1e5 against 1e-5) quadprog was 30× less accurate with the correction.
    """
    D = np.asarray(scale, dtype=float)
    diag = np.diag(problem.P) * D * D
    curved = diag > 0.0
    return np.where(curved, D / np.sqrt(np.where(curved, diag, 1.0)), D)


def unit_rows(M: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of M·x (≤ or =) rhs divided by their norms (zero rows kept as they are)."""
    norms = np.sqrt(np.add.reduce(M * M, axis=1))  # np.linalg.norm(M, axis=1), bit for bit
    norms[norms == 0.0] = 1.0
    return M / norms[:, None], rhs / norms


def solve(
    problem: qpsolvers.Problem, backend: str, scale: np.ndarray | None = None
) -> tuple[np.ndarray | None, str]:
    """Solve a QP; returns ``(x, note)`` or ``(None, reason)``, never raises, never returns NaN.

    ``note`` is empty when the backend solved the problem as given; it names every retry and
    refinement otherwise (the raw problem after the preconditioned one failed, the KKT polish
    of an iterative backend's point, the exact KKT solve of the inactive set).

    Args:
        problem: The QP in x.
        backend: qpsolvers backend name.
        scale: Optional diagonal preconditioner: the backend solves for z, x = scale·z. If
            the backend fails on the preconditioned problem, the raw problem is tried too
            (with extreme weights the preconditioned equalities can look rank-deficient to
            an active-set solver's thresholds), and the note says so.
    """
    if scale is not None:
        if backend == "daqp":  # scaled inside its compiled form
            x, note = _daqp(problem, scale)
        else:
            if backend not in _DIRECT:  # the exact active-set solvers keep it as it is
                scale = equilibrated(problem, scale)
            x, note = _solve_once(scaled(problem, scale), backend)
            x = None if x is None else x * scale
            if x is not None and backend not in _DIRECT and not feasible(problem, x):
                # An iterative backend's tolerance holds in the preconditioned rows: a point
                # within it may still miss a bound of the problem itself (an acceleration
                # limit by 2e-5 of its step), which the controller's guard would brake on.
                x, note = None, f"{backend} returned a point outside the unscaled bounds"
        if x is not None:
            return x, note
        x, note_raw = _solve_once(problem, backend)
        if x is not None:
            return x, _join(f"preconditioned problem: {note}; the raw problem was solved", note_raw)
        reason = f"{note} (raw problem: {note_raw})"
    else:
        x, reason = _solve_once(problem, backend)
        if x is not None:
            return x, reason
    # Last resort, reported: the KKT system with no inequality active, accepted only if it is
    # feasible (then it is the QP's optimum). Active-set solvers can misjudge feasibility of
    # QPs whose Hessian spans 1e-5..1e5 (the paper's extreme weights).
    none_active = np.array([], dtype=int)
    candidate, outside = _kkt_candidate(problem, none_active)
    if candidate is None and scale is not None and not outside:  # the same point, scaled
        z = _kkt_on(scaled(problem, scale), none_active)
        candidate = None if z is None else z * scale
    if candidate is not None:
        return candidate, f"{reason}; solved by the KKT system of the inactive set instead"
    return None, reason


def _join(*notes: str) -> str:
    return "; ".join(note for note in notes if note)


def _solve_once(target: qpsolvers.Problem, backend: str) -> tuple[np.ndarray | None, str]:
    """One backend call: ``(x, note)`` (note non-empty for a refinement) or ``(None, reason)``."""
    direct = _DIRECT.get(backend)
    if direct is not None:
        return direct(target)
    try:
        with warnings.catch_warnings():
            # Backends' own chatter (sparse conversion, "max iterations", "insufficient
            # progress"): the outcome is reported through the returned reason instead.
            warnings.simplefilter("ignore")
            solution = qpsolvers.solve_problem(
                target, solver=backend, **TOLERANCES.get(backend, {})
            )
    except Exception as exc:
        return None, f"{backend} raised {type(exc).__name__}: {exc}"
    if solution.x is None or not np.all(np.isfinite(solution.x)):
        return None, f"{backend} found no solution (infeasible or failed)"
    x = np.asarray(solution.x, dtype=float)
    duals = None if solution.z is None else np.asarray(solution.z, dtype=float)
    refined, verified = refine(target, x, duals=duals)
    if verified:  # the iterative backends' polish: the exact optimum of their active set
        if solution.found:
            return refined, ""
        return refined, (
            f"{backend} reported no solution; the KKT solve of its active set was verified optimal"
        )
    if solution.found and feasible(target, x):
        return x, ""
    what = "returned an infeasible point" if solution.found else "found no solution"
    return None, f"{backend} {what} (infeasible or failed)"


def _daqp(
    problem: qpsolvers.Problem, scale: np.ndarray | None = None
) -> tuple[np.ndarray | None, str]:
    """daqp called directly on :func:`~mmqp.control.daqp_form.daqp_form` (x = scale·z)."""
    form_in = getattr(problem, "_daqp_form_in", None)  # a TickProblem forms it from its rows
    if scale is not None:
        D = scale
    elif form_in is not None:
        D = np.ones(problem.S.shape[1])  # type: ignore[attr-defined]
    else:
        D = np.ones(problem.q.size)
    form = None
    if form_in is not None:  # into this thread's buffers, which daqp reads right away
        buffers = getattr(_FORMS, "buffers", None)
        if buffers is None:
            buffers = _FORMS.buffers = {}
        form = form_in(D, buffers)
    if form is None:
        P, c, G, h, A, b = problem.P, problem.q, problem.G, problem.h, problem.A, problem.b
        n = c.size
        empty = _EMPTY.get(n)
        if empty is None:
            empty = _EMPTY[n] = (np.zeros((0, n)), np.zeros(0))
        G, h = (G, h) if G is not None and h is not None else empty
        A, b = (A, b) if A is not None and b is not None else empty
        form = daqp_form(P, c, G, h, A, b, D)
    try:  # form: (H, f, M, bupper, blower, sense)
        z, _, exitflag, _ = daqp.solve(*form, **_DAQP_SETTINGS)
    except Exception as exc:
        return None, f"daqp raised {type(exc).__name__}: {exc}"
    if exitflag != _DAQP_OPTIMAL:
        return None, f"daqp exit flag {exitflag} (infeasible or failed)"
    return D * z, ""  # optimal: finite, feasible to daqp's primal tolerance


_DAQP_OPTIMAL = 1
_FORMS = threading.local()  # per thread: {n: daqp's H, f, M, bounds, senses}, rewritten per solve
_EMPTY: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _quadprog(problem: qpsolvers.Problem) -> tuple[np.ndarray | None, str]:
    """quadprog called directly (equalities first, then −G x ≥ −h)."""
    P, c, G, h, A, b = problem.P, problem.q, problem.G, problem.h, problem.A, problem.b
    parts, rhs, meq = [], [], 0
    if A is not None and b is not None:
        parts.append(A)
        rhs.append(b)
        meq = b.size
    if G is not None and h is not None:
        parts.append(-G)
        rhs.append(-h)
    try:
        if parts:
            C = np.concatenate(parts)
            x = quadprog.solve_qp(P, -c, C.T.copy(), np.concatenate(rhs), meq)[0]
        else:
            x = quadprog.solve_qp(P, -c)[0]
    except Exception as exc:
        return None, f"quadprog raised {type(exc).__name__}: {exc}"
    if not math.isfinite(float(x @ x)):
        return None, "quadprog returned a non-finite point"
    return np.asarray(x, dtype=float), ""


#: daqp's settings: those of the table and an iteration cap.
_DAQP_SETTINGS = {**TOLERANCES["daqp"], "iter_limit": 1000}
#: Backends called directly rather than through qpsolvers (the exact active-set solvers).
_DIRECT = {"daqp": _daqp, "quadprog": _quadprog}


def feasible(problem: qpsolvers.Problem, x: np.ndarray, rtol: float = 1e-9) -> bool:
    """Whether x meets the equalities and inequalities to ``rtol`` of each row's scale.

    A row's scale is ``‖row‖·‖x‖ + |rhs|``: backends have reported ``found`` at points whose
    equality residual was of the order of the right-hand side itself.
    """
    norm_x = float(np.linalg.norm(x))
    for M, rhs, equality in ((problem.A, problem.b, True), (problem.G, problem.h, False)):
        if M is None or rhs is None:
            continue
        scale = np.linalg.norm(M, axis=1) * norm_x + np.abs(rhs) + 1e-300
        residual = M @ x - rhs
        bad = np.abs(residual) if equality else residual
        if np.any(bad > rtol * scale):
            return False
    return True


def refine(
    problem: qpsolvers.Problem,
    x: np.ndarray,
    tol: float = 1e-7,
    duals: np.ndarray | None = None,
) -> tuple[np.ndarray, bool]:
    """Exact KKT solves on candidate active sets of ``x`` (polishing, for every backend).

    The candidates are the inequalities with ``G·x ≥ h − tol``; then, given the backend's
    inequality multipliers ``duals``, the k inequalities with the largest ratio of multiplier
    to slack, for k = 1 … n (an interior-point solver stops strictly inside its constraints,
    by more than ``tol`` where the objective is flat along them: clarabel 1 mm/s inside a
    limit whose multiplier was 8e-9); then none. The first candidate whose
    equality-constrained QP solution is feasible and has non-negative inequality multipliers
    is the optimum and is returned with ``True``; otherwise ``(x, False)``.
    """
    G, h = problem.G, problem.h
    none = np.array([], dtype=int)
    if G is None or h is None:
        candidate = _kkt_on(problem, none)
        return (x, False) if candidate is None else (candidate, True)
    slack = h - G @ x
    candidates = [np.flatnonzero(slack <= tol)]
    if duals is not None and duals.size == h.size and np.all(np.isfinite(duals)):
        with np.errstate(over="ignore"):  # a zero slack ranks first (inf)
            ratio = np.maximum(duals, 0.0) / np.maximum(slack, 1e-300)
        order = np.argsort(-ratio, kind="stable")
        candidates += [np.sort(order[:k]) for k in range(1, min(x.size, h.size) + 1)]
    candidates.append(none)
    tried: list[np.ndarray] = []
    for rows in candidates:
        if any(np.array_equal(rows, seen) for seen in tried):
            continue
        tried.append(rows)
        candidate = _kkt_on(problem, rows)
        if candidate is not None:
            return candidate, True
    return x, False


def _kkt_on(problem: qpsolvers.Problem, rows: np.ndarray) -> np.ndarray | None:
    """Solution of the QP with the inequalities ``rows`` as equalities, if it is the optimum."""
    return _kkt_candidate(problem, rows)[0]


#: Violation of an inequality, relative to its row's scale ‖G_i‖·‖x‖ + abs(h_i), beyond which a
#: KKT point is outside for certain: the iterative refinement moves it by orders of magnitude
#: less (a relative 1e-10 at the condition numbers of these QPs), so it is not refined.
OUTSIDE = 1e-6


def _kkt_candidate(problem: qpsolvers.Problem, rows: np.ndarray) -> tuple[np.ndarray | None, bool]:
    """:func:`_kkt_on`, and whether its first solve was already outside an inequality by more
    than :data:`OUTSIDE` (then no refinement is spent on it)."""
    P, c, G, h, A, b = problem.P, problem.q, problem.G, problem.h, problem.A, problem.b
    n = c.size
    C_parts = ([A] if A is not None else []) + ([G[rows]] if rows.size and G is not None else [])
    d_parts = ([b] if b is not None else []) + ([h[rows]] if rows.size and h is not None else [])
    C = np.vstack(C_parts) if C_parts else np.zeros((0, n))
    d = np.concatenate(d_parts) if d_parts else np.zeros(0)
    m = C.shape[0]
    kkt = np.block([[P, C.T], [C, np.zeros((m, m))]])
    rhs = np.concatenate([-c, d])
    try:
        sol = np.linalg.lstsq(kkt, rhs, rcond=1e-14)[0]
        if G is not None and h is not None:
            x = sol[:n]
            scale = np.sqrt(np.add.reduce(G * G, axis=1)) * float(np.linalg.norm(x)) + np.abs(h)
            if np.any(G @ x - h > OUTSIDE * scale):
                return None, True
        for _ in range(2):  # iterative refinement: the KKT matrix is ill-conditioned at 1e±5
            sol = sol + np.linalg.lstsq(kkt, rhs - kkt @ sol, rcond=1e-14)[0]
    except np.linalg.LinAlgError:
        return None, False
    x, mult = sol[:n], sol[n:]
    n_eq = 0 if A is None else A.shape[0]
    feasible = G is None or h is None or bool(np.all(G @ x <= h + 1e-10))
    equal = A is None or b is None or bool(np.all(np.abs(A @ x - b) <= 1e-10 * (1.0 + np.abs(b))))
    optimal = bool(np.all(mult[n_eq:] >= -1e-10))
    found = feasible and equal and optimal and bool(np.all(np.isfinite(x)))
    return (x if found else None), False
