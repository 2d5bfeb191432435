"""What the escape looked like where a stress scene's run entered r_min (docs/stress.md).

For each named scene (``family-index`` of the stress generator, seed 0 unless ``--seed``), the
`qp` run is simulated; at the first tick where a part is inside an obstacle's r_min, and 0.1,
0.3 and 0.5 s before it, the pair with the least margin is printed, as the run's own
controller saw it (a second run records those ticks' pairs: a tick replayed from the log
would lack the r_min floors the controller carries from tick to tick): its margin, how fast the
obstacle approaches the part along the contact normal, how fast the part moves away along it
(the previous command), its best escape speed there (Σ_i |row_i|·u_max,i: every input at its
velocity limit in the escape's direction) and its deceleration capacity along the normal
(Σ_i |row_i|·u̇_max,i). Run it as ``python docs/entry_escape.py crossing_elbow-0037 ...``.
"""

from __future__ import annotations

import argparse

import numpy as np

import mmqp
from mmqp import scenes

BEFORE_S = (0.5, 0.3, 0.1, 0.0)  #: times before the entry to print, in [s]


def entry_escape(name: str, seed: int = 0) -> list[str]:
    """The lines printed for one scene ``family-index``; one line if the run kept out."""
    family, _, index = name.rpartition("-")
    scenario = scenes.generate(family, int(index) + 1, seed)[int(index)].scenario
    log = mmqp.simulate(scenario, solver="qp").log
    inside = (log["margin"] < 0).any(axis=1)
    if not inside.any():
        return [
            f"{name}: kept out of every r_min (least margin {1e3 * log['margin'].min():.1f} mm)"
        ]
    first = int(np.argmax(inside))
    obstacle = int(np.argmin(log["margin"][first]))
    ticks = {max(1, first - round(before / scenario.dt)) for before in BEFORE_S}
    seen: dict[int, tuple] = {}
    step = mmqp.Controller.step

    def recording(self, q, t, obstacles_xyz, obstacles_velocity=None, *args, **kwargs):
        # the run itself, its controller's state included (the r_min floors it carries)
        u_prev = self.state.u
        command = step(self, q, t, obstacles_xyz, obstacles_velocity, *args, **kwargs)
        k = round(t / scenario.dt)
        if k in ticks:
            prox = command.info["situation"].proximity
            seen[k] = (t, prox, np.array(obstacles_velocity), u_prev)
        return command

    mmqp.Controller.step = recording
    try:
        mmqp.simulate(scenario, solver="qp")
    finally:
        mmqp.Controller.step = step
    u_max = scenario.params.u_max(mmqp.Controller.from_scenario(scenario).robot.n_arm)
    lines = []
    for k in sorted(ticks):
        t, pairs, velocity, u_prev = seen[k]
        part = int(np.argmin(pairs.distance[obstacle] - pairs.r_min[obstacle]))
        normal, row = pairs.normal[obstacle, part], pairs.rows[obstacle, part]
        margin = pairs.distance[obstacle, part] - pairs.r_min[obstacle, part]
        lines.append(
            f"{name} t = {t:.3f} s, obstacle {obstacle}, part {part}: margin {1e3 * margin:6.1f} mm,"
            f" obstacle approaches at {float(velocity[obstacle] @ normal):.3f} m/s, part moves away"
            f" at {float(row @ u_prev):.3f} m/s, best escape {float(np.abs(row) @ u_max):.3f}"
            f" m/s, deceleration capacity {pairs.deceleration[obstacle, part]:.2f} m/s²"
        )
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="+", help="stress scenes, e.g. crossing_elbow-0037")
    parser.add_argument("--seed", type=int, default=0, help="the generator's seed (default 0)")
    args = parser.parse_args()
    for name in args.names:
        print("\n".join(entry_escape(name, args.seed)))


if __name__ == "__main__":
    main()
