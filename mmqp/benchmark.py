"""Tick timing: ``Controller.step`` over a closed-loop run, interleaved with a bare ``mink.solve_ik`` as the yardstick."""

from __future__ import annotations

import cProfile
import math
import pstats
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mink
import numpy as np

from .controller import Controller, Stages
from .robot import Robot
from .scenario import Scenario
from .simulation import simulate

#: The targets of a tick's median as a ratio to the yardstick's, per solver, over whole runs
#: (docs/performance.md, "Targets").
TARGET_RATIO = {"qp": 0.5, "closed_form": 0.5}
#: The target of a ``qp`` tick's median on the ticks with active dampers (≥ 1 obstacle
#: damper row in its QP), as a ratio to the yardstick's median over the same ticks.
TARGET_ACTIVE_RATIO = 0.7
#: The target of a run's p99 over its median, on a quiet core.
TARGET_P99_OVER_MEDIAN = 2.0


class Yardstick:
    """A bare ``mink.solve_ik``: the end-effector frame task and two limits on the robot's model.

    The yardstick the tick's targets are stated against: a configuration limit and a velocity
    limit (the arm joints at π/2 rad/s), the target circling 5 cm around the start pose once
    every 2 s, so that no solve repeats the last. :meth:`tick` times the task update and the
    solve, as a controller tick is timed.

    Args:
        robot: The robot whose MuJoCo model is solved over.
        backend: qpsolvers backend.
        dt: Integration step in [s].
    """

    def __init__(self, robot: Robot, backend: str = "daqp", dt: float = 0.002) -> None:
        self.backend, self.dt = backend, dt
        self.configuration = mink.Configuration(robot.model, robot.home)
        self.task = mink.FrameTask(robot.ee_site, "site", position_cost=1.0, orientation_cost=1.0)
        speeds = {joint: np.pi / 2 for joint in robot.arm_joints}
        self.limits = [
            mink.ConfigurationLimit(robot.model),
            mink.VelocityLimit(robot.model, speeds),
        ]
        self.start = self.configuration.get_transform_frame_to_world(robot.ee_site, "site")
        self.t = 0.0

    def tick(self) -> float:
        """One solve; its wall time in [µs]."""
        self.t += self.dt
        phase = np.pi * self.t  # [rad], one turn in 2 s
        offset = 0.05 * np.array([np.cos(phase) - 1.0, np.sin(phase), 0.0])
        start = time.perf_counter()
        self.task.set_target(self.start @ mink.SE3.from_translation(offset))
        velocity = mink.solve_ik(
            self.configuration, [self.task], self.dt, self.backend, limits=self.limits
        )
        elapsed = (time.perf_counter() - start) * 1e6
        self.configuration.integrate_inplace(velocity, self.dt)
        return elapsed


@dataclass(frozen=True)
class Timing:
    """Wall times in [µs] of a run's ticks and of the yardstick solves interleaved with them.

    Attributes:
        tick_us: (n,) each tick's wall time.
        yardstick_us: (n,) the yardstick solve timed right after each tick.
        stages_us: (n, 4) each tick's :class:`~mmqp.controller.Stages`, or None.
        active: (n,) whether each tick's QP had at least one obstacle damper row, or None.
    """

    tick_us: np.ndarray
    yardstick_us: np.ndarray
    stages_us: np.ndarray | None = None
    active: np.ndarray | None = None

    def summary(self) -> dict[str, Any]:
        """Ticks; median, p99, p99.9 and max of the ticks; the yardstick's median; their ratio;
        the median of each stage of a tick (:class:`~mmqp.controller.Stages`) and its ratio;
        the ticks with active dampers, their median and its ratio to the yardstick's median
        over the same ticks (NaN without such ticks)."""
        median, yardstick = float(np.median(self.tick_us)), float(np.median(self.yardstick_us))
        stages = {}
        if self.stages_us is not None:
            for name, column in zip(Stages._fields, self.stages_us.T, strict=True):
                stages[f"{name}_us_median"] = float(np.median(column))
                stages[f"{name}_ratio"] = float(np.median(column)) / yardstick
        active = np.zeros(self.tick_us.size, bool) if self.active is None else self.active
        n_active = int(np.count_nonzero(active))
        active_median = float(np.median(self.tick_us[active])) if n_active else math.nan
        stages["active_ticks"] = n_active
        stages["active_us_median"] = active_median
        stages["active_ratio"] = (
            active_median / float(np.median(self.yardstick_us[active])) if n_active else math.nan
        )
        return {
            "ticks": int(self.tick_us.size),
            "tick_us_median": median,
            "tick_us_p99": float(np.percentile(self.tick_us, 99)),
            "tick_us_p999": float(np.percentile(self.tick_us, 99.9)),
            "tick_us_max": float(np.max(self.tick_us)),
            "yardstick_us_median": yardstick,
            "ratio": median / yardstick,
            **stages,
        }


def replay_states(
    scenario: Scenario, solver: str, backend: str
) -> list[tuple[np.ndarray, float, np.ndarray, np.ndarray]]:
    """The closed-loop run's ``Controller.step`` arguments, tick by tick: ``(q, t, obstacles,
    obstacle velocities)`` of a simulation of ``scenario`` (a fresh controller replaying them
    makes the run's calls, in the same order)."""
    log = simulate(scenario, solver=solver, backend=backend).log
    return [(q, t, *scenario.obstacle_state(t)) for q, t in zip(log["q"], log["t"], strict=True)]


def time_ticks(scenario: Scenario, solver: str, backend: str, repeat: int = 3) -> Timing:
    """Time every ``Controller.step`` of a closed-loop run, each followed by a yardstick solve.

    The run is simulated once for its states; each repetition then replays them through a
    fresh controller (the same calls, in the same order, as the closed loop makes). Timing a
    tick and a yardstick solve one after the other cancels the machine's drift in speed,
    which here reaches ±40 % from minute to minute: the ratio of the medians is what carries
    from one machine to another.

    Args:
        scenario: The scenario.
        solver: ``"closed_form"``, ``"qp_equivalent"`` or ``"qp"``.
        backend: QP backend name.
        repeat: Replays; their ticks are pooled.
    """
    states = replay_states(scenario, solver, backend)
    ticks, yardsticks, stages, active = [], [], [], []
    for _ in range(repeat):
        controller = Controller.from_scenario(scenario, solver=solver, backend=backend)
        yardstick = Yardstick(controller.robot, backend, scenario.dt)
        for q, t, obstacles, velocities in states:
            start = time.perf_counter()
            command = controller.step(q, t, obstacles, velocities)
            ticks.append((time.perf_counter() - start) * 1e6)
            stages.append(controller.stages)
            active.append(command.info.get("n_dampers", 0) > 0)
            yardsticks.append(yardstick.tick())
    return Timing(
        np.array(ticks), np.array(yardsticks), np.array(stages) * 1e6, np.array(active, dtype=bool)
    )


@dataclass(frozen=True)
class CallProfile:
    """Python-level calls a tick (cProfile's count: Python functions, builtins, compiled
    kernels' dispatchers) of a replayed run and of the yardstick.

    A call costs about as much in a tick as in the yardstick (~1 µs on the machine the docs
    quote): the tick's ratio followed the ratio of the calls to within ~25 % in every run
    measured (docs/performance.md).

    Attributes:
        calls_per_tick: The controller's calls a tick.
        yardstick_calls_per_tick: A bare ``mink.solve_ik``'s (:class:`Yardstick`).
        top: The functions of most own time, as ``(function, calls a tick, own µs a tick)``;
            the µs are inflated by the profiler (compare them with each other only).
    """

    calls_per_tick: float
    yardstick_calls_per_tick: float
    top: tuple[tuple[str, float, float], ...]

    @property
    def ratio(self) -> float:
        """The controller's calls a tick over the yardstick's."""
        return self.calls_per_tick / self.yardstick_calls_per_tick


#: Ticks a profile leaves out at the start of a replay (caches filled, kernels dispatched once).
PROFILE_WARMUP = 100


def profile_ticks(scenario: Scenario, solver: str, backend: str, top: int = 12) -> CallProfile:
    """Count the Python-level calls of every ``Controller.step`` of a closed-loop run (replayed
    as :func:`time_ticks` does, after :data:`PROFILE_WARMUP` unprofiled ticks) and of as many
    yardstick solves, under ``cProfile``.

    Args:
        scenario: The scenario.
        solver: ``"closed_form"``, ``"qp_equivalent"`` or ``"qp"``.
        backend: QP backend name.
        top: How many functions of most own time to list.
    """
    states = replay_states(scenario, solver, backend)
    warmup = min(PROFILE_WARMUP, len(states) // 2)
    controller = Controller.from_scenario(scenario, solver=solver, backend=backend)
    for q, t, obstacles, velocities in states[:warmup]:
        controller.step(q, t, obstacles, velocities)
    profiled = states[warmup:]
    profile = cProfile.Profile()
    profile.enable()
    for q, t, obstacles, velocities in profiled:
        controller.step(q, t, obstacles, velocities)
    profile.disable()
    stats = pstats.Stats(profile)
    yardstick = Yardstick(controller.robot, backend, scenario.dt)
    for _ in range(warmup):
        yardstick.tick()
    ruler = cProfile.Profile()
    ruler.enable()
    for _ in profiled:
        yardstick.tick()
    ruler.disable()
    n = len(profiled)
    own = sorted(stats.stats.items(), key=lambda item: -item[1][2])[:top]  # type: ignore[attr-defined]
    rows = tuple((_label(*key), row[1] / n, row[2] / n * 1e6) for key, row in own)
    ruler_calls = pstats.Stats(ruler).total_calls  # type: ignore[attr-defined]
    return CallProfile(stats.total_calls / n, ruler_calls / n, rows)  # type: ignore[attr-defined]


def _label(filename: str, line: int, name: str) -> str:
    """``package/module.py:line(name)`` (the path from the last ``site-packages`` or from
    mmqp's parent), or the builtin's name."""
    if filename == "~":
        return name
    path = Path(filename)
    parts = path.parts
    if "site-packages" in parts:
        parts = parts[len(parts) - parts[::-1].index("site-packages") :]
    elif Path(__file__).parent in path.parents:
        parts = path.relative_to(Path(__file__).parent.parent).parts
    return f"{'/'.join(parts)}:{line}({name})"
