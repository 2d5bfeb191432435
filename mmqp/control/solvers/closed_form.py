"""The ``closed_form`` mode: the paper's law (Eqs. 7–9, 17–20) with its saturation and stop."""

from __future__ import annotations

from collections.abc import Sequence

import mink
import numpy as np

from ...errors import InvalidInputError
from ...params import Params
from ...robot import Robot
from ..closed_form import clip_to_limits, closed_form_velocity
from ..situation import Situation
from ..solution import Solution, Status


def refuse_extra_terms(mode: str, *terms: Sequence[object]) -> None:
    """Extra mink terms enter the ``qp`` mode only: the other modes are the paper's law."""
    if any(terms):
        raise InvalidInputError(
            f"extra tasks, constraints and limits enter the 'qp' mode only; {mode} is the "
            f"paper's law (use solver='qp')"
        )


def stop_reason(sit: Situation) -> str:
    """Why the closed form and qp_equivalent stop: the nearest distance below r_min."""
    return f"distance {sit.distance:.4f} m below r_min = {sit.radii.r_min:.4f} m: stop"


class ClosedFormSolver:
    """The paper's closed-form controller: a stop below r_min, else the law, then clipping.

    Args:
        robot: The robot.
        params: Controller parameters.
        backend: Unused (no QP).
        dt: Unused (the law is a velocity).
        tasks, constraints, limits: Must be empty: extra mink terms enter the ``qp`` mode only.
    """

    name = "closed_form"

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
        self.robot, self.params = robot, params
        self._u_max = params.u_max(robot.n_arm)

    def solve(self, q: np.ndarray, sit: Situation) -> Solution:
        """The saturated law, a stop below r_min, or a stop on a non-finite velocity."""
        critical = sit.critical
        if critical.distance < critical.radii.r_min:
            return Solution(np.zeros(self.robot.nu), Status.STOP, stop_reason(sit))
        u = closed_form_velocity(q, sit, self.params, self.robot.n_arm)  # a new array
        clipped, finite = clip_to_limits(u, self._u_max, u)  # the paper's saturation, in place
        if not finite:
            reason = "closed form produced a non-finite velocity"
            return Solution(np.zeros(self.robot.nu), Status.FALLBACK_STOP, reason)
        if clipped:
            return Solution(u, Status.SATURATED, "clipped to the limits: the paper's saturation")
        return Solution(u, Status.OK)
