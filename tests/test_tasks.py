"""Finite-difference checks of every mink task and limit of :mod:`mmqp.tasks`.

mink's decision variable is the displacement Δq = q̇·dt over the model's nv = 9 coordinates
``[x, y, yaw, q_1 … q_6]``. All joints of the model are slides and hinges, so a configuration
moves as q + h·δ; every Jacobian is compared with the central difference of the quantity it
maps, at random configurations ``mink.Configuration(robot.model)`` is updated to.
"""

from __future__ import annotations

import mink
import mujoco
import numpy as np
import pytest

import mmqp
from mmqp.geometry.unicycle import base_map
from mmqp.params import Params
from mmqp.tasks import (
    DamperPair,
    EndEffectorTask,
    JointRoomLimit,
    MetricTask,
    NonholonomicTask,
    ObstacleDamperLimit,
    PointVelocityTask,
    UnicycleVelocityLimit,
    VelocityTargetTask,
    build_ik,
)

SEEDS = (0, 1, 2, 3, 4)
H = 1e-6  # finite-difference step along a unit direction of Δq space
FD_ATOL = 1e-8  # central difference: O(H²) truncation + O(eps/H) rounding, both ≪ 1e-8
N_ARM = 6
NV = 9


# ----------------------------------------------------------------------------- helpers
@pytest.fixture
def configuration(robot: mmqp.Robot) -> mink.Configuration:
    """A fresh mink configuration of the paper's robot for each test (its own MjData)."""
    return mink.Configuration(robot.model)


def random_q(robot: mmqp.Robot, seed: int) -> np.ndarray:
    """Random base pose, arm = the paper's start posture + N(0, 0.3) rad."""
    rng = np.random.default_rng(seed)
    q = robot.home.copy()
    q[:2] = rng.uniform(-2.0, 2.0, 2)
    q[2] = rng.uniform(-np.pi, np.pi)
    q[3:] += rng.normal(0.0, 0.3, N_ARM)
    return q


def random_direction(seed: int) -> np.ndarray:
    """A unit direction δ in Δq space."""
    delta = np.random.default_rng(1000 + seed).normal(size=NV)
    return delta / np.linalg.norm(delta)


def central_difference(configuration: mink.Configuration, q: np.ndarray, delta: np.ndarray, read):
    """(read(q + Hδ) − read(q − Hδ)) / 2H; leaves the configuration at q."""
    configuration.update(q + H * delta)
    plus = np.array(read(configuration), dtype=float)
    configuration.update(q - H * delta)
    minus = np.array(read(configuration), dtype=float)
    configuration.update(q)
    return (plus - minus) / (2.0 * H)


def angular_difference(configuration: mink.Configuration, q: np.ndarray, delta: np.ndarray, read):
    """World angular velocity ω along δ from rotation matrices: R₊R₋ᵀ ≈ exp(2H·[ω]×)."""
    configuration.update(q + H * delta)
    R_plus = np.array(read(configuration), dtype=float)
    configuration.update(q - H * delta)
    R_minus = np.array(read(configuration), dtype=float)
    configuration.update(q)
    A = R_plus @ R_minus.T
    skew = 0.5 * (A - A.T)
    return np.array([skew[2, 1], skew[0, 2], skew[1, 0]]) / (2.0 * H)


def body_point(configuration: mink.Configuration, body_id: int, p_body: np.ndarray) -> np.ndarray:
    """World position of a point given in the frame of ``body_id``."""
    data = configuration.data
    return data.xpos[body_id] + data.xmat[body_id].reshape(3, 3) @ p_body


def to_body(configuration: mink.Configuration, body_id: int, p_world: np.ndarray) -> np.ndarray:
    """Coordinates in the frame of ``body_id`` of a world point."""
    data = configuration.data
    return data.xmat[body_id].reshape(3, 3).T @ (p_world - data.xpos[body_id])


def site_id(robot: mmqp.Robot, name: str) -> int:
    return int(mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_SITE, name))


def body_id(robot: mmqp.Robot, name: str) -> int:
    return int(mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_BODY, name))


# ----------------------------------------------------------------------------- EndEffectorTask
@pytest.mark.parametrize("seed", SEEDS)
def test_end_effector_pose_jacobian_matches_finite_differences(robot, configuration, seed):
    q, delta = random_q(robot, seed), random_direction(seed)
    sid = site_id(robot, robot.ee_site)
    task = EndEffectorTask(robot.model, robot.ee_site, "pose")
    configuration.update(q)
    jac = task.compute_jacobian(configuration)
    assert jac.shape == (6, NV)
    linear = central_difference(configuration, q, delta, lambda c: c.data.site_xpos[sid])
    angular = angular_difference(
        configuration, q, delta, lambda c: c.data.site_xmat[sid].reshape(3, 3)
    )
    np.testing.assert_allclose(jac[:3] @ delta, linear, rtol=0, atol=FD_ATOL)
    np.testing.assert_allclose(jac[3:] @ delta, angular, rtol=0, atol=FD_ATOL)


@pytest.mark.parametrize("seed", SEEDS)
def test_end_effector_position_jacobian_is_the_linear_rows(robot, configuration, seed):
    q, delta = random_q(robot, seed), random_direction(seed)
    sid = site_id(robot, robot.ee_site)
    pose = EndEffectorTask(robot.model, robot.ee_site, "pose")
    position = EndEffectorTask(robot.model, robot.ee_site, "position")
    configuration.update(q)
    jac = position.compute_jacobian(configuration)
    assert jac.shape == (3, NV)
    np.testing.assert_allclose(jac, pose.compute_jacobian(configuration)[:3], rtol=0, atol=0)
    linear = central_difference(configuration, q, delta, lambda c: c.data.site_xpos[sid])
    np.testing.assert_allclose(jac @ delta, linear, rtol=0, atol=FD_ATOL)


def test_end_effector_jacobian_in_u_is_the_robot_jacobian(robot, configuration):
    """J(q)·S(q) is the (6, nu) Jacobian the closed form uses (Robot.ee_jacobian)."""
    q = random_q(robot, 7)
    task = EndEffectorTask(robot.model, robot.ee_site, "pose")
    configuration.update(q)
    np.testing.assert_allclose(
        task.compute_jacobian(configuration) @ base_map(q[2], N_ARM),
        robot.ee_jacobian(q),
        rtol=0,
        atol=1e-14,
    )


def test_end_effector_task_rejects_unknown_names(robot):
    with pytest.raises(ValueError, match="components must be 'pose' or 'position'"):
        EndEffectorTask(robot.model, robot.ee_site, "orientation")
    with pytest.raises(mmqp.UnknownNameError, match=r"site 'nope' does not exist\. Available"):
        EndEffectorTask(robot.model, "nope")


# ----------------------------------------------------------------------------- PointVelocityTask
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("body", ["base", "upper_arm_link", "forearm_link", "wrist_3_link"])
def test_point_velocity_jacobian_matches_finite_differences(robot, configuration, seed, body):
    """A point rigidly attached to ``body``: its world velocity along δ, all 3 rows."""
    q, delta = random_q(robot, seed), random_direction(seed)
    bid = body_id(robot, body)
    configuration.update(q)
    rng = np.random.default_rng(seed)
    p_world = configuration.data.xpos[bid] + rng.uniform(-0.2, 0.2, 3)
    p_body = to_body(configuration, bid, p_world)
    task = PointVelocityTask(robot.model, along_direction=False)
    task.set_point(bid, p_world)
    jac = task.compute_jacobian(configuration)
    assert jac.shape == (3, NV)
    fd = central_difference(configuration, q, delta, lambda c: body_point(c, bid, p_body))
    np.testing.assert_allclose(jac @ delta, fd, rtol=0, atol=FD_ATOL)


@pytest.mark.parametrize("seed", SEEDS)
def test_point_velocity_with_direction_is_one_projected_row(robot, configuration, seed):
    q, delta = random_q(robot, seed), random_direction(seed)
    bid = body_id(robot, "forearm_link")
    configuration.update(q)
    rng = np.random.default_rng(seed)
    p_world = configuration.data.xpos[bid] + rng.uniform(-0.2, 0.2, 3)
    p_body = to_body(configuration, bid, p_world)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    task = PointVelocityTask(robot.model, along_direction=True, cost=2.0)
    task.set_point(bid, p_world, direction)
    jac = task.compute_jacobian(configuration)
    assert jac.shape == (1, NV)
    assert task.cost.shape == (1,)
    fd = central_difference(configuration, q, delta, lambda c: body_point(c, bid, p_body))
    np.testing.assert_allclose(jac @ delta, [direction @ fd], rtol=0, atol=FD_ATOL)


@pytest.mark.parametrize("seed", SEEDS)
def test_point_velocity_with_projector_is_jacobian_times_projector(robot, configuration, seed):
    """Jacobian = J·N; J·N·δ is the point's velocity along the direction N·δ."""
    q, delta = random_q(robot, seed), random_direction(seed)
    bid = body_id(robot, "wrist_1_link")
    configuration.update(q)
    rng = np.random.default_rng(seed)
    p_world = configuration.data.xpos[bid] + rng.uniform(-0.1, 0.1, 3)
    p_body = to_body(configuration, bid, p_world)
    projector = rng.normal(size=(NV, NV))
    task = PointVelocityTask(robot.model, along_direction=False)
    task.set_point(bid, p_world)
    plain = task.compute_jacobian(configuration)
    task.set_projector(projector)
    jac = task.compute_jacobian(configuration)
    np.testing.assert_allclose(jac, plain @ projector, rtol=0, atol=1e-14)
    direction = projector @ delta
    fd = central_difference(configuration, q, direction, lambda c: body_point(c, bid, p_body))
    np.testing.assert_allclose(jac @ delta, fd, rtol=0, atol=FD_ATOL * np.linalg.norm(direction))
    task.set_projector(None)
    np.testing.assert_allclose(task.compute_jacobian(configuration), plain, rtol=0, atol=0)


@pytest.mark.parametrize("seed", SEEDS)
def test_point_velocity_jacobian_has_the_bits_of_matmul(robot, configuration, seed):
    """ndarray.dot in compute_jacobian gives the very bits of ``@`` (the same BLAS product),
    with and without a direction and a projector."""
    configuration.update(random_q(robot, seed))
    rng = np.random.default_rng(seed)
    bid = body_id(robot, "wrist_2_link")
    p_world = configuration.data.xpos[bid] + rng.uniform(-0.2, 0.2, 3)
    direction = rng.normal(size=3)
    for projector in (None, rng.normal(size=(NV, NV))):
        one = PointVelocityTask(robot.model, along_direction=True)
        one.set_point(bid, p_world, direction)
        full = PointVelocityTask(robot.model, along_direction=False)
        full.set_point(bid, p_world)
        one.set_projector(projector)
        full.set_projector(projector)
        jacp = np.zeros((3, NV))
        mujoco.mj_jac(robot.model, configuration.data, jacp, None, p_world, bid)
        jac = jacp if projector is None else jacp @ projector
        assert np.array_equal(full.compute_jacobian(configuration), jac)
        assert np.array_equal(one.compute_jacobian(configuration), (direction @ jac)[None, :])


def test_point_velocity_rows_are_fixed_per_instance(robot):
    full = PointVelocityTask(robot.model, along_direction=False, cost=3.0)
    assert full.cost.shape == (3,)
    one = PointVelocityTask(robot.model, along_direction=True)
    one.set_cost(0.5)
    np.testing.assert_allclose(one.cost, [0.5], rtol=0, atol=0)
    with pytest.raises(ValueError, match="needs a direction"):
        one.set_point(1, np.zeros(3))
    with pytest.raises(mink.exceptions.TargetNotSet):
        one.compute_jacobian(mink.Configuration(robot.model))  # no point set yet


# ----------------------------------------------------------------------------- mink's contract
def velocity_tasks(robot) -> list:
    return [
        EndEffectorTask(robot.model, robot.ee_site, "pose"),
        EndEffectorTask(robot.model, robot.ee_site, "position"),
        PointVelocityTask(robot.model, along_direction=True),
        PointVelocityTask(robot.model, along_direction=False),
        VelocityTargetTask(N_ARM),
    ]


def test_an_unset_target_or_dt_raises_as_mink_does(robot, configuration):
    for task in velocity_tasks(robot):
        with pytest.raises(mink.exceptions.TargetNotSet):
            task.compute_error(configuration)
        task.set_velocity(np.zeros(task.rows))
        with pytest.raises(mink.exceptions.IntegrationTimestepNotSet):
            task.compute_error(configuration)
        task.set_dt(0.002)
        np.testing.assert_array_equal(task.compute_error(configuration), np.zeros(task.rows))


@pytest.mark.parametrize("bad", [-1.0, np.nan, np.inf, [1.0, 2.0], "high"])
def test_costs_are_validated(robot, bad):
    with pytest.raises(mink.exceptions.TaskDefinitionError, match="cost"):
        EndEffectorTask(robot.model, robot.ee_site, cost=bad)
    task = VelocityTargetTask(N_ARM)
    with pytest.raises(mink.exceptions.TaskDefinitionError, match="cost"):
        task.set_cost(bad)


@pytest.mark.parametrize("entry", [-1e-12, np.nan, np.inf, -np.inf])
def test_cost_vectors_of_the_right_shape_are_validated(entry):
    """The fast path for a float64 vector of the task's rows checks every entry too."""
    task = VelocityTargetTask(N_ARM)
    for i in (0, task.rows - 1):
        cost = np.ones(task.rows)
        cost[i] = entry
        with pytest.raises(mink.exceptions.TaskDefinitionError, match="finite and >= 0"):
            task.set_cost(cost)
    good = np.linspace(0.0, 2.0, task.rows)
    task.set_cost(good)
    good[0] = 5.0  # the task keeps its own copy
    assert task.cost[0] == 0.0


@pytest.mark.parametrize("bad", [np.zeros(5), np.full(6, np.nan), [[0.0] * 6] * 2])
def test_targets_are_validated(robot, bad):
    task = EndEffectorTask(robot.model, robot.ee_site, "pose")
    with pytest.raises(mink.exceptions.TaskDefinitionError, match=r"finite \(6,\) vector"):
        task.set_velocity(bad)
    with pytest.raises(mink.exceptions.TaskDefinitionError, match="dt must be > 0"):
        task.set_dt(0.0)


def test_metric_task_is_the_weighted_norm_of_u(robot, configuration):
    """½·s²·ΔqᵀW_qΔq at Δq = S·u·dt equals ½·s²·‖u‖²_W·dt²."""
    q = random_q(robot, 4)
    configuration.update(q)
    weights = np.array([1e-3, 1e-3, *np.full(N_ARM, 1e3)])
    task = MetricTask(robot.model)
    task.set_weights(weights, 1e-2)
    H, c = task.compute_qp_objective(configuration)
    u = np.random.default_rng(4).normal(size=N_ARM + 2)
    dq = base_map(q[2], N_ARM) @ u * 0.002
    assert 0.5 * dq @ H @ dq == pytest.approx(0.5 * 1e-4 * (weights * u) @ u * 0.002**2, rel=1e-12)
    np.testing.assert_array_equal(c, np.zeros(NV))
    with pytest.raises(mink.exceptions.TaskDefinitionError, match="positive"):
        task.set_weights(np.zeros(N_ARM + 2))


# ----------------------------------------------------------------------------- NonholonomicTask
@pytest.mark.parametrize("seed", SEEDS)
def test_nonholonomic_row_annihilates_base_map(robot, configuration, seed):
    q = random_q(robot, seed)
    configuration.update(q)
    task = NonholonomicTask(NV)
    row = task.compute_jacobian(configuration)
    assert row.shape == (1, NV)
    np.testing.assert_allclose(row @ base_map(q[2], N_ARM), np.zeros((1, N_ARM + 2)), atol=1e-15)
    np.testing.assert_allclose(task.compute_error(configuration), [0.0], rtol=0, atol=0)


@pytest.mark.parametrize("seed", SEEDS)
def test_nonholonomic_row_is_the_lateral_velocity_of_the_base(robot, configuration, seed):
    """A·δ = ŷ_baseᵀ·(d/dh) p_base: the velocity of the base origin across its heading."""
    q, delta = random_q(robot, seed), random_direction(seed)
    bid = body_id(robot, "base")
    configuration.update(q)
    lateral_axis = configuration.data.xmat[bid].reshape(3, 3)[:, 1].copy()
    np.testing.assert_allclose(lateral_axis, [-np.sin(q[2]), np.cos(q[2]), 0.0], atol=1e-15)
    velocity = central_difference(configuration, q, delta, lambda c: c.data.xpos[bid])
    row = NonholonomicTask(NV).compute_jacobian(configuration)
    np.testing.assert_allclose(row @ delta, [lateral_axis @ velocity], rtol=0, atol=FD_ATOL)


# ----------------------------------------------------------------------------- VelocityTargetTask
@pytest.mark.parametrize("seed", SEEDS)
def test_velocity_target_jacobian_is_base_map_transpose(robot, configuration, seed):
    q = random_q(robot, seed)
    configuration.update(q)
    task = VelocityTargetTask(N_ARM)
    jac = task.compute_jacobian(configuration)
    S = base_map(q[2], N_ARM)
    np.testing.assert_allclose(jac, S.T, rtol=0, atol=0)
    np.testing.assert_allclose(S.T @ S, np.eye(N_ARM + 2), rtol=0, atol=1e-15)


@pytest.mark.parametrize("seed", SEEDS)
def test_velocity_target_recovers_u_from_the_unicycle_flow(robot, configuration, seed):
    """Sᵀ·(q(+h) − q(−h))/2h = u along the exact unicycle motion with velocity u."""
    q = random_q(robot, seed)
    u = np.random.default_rng(seed).normal(size=N_ARM + 2)
    qdot = (robot.integrate(q, u, H) - robot.integrate(q, u, -H)) / (2.0 * H)
    configuration.update(q)
    jac = VelocityTargetTask(N_ARM).compute_jacobian(configuration)
    np.testing.assert_allclose(jac @ qdot, u, rtol=0, atol=FD_ATOL)


# ----------------------------------------------------------------------------- mink's convention
@pytest.mark.parametrize("dt", [0.01, 0.002])
def test_task_errors_follow_minks_convention(robot, configuration, dt):
    """J·Δq = −e with e = −target·dt: the equality rows are b = target·dt, the least-squares
    optimum of the objective moves each task's quantity by target·dt."""
    q = random_q(robot, 3)
    configuration.update(q)
    rng = np.random.default_rng(3)
    ee = EndEffectorTask(robot.model, robot.ee_site, "pose")
    ee_position = EndEffectorTask(robot.model, robot.ee_site, "position")
    point = PointVelocityTask(robot.model)
    forearm = body_id(robot, "forearm_link")
    direction = rng.normal(size=3)
    point.set_point(
        forearm, configuration.data.xpos[forearm], direction / np.linalg.norm(direction)
    )
    velocity = VelocityTargetTask(N_ARM)
    targets = {
        ee: rng.normal(size=6),
        ee_position: rng.normal(size=6),  # only the first 3 components are kept
        point: rng.normal(size=1),
        velocity: rng.normal(size=N_ARM + 2),
    }
    for task, target in targets.items():
        task.set_velocity(target[: task.rows])
        expected = target[: task.rows] * dt
        problem = build_ik(configuration, [], dt, limits=[], constraints=[task])
        np.testing.assert_allclose(task.compute_error(configuration), -expected, rtol=0, atol=0)
        np.testing.assert_allclose(problem.b, expected, rtol=0, atol=0)
        objective = build_ik(configuration, [task], dt, limits=[])
        delta_q = np.linalg.lstsq(objective.P, -objective.q, rcond=None)[0]
        jac = task.compute_jacobian(configuration)
        np.testing.assert_allclose(jac @ delta_q, expected, rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- UnicycleVelocityLimit
LIMITS = Params(v_max=0.5, omega_max=np.pi / 2, qdot_max=np.pi / 2, wheel_speed_max=10.0)


def velocity_limit(robot: mmqp.Robot) -> UnicycleVelocityLimit:
    """The limit with a 10 rad/s wheel bound (below the 15.3 rad/s that |v|, |ω| allow)."""
    return UnicycleVelocityLimit(
        N_ARM,
        LIMITS.v_max,
        LIMITS.omega_max,
        LIMITS.qdot_max,
        robot.base.wheel_radius,
        robot.base.wheel_separation,
        LIMITS.wheel_speed_max,
    )


def u_max() -> np.ndarray:
    return np.concatenate([[LIMITS.v_max, LIMITS.omega_max], np.full(N_ARM, LIMITS.qdot_max)])


def within_limits(robot: mmqp.Robot, u: np.ndarray) -> bool:
    """|u| within the box and both wheel speeds (Eq. 3) within the wheel bound."""
    wheels = robot.wheel_speeds(u[0], u[1])
    return bool(np.all(np.abs(u) <= u_max()) and np.all(np.abs(wheels) <= LIMITS.wheel_speed_max))


def displacement(q: np.ndarray, u: np.ndarray, dt: float, lateral: float = 0.0) -> np.ndarray:
    """Δq = S(q)·u·dt plus an optional lateral slip (invisible to the limit)."""
    slip = np.zeros(NV)
    slip[:2] = lateral * np.array([-np.sin(q[2]), np.cos(q[2])])
    return base_map(q[2], N_ARM) @ u * dt + slip


@pytest.mark.parametrize("dt", [0.01, 0.002])
def test_velocity_limit_feasible_and_infeasible_examples(robot, configuration, dt):
    q = random_q(robot, 5)
    configuration.update(q)
    limit = velocity_limit(robot)
    constraint = limit.compute_qp_inequalities(configuration, dt)
    G, h = constraint.G, constraint.h
    feasible = 0.9 * u_max()
    feasible[:2] = [0.45, 0.1]  # wheels 7.2 ± 0.46 rad/s
    assert within_limits(robot, feasible)
    assert np.all(G @ displacement(q, feasible, dt) <= h)
    assert np.all(G @ displacement(q, feasible, dt, lateral=0.3 * dt) <= h)  # slip: not u
    too_fast_joint = feasible.copy()
    too_fast_joint[4] = 1.1 * LIMITS.qdot_max
    assert np.any(G @ displacement(q, too_fast_joint, dt) > h)
    # |v|, |ω| within their bounds, but the outer wheel turns at 7.84 + 4.64 = 12.5 rad/s > 10.
    wheel_bound = np.zeros(N_ARM + 2)
    wheel_bound[:2] = [0.49, 1.0]
    assert np.all(np.abs(wheel_bound) <= u_max())
    assert np.max(np.abs(robot.wheel_speeds(0.49, 1.0))) > LIMITS.wheel_speed_max
    violated = np.flatnonzero(G @ displacement(q, wheel_bound, dt) > h)
    nu = N_ARM + 2
    assert violated.size == 1 and violated[0] in (nu, nu + 1), violated  # an upper wheel row


@pytest.mark.parametrize("dt", [0.01, 0.002])
def test_velocity_limit_rows_are_u_and_wheel_speeds(robot, configuration, dt):
    """G·Δq ≤ h ⇔ u = SᵀΔq/dt and the wheel speeds of (v, ω) lie within the limits."""
    rng = np.random.default_rng(11)
    limit = velocity_limit(robot)
    agree = 0
    for seed in range(200):
        q = random_q(robot, seed)
        configuration.update(q)
        constraint = limit.compute_qp_inequalities(configuration, dt)
        u = rng.uniform(-1.3, 1.3, N_ARM + 2) * u_max() * rng.uniform(0.2, 1.0)
        delta_q = displacement(q, u, dt, lateral=rng.normal() * dt)
        np.testing.assert_allclose(
            limit.matrix(configuration) @ delta_q / dt,
            np.concatenate([u, robot.wheel_speeds(u[0], u[1])]),
            rtol=0,
            atol=1e-12,
        )
        assert bool(np.all(constraint.G @ delta_q <= constraint.h)) == within_limits(robot, u)
        agree += within_limits(robot, u)
    assert 20 <= agree <= 180  # both outcomes were exercised


def test_joint_room_limit_is_minks_limit_minus_the_spent_displacement(robot, configuration):
    q = random_q(robot, 4)
    q[3] = robot.joint_range[0, 1] - 0.01  # shoulder pan 10 mrad below its upper limit
    configuration.update(q)
    limit = JointRoomLimit(robot.model)
    mink_limit = mink.ConfigurationLimit(robot.model)
    plain = limit.compute_qp_inequalities(configuration, 0.002)
    reference = mink_limit.compute_qp_inequalities(configuration, 0.002)
    np.testing.assert_array_equal(plain.G, reference.G)
    np.testing.assert_allclose(plain.h, reference.h, rtol=1e-15, atol=1e-15)
    spent = np.zeros(robot.nq)
    spent[3] = 0.006  # 6 mrad already commanded towards the limit: 0.95·10 − 6 = 3.5 mrad left
    limit.set_offset(spent)
    constraint = limit.compute_qp_inequalities(configuration, 0.002)
    for step, fits in ((0.0034, True), (0.0036, False), (-0.5, True)):
        dq = np.zeros(robot.nq)
        dq[3] = step
        assert bool(np.all(constraint.G @ dq <= constraint.h)) == fits, step
    np.testing.assert_array_equal(limit.offset, spent)  # a copy, not the caller's array
    spent[3] = 1.0
    assert limit.offset[3] == 0.006


@pytest.mark.parametrize("dt", [0.01, 0.002])
def test_velocity_limit_offset_is_spent_budget(robot, configuration, dt):
    """With an offset u₀ the rows bound u₀ + SᵀΔq/dt (box and wheels)."""
    q = random_q(robot, 9)
    configuration.update(q)
    limit = velocity_limit(robot)
    u0 = 0.6 * u_max()
    u0[:2] = [0.3, 0.3]
    limit.set_offset(u0)
    constraint = limit.compute_qp_inequalities(configuration, dt)
    small = 0.3 * u_max()
    small[:2] = [0.1, 0.1]
    large = 0.5 * u_max()
    large[:2] = [0.1, 0.1]
    wheels = np.zeros(N_ARM + 2)
    wheels[:2] = [0.19, 0.65]  # |v|, |ω| within what is left, wheels of u₀ + Δu above 10 rad/s
    for du in (small, large, -large, wheels):
        fits = bool(np.all(constraint.G @ displacement(q, du, dt) <= constraint.h))
        assert fits == within_limits(robot, u0 + du), du
    assert within_limits(robot, u0 + small) and not within_limits(robot, u0 + large)
    assert np.all(np.abs(u0 + wheels) <= u_max()) and not within_limits(robot, u0 + wheels)


# ----------------------------------------------------------------------------- ObstacleDamperLimit
XI = 0.5  # damper speed ξ [m/s]
R_MIN, R = 0.1, 0.4 / 3.0  # r_min and r = 4/3·r_min [m]


def damper_pair(
    configuration: mink.Configuration,
    robot: mmqp.Robot,
    seed: int,
    distance: float,
    body: str = "forearm_link",
    approach_speed: float = 0.0,
) -> tuple[DamperPair, np.ndarray, np.ndarray]:
    """A pair on a point of ``body``: (pair, obstacle position, point in the body frame)."""
    rng = np.random.default_rng(seed)
    bid = body_id(robot, body)
    p_world = configuration.data.xpos[bid] + rng.uniform(-0.2, 0.2, 3)
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    p_obstacle = p_world - distance * normal
    # approach_speed > 0: the obstacle moves along n̂, towards P.
    pair = DamperPair(bid, p_world, normal, distance, approach_speed * normal, R_MIN, R)
    return pair, p_obstacle, to_body(configuration, bid, p_world)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("body", ["base", "shoulder_link", "forearm_link", "wrist_3_link"])
def test_damper_rows_are_the_distance_gradient(robot, configuration, seed, body):
    q, delta = random_q(robot, seed), random_direction(seed)
    configuration.update(q)
    pair, p_obstacle, p_body = damper_pair(configuration, robot, seed, 0.12, body)
    limit = ObstacleDamperLimit(robot.model, XI)
    limit.set_pairs([pair])
    rows = limit.rows(configuration)
    assert rows.shape == (1, NV)
    fd = central_difference(
        configuration,
        q,
        delta,
        lambda c: [np.linalg.norm(body_point(c, pair.body_id, p_body) - p_obstacle)],
    )
    np.testing.assert_allclose(rows @ delta, fd, rtol=0, atol=FD_ATOL)


@pytest.mark.parametrize("dt", [0.01, 0.002])
def test_damper_constraint_is_dt_times_velocity_bound(robot, configuration, dt):
    q = random_q(robot, 2)
    configuration.update(q)
    pairs = [
        damper_pair(configuration, robot, 1, 0.11, "forearm_link", 0.2)[0],
        damper_pair(configuration, robot, 2, 0.125, "wrist_1_link", -0.1)[0],
    ]
    limit = ObstacleDamperLimit(robot.model, XI)
    limit.set_pairs(pairs)
    constraint = limit.compute_qp_inequalities(configuration, dt)
    np.testing.assert_allclose(constraint.G, -limit.rows(configuration), rtol=0, atol=0)
    expected = [
        dt * (XI * (p.distance - R_MIN) / (R - R_MIN) - p.normal @ p.obstacle_velocity)
        for p in pairs
    ]
    np.testing.assert_allclose(constraint.h, expected, rtol=0, atol=1e-15)
    limit.set_pairs([])
    assert limit.compute_qp_inequalities(configuration, dt).inactive


@pytest.mark.parametrize("dt", [0.01, 0.002])
@pytest.mark.parametrize("approach_speed", [0.0, 0.05, -0.05])
@pytest.mark.parametrize("seed", SEEDS)
def test_damper_step_keeps_distance_above_r_min(robot, configuration, dt, approach_speed, seed):
    """The largest approach G·Δq = h allowed in one tick, at d slightly above r_min, keeps
    |P(q + Δq) − (P_o + v_o·dt)| ≥ r_min: the bound carries the dt. The same step without
    the dt (a displacement bound, as in mink's CollisionAvoidanceLimit) would cross r_min."""
    q = random_q(robot, seed)
    configuration.update(q)
    d0 = R_MIN + 1e-3
    pair, p_obstacle, p_body = damper_pair(
        configuration, robot, seed, d0, "forearm_link", approach_speed
    )
    limit = ObstacleDamperLimit(robot.model, XI)
    limit.set_pairs([pair])
    constraint = limit.compute_qp_inequalities(configuration, dt)
    G, h = constraint.G[0], constraint.h[0]
    rng = np.random.default_rng(seed)
    sideways = rng.normal(size=NV)
    sideways -= (sideways @ G) / (G @ G) * G  # no first-order effect on d
    sideways *= 1e-3 / np.linalg.norm(sideways)

    def distance_after(delta_q: np.ndarray) -> float:
        configuration.update(q + delta_q)
        p = body_point(configuration, pair.body_id, p_body)
        configuration.update(q)
        return float(np.linalg.norm(p - (p_obstacle + pair.obstacle_velocity * dt)))

    for extra in (np.zeros(NV), sideways):
        delta_q = G * h / (G @ G) + extra  # on the constraint's boundary (extra ⊥ G)
        d1 = distance_after(delta_q)
        predicted = d0 - dt * XI * (d0 - R_MIN) / (R - R_MIN)
        assert d1 >= R_MIN, f"d = {d1:.6f} m < r_min after one tick of dt = {dt}"
        assert d1 == pytest.approx(predicted, rel=0, abs=2e-5)
    if h > 0.0:  # Control: a bound that forgets the dt lets the point through r_min.
        assert distance_after(G * (h / dt) / (G @ G)) < R_MIN


def test_clik_target_has_numpys_bits():
    """clik_target in plain floats: the same bits as numpy's ``xdot_d + gains * error`` with
    ``[:3] += ee_repulsion``, for an array or three floats as the repulsion."""
    from mmqp.tasks import clik_target

    rng = np.random.default_rng(7)
    for _ in range(20000):
        xdot_d = rng.normal(size=6) * rng.choice([1e-6, 1e-2, 1.0, 1e3])
        gains, error = rng.random(6) * 10.0, rng.normal(size=6) * rng.choice([1e-9, 1e-3, 1.0])
        rep = rng.normal(size=3) * rng.choice([0.0, 1e-3, 1.0])
        expected = xdot_d + gains * error
        expected[:3] += rep
        assert clik_target(xdot_d, gains, error, rep).tobytes() == expected.tobytes()
        assert (
            clik_target(xdot_d, gains, error, tuple(rep.tolist())).tobytes() == expected.tobytes()
        )


def test_damper_rows_and_bounds_at_rest_are_the_general_ones(robot, configuration):
    """bounds() skips n̂ᵀv_o for a pair at AT_REST and rows() copies known rows at once: the
    same bits as the product with a zero velocity of its own and the per-pair copy."""
    from mmqp.tasks.damper_limit import AT_REST

    rng = np.random.default_rng(7)
    configuration.update(random_q(robot, 3))
    for trial in range(200):
        k = int(rng.integers(1, 7))
        pairs, copies = [], []
        for i in range(k):
            pair = damper_pair(configuration, robot, 1000 * trial + i, rng.uniform(0.05, 0.3))[0]
            pair.normal = pair.normal * rng.choice([1.0, -1.0, 0.0])  # −0.0 entries too
            pair.r_min, pair.r = R_MIN, R
            pair.row = rng.normal(size=NV) if rng.random() < 0.9 else None
            if rng.random() < 0.5:
                pair.exit_time, pair.leeway = rng.uniform(0.01, 2.0), rng.normal()
            at_rest = rng.random() < 0.6
            pair.obstacle_velocity = AT_REST if at_rest else rng.normal(size=3)
            pairs.append(pair)
            copies.append(DamperPair(**{f: getattr(pair, f) for f in DamperPair.__slots__}))
            copies[-1].obstacle_velocity = np.array(pair.obstacle_velocity)  # not AT_REST
        fast, slow = ObstacleDamperLimit(robot.model, XI), ObstacleDamperLimit(robot.model, XI)
        fast.set_pairs(pairs)
        slow.set_pairs(copies)
        assert fast.bounds().tobytes() == slow.bounds().tobytes(), trial
        expected = np.empty((k, NV))
        for i, pair in enumerate(pairs):
            if pair.row is None:
                expected[i] = slow.rows(configuration)[i]
            else:
                expected[i] = pair.row
        assert fast.rows(configuration).tobytes() == expected.tobytes(), trial
