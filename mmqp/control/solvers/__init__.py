"""One solver class per mode behind one protocol, chosen by name from :data:`SOLVERS`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import mink
import numpy as np

from ...errors import unknown_name
from ...params import Params
from ...robot import Robot
from ..situation import Situation
from ..solution import Solution
from .closed_form import ClosedFormSolver
from .qp import QPSolver
from .qp_equivalent import QPEquivalentSolver


class Solver(Protocol):
    """What the controller asks of a mode: a :class:`Solution` for the tick's situation.

    Constructed as ``Solver(robot, params, backend, dt, tasks, constraints, limits)``.
    """

    name: str

    def solve(self, q: np.ndarray, sit: Situation) -> Solution:
        """The command for configuration q in the situation ``sit``."""
        ...


#: The registry: each mode's solver class by name.
REGISTRY: dict[str, type[ClosedFormSolver] | type[QPEquivalentSolver] | type[QPSolver]] = {
    "closed_form": ClosedFormSolver,
    "qp_equivalent": QPEquivalentSolver,
    "qp": QPSolver,
}
#: The mode names.
SOLVERS = tuple(REGISTRY)


def make_solver(
    name: str,
    robot: Robot,
    params: Params,
    backend: str,
    dt: float,
    tasks: Sequence[mink.Task] = (),
    constraints: Sequence[mink.Task] = (),
    limits: Sequence[mink.Limit] = (),
) -> Solver:
    """The solver of mode ``name``; raises listing the modes if unknown."""
    if name not in REGISTRY:
        raise unknown_name("solver", name, SOLVERS)
    return REGISTRY[name](robot, params, backend, dt, tasks, constraints, limits)


__all__ = [
    "REGISTRY",
    "SOLVERS",
    "ClosedFormSolver",
    "QPEquivalentSolver",
    "QPSolver",
    "Solver",
    "make_solver",
]
