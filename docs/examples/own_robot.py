"""Your own robot: a 7-DOF arm on a differential-drive base, from MJCF, through a scenario.

Run from anywhere (about 10 s)::

    python docs/examples/own_robot.py

It loads ``seven_dof_on_base.xml`` (next to this file) with :meth:`mmqp.Robot.from_mjcf`, finds
the start posture by inverse kinematics, builds a :class:`mmqp.Scenario` in Python (a 2 m
transfer of the tool through the three zones, past an obstacle crossing its path and one on
the floor beside the base's path) and runs it with the closed form and the constrained QP.
It exits with status 1 if a run stopped or entered r_min. docs/own_robot.md explains each step.
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np

import mmqp
from mmqp.geometry import vector_to_pose

MODEL = Path(__file__).with_name("seven_dof_on_base.xml")
ARM_JOINTS = [f"a{i}" for i in range(1, 8)]
# Control points, base to tip: the mount plate, one site per joint origin, the flange.
SITES = ["cp_mount", *(f"cp_{joint}" for joint in ARM_JOINTS), "cp_flange"]
# Elbow up, tool down: a2 + a4 + a6 ≈ π. Only a seed: the start posture comes from IK.
HOME_ARM = [0.0, 0.5, 0.0, 1.6, 0.0, 1.04, 0.0]  # [rad]
TOOL_DOWN = [np.pi, np.pi, 0.0]  # ZYZ [rad]: the approach axis z points at the floor
METRICS = (
    "delta_L",
    "path_deviation_max",
    "final_position_error",
    "min_distance",
    "min_margin_to_r_min",
    "v_max",
    "omega_max",
    "qdot_max",
    "stop_ticks",
    "saturated_ticks",
    "fallback_ticks",
    "zone_sequence",
)


def load_robot() -> mmqp.Robot:
    """The 7-DOF arm on its base, with the base's own dimensions."""
    return mmqp.Robot.from_mjcf(
        MODEL,
        base_joints=("base_x", "base_y", "base_yaw"),
        arm_joints=ARM_JOINTS,
        ee_site="ee",
        # (start_site, end_site): each segment moves with its start site's body.
        segments=list(itertools.pairwise(SITES)),
        footprint=mmqp.BaseGeometry(
            length=0.70,  # L [m]
            width=0.50,  # D [m]
            height=0.40,  # h: platform top [m]
            wheel_radius=0.08,  # [m]
            wheel_separation=0.45,  # [m]
        ),
        home=[0.0, 0.0, 0.0, *HOME_ARM],
    )


def build_scenario() -> mmqp.Scenario:
    """A 2 m transfer in 10 s through the three zones, past two obstacles."""
    crossing = mmqp.Obstacle(
        waypoints=np.array([[1.7, -0.8, 0.8], [1.7, 0.8, 0.8]]),  # [m], at the tool's height
        times=np.array([0.0, 10.0]),  # [s]: 0.16 m/s across the tool's line
        name="crossing",
    )
    floor = mmqp.Obstacle(
        waypoints=np.array([[1.2, -0.38, 0.1]]),  # [m]: static, 0.13 m beside the base's side
        times=np.array([0.0]),
        name="floor",
    )
    return mmqp.Scenario(
        name="seven_dof_transfer",
        description="7-DOF arm on a small base: 2 m tool transfer past two obstacles",
        duration=10.0,  # T [s]
        dt=0.002,  # [s]
        ee_start=np.array([0.7, 0.0, 0.8, *TOOL_DOWN]),  # [m, rad]
        ee_target=np.array([2.7, 0.0, 0.8, *TOOL_DOWN]),
        base_start=np.zeros(3),  # [x, y, θ] in [m, rad]
        params=mmqp.Params(
            k_ep=1.0,  # [1/s]
            k_er=2.0,  # [1/s]
            zones=True,
            zone1_distance=1.5,  # [m]: this base is shorter than the MiR100's 3 m run-up
            zone2_distance=0.8,  # [m]
            wheel_speed_max=20.0,  # [rad/s], the QP solvers' wheel limit
        ),
        obstacles=(crossing, floor),
    )


def main() -> int:
    """Load, find the start posture, run both solvers; 1 if a run stopped or entered r_min."""
    robot = load_robot()
    print(robot)
    print(f"nq = {robot.nq} (x, y, θ, a1..a7), nu = {robot.nu} (v, ω, q̇1..q̇7)")

    scenario = build_scenario()
    # mmqp.simulate does the same: IK for ee_start, seeded with robot.home at base_start.
    q_start = robot.inverse_kinematics(vector_to_pose(scenario.ee_start))
    with np.printoptions(precision=3, suppress=True):
        print("start posture a1..a7 [deg]:", np.degrees(q_start[3:]).round(1) + 0.0)
        print("start tool position [m]:", robot.ee_pose(q_start)[:3, 3].round(3) + 0.0)

    failed = False
    for solver in ("closed_form", "qp"):
        result = mmqp.simulate(scenario, solver=solver, robot=robot)
        metrics = result.metrics
        print(f"\n{scenario.name} ({solver}):")
        for key in METRICS:
            print(f"  {key:<22s} {metrics[key]:.4g}")
        for reason in result.failures:  # the run's verdict
            print(f"  failed: {reason}")
        if solver == "qp":  # the constrained controller must keep out of r_min and not stop
            failed |= metrics["stop_ticks"] > 0 or metrics["min_margin_to_r_min"] < 0.0
    if failed:
        print("the qp run stopped or came closer than r_min", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
