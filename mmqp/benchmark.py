"""Tick timing: ``Controller.step`` over a closed-loop run, interleaved with a bare ``mink.solve_ik`` as the yardstick."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import mink
import numpy as np

from .controller import Controller, Stages
from .robot import Robot
from .scenario import Scenario
from .simulation import simulate

#: The issue's budget: a ``qp`` tick under 100 µs where a bare ``mink.solve_ik`` takes 80 µs.
BUDGET_RATIO = 100.0 / 80.0


class Yardstick:
    """A bare ``mink.solve_ik``: the end-effector frame task and two limits on the robot's model.

    The yardstick the tick budget is stated against: a configuration limit and a velocity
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
    """Wall times in [µs] of a run's ticks and of the yardstick solves interleaved with them."""

    tick_us: np.ndarray
    yardstick_us: np.ndarray
    stages_us: np.ndarray | None = None

    def summary(self) -> dict[str, Any]:
        """Ticks; median, p99, p99.9 and max of the ticks; the yardstick's median; their ratio;
        the median of each stage of a tick (:class:`~mmqp.controller.Stages`) and its ratio."""
        median, yardstick = float(np.median(self.tick_us)), float(np.median(self.yardstick_us))
        stages = {}
        if self.stages_us is not None:
            for name, column in zip(Stages._fields, self.stages_us.T, strict=True):
                stages[f"{name}_us_median"] = float(np.median(column))
                stages[f"{name}_ratio"] = float(np.median(column)) / yardstick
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
    log = simulate(scenario, solver=solver, backend=backend).log
    states = [(q, t, *scenario.obstacle_state(t)) for q, t in zip(log["q"], log["t"], strict=True)]
    ticks, yardsticks, stages = [], [], []
    for _ in range(repeat):
        controller = Controller.from_scenario(scenario, solver=solver, backend=backend)
        yardstick = Yardstick(controller.robot, backend, scenario.dt)
        for q, t, obstacles, velocities in states:
            start = time.perf_counter()
            controller.step(q, t, obstacles, velocities)
            ticks.append((time.perf_counter() - start) * 1e6)
            stages.append(controller.stages)
            yardsticks.append(yardstick.tick())
    return Timing(np.array(ticks), np.array(yardsticks), np.array(stages) * 1e6)
