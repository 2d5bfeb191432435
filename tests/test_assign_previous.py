"""The limits' unchecked ``_assign_previous`` (the controller's own arrays) gives the same rows
as their checked ``set_previous``."""

from __future__ import annotations

import numpy as np

import mmqp
from mmqp.tasks import AccelerationLimit
from mmqp.tasks.self_collision_limit import SelfCollisionLimit


def test_assign_previous_is_set_previous(robot):
    params = mmqp.Params()
    rng = np.random.default_rng(0)
    q = robot.home.copy()
    q[3:] = (0.0, -0.2, 2.4, -0.6, 1.57, 0.0)  # the wrist folded near the deck: pairs near
    robot.configuration.update(q)
    for _ in range(20):
        u = rng.uniform(-0.5, 0.5, robot.nu)
        a = rng.uniform(-2.0, 2.0, robot.nu)
        pairs = [AccelerationLimit.from_params(robot, params) for _ in range(2)]
        pairs[0].set_previous(u, a)
        pairs[1]._assign_previous(u, a)
        h = [m.compute_qp_inequalities(robot.configuration, 0.002).h.copy() for m in pairs]
        assert np.array_equal(h[0], h[1])
        limits = [
            SelfCollisionLimit(
                robot.model, params.u_dot_max(robot.n_arm), r=1.0, reachable_only=False
            )
            for _ in range(2)
        ]
        limits[0].set_previous(u)
        limits[1]._assign_previous(u)
        rows = [limit.compute_qp_inequalities(robot.configuration, 0.002) for limit in limits]
        assert rows[0].G is not None  # rows to compare
        assert np.array_equal(rows[0].G, rows[1].G) and np.array_equal(rows[0].h, rows[1].h)
