r"""Terms → the tick's QP in u = [v, ω, q̇]: each mink task's and limit's own output in Δq, mapped by Δq = S(θ)·u·dt.

Generic over any ``mink.Task`` (cost or equality) and ``mink.Limit``: mmqp's own terms and a
user's go through the same code. With the non-holonomic map S the Pfaffian equality
:math:`A(q)\Delta q = 0` holds identically (:math:`A S = 0`): its rows vanish and are left out,
one variable fewer than the problem in Δq, and the same minimiser.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, NamedTuple

import mink
import numpy as np
import qpsolvers

from ..tasks.velocity_task import VelocityTask
from .map_to_u import map_to_u

#: Relative size below which an equality row is taken as annihilated by S (then dropped when
#: its right-hand side vanishes too).
_VANISHING = 1e-12


class Term(NamedTuple):
    """One term of a tick's QP and the rows it contributed.

    Attributes:
        name: The term's class name.
        kind: ``"cost"``, ``"equality"`` or ``"inequality"``.
        term: The mink task or limit itself.
        rows: Its rows: of the stacked weighted residual (cost; None for a task whose
            objective is not a least-squares residual), of A (equality, after the rows S
            annihilates are left out) or of G (inequality).
    """

    name: str
    kind: Literal["cost", "equality", "inequality"]
    term: mink.Task | mink.Limit
    rows: slice | None


class TickProblem(qpsolvers.Problem):
    r"""The tick's QP in u, as a ``qpsolvers.Problem``: :math:`\min \tfrac12 u^T P u + q^T u`,
    :math:`G u \le h`, :math:`A u = b`.

    The objective is mink's divided by dt² (the minimiser is unchanged), so that the rows are
    velocities: a task row is ``cost·(J S u − v)``, a limit row ``G S u ≤ h/dt``.

    Attributes:
        terms: The :class:`Term` objects that built it, in order.
        scale: (nu,) diagonal preconditioner the backends solve with (u = scale·z), or None.
        S: (nv, nu) the map from u to q̇ at the tick's heading.
        dt: Control period in [s].
    """

    def __init__(
        self,
        P: np.ndarray,
        q: np.ndarray,
        G: np.ndarray | None,
        h: np.ndarray | None,
        A: np.ndarray | None,
        b: np.ndarray | None,
        parts: list[tuple[str, mink.Task | mink.Limit, int]],
        kept: np.ndarray,
        scale: np.ndarray | None,
        S: np.ndarray,
        dt: float,
    ) -> None:
        super().__init__(P, q, G, h, A, b)
        self._parts, self._kept = parts, kept
        self.scale = scale
        self.S = S
        self.dt = dt

    @property
    def terms(self) -> tuple[Term, ...]:
        """The terms in order (costs, equalities, inequalities), each with its rows."""
        out, rows = [], {"cost": 0, "equality": 0, "inequality": 0}
        eq_before = 0
        for kind, term, n in self._parts:
            start = rows[kind]
            if kind == "equality":  # rows S annihilates were left out
                n_kept = int(np.count_nonzero(self._kept[eq_before : eq_before + n]))
                eq_before += n
                n = n_kept
            rows[kind] = start + max(n, 0)
            span = None if n < 0 else slice(start, start + n)
            out.append(Term(type(term).__name__, kind, term, span))  # type: ignore[arg-type]
        return tuple(out)

    def term(self, name: str) -> Term:
        """The first term named ``name``; raises ``KeyError`` listing the terms."""
        for term in self.terms:
            if term.name == name:
                return term
        raise KeyError(f"no term '{name}'; the problem's terms: {[t.name for t in self.terms]}")


def assemble(
    configuration: mink.Configuration,
    S: np.ndarray,
    dt: float,
    tasks: Sequence[mink.Task],
    constraints: Sequence[mink.Task] = (),
    limits: Sequence[mink.Limit] = (),
    scale: np.ndarray | None = None,
) -> TickProblem:
    """The QP in u of ``tasks`` (costs), ``constraints`` (equalities) and ``limits``.

    Each term's own mink output (``compute_qp_residual`` or ``compute_qp_objective``,
    ``compute_jacobian`` and ``compute_error``, ``compute_qp_inequalities``) in Δq, stacked
    and mapped to u by :func:`~mmqp.control.map_to_u.map_to_u`.

    Args:
        configuration: The mink configuration at the tick's q (kinematics computed).
        S: (nv, nu) map u → q̇ (Eq. 2 extended by the arm).
        dt: Control period in [s]; given to every :class:`~mmqp.tasks.VelocityTask` here.
        tasks: Costs: any mink task (least-squares residual or dense objective).
        constraints: Tasks held as equalities, ``J Δq = −α e``.
        limits: Any mink limit, ``G Δq ≤ h``.
        scale: Optional (nu,) preconditioner stored with the problem.
    """
    nv = S.shape[0]
    parts: list[tuple[str, mink.Task | mink.Limit, int]] = []
    jacobians, errors, mu = [], [], 0.0
    dense: list[tuple[np.ndarray, np.ndarray]] = []
    for task in tasks:
        if isinstance(task, VelocityTask):
            task.set_dt(dt)
        residual = task.compute_qp_residual(configuration)
        if residual is None:  # a dense objective, mapped as it is
            dense.append(task.compute_qp_objective(configuration))
            parts.append(("cost", task, -1))
            continue
        jacobians.append(residual[0])
        errors.append(residual[1])
        mu += residual[2]
        parts.append(("cost", task, residual[1].size))
    rows_A, rows_b = [], []
    for task in constraints:
        if isinstance(task, VelocityTask):
            task.set_dt(dt)
        rows_A.append(task.compute_jacobian(configuration))
        rows_b.append(-task.gain * task.compute_error(configuration))
        parts.append(("equality", task, rows_b[-1].size))
    rows_G, rows_h = [], []
    for limit in limits:
        constraint = limit.compute_qp_inequalities(configuration, dt)
        n = 0
        if constraint.G is not None and constraint.h is not None:
            rows_G.append(constraint.G)
            rows_h.append(constraint.h)
            n = constraint.h.size
        parts.append(("inequality", limit, n))
    P, c, A, b, kept, G, h = map_to_u(
        _stack(jacobians, nv),
        _stack(errors),
        mu,
        _stack(rows_A, nv),
        _stack(rows_b),
        _stack(rows_G, nv),
        _stack(rows_h),
        S,
        dt,
        _VANISHING,
    )
    for H_dense, c_dense in dense:  # dt²·SᵀHS / dt² and dt·Sᵀc / dt²
        P += S.T @ H_dense @ S
        c += (c_dense @ S) / dt
    return TickProblem(
        P,
        c,
        G if h.size else None,
        h if h.size else None,
        A if b.size else None,
        b if b.size else None,
        parts,
        kept,
        scale,
        S,
        dt,
    )


def _stack(blocks: list[np.ndarray], width: int | None = None) -> np.ndarray:
    """The blocks stacked (rows), or an empty (0, width) / (0,) array."""
    if not blocks:
        return np.zeros((0, width)) if width is not None else np.zeros(0)
    return blocks[0] if len(blocks) == 1 else np.concatenate(blocks)
