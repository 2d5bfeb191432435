"""The dense daqp path of the qp mode (mmqp.control.qp_dense) is the mink-built QP, faster.

The mink-built problem (``ConstrainedQP.solve_built``) is the reference formulation: Δq over
the model's nv coordinates with the Pfaffian equality; the dense one is stated in u, where
that equality holds identically. Both must give the same command, meet every bound and be
the exact optimum of the problem when no constraint is active.
"""

from __future__ import annotations

import dataclasses

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mmqp
import mmqp.control.qp_dense
from mmqp.control.dampers import damper_pairs
from mmqp.control.qp_constrained import METRIC_SCALE
from mmqp.control.situation import Reference, observe
from mmqp.controller import initial_configuration
from mmqp.geometry.gains import safety_radii
from mmqp.geometry.rotations import pose_to_vector

#: dense vs mink-built, relative to max(1, ‖u‖∞). Measured worst over the runs below 4.2e-8:
#: the metric's curvature s²·w = 1e-8·w makes the null-space component of u sensitive to
#: round-off at that level in both formulations (each is within 2e-8 of the exact optimum).
AGREEMENT_RTOL = 1e-7
#: dense vs the 40-digit optimum of the same QP (no constraint active). Measured 1.5e-8.
EXACT_RTOL = 5e-8
#: Slack on a bound: daqp's PRIMAL_TOL in the scaled problem, relative to the bound.
BOUND_RTOL = 1e-8

RUN_SCENARIOS = (
    "example1_equal",
    "example1_base",
    "example1_arm",
    "example2_nullspace",
    "example3_zones",
    "head_on_arm",
    "saturation_line",
)


def limits(p: mmqp.Params, n_arm: int) -> np.ndarray:
    """``[v_max, ω_max, q̇_max …]``, spelled out here (the test's own oracle)."""
    return np.concatenate([[p.v_max, p.omega_max], np.full(n_arm, p.qdot_max)])


def relative(u: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(u - ref)) / max(1.0, float(np.max(np.abs(ref)))))


def tick(controller: mmqp.Controller, q: np.ndarray, t: float, obstacles, velocities):
    """(situation, damper pairs) of one tick, as the controller's qp mode sees it."""
    sit = observe(
        controller.robot, controller.params, controller.reference, q, t, obstacles, velocities
    )
    pairs = damper_pairs(controller.robot, obstacles, velocities, sit.distances, sit.radii.r)
    return sit, pairs


def check_feasible(controller: mmqp.Controller, q, sit, pairs, u: np.ndarray) -> None:
    """Every bound of the qp mode at u: box, wheels, dampers, lateral velocity."""
    robot, p, dt = controller.robot, controller.params, controller.dt
    u_max = limits(p, robot.n_arm)
    assert np.all(np.abs(u) <= u_max * (1.0 + BOUND_RTOL)), u / u_max
    wheels = robot.wheel_speeds(u[0], u[1])
    assert np.all(np.abs(wheels) <= p.wheel_speed_max * (1.0 + BOUND_RTOL)), wheels
    room_hi = 0.95 * (robot.joint_range[:, 1] - q[3:]) / dt
    room_lo = 0.95 * (robot.joint_range[:, 0] - q[3:]) / dt
    assert np.all(u[2:] <= room_hi + BOUND_RTOL) and np.all(u[2:] >= room_lo - BOUND_RTOL)
    if sit.zone == 1:
        assert np.all(u[2:] == 0.0)
    span = sit.radii.r - sit.radii.r_min
    for pair in pairs:
        rate = (
            pair.normal @ robot.point_jacobian(q, robot._body_names[pair.body_id], pair.point) @ u
            - pair.normal @ pair.obstacle_velocity
        )
        floor = -controller._qp.dampers.xi * (pair.distance - sit.radii.r_min) / span
        assert rate >= floor - BOUND_RTOL * (1.0 + abs(floor)), (rate, floor)


@pytest.fixture(scope="module")
def run_ticks():
    """Every 50th tick of the qp-mode runs of the shipped scenarios: (name, controller, q, t,
    obstacles, velocities)."""
    out = []
    for name in RUN_SCENARIOS:
        scenario = mmqp.load_scenario(name)
        if name == "example3_zones":
            scenario = scenario.with_dt(0.01)
        result = mmqp.simulate(scenario, solver="qp")
        controller = mmqp.Controller.from_scenario(scenario, solver="qp")
        for k in range(0, len(result.log["t"]), 50):
            t = float(result.log["t"][k])
            obstacles, velocities = scenario.obstacle_state(t)
            out.append((name, controller, result.log["q"][k], t, obstacles, velocities))
    return out


def test_dense_equals_the_mink_built_qp_along_the_runs(run_ticks):
    worst: dict[str, float] = {}
    zones, with_pairs = set(), 0
    for name, controller, q, t, obstacles, velocities in run_ticks:
        sit, pairs = tick(controller, q, t, obstacles, velocities)
        u, reason = controller._qp.dense.solve(q, sit, pairs, controller.dt)
        assert u is not None, f"{name} t = {t}: {reason}"
        built = controller._qp.solve_built(q, sit, pairs, controller.dt)
        assert built.status == "ok", built.reason
        worst[name] = max(worst.get(name, 0.0), relative(u, built.u))
        check_feasible(controller, q, sit, pairs, u)
        zones.add(sit.zone)
        with_pairs += bool(pairs)
    assert zones == {1, 2, 3}  # Example 3 crosses all three zones
    assert with_pairs >= 10  # dampers were present in some of the compared ticks
    assert max(worst.values()) <= AGREEMENT_RTOL, worst


def exact_optimum(controller: mmqp.Controller, sit) -> np.ndarray:
    """The dense QP's minimiser with no inequality active, in 40-digit arithmetic."""
    mpmath.mp.dps = 40
    p = controller.params
    w = [mpmath.mpf(x) for x in sit.weights]
    J = mpmath.matrix(sit.jac_ee.tolist())
    b = sit.xdot_d + p.gains * sit.error
    b[:3] += sit.a_e * p.v_rep * sit.d_hat_ee
    b = mpmath.matrix(b.tolist())
    H = mpmath.diag([METRIC_SCALE**2 * x for x in w])
    f = mpmath.matrix(len(w), 1)
    if sit.a_h > 0.0:
        r = mpmath.matrix((sit.d_hat @ sit.jac_pr).tolist()).T
        H += sit.a_h**2 * (r.T * r)
        f -= sit.a_h**2 * sit.a_v * p.v_rep * r.T
    if p.avoidance == "null_space":  # KKT of the hold: J u = b
        n, m = len(w), 6
        K = mpmath.matrix(n + m, n + m)
        rhs = mpmath.matrix(n + m, 1)
        for i in range(n):
            rhs[i] = -f[i]
            for j in range(n):
                K[i, j] = H[i, j]
            for j in range(m):
                K[i, n + j] = J[j, i]
                K[n + j, i] = J[j, i]
        for j in range(m):
            rhs[n + j] = b[j]
        sol = mpmath.lu_solve(K, rhs)
        return np.array([float(sol[i]) for i in range(n)])
    sol = mpmath.lu_solve(H + J.T * J, -(f - J.T * b))
    return np.array([float(x) for x in sol])


def test_dense_is_the_exact_optimum_when_no_constraint_is_active(run_ticks):
    worst, compared = 0.0, 0
    for _, controller, q, t, obstacles, velocities in run_ticks[::3]:
        sit, pairs = tick(controller, q, t, obstacles, velocities)
        if sit.zone == 1 or pairs:
            continue
        u_exact = exact_optimum(controller, sit)
        p = controller.params
        u_max = limits(p, 6)
        wheels = controller.robot.wheel_speeds(u_exact[0], u_exact[1])
        if np.any(np.abs(u_exact) >= u_max) or np.any(np.abs(wheels) >= p.wheel_speed_max):
            continue  # a limit is active: not this test's case
        u, reason = controller._qp.dense.solve(q, sit, pairs, controller.dt)
        assert u is not None, reason
        worst = max(worst, relative(u, u_exact))
        compared += 1
    assert compared >= 20
    assert worst <= EXACT_RTOL, worst


@pytest.fixture(scope="module")
def near_controller(robot) -> mmqp.Controller:
    scenario = mmqp.load_scenario("example1_equal")
    return mmqp.Controller.from_scenario(scenario, robot=robot, solver="qp")


@settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(
    seed=st.integers(0, 2**32 - 1),
    zone=st.sampled_from([2, 3]),
    avoidance=st.sampled_from(["additive", "null_space"]),
    n_obstacles=st.integers(1, 4),
    speed=st.floats(0.0, 0.3),
)
def test_dense_equals_built_at_random_states(
    robot, near_controller, seed, zone, avoidance, n_obstacles, speed
):
    """Random postures with 1–4 obstacles within [r_min + 5 mm, r + 2 cm] of the links (dampers
    and repulsion active), zone 2 (base priority, 1e-5/1e5 weights) or 3, both variants,
    obstacles moving at up to 0.3 m/s."""
    rng = np.random.default_rng(seed)
    params = dataclasses.replace(near_controller.params, avoidance=avoidance)
    q = robot.home.copy()
    q[:2] = rng.uniform(-2.0, 2.0, 2)
    q[2] = rng.uniform(-np.pi, np.pi)
    q[3:] += rng.normal(0.0, 0.3, robot.n_arm)
    x0 = pose_to_vector(robot.ee_pose(q))
    xt = x0.copy()
    xt[:3] += rng.normal(0.0, 0.05, 3)
    reference = Reference(x0, xt, q[:3].copy(), q[:3].copy(), 2.0)
    controller = mmqp.Controller(robot, params, reference, solver="qp", dt=0.002)
    velocities = rng.normal(size=(n_obstacles, 3))
    velocities *= speed / np.linalg.norm(velocities, axis=1, keepdims=True)  # one speed: one r_min
    radii = safety_radii(speed, params.r_inf, params.r_sup, params.v_inf, params.v_sup)
    segments = robot.segments(q)
    obstacles = []
    for s in rng.integers(len(segments), size=n_obstacles):
        start, end = segments[s]
        point = start + rng.uniform(0.1, 0.9) * (end - start)
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        obstacles.append(point + rng.uniform(radii.r_min + 0.005, radii.r + 0.02) * normal)
    obstacles = np.array(obstacles)
    sit, pairs = tick(controller, q, 1.0, obstacles, velocities)
    if sit.zone != zone:
        sit = dataclasses.replace(
            sit, zone=zone, weights=mmqp.control.situation.zone_weights(zone, 6, params)
        )
    u, reason = controller._qp.dense.solve(q, sit, pairs, controller.dt)
    built = controller._qp.solve_built(q, sit, pairs, controller.dt)
    if u is None:  # the dense path may fail only where the built primary QP fails too
        STATS["both_failed"] += 1
        assert built.status != "ok", reason
        return
    check_feasible(controller, q, sit, pairs, u)
    if avoidance == "null_space":  # the hold is an equality of the dense QP
        target = sit.xdot_d + params.gains * sit.error
        target[:3] += sit.a_e * params.v_rep * sit.d_hat_ee
        assert np.abs(sit.jac_ee @ u - target).max() <= 1e-9 * (1.0 + np.abs(target).max())
    if built.status != "ok":
        # Seen with the zone-2 weights (1e-5/1e5), hold and dampers at a velocity bound: daqp
        # reports the 9-variable mink-built problem infeasible, while the dense point above is
        # feasible and meets the hold. The dense QP is the better conditioned of the two.
        assert built.status == "hold_relaxed" and zone == 2, built.reason
        STATS["built_failed"] += 1
        return
    STATS["compared"] += 1
    assert relative(u, built.u) <= AGREEMENT_RTOL


STATS = {"compared": 0, "both_failed": 0, "built_failed": 0}


def test_random_states_were_mostly_compared():
    """Runs after the property test: most of its states were solved by both formulations."""
    total = sum(STATS.values())
    assert total >= 100, STATS
    assert STATS["compared"] >= 0.5 * total, STATS


def test_dense_failure_hands_over_to_the_built_qp_and_says_so(monkeypatch, near_controller):
    controller = near_controller
    scenario = mmqp.load_scenario("example1_equal")
    q = initial_configuration(controller.robot, scenario)
    obstacles, velocities = scenario.obstacle_state(1.0)
    expected = controller.step(q, 1.0, obstacles, velocities)
    assert expected.status == "ok" and expected.info["reason"] == ""

    class Failing:
        @staticmethod
        def solve(*args, **kwargs):
            return np.zeros(8), 0.0, -1, {}  # daqp's "infeasible"

    monkeypatch.setattr(mmqp.control.qp_dense, "daqp", Failing())
    cmd = controller.step(q, 1.0, obstacles, velocities)
    assert cmd.status == "ok"
    assert "dense QP: daqp exit flag -1" in cmd.info["reason"]
    assert "mink-built QP was solved instead" in cmd.info["reason"]
    assert relative(cmd.u, expected.u) <= AGREEMENT_RTOL


def test_dense_leaves_its_cached_arrays_unchanged(near_controller):
    """The cached box, rows and Hessian are handed to daqp as they are: it must copy them."""
    controller = near_controller
    scenario = mmqp.load_scenario("example1_equal")
    q = initial_configuration(controller.robot, scenario)
    obstacles, velocities = scenario.obstacle_state(0.0)
    controller.step(q, 0.0, obstacles, velocities)
    cached = [[a.copy() for a in scaling] for scaling in controller._qp.dense._scalings.values()]
    for t in np.linspace(0.0, 4.0, 9):
        controller.step(q, float(t), *scenario.obstacle_state(float(t)))
    for before, scaling in zip(cached, controller._qp.dense._scalings.values(), strict=False):
        for a, b in zip(before, scaling, strict=True):
            np.testing.assert_array_equal(a, b)


def test_joint_room_binds_near_a_joint_limit(robot):
    """A joint 1e-4 rad inside its limit: the dense QP's box includes the position room."""
    scenario = mmqp.load_scenario("example1_equal")
    controller = mmqp.Controller.from_scenario(scenario, robot=robot, solver="qp")
    q = initial_configuration(robot, scenario)
    q[3] = robot.joint_range[0, 1] - 1e-4  # shoulder pan at its upper limit
    sit, pairs = tick(controller, q, 1.0, np.zeros((0, 3)), np.zeros((0, 3)))
    dense = controller._qp.dense
    assert dense._near_joint_limit(q, controller.dt)
    u, reason = dense.solve(q, sit, pairs, controller.dt)
    assert u is not None, reason
    assert u[2] <= 0.95 * 1e-4 / controller.dt * (1.0 + 1e-9)
    check_feasible(controller, q, sit, pairs, u)
    built = controller._qp.solve_built(q, sit, pairs, controller.dt)
    assert relative(u, built.u) <= AGREEMENT_RTOL
