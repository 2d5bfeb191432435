"""mmqp: reactive, plan-free obstacle avoidance for non-holonomic mobile manipulators.

The main entry points: :class:`Robot` (model and kinematics), :func:`load_scenario`,
:func:`simulate` (closed loop, returns a :class:`Result`), :func:`sweep` (suites of scenes,
solvers and parameter grids on a process pool or Ray), :class:`Controller` (one tick at a
time, for real-time loops) and :func:`available_backends` (the installed QP backends).
"""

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
