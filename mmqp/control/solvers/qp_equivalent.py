"""The ``qp_equivalent`` mode: the closed-form law term by term as QPs, within one velocity budget."""

from __future__ import annotations

from collections.abc import Sequence

import mink
import numpy as np

from ...params import Params
from ...robot import Robot
from ..qp_equivalent import QPWorkspace, solve_equivalent
from ..situation import Situation
from ..solution import Solution, Status
from .closed_form import refuse_extra_terms, stop_reason
from .qp import QPSolver


class QPEquivalentSolver:
    """The paper's law as QPs (:func:`~mmqp.control.qp_equivalent.solve_equivalent`).

    A stop below r_min as the closed form; when a term's QP fails, the ``qp`` mode's fallback
    chain (built on the first failure) with the reason.

    Args:
        robot: The robot.
        params: Controller parameters.
        backend: qpsolvers backend.
        dt: Control period in [s].
        tasks, constraints, limits: Must be empty: extra mink terms enter the ``qp`` mode only.
    """

    name = "qp_equivalent"

    def __init__(
        self,
        robot: Robot,
        params: Params,
        backend: str = "daqp",
        dt: float = 0.002,
        tasks: Sequence[mink.Task] = (),
        constraints: Sequence[mink.Task] = (),
        limits: Sequence[mink.Limit] = (),
    ) -> None:
        refuse_extra_terms(self.name, tasks, constraints, limits)
        self.robot, self.params, self.backend, self.dt = robot, params, backend, dt
        self.workspace = QPWorkspace.build(robot, params)
        self._fallback: QPSolver | None = None

    def solve(self, q: np.ndarray, sit: Situation) -> Solution:
        """The law's sum of QPs, a stop below r_min, or the qp mode's fallbacks."""
        if sit.distance < sit.radii.r_min:
            return Solution(np.zeros(self.robot.nu), Status.STOP, stop_reason(sit))
        u, note = solve_equivalent(
            self.workspace, q, sit, self.params, self.robot.n_arm, self.dt, self.backend
        )
        if u is not None:
            return Solution(u, Status.OK, note)
        if self._fallback is None:
            self._fallback = QPSolver(self.robot, self.params, self.backend, self.dt)
        return self._fallback.solve_fallbacks(q, sit, f"qp_equivalent: {note}")
