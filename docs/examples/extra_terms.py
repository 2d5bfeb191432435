"""Your own tasks and limits in the ``qp`` tick: a posture bias, a held tool height, and a look inside.

Run from anywhere (about 10 s)::

    python docs/examples/extra_terms.py

Every term of a ``qp`` tick is a mink task or limit; ``Controller(..., tasks=[...],
constraints=[...], limits=[...])`` adds yours to every tick, for every backend. This script
adds mink's ``PostureTask`` (a cost) and a task of its own held as an equality (the tool's
vertical velocity is zero), runs Example 1 for 2 s, then rebuilds one tick's QP with
``Controller.build_problem`` and prints its terms and their rows. It exits with status 1 if
the equality was not held or the posture task made no difference. docs/extending.md explains it.
"""

from __future__ import annotations

import sys

import mink
import mujoco
import numpy as np

import mmqp
from mmqp.controller import initial_configuration


class ToolHeightHeld(mink.Task):
    """J_z·Δq = 0: the end effector's vertical velocity is zero (one row)."""

    def __init__(self, model: mujoco.MjModel, site: str) -> None:
        super().__init__(cost=np.ones(1), gain=1.0)
        self.site_id = model.site(site).id
        self.jac = np.zeros((3, model.nv))

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        return np.zeros(1)  # no displacement to chase: J_z Δq = 0

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        mujoco.mj_jacSite(configuration.model, configuration.data, self.jac, None, self.site_id)
        return self.jac[2:3].copy()


def run(controller: mmqp.Controller, scenario: mmqp.Scenario, q: np.ndarray, ticks: int):
    """Closed loop for ``ticks`` ticks: the commands and the tool's vertical speeds [m/s]."""
    robot = controller.robot
    commands, v_z = [], []
    for k in range(ticks):
        t = k * scenario.dt
        cmd = controller.step(q, t, *scenario.obstacle_state(t))
        commands.append(cmd.u)
        v_z.append((robot.ee_jacobian(q) @ cmd.u)[2])
        q = robot.integrate(q, cmd.u, scenario.dt)
    return np.array(commands), np.array(v_z)


def main() -> int:
    scenario = mmqp.load_scenario("example1_equal")
    robot = mmqp.Robot.mir100_ur10()
    q0 = initial_configuration(robot, scenario)
    # mink's error is a displacement per tick, corrected at the rate gain/dt: gain = dt/τ
    # closes the posture error with a time constant τ = 1 s (gain 1 would ask for it in one tick).
    posture = mink.PostureTask(robot.model, cost=1.0, gain=scenario.dt / 1.0)
    q_posture = q0.copy()
    q_posture[3:] += 0.3
    posture.set_target(q_posture)
    plain = mmqp.Controller.from_scenario(scenario, robot, solver="qp")
    extended = mmqp.Controller.from_scenario(
        scenario,
        robot,
        solver="qp",
        tasks=[posture],
        constraints=[ToolHeightHeld(robot.model, "ee")],
    )
    ticks = round(2.0 / scenario.dt)
    u_plain, _ = run(plain, scenario, q0, ticks)
    u_extended, v_z = run(extended, scenario, q0, ticks)
    change = float(np.max(np.abs(u_extended - u_plain)))
    print(f"largest change of u from the posture task: {change:.3f} (rad/s or m/s)")
    print(f"largest |tool vertical speed| with the held height: {np.max(np.abs(v_z)):.1e} m/s")
    problem = extended.build_problem(q0, 1.0, *scenario.obstacle_state(1.0))
    print(f"the tick's QP in u: {problem.P.shape[0]} variables")
    for term in problem.terms:
        rows = "dense" if term.rows is None else f"rows {term.rows.start}:{term.rows.stop}"
        print(f"  {term.kind:<10} {term.name:<22} {rows}")
    ok = change > 1e-2 and np.max(np.abs(v_z)) <= 1e-9
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
