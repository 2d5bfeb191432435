"""The floor of a ``qp`` tick beside the yardstick of ``mmqp bench`` (docs/performance.md, "What is left").

In one process, over every fifth state of Example 3's closed-loop run (three passes), each
timed right after one ``Controller.step`` and one yardstick solve: MuJoCo's kinematics and
four site Jacobians, daqp on the tick's own daqp form (built beforehand), and 25 Python
method calls each dispatching one small compiled kernel (what a tick that calls every term's
``compute_*`` once, each one kernel, would pay in calls). Prints each median in [µs] and its
ratio to the yardstick's median. Run it on free cores: ``python docs/measure_floor.py``.
"""

from __future__ import annotations

import statistics
import time

import daqp
import mujoco
import numba
import numpy as np

import mmqp
from mmqp.benchmark import Yardstick
from mmqp.control.backends import _DAQP_SETTINGS
from mmqp.scenario import load_scenario


@numba.njit(cache=False)
def _kernel(a: np.ndarray, b: float) -> np.ndarray:
    out = np.empty(a.shape[0])
    for i in range(a.shape[0]):
        out[i] = a[i] * b
    return out


class _Term:
    """A term whose compute call is one compiled kernel returning a small array."""

    def __init__(self) -> None:
        self.a = np.ones(8)

    def compute(self, x: float) -> np.ndarray:
        return _kernel(self.a, x)


def main() -> None:
    scenario = load_scenario("example3_zones")
    log = mmqp.simulate(scenario, solver="qp").log
    states = [(q, t, *scenario.obstacle_state(t)) for q, t in zip(log["q"], log["t"], strict=True)]
    states = states[::5]
    controller = mmqp.Controller.from_scenario(scenario, solver="qp")
    yardstick = Yardstick(controller.robot, "daqp", scenario.dt)
    forms = []
    for state in states:
        problem = controller.build_problem(*state)
        forms.append(tuple(np.array(x) for x in problem.daqp_form(problem.scale)))
    model = controller.robot.model
    data = mujoco.MjData(model)
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    terms = [_Term() for _ in range(25)]
    terms[0].compute(1.0)  # compiled before timing
    times: dict[str, list[float]] = {"yardstick": [], "step": [], "mujoco": [], "daqp": []}
    times["25 kernel calls"] = []
    for _ in range(3):
        for (q, t, obstacles, velocities), form in zip(states, forms, strict=True):
            start = time.perf_counter()
            controller.step(q, t, obstacles, velocities)
            times["step"].append(time.perf_counter() - start)
            times["yardstick"].append(yardstick.tick() * 1e-6)
            start = time.perf_counter()
            data.qpos[: q.size] = q[: model.nq]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            for _ in range(4):
                mujoco.mj_jacSite(model, data, jacp, jacr, 0)
            times["mujoco"].append(time.perf_counter() - start)
            start = time.perf_counter()
            daqp.solve(*form, **_DAQP_SETTINGS)
            times["daqp"].append(time.perf_counter() - start)
            start = time.perf_counter()
            for term in terms:
                term.compute(1.0)
            times["25 kernel calls"].append(time.perf_counter() - start)
    ruler = statistics.median(times["yardstick"])
    for name, values in times.items():
        median = statistics.median(values)
        print(f"{name:16s} {median * 1e6:7.1f} µs   ratio {median / ruler:.3f}")


if __name__ == "__main__":
    main()
