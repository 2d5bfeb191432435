r"""Terms → the tick's QP in u = [v, ω, q̇]: each mink task's and limit's own output in Δq, mapped by Δq = S(θ)·u·dt.

Generic over any ``mink.Task`` (cost or equality) and ``mink.Limit``: mmqp's own terms and a
user's go through the same code. With the non-holonomic map S the Pfaffian equality
:math:`A(q)\Delta q = 0` holds identically (:math:`A S = 0`): its rows vanish and are left out,
one variable fewer than the problem in Δq, and the same minimiser. A caller that knows an
equality to be such (its own Pfaffian task) names it ``annihilated``: it is not even
computed, and its residual is measured from its rows the caller already has
(:meth:`TickProblem.residuals`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal, NamedTuple

import mink
import numpy as np
import qpsolvers

from ..tasks.velocity_task import VelocityTask
from .daqp_form import fill_daqp_form_of_rows, form_views
from .map_to_u import map_to_u, row_residuals

#: mink's generic least-squares residual; a task that keeps it is weighted in the kernel.
_GENERIC_RESIDUAL = mink.Task.compute_qp_residual
#: Per task class: (keeps mink's generic residual, is a VelocityTask, keeps VelocityTask's own
#: set_dt). A dict lookup is cheaper than isinstance on an ABC, every tick.
_KINDS: dict[type, tuple[bool, bool, bool]] = {}


def _kind(task: mink.Task) -> tuple[bool, bool, bool]:
    cls = type(task)
    kind = _KINDS.get(cls)
    if kind is None:
        velocity = issubclass(cls, VelocityTask)
        kind = _KINDS[cls] = (
            cls.compute_qp_residual is _GENERIC_RESIDUAL,
            velocity,
            velocity and getattr(cls, "set_dt", None) is VelocityTask.set_dt,
        )
    return kind


#: numpy's float64 (a dtype is compared faster by identity than with a type).
_FLOAT64 = np.dtype(np.float64)
#: np.concatenate without its ``__array_function__`` dispatch (NEP 18's implementation, the
#: same C function), which runs a Python frame a call: the terms hand out ndarrays (a duck
#: array that overrides the protocol would be converted as by np.asarray).
_CONCATENATE: Callable[..., np.ndarray] = np.concatenate.__wrapped__  # type: ignore[attr-defined]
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


#: How a problem's rows came from its terms: the tasks, the cost array of each task with rows
#: (its size is the task's number of rows), the tasks with a dense objective, and
#: ``(kind, term, rows)`` of the equalities and limits in order.
_Layout = tuple[
    tuple[mink.Task, ...],
    list[np.ndarray],
    list[mink.Task],
    list[tuple[str, mink.Task | mink.Limit, int]],
]


class TickProblem(qpsolvers.Problem):
    r"""The tick's QP in u, as a ``qpsolvers.Problem``: :math:`\min \tfrac12 u^T P u + q^T u`,
    :math:`G u \le h`, :math:`A u = b`.

    The objective is mink's divided by dt² (the minimiser is unchanged), so that the rows are
    velocities: a task row is ``cost·(J S u − v)``, a limit row ``G S u ≤ h/dt``. The terms'
    rows are kept as mink gave them (in Δq); P, q, G, h, A and b are mapped to u by
    :func:`~mmqp.control.map_to_u.map_to_u` when first read, and daqp takes its form straight
    from the rows (:meth:`daqp_form`), in one compiled call.

    Attributes:
        terms: The :class:`Term` objects that built it, in order.
        scale: (nu,) diagonal preconditioner the backends solve with (u = scale·z), or None.
        S: (nv, nu) the map from u to q̇ at the tick's heading.
        dt: Control period in [s].
    """

    def __init__(
        self,
        stacks: tuple[np.ndarray, np.ndarray, int, int, float],
        dense: list[tuple[np.ndarray, np.ndarray]],
        layout: _Layout,
        scale: np.ndarray | None,
        S: np.ndarray,
        dt: float,
    ) -> None:
        # qpsolvers.Problem's fields are properties here (mapped on first use): its __init__
        # would only check and copy float64 arrays again.
        self._stacks, self._dense, self._layout = stacks, dense, layout
        self._u: tuple | None = None
        self.lb = self.ub = None
        self.scale = scale
        self.S = S
        self.dt = dt

    @property
    def _parts(self) -> list[tuple[str, mink.Task | mink.Limit, int]]:
        """``(kind, term, rows)`` of every term in order (rows −1: a dense objective)."""
        tasks, costs, dense_tasks, parts = self._layout
        sizes = iter(costs)  # one cost array per task with rows, of its number of rows
        return [
            ("cost", task, -1 if any(task is d for d in dense_tasks) else next(sizes).size)
            for task in tasks
        ] + parts

    def _mapped(self) -> tuple:
        if self._u is None:
            P, c, A, b, kept, G, h = map_to_u(*self._stacks, self.S, self.dt, _VANISHING)
            for H_dense, c_dense in self._dense:  # dt²·SᵀHS / dt² and dt·Sᵀc / dt²
                P += self.S.T @ H_dense @ self.S
                c += (c_dense @ self.S) / self.dt
            none = h.size == 0, b.size == 0
            self._u = (
                P,
                c,
                None if none[0] else G,
                None if none[0] else h,
                None if none[1] else A,
                None if none[1] else b,
                kept,
            )
        return self._u

    def with_bounds(self, limit: mink.Limit, h: np.ndarray) -> TickProblem:
        """The same problem with ``limit``'s right-hand side replaced by ``h`` (its rows G
        unchanged): a retry that only moves a limit's bounds needs no new assembly.

        Raises:
            KeyError: ``limit`` is not one of the problem's limits.
            ValueError: ``h`` has another size than the limit's rows.
        """
        R, v, n_cost, n_equal, mu = self._stacks
        start = n_cost + n_equal
        for kind, term, n in self._layout[3]:  # the equalities', then the limits'
            if kind != "inequality":
                continue
            if term is limit:
                if h.shape != (n,):
                    raise ValueError(f"{type(limit).__name__} has {n} rows; h has shape {h.shape}")
                values = v.copy()
                values[start : start + n] = h
                stacks = (R, values, n_cost, n_equal, mu)
                return TickProblem(stacks, self._dense, self._layout, self.scale, self.S, self.dt)
            start += n
        raise KeyError(f"{type(limit).__name__} is not a limit of this problem")

    P = property(lambda self: self._mapped()[0], doc="(nu, nu) Hessian in u.")
    q = property(lambda self: self._mapped()[1], doc="(nu,) linear term in u.")
    G = property(lambda self: self._mapped()[2], doc="Inequality rows in u, or None.")
    h = property(lambda self: self._mapped()[3], doc="Inequality bounds, or None.")
    A = property(lambda self: self._mapped()[4], doc="Equality rows in u, or None.")
    b = property(lambda self: self._mapped()[5], doc="Equality right-hand sides, or None.")

    def daqp_form(self, D: np.ndarray) -> tuple[np.ndarray, ...] | None:
        """daqp's ``(H, f, M, bupper, blower, sense)`` in z, u = D·z, straight from the rows
        (:func:`~mmqp.control.daqp_form.fill_daqp_form_of_rows`), in new arrays; None once the
        problem is mapped or with a dense task (then daqp's form is taken from P, q, G, h, A, b)."""
        return self._daqp_form_in(D, {})

    def _daqp_form_in(
        self, D: np.ndarray, buffers: dict[int, tuple[np.ndarray, ...]]
    ) -> tuple[np.ndarray, ...] | None:
        """:meth:`daqp_form` written into ``buffers`` (per number of variables, grown as
        needed): views that the next call with the same buffers rewrites, for a solve that
        uses them at once."""
        if self._u is not None or self._dense:
            return None
        R, v, r, m, mu = self._stacks
        n = D.size  # (len and size: no shape tuple built)
        rows = len(R) - r
        out = buffers.get(n)
        if out is None or len(out[4]) < rows:
            out = buffers[n] = form_views(n, rows)
        work, sense, H, f, M, bu, bl = out
        k = fill_daqp_form_of_rows(R, v, r, m, mu, self.S, self.dt, _VANISHING, D, work, sense)
        end = n + k
        return H, f, M[:k], bu[:end], bl[:end], sense[:end]

    def residuals(self, u: np.ndarray, pfaffian: np.ndarray) -> tuple[float, float, float]:
        """``(|a·S u|, max |A u − b|, max(G u − h, 0))``: ``pfaffian`` (k ≥ 1, nv) the rows of the
        equalities ``assemble`` left out as ``annihilated`` (their own Jacobians at the tick's
        q), a its first, the Pfaffian row; the equality residual counts them with A's rows."""
        R, v, r, m, _ = self._stacks
        return row_residuals(R, v, r, m, self.S, self.dt, pfaffian, u)

    @property
    def terms(self) -> tuple[Term, ...]:
        """The terms in order (costs, equalities, inequalities), each with its rows."""
        out, rows = [], {"cost": 0, "equality": 0, "inequality": 0}
        eq_before = 0
        kept = self._mapped()[6]
        for kind, term, n in self._parts:
            start = rows[kind]
            if kind == "equality":  # rows S annihilates were left out
                n_kept = int(np.count_nonzero(kept[eq_before : eq_before + n]))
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
    annihilated: Sequence[mink.Task] = (),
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
        annihilated: Those of ``constraints`` that S annihilates identically, ``A(q) S(q) = 0``
            with a zero error at every q (the Pfaffian of the base S maps): listed among the
            terms with no rows, their rows and errors not computed (the rows would be left out).
    """
    rows: list[np.ndarray] = []  # every term's rows in Δq: tasks, equalities, limits
    rhs: list[np.ndarray] = []  # their α·e and h, then the tasks' costs
    costs: list[np.ndarray] = []  # one per task with rows, of its size (the layout reads it)
    parts: list[tuple[str, mink.Task | mink.Limit, int]] = []  # the equalities and limits
    mu = 0.0
    dense: list[tuple[np.ndarray, np.ndarray]] = []
    dense_tasks: list[mink.Task] = []
    dt_set = float(dt) if dt > 0.0 else None  # VelocityTask.set_dt's value (it refuses dt ≤ 0)
    kinds = _KINDS
    for task in tasks:
        generic, velocity, own_dt = kinds.get(type(task)) or _kind(task)
        if own_dt and dt_set is not None:
            task.dt = dt_set  # type: ignore[attr-defined]
        elif velocity:
            task.set_dt(dt)  # type: ignore[attr-defined]
        if generic:  # mink's own residual (cost·J, cost·(−α e), LM term), weighted in the kernel
            error = task.compute_error(configuration)  # the kernel takes −α·e with α = 1
            if task.gain != 1.0 or task.lm_damping:
                if task.gain != 1.0:
                    error = task.gain * error
                if task.lm_damping:
                    weighted = task.cost * error
                    mu += task.lm_damping * float(weighted @ weighted)
            rows.append(task.compute_jacobian(configuration))
            rhs.append(error)
            costs.append(task.cost)
            continue
        residual = task.compute_qp_residual(configuration)
        if residual is None:  # a dense objective, mapped as it is
            dense.append(task.compute_qp_objective(configuration))
            dense_tasks.append(task)
            continue
        rows.append(residual[0])
        rhs.append(-residual[1])  # mink's weighted error is already −α·e
        costs.append(np.ones(residual[1].size))
        mu += residual[2]
    n_equal = 0
    for task in constraints:
        if task in annihilated:
            parts.append(("equality", task, 0))
            continue
        _, velocity, own_dt = kinds.get(type(task)) or _kind(task)
        if own_dt and dt_set is not None:
            task.dt = dt_set  # type: ignore[attr-defined]
        elif velocity:
            task.set_dt(dt)  # type: ignore[attr-defined]
        error = task.compute_error(configuration)
        rows.append(task.compute_jacobian(configuration))
        rhs.append(error if task.gain == 1.0 else task.gain * error)
        n = error.size
        parts.append(("equality", task, n))
        n_equal += n
    for limit in limits:
        G, h = limit.compute_qp_inequalities(configuration, dt)
        if h is not None and G is not None:
            rows.append(G)
            rhs.append(h)
            parts.append(("inequality", limit, h.size))
        else:
            parts.append(("inequality", limit, 0))
    # Stacked in new arrays (terms may hand out buffers they rewrite next tick; the problem
    # keeps its own copy): every row; the right-hand sides, then the costs.
    R = _CONCATENATE(rows) if rows else np.zeros((0, S.shape[0]))
    rhs += costs
    values = _CONCATENATE(rhs) if rhs else np.zeros(0)
    if values.dtype is not _FLOAT64:  # a user's integer costs
        values = values.astype(np.float64)
    # One cost per task row: the costs are what the values hold beyond one entry per row.
    stacks = (R, values, values.size - len(R), n_equal, mu)
    layout = (tuple(tasks), costs, dense_tasks, parts)  # (a tuple as it is, a list copied)
    return TickProblem(stacks, dense, layout, scale, S, dt)
