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


def twenty_geoms(near: float, far: float) -> str:
    """An MJCF of 20 boxes and cylinders in a ring ``near``–``far`` [m] around the base,
    0.8–1.6 m up (above the deck): every one within the arm's reach."""
    rng = np.random.default_rng(0)
    geoms = []
    for i in range(20):
        angle, radius, z = 2 * np.pi * i / 20, rng.uniform(near, far), rng.uniform(0.8, 1.6)
        x, y = radius * np.cos(angle), radius * np.sin(angle)
        if i % 2:
            geoms.append(f'<geom type="box" size="0.08 0.08 0.08" pos="{x} {y} {z}"/>')
        else:
            geoms.append(f'<geom type="cylinder" size="0.05 0.15" pos="{x} {y} {z}"/>')
    return "<mujoco><worldbody>" + "".join(geoms) + "</worldbody></mujoco>"


def interleaved(cases: dict[str, tuple[mmqp.Controller, dict]], n: int) -> dict[str, np.ndarray]:
    """(n,) wall times [µs] of each case's closed-loop ticks, the cases stepped in turn (so a
    load on the machine falls on all alike); the first 20 ticks dropped (warm-up)."""
    states = {name: c.robot.home.copy() for name, (c, _) in cases.items()}
    out: dict[str, list[float]] = {name: [] for name in cases}
    for k in range(n + 20):
        for name, (controller, kwargs) in cases.items():
            robot = controller.robot
            robot.update(states[name])
            start = time.perf_counter()
            command = controller.step(states[name], 0.002 * k, **kwargs)
            out[name].append((time.perf_counter() - start) * 1e6)
            states[name] = robot.integrate(states[name], command.u, 0.002)
    return {name: np.array(t[20:]) for name, t in out.items()}


def main(n: int = 400) -> None:
    robot = mmqp.Robot.mir100_ur10()  # one robot each: a controller's MjData is its own
    yardstick = float(np.median([Yardstick(robot).tick() for _ in range(n)]))
    none = np.zeros((0, 3))
    with tempfile.TemporaryDirectory() as folder:
        cases = {
            "3 points": (
                mmqp.Controller(mmqp.Robot.mir100_ur10(), solver="qp"),
                {"obstacles_xyz": POINTS},
            )
        }
        for label, ring in (
            ("20 geoms 0.9-1.3 m", (0.9, 1.3)),
            ("20 geoms 0.8-0.95 m", (0.8, 0.95)),
        ):
            path = Path(folder) / f"twenty_{ring[0]}.xml"
            path.write_text(twenty_geoms(*ring))
            cases[label] = (
                mmqp.Controller(mmqp.Robot.mir100_ur10(), solver="qp", scene=Scene(path)),
                {"obstacles_xyz": none},
            )
        for size in (2000, 10000):
            cloud = person_points(size) + np.array([1.0, 0.3, 0.0])
            cases[f"{size} cloud points"] = (
                mmqp.Controller(mmqp.Robot.mir100_ur10(), solver="qp"),
                {"obstacles_xyz": none, "points": cloud},
            )
        times = interleaved(cases, n)
        seen = {
            name: len(c.step(c.robot.home, 0.0, **kw).info["situation"].obstacles)  # type: ignore[arg-type]
            for name, (c, kw) in cases.items()
        }
    reference = float(np.median(times["3 points"]))
    print(f"yardstick (bare mink.solve_ik): {yardstick:.0f} µs")
    for name, t in times.items():
        median = float(np.median(t))
        print(
            f"{name:>19} ({seen[name]:2d} point obstacles at the start): median {median:6.0f} µs, "
            f"p99 {np.percentile(t, 99):6.0f} µs, "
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
