"""mmqp: reactive, plan-free obstacle avoidance for non-holonomic mobile manipulators.

The main entry points: :class:`Robot` (model and kinematics), :func:`load_scenario`,
:func:`simulate` (closed loop, returns a :class:`Result`), :func:`sweep` (suites of scenes,
solvers and parameter grids on a process pool or Ray), :class:`Controller` (one tick at a
time, for real-time loops) and :func:`available_backends` (the installed QP backends).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .control.assemble import TickProblem
    from .control.backends import available_backends
    from .control.solution import Residuals, Status
    from .controller import SOLVERS, Command, Controller, ControllerState
    from .environment.scene import Scene
    from .errors import (
        InvalidInputError,
        MmqpError,
        RenderError,
        ScenarioError,
        SolverError,
        UnknownNameError,
    )
    from .params import Params
    from .robot import BaseGeometry, Robot, Segment
    from .scenario import Obstacle, Scenario, list_scenarios, load_scenario
    from .simulation import Result, simulate
    from .sweeps import sweep

#: Where each public name lives: imported on first use (PEP 562), so that ``import mmqp`` and
#: the command line's ``--help`` and ``list`` start at once, and the controller's modules
#: (MuJoCo, mink, qpsolvers, the compiled kernels) load when a name that needs them is used.
_LOCATIONS = {
    "TickProblem": "control.assemble",
    "available_backends": "control.backends",
    "Residuals": "control.solution",
    "Status": "control.solution",
    "SOLVERS": "controller",
    "Command": "controller",
    "Controller": "controller",
    "ControllerState": "controller",
    "Scene": "environment.scene",
    "InvalidInputError": "errors",
    "MmqpError": "errors",
    "RenderError": "errors",
    "ScenarioError": "errors",
    "SolverError": "errors",
    "UnknownNameError": "errors",
    "Params": "params",
    "BaseGeometry": "robot",
    "Robot": "robot",
    "Segment": "robot",
    "Obstacle": "scenario",
    "Scenario": "scenario",
    "list_scenarios": "scenario",
    "load_scenario": "scenario",
    "Result": "simulation",
    "simulate": "simulation",
    "sweep": "sweeps",
}


def __getattr__(name: str) -> Any:
    """The public name ``name``, its module imported on first use."""
    module = _LOCATIONS.get(name)
    if module is None:
        raise AttributeError(f"module 'mmqp' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # the next lookup is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LOCATIONS])


__version__ = "0.1.0"

__all__ = [
    "SOLVERS",
    "BaseGeometry",
    "Command",
    "Controller",
    "ControllerState",
    "InvalidInputError",
    "MmqpError",
    "Obstacle",
    "Params",
    "RenderError",
    "Residuals",
    "Result",
    "Robot",
    "Scenario",
    "ScenarioError",
    "Scene",
    "Segment",
    "SolverError",
    "Status",
    "TickProblem",
    "UnknownNameError",
    "__version__",
    "available_backends",
    "list_scenarios",
    "load_scenario",
    "simulate",
    "sweep",
]
