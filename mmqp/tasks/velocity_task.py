"""The velocity-target convention of every mmqp task, in one place: error e = −v·dt, so J·Δq = v·dt."""

from __future__ import annotations

import math

import mink
import numpy as np
import numpy.typing as npt
import qpsolvers
from mink.exceptions import IntegrationTimestepNotSet, TargetNotSet, TaskDefinitionError

#: The native float64 dtype (a target of another dtype keeps numpy's promotion of a float).
_FLOAT64 = np.dtype(np.float64)


def check_cost(cost: npt.ArrayLike, rows: int, name: str) -> np.ndarray:
    """``cost`` broadcast to (rows,), finite and ≥ 0, else mink's ``TaskDefinitionError``."""
    if isinstance(cost, (float, int)) and 0.0 <= cost < math.inf:  # the common, cheap case
        array = np.empty(rows)
        array.fill(cost)  # (np.full's own steps, without its Python layer)
        return array
    if type(cost) is np.ndarray and cost.shape == (rows,) and cost.dtype == np.float64:
        # A vector of the right shape (the other common case): finite and ≥ 0 iff its least
        # entry is ≥ 0 and its sum finite (a NaN makes the sum NaN); plain floats, as numpy's
        # reductions cost µs on a handful of entries.
        values = cost.tolist()
        if rows == 0 or (min(values) >= 0.0 and math.isfinite(sum(values))):
            return cost.copy()
    try:
        array = np.array(np.broadcast_to(np.asarray(cost, dtype=float), (rows,)))
    except (TypeError, ValueError) as exc:
        raise TaskDefinitionError(
            f"{name} cost must be a scalar or a ({rows},) vector, got {cost!r}"
        ) from exc
    if not np.all(np.isfinite(array)) or np.any(array < 0.0):
        raise TaskDefinitionError(f"{name} cost must be finite and >= 0, got {array}")
    return array


class VelocityTask(mink.Task):
    r"""A mink task whose target is a velocity :math:`v`: :math:`J(q)\,\Delta q = v\,dt`.

    mink's task dynamics are :math:`J\,\Delta q = -\alpha\,e` with gain α and a displacement
    as the decision variable, so a velocity target is the error :math:`e = -v\,dt`. This is
    the only place of that convention: every velocity task of mmqp derives from this class.

    ``dt`` enters only when the QP is built: mmqp's assembler
    (:func:`mmqp.control.assemble.assemble`) and :func:`mmqp.tasks.build_ik` call
    :meth:`set_dt` first. Until a target is set :meth:`compute_error` raises mink's
    ``TargetNotSet``; until a dt is set, ``IntegrationTimestepNotSet``. The gain is mink's α
    and fixed at 1 (the target velocity itself); the number of rows is fixed per instance.

    Args:
        rows: Number of task rows.
        cost: Cost per row, a scalar or (rows,), finite and ≥ 0; its unit is 1/[target
            unit · s], so that the weighted residual is dimensionless.
    """

    def __init__(self, rows: int, cost: npt.ArrayLike = 1.0) -> None:
        self.rows = int(rows)
        super().__init__(cost=check_cost(cost, self.rows, type(self).__name__), gain=1.0)
        self.target: np.ndarray | None = None
        self.dt: float | None = None

    def set_cost(self, cost: npt.ArrayLike) -> None:
        """Cost per row (validated; 0 disables the task without changing its rows)."""
        self.cost = check_cost(cost, self.rows, type(self).__name__)

    def _assign_cost(self, cost: float | np.ndarray) -> None:
        """Cost per row as the controller computes it, taken without :func:`check_cost`: a
        finite float ≥ 0 for every row, or a new (rows,) float64 array of such, kept (not
        copied). Values from outside mmqp go through :meth:`set_cost`. A float the cost
        array was last filled with, that array still the cost, leaves it as it is."""
        if isinstance(cost, float):
            if cost != self._filled_with or self.cost is not self._filled:
                self._filled = self.cost = np.empty(self.rows)
                self.cost.fill(cost)
                self._filled_with = cost
        else:
            self.cost = cost

    def set_dt(self, dt: float) -> None:
        """The control period dt in [s] of the QP being built (> 0)."""
        if not dt > 0.0:
            raise TaskDefinitionError(f"{type(self).__name__}: dt must be > 0 s, got {dt!r}")
        self.dt = float(dt)

    def set_velocity(self, velocity: npt.ArrayLike) -> None:
        """The target velocity v, (rows,), in the task's units ([m/s], [rad/s] …)."""
        if type(velocity) is np.ndarray and velocity.dtype == np.float64 and velocity.ndim == 1:
            target = velocity.copy()  # the caller keeps its own
        else:
            target = np.array(velocity, dtype=float).reshape(-1)
        # (a sum is finite iff every entry is, short of 1e308 in the task's units)
        if target.shape != (self.rows,) or not math.isfinite(sum(target.tolist())):
            raise TaskDefinitionError(
                f"{type(self).__name__} target must be a finite ({self.rows},) vector, "
                f"got {velocity!r}"
            )
        self.target = target

    def _assign_velocity(self, velocity: np.ndarray) -> None:
        """The target velocity as the controller computes it, taken without the checks of
        :meth:`set_velocity`: a finite (rows,) float64 array, kept (not copied; the caller
        does not change it). Values from outside mmqp go through :meth:`set_velocity`."""
        self.target = velocity

    #: dt of :attr:`_minus_dt`, the 0-d array −dt a float64 target is multiplied by (numpy
    #: takes it faster than a float, with the same product; another dtype keeps the float's
    #: promotion).
    _dt_of: float | None = None
    _minus_dt: np.ndarray
    #: The array :meth:`_assign_cost` last filled, and the float it was filled with.
    _filled: np.ndarray | None = None
    _filled_with: float | None = None

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        """mink's error of a velocity target: e = −v·dt."""
        if self.target is None:
            raise TargetNotSet(type(self).__name__)
        dt = self.dt
        if dt is None:
            raise IntegrationTimestepNotSet(type(self).__name__)
        if self.target.dtype is not _FLOAT64:
            return self.target * -dt
        if dt != self._dt_of:
            self._minus_dt, self._dt_of = np.array(-dt), dt
        return self.target * self._minus_dt


def set_dt(tasks: list[mink.Task] | tuple[mink.Task, ...], dt: float) -> None:
    """Give every :class:`VelocityTask` among ``tasks`` the control period dt in [s]."""
    for task in tasks:
        if isinstance(task, VelocityTask):
            task.set_dt(dt)


def build_ik(
    configuration: mink.Configuration,
    tasks: list[mink.Task],
    dt: float,
    limits: list[mink.Limit] | None = None,
    constraints: list[mink.Task] | None = None,
) -> qpsolvers.Problem:
    """``mink.build_ik`` (no damping) after giving the velocity tasks their dt: the QP in Δq."""
    set_dt([*tasks, *(constraints or [])], dt)
    return mink.build_ik(
        configuration, tasks, dt, damping=0.0, limits=limits or [], constraints=constraints
    )
