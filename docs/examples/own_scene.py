"""Bring your own scene (docs/own_scene.md): an MJCF file of static geoms and a point-cloud source.

Runs the ``qp`` controller closed-loop for 4 s: the tool reaches 0.55 m forward over a
workbench (the scene file next to this script) while a simulated depth camera reports a box
carried towards the tool as a cloud of 3 000 points, downsampled to 3 cm cubes. Prints the
least margin to r_min over the run (the scene's and the cloud's points included) and the
tick's median time.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import mmqp
from mmqp.control.situation import Reference
from mmqp.environment import Scene

HERE = Path(__file__).resolve().parent
DT = 0.005  # control period [s]


def camera(t: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """What a depth camera would report at t [s]: (3000, 3) points on a 0.3 m box's faces,
    carried from 1.6 m towards the tool at 0.2 m/s, and the box's velocity [m/s]."""
    velocity = np.array([-0.2, 0.0, 0.0])
    centre = np.array([1.6, 0.35, 1.15]) + velocity * t
    faces = rng.uniform(-0.15, 0.15, (3000, 3))
    axis = rng.integers(0, 3, 3000)
    faces[np.arange(3000), axis] = np.sign(faces[np.arange(3000), axis]) * 0.15  # on a face
    return centre + faces, velocity


def main() -> None:
    robot = mmqp.Robot.mir100_ur10()
    scene = Scene(HERE / "workbench.xml")  # every geom but the floor is an obstacle
    print(f"scene: {len(scene)} geoms {scene.names}")
    start = mmqp.geometry.pose_to_vector(robot.ee_pose(robot.home))
    target = start.copy()
    target[:3] = [1.05, 0.0, 1.0]  # over the bench top, 0.175 m above it
    reference = Reference(start, target, robot.home[:3].copy(), robot.home[:3].copy(), 3.0)
    controller = mmqp.Controller(
        robot, mmqp.Params(), reference, solver="qp", dt=DT, scene=scene, voxel=0.03
    )
    rng = np.random.default_rng(0)
    q, least, times = robot.home.copy(), np.inf, []
    for k in range(int(4.0 / DT) + 1):
        t = k * DT
        points, velocity = camera(t, rng)
        tick = time.perf_counter()
        command = controller.step(q, t, np.zeros((0, 3)), points=points, points_velocity=velocity)
        times.append(time.perf_counter() - tick)
        sit = command.info["situation"]
        if sit.obstacle_margin.size:
            least = min(least, float(sit.obstacle_margin.min()))
        q = robot.integrate(q, command.u, DT)
    error = float(np.linalg.norm(robot.ee_pose(q)[:3, 3] - target[:3]))
    print(f"least margin to r_min: {least * 1e3:.1f} mm")
    print(f"final end-effector error: {error * 1e3:.1f} mm")
    print(f"median tick: {np.median(times) * 1e6:.0f} us")


if __name__ == "__main__":
    main()
