"""The tick's glue takes shortcuts that must give the same bits as the general calls."""

import numpy as np

from mmqp.control.situation import smooth_step
from mmqp.robot import Robot


def test_ee_jacobian_at_is_ee_jacobian_bit_for_bit():
    robot = Robot.mir100_ur10()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = robot.home + rng.uniform(-1.0, 1.0, robot.nq)
        expected = robot.ee_jacobian(q).copy()
        robot.kinematics_views(q)
        got = robot.ee_jacobian_at(robot.map_at(float(q[2])))
        assert got.tobytes() == expected.tobytes()


def test_smooth_step_is_the_clamped_polynomial_bit_for_bit():
    rng = np.random.default_rng(1)
    xs = [*rng.uniform(-0.5, 1.5, 20000).tolist(), 0.0, -0.0, 1.0, float("inf"), -float("inf")]
    for x in xs:
        clamped = min(max(x, 0.0), 1.0)
        expected = clamped * clamped * (3.0 - 2.0 * clamped)
        assert np.float64(smooth_step(x)).tobytes() == np.float64(expected).tobytes()
    assert np.isnan(smooth_step(float("nan")))
