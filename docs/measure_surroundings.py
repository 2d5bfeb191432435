"""Tick times with the surroundings (CHANGELOG, docs/own_scene.md): 3 points, 20 scene geoms, clouds.

Each case runs the ``qp`` controller closed-loop for a few hundred ticks holding the paper's
start pose and prints the median and p99 tick in [µs], with its ratio to the 3-point tick
and to a bare ``mink.solve_ik`` (the yardstick of ``mmqp bench``). Run it on free cores:
``python docs/measure_surroundings.py [TICKS]``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import mmqp
from mmqp.benchmark import Yardstick
from mmqp.environment import Scene, Surroundings
from mmqp.environment.clouds import person_points

POINTS = np.array([[1.2, 0.5, 1.0], [1.0, -0.6, 0.5], [-1.0, 0.0, 1.0]])  # [m]


def twenty_geoms() -> str:
    """An MJCF of 20 boxes and cylinders in a ring 0.9–1.3 m around the base, 0.3–1.6 m up:
    every one within the arm's reach, a few within the influence distance of a part."""
    rng = np.random.default_rng(0)
    geoms = []
    for i in range(20):
        angle, radius, z = 2 * np.pi * i / 20, rng.uniform(0.9, 1.3), rng.uniform(0.3, 1.6)
        x, y = radius * np.cos(angle), radius * np.sin(angle)
        if i % 2:
            geoms.append(f'<geom type="box" size="0.08 0.08 0.08" pos="{x} {y} {z}"/>')
        else:
            geoms.append(f'<geom type="cylinder" size="0.05 0.15" pos="{x} {y} {z}"/>')
    return "<mujoco><worldbody>" + "".join(geoms) + "</worldbody></mujoco>"


def ticks(controller: mmqp.Controller, n: int, **kwargs: object) -> np.ndarray:
    """(n,) wall times [µs] of closed-loop ticks (the first 20 dropped: warm-up)."""
    robot, q, out = controller.robot, controller.robot.home.copy(), []
    for k in range(n + 20):
        start = time.perf_counter()
        command = controller.step(q, 0.002 * k, **kwargs)  # type: ignore[arg-type]
        out.append((time.perf_counter() - start) * 1e6)
        q = robot.integrate(q, command.u, 0.002)
    return np.array(out[20:])


def main(n: int = 400) -> None:
    robot = mmqp.Robot.mir100_ur10()
    yardstick = float(np.median([Yardstick(robot).tick() for _ in range(n)]))
    none = np.zeros((0, 3))
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "twenty.xml"
        path.write_text(twenty_geoms())
        scene = Scene(path)
        cases = {
            "3 points": (mmqp.Controller(robot, solver="qp"), {"obstacles_xyz": POINTS}),
            "20 scene geoms": (
                mmqp.Controller(robot, solver="qp", scene=scene),
                {"obstacles_xyz": none},
            ),
        }
        for size in (2000, 10000):
            cloud = person_points(size) + np.array([1.0, 0.3, 0.0])
            cases[f"{size} cloud points"] = (
                mmqp.Controller(robot, solver="qp"),
                {"obstacles_xyz": none, "points": cloud},
            )
        times = {name: ticks(c, n, **kw) for name, (c, kw) in cases.items()}
    reference = float(np.median(times["3 points"]))
    print(f"yardstick (bare mink.solve_ik): {yardstick:.0f} µs")
    for name, t in times.items():
        median = float(np.median(t))
        print(
            f"{name:>18}: median {median:6.0f} µs, p99 {np.percentile(t, 99):6.0f} µs, "
            f"{median / reference:4.2f}× the 3-point tick, {median / yardstick:4.2f}× the yardstick"
        )
    surroundings = Surroundings(robot, mmqp.Params())
    q = robot.update(robot.home)
    cloud = person_points(10000) + np.array([1.0, 0.3, 0.0])
    kernel = []
    for _ in range(n):
        start = time.perf_counter()
        surroundings.cloud(q, cloud, None)
        kernel.append((time.perf_counter() - start) * 1e6)
    print(
        f"10000-point cloud reduction alone: median {np.median(kernel):.0f} µs, "
        f"p99 {np.percentile(kernel, 99):.0f} µs"
    )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 400)
