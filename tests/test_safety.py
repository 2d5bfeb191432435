"""The qp mode under stress: the base as a 3-D body, each pair's own radii, braking-aware dampers
that are relaxed but never dropped, acceleration limits, a braking stop and continuity."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

import mmqp
from mmqp import Controller, Params, Robot, scenes
from mmqp.control.proximity import proximity
from mmqp.control.situation import smooth_step, zone_blend
from mmqp.control.solution import Status
from mmqp.control.solvers.qp import blended_weights
from mmqp.errors import InvalidInputError
from mmqp.geometry.distances import polygon_edges, prism_distances
from mmqp.tasks import AccelerationLimit
from mmqp.tasks.acceleration_limit import BOX_END_SHARE, REVERSE_EASE

ROBOT = Robot.mir100_ur10()
SQUARE = polygon_edges(np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]))


def test_prism_distances_known_points() -> None:
    points = np.array(
        [
            [2.0, 0.0, 0.5],  # beside: 1 m from the face x = 1
            [0.9, 0.0, 0.5],  # inside, 0.1 m from that face
            [0.0, 0.0, 0.95],  # inside, 0.05 m below the top
            [0.0, 0.0, 2.0],  # above the top by 1 m
            [2.0, 0.0, 2.0],  # beyond the top edge: √2
        ]
    )
    result = prism_distances(points, SQUARE, 0.0, 0.0, 0.0, 1.0)
    np.testing.assert_allclose(result.distance, [1.0, -0.1, -0.05, 1.0, np.sqrt(2.0)])
    np.testing.assert_allclose(result.closest[4], [1.0, 0.0, 1.0])
    # The normal is the direction the body moves to increase the distance: away from the point.
    np.testing.assert_allclose(result.normal[0], [-1.0, 0.0, 0.0])
    np.testing.assert_allclose(result.normal[1], [-1.0, 0.0, 0.0])  # the same across the face
    np.testing.assert_allclose(result.normal[2], [0.0, 0.0, -1.0])


def test_prism_distance_is_continuous_through_the_surface_and_the_pose() -> None:
    xs = np.linspace(0.5, 1.5, 1001)
    points = np.column_stack([xs, np.full_like(xs, 0.2), np.full_like(xs, 0.4)])
    distance = prism_distances(points, SQUARE, 0.0, 0.0, 0.0, 1.0).distance
    assert np.max(np.abs(np.diff(distance))) <= 1e-3 + 1e-12  # Lipschitz 1 along a 1 mm grid
    # Rotating and moving the base moves the prism rigidly.
    theta, x, y = 0.7, 0.3, -0.2
    c, s = np.cos(theta), np.sin(theta)
    world = points.copy()
    world[:, 0], world[:, 1] = c * xs - s * 0.2 + x, s * xs + c * 0.2 + y
    moved = prism_distances(world, SQUARE, x, y, theta, 1.0).distance
    np.testing.assert_allclose(moved, distance, atol=1e-12)


def test_an_obstacle_coming_down_onto_the_deck_is_seen_at_every_height() -> None:
    q = ROBOT.home.copy()
    params = Params()
    heights = np.linspace(1.8, 0.3, 301)  # over the rear of the deck, away from the arm
    distances = []
    for z in heights:
        obstacle = np.array([[-0.35, 0.15, z]])
        ROBOT.update(q)
        prox = proximity(
            ROBOT, q, ROBOT.map_at(0.0), np.zeros(ROBOT.nu), obstacle, np.zeros((1, 3)), params
        )
        distances.append(prox.distance[0, -1])  # the base column
    distances = np.array(distances)
    deck = ROBOT.base.height
    np.testing.assert_allclose(distances[heights >= deck], heights[heights >= deck] - deck)
    assert np.all(distances[heights < deck] < 0.0)  # inside the body: reported, not ignored
    assert np.max(np.abs(np.diff(distances))) <= 1.01 * (heights[0] - heights[1])


def test_proximity_rows_are_the_point_jacobians_along_the_normals() -> None:
    rng = np.random.default_rng(3)
    params = Params()
    for _ in range(20):
        q = ROBOT.home.copy()
        q[:3] = rng.uniform([-1, -1, -np.pi], [1, 1, np.pi])
        q[3:] += rng.uniform(-0.5, 0.5, ROBOT.n_arm)
        obstacles = np.column_stack([q[:2] + rng.uniform(-1.5, 1.5, (4, 2)), rng.uniform(0, 2, 4)])
        u_prev = rng.uniform(-0.3, 0.3, ROBOT.nu)
        ROBOT.update(q)
        S = ROBOT.map_at(float(q[2])).copy()
        prox = proximity(ROBOT, q, S, u_prev, obstacles, np.zeros((4, 3)), params)
        jac = np.zeros((3, ROBOT.model.nv))
        for o in range(4):
            for part, body in enumerate(prox.body.tolist()):
                mujoco.mj_jac(ROBOT.model, ROBOT.data, jac, None, prox.point[o, part], body)
                expected = prox.normal[o, part] @ jac @ S
                np.testing.assert_allclose(prox.rows[o, part], expected, atol=1e-12)
                np.testing.assert_allclose(
                    prox.rows_q[o, part], prox.normal[o, part] @ jac, atol=1e-12
                )
        # Static obstacles: the closing speed is the robot's own approach.
        np.testing.assert_allclose(prox.closing, -(prox.rows @ u_prev), atol=1e-12)


def test_the_compiled_pair_summaries_are_their_definitions() -> None:
    """The kernels' per-obstacle worst pair, end-effector radii and damper bounds equal their
    definitions written out in numpy, on random states with moving obstacles."""
    from mmqp.control.dampers import (
        BRAKING_FLOOR,
        BRAKING_REACH,
        DAMPER_BUFFER,
        MOVABLE,
        damper_bounds,
    )
    from mmqp.control.proximity import ee_pairs
    from mmqp.geometry.gains import safety_radii

    rng = np.random.default_rng(11)
    params = Params()
    u_max, u_dot_max = params.u_max(ROBOT.n_arm), params.u_dot_max(ROBOT.n_arm)
    shared = 0  # pairs whose plan gave a joint up to another pair's claim
    for _ in range(30):
        q = ROBOT.home.copy()
        q[:3] = rng.uniform([-1, -1, -np.pi], [1, 1, np.pi])
        q[3:] += rng.uniform(-0.5, 0.5, ROBOT.n_arm)
        n = int(rng.integers(1, 6))
        obstacles = np.column_stack([q[:2] + rng.uniform(-1.2, 1.2, (n, 2)), rng.uniform(0, 2, n)])
        velocities = rng.uniform(-1.0, 1.0, (n, 3))
        u_prev = rng.uniform(-0.4, 0.4, ROBOT.nu)
        ROBOT.update(q)
        prox = proximity(ROBOT, q, ROBOT.map_at(float(q[2])), u_prev, obstacles, velocities, params)
        worst = np.argmin(prox.margin, axis=1)
        np.testing.assert_array_equal(prox.worst_distance, prox.distance[np.arange(n), worst])
        np.testing.assert_array_equal(prox.worst_r_min, prox.r_min[np.arange(n), worst])
        # The end effector: distance, normal, and r_min from its closing speed.
        p_ee, jac_ee = ROBOT.ee_pose(q)[:3, 3], ROBOT.ee_jacobian(q)
        distance, normal, radii = ee_pairs(p_ee, jac_ee, u_prev, obstacles, velocities, params)
        offsets = p_ee - obstacles
        np.testing.assert_allclose(distance, np.linalg.norm(offsets, axis=1), atol=1e-15)
        np.testing.assert_allclose(normal, offsets / distance[:, None], atol=1e-15)
        closing = np.einsum("ni,ni->n", normal, velocities - jac_ee[:3] @ u_prev)
        for o in range(n):
            expected = safety_radii(max(closing[o], 0.0), *(params.r_inf, params.r_sup),
                                    params.v_inf, params.v_sup)  # fmt: skip
            np.testing.assert_allclose(radii[o], expected, atol=1e-15)
        # The braking-aware dampers.
        dt, xi, share = 0.002, 0.5, params.braking_share
        bounds = damper_bounds(prox, velocities, xi, share, u_prev, u_max, dt, u_dot_max, True)
        r_min = prox.r_min + DAMPER_BUFFER
        gap = prox.distance - r_min
        linear = xi * gap / (prox.r - prox.r_min)
        feed = np.einsum("nmi,ni->nm", prox.normal, velocities)
        # Each pair's claim: how close its closing speed is to its allowed approach alone.
        claim = np.where(gap <= 0, 1.0, 0.0)
        for o, j in zip(*np.nonzero(gap > 0), strict=True):
            alone = _brake(gap[o, j], prox.rows[o, j], u_prev, u_max, u_dot_max, share)
            far = np.sqrt(2 * share * prox.deceleration[o, j] * max(gap[o, j] - BRAKING_REACH, 0))
            allowed = min(linear[o, j], max(alone, far, np.sqrt(2 * BRAKING_FLOOR * gap[o, j])))
            x = np.clip(2 * (feed[o, j] - prox.rows[o, j] @ u_prev) / allowed - 1, 0, 1)
            claim[o, j] = x * x * (3 - 2 * x)
        claim[prox.deceleration <= MOVABLE] = 0.0
        total = np.where(prox.deceleration > 0, prox.deceleration, 1.0)[..., None]
        reliance = np.abs(prox.rows) * u_dot_max / total
        brake = np.zeros_like(gap)
        for o, j in zip(*np.nonzero(gap > 0), strict=True):
            # Its share of each arm joint: less the largest claim on it the other way.
            opposed = prox.rows * prox.rows[o, j] < 0  # (n, m, nu)
            opposed[..., :2] = False  # the base's v and ω keep their share
            taken = np.where(opposed, claim[..., None] * reliance, 0.0)
            taken[o, j] = 0.0
            shares = share * (1 - taken.reshape(-1, ROBOT.nu).max(axis=0))
            shared += bool(np.any(shares < share - 1e-12))
            speed = _brake(gap[o, j], prox.rows[o, j], u_prev, u_max, u_dot_max, shares)
            capacity = shares @ (np.abs(prox.rows[o, j]) * u_dot_max)
            far = np.sqrt(2 * capacity * max(gap[o, j] - BRAKING_REACH, 0))
            brake[o, j] = max(speed, far, np.sqrt(2 * BRAKING_FLOOR * gap[o, j]))
        decel = np.where(
            gap > 0,
            brake**2 / (2 * np.where(gap > 0, gap, 1.0)),
            np.maximum(share * prox.deceleration, BRAKING_FLOOR),
        )
        allowed = np.where(gap > 0, np.minimum(linear, brake), linear)
        bound = allowed - feed
        reach = -(prox.rows @ u_prev) + prox.deceleration * dt
        np.testing.assert_allclose(bounds.r_min, r_min, atol=1e-15)
        np.testing.assert_allclose(bounds.deceleration, decel, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(bounds.bound, bound, atol=1e-12)
        decided = np.abs(reach - (bound - 1e-9)) > 1e-12  # away from the threshold
        binds = (prox.deceleration > MOVABLE) & (reach >= bound - 1e-9)
        np.testing.assert_array_equal(bounds.binds[decided], binds[decided])
    assert shared >= 10  # the states exercise the shared plan


def _brake(gap, rows, u_prev, u_max, u_dot_max, share):
    """The damper kernel's braking speed, every component at ``share`` (a scalar or (nu,))."""
    from mmqp.control.dampers import _braking_speed

    return _braking_speed(
        gap,
        rows,
        u_prev,
        u_max,
        u_dot_max,
        np.broadcast_to(np.asarray(share, float), rows.shape).copy(),
        np.empty((2, rows.size)),
        np.empty(rows.size, np.int64),
    )


def _braking_speed_by_definition(gap, rows, u_prev, u_max, u_dot_max, share):
    """The fastest relative approach w0 from which the point stops within gap, by bisection:
    component k adds min(ρ_k·t, Δ_k) to the escape by time t (ρ_k = share·|rows_k|·u̇_max,k,
    Δ_k = |rows_k|·u_max,k − rows_k·u_prev,k), w(t) = w0 − Σ_k min(ρ_k·t, Δ_k), and the
    distance covered is ∫ w dt up to w = 0 (exact per component)."""
    rate = share * np.abs(rows) * u_dot_max
    room = np.maximum(np.abs(rows) * u_max - rows * u_prev, 0.0)
    rate, room = rate[(rate > 0) & (room > 0)], room[(rate > 0) & (room > 0)]
    if not rate.size:
        return 0.0
    end = room / rate

    def stopping_distance(w0):
        lo, hi = 0.0, float(end.max())
        for _ in range(60):  # the time t at which Σ min(ρ t, Δ) = w0
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if np.minimum(rate * mid, room).sum() < w0 else (lo, mid)
        t = hi
        gained = np.where(t <= end, rate * t * t / 2, room**2 / (2 * rate) + room * (t - end))
        return w0 * t - gained.sum()

    lo, hi = 0.0, float(room.sum())
    if stopping_distance(hi) <= gap:
        return hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stopping_distance(mid) <= gap else (lo, mid)
    return lo


def test_the_braking_speed_counts_each_command_component_until_its_velocity_limit() -> None:
    """The braking curve of a damper: a joint already escaping at its limit adds nothing, the
    command's components saturate one after another, and the kernel's speed is the one its
    definition gives (bisection on the stopping distance) on random states."""
    params = Params()
    u_max, a = params.u_max(ROBOT.n_arm), params.u_dot_max(ROBOT.n_arm)
    share, gap = 0.5, 0.05
    rows = np.zeros(ROBOT.nu)
    rows[2] = 0.3  # one joint moves the point along the normal, 0.3 m/s per rad/s
    free = _brake(gap, rows, np.zeros(ROBOT.nu), u_max, a, share)
    assert free == pytest.approx(np.sqrt(2 * share * 0.3 * a[2] * gap), rel=1e-12)
    escaping = np.zeros(ROBOT.nu)
    escaping[2] = u_max[2]  # already at its limit, away from the obstacle
    assert _brake(gap, rows, escaping, u_max, a, share) == 0.0
    rows[0] = -0.4  # and the base, driving forward towards the obstacle at 0.5 m/s
    driving = escaping.copy()
    driving[0] = 0.5
    slow = _brake(gap, rows, driving, u_max, a, share)
    assert 0.0 < slow < np.sqrt(2 * share * 0.4 * a[0] * gap) + 1e-12
    rng = np.random.default_rng(5)
    for _ in range(150):
        rows = rng.normal(0.0, 0.3, ROBOT.nu) * (rng.random(ROBOT.nu) < 0.8)
        u_prev = rng.uniform(-1, 1, ROBOT.nu) * u_max
        if rng.random() < 0.4:  # some components at their limits, several saturating together
            u_prev = np.sign(rows) * u_max * (rng.random(ROBOT.nu) < 0.5)
        gap = 10 ** rng.uniform(-4, 0)
        speed = _brake(gap, rows, u_prev, u_max, a, share)
        expected = _braking_speed_by_definition(gap, rows, u_prev, u_max, a, share)
        assert speed == pytest.approx(expected, rel=1e-9, abs=1e-12)
        assert speed <= np.sqrt(2 * share * (np.abs(rows) * a).sum() * gap) + 1e-12


def test_each_pair_gets_its_own_r_min_from_its_closing_speed() -> None:
    params = Params()
    q = ROBOT.home.copy()
    ROBOT.update(q)
    tool = ROBOT.ee_pose(q)[:3, 3]
    obstacles = np.array([tool + np.array([0.4, 0.0, 0.0]), tool + np.array([0.0, 0.4, 0.0])])
    velocities = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # closing in, moving away
    prox = proximity(ROBOT, q, ROBOT.map_at(0.0), np.zeros(ROBOT.nu), obstacles, velocities, params)
    tool_part = len(ROBOT.segment_sites) - 1
    assert prox.r_min[0, tool_part] == pytest.approx(params.r_sup)
    assert prox.r_min[1, tool_part] == pytest.approx(params.r_inf)


def test_acceleration_limit_bounds_and_braking() -> None:
    limit = AccelerationLimit.from_params(ROBOT, Params())
    dt = 0.002
    u_prev = np.array([0.4, -1.0, 1.5, 0.0, -0.2, 0.1, 0.0, 0.0])
    limit.set_previous(u_prev)
    lower, upper = limit.bounds(dt, jerk=False)
    a = Params().u_dot_max(ROBOT.n_arm)
    np.testing.assert_allclose(upper, np.minimum(u_prev + a * dt, Params().u_max(ROBOT.n_arm)))
    np.testing.assert_allclose(lower, u_prev - a * dt)
    brake = limit.brake(dt)
    assert np.all(np.abs(brake - u_prev) <= a * dt * (1 + 1e-12))
    assert np.all(np.abs(brake) <= np.abs(u_prev))
    np.testing.assert_allclose(brake / np.linalg.norm(brake), u_prev / np.linalg.norm(u_prev))
    limit.reverse_max = 0.0
    limit.set_previous(np.r_[-0.1, np.zeros(7)])
    lower, upper = limit.bounds(dt, jerk=False)
    assert lower[0] == pytest.approx(-0.1 + REVERSE_EASE * a[0] * dt)  # brakes towards 0


def test_zone_blend_is_smooth_and_the_weights_continuous() -> None:
    params = Params(zones=True, zone2_w_mp=1e-3, zone2_w_a=1e3)
    ds = np.linspace(0.5, 4.0, 3501)
    shares = np.array([zone_blend(d, params) for d in ds])
    assert np.max(np.abs(np.diff(shares, axis=0))) <= 1.5 / (2 * params.zone_blend) * 1e-3 + 1e-9
    assert zone_blend(params.zone1_distance + params.zone_blend, params) == (1.0, 1.0)
    assert zone_blend(params.zone2_distance - params.zone_blend, params) == (0.0, 0.0)
    assert smooth_step(0.5) == 0.5
    log_w = []
    for _, priority in shares:
        sit = type("S", (), {"blend_priority": priority})()
        log_w.append(np.log(blended_weights(sit, params, ROBOT.n_arm)))  # type: ignore[arg-type]
    steps = np.abs(np.diff(np.array(log_w), axis=0))
    assert np.max(steps) <= 0.05  # ln-weight steps per mm: the metric never jumps


def _command(q, u_prev, obstacles, velocities=None, params=None, t=0.0):
    """One qp tick of a fresh controller that starts from ``u_prev``."""
    controller = Controller(ROBOT, params or Params(), solver="qp")
    controller.reset(u_prev)
    velocities = np.zeros_like(obstacles) if velocities is None else velocities
    return controller.step(q, t, obstacles, velocities)


def test_the_command_is_continuous_in_the_obstacles() -> None:
    """Moving the obstacles by 1 mm changes u by far less than the acceleration box allows,
    also with two obstacles nearly equidistant from two parts (no nearest-obstacle switch)."""
    q = ROBOT.home.copy()
    ROBOT.update(q)
    tool = ROBOT.ee_pose(q)[:3, 3]
    elbow = ROBOT.segments(q)[3, 0]
    u_prev = np.zeros(ROBOT.nu)
    rng = np.random.default_rng(7)
    box = Params().u_dot_max(ROBOT.n_arm) * 0.002
    worst = 0.0
    for _ in range(12):
        # One obstacle at the tool, one at the elbow, at nearly equal distances.
        d = rng.uniform(0.11, 0.14)
        obstacles = np.array(
            [tool + d * np.array([1.0, 0.0, 0.0]), elbow + (d + 1e-4) * np.array([0, 1.0, 0])]
        )
        velocities = np.array([[-0.3, 0.0, 0.0], [0.0, -0.3, 0.0]])
        base = _command(q, u_prev, obstacles, velocities).u
        for shift in np.eye(3)[rng.permutation(3)[:2]] * 1e-3:
            moved = _command(q, u_prev, obstacles + shift, velocities).u
            worst = max(worst, float(np.max(np.abs(moved - base) / box)))
    assert worst <= 0.5  # at most half the acceleration box for a 1 mm move


def test_a_pinch_relaxes_the_dampers_and_still_pushes_the_part_away() -> None:
    """Two obstacles closing in on the tool from both sides: no command keeps both dampers; each
    is relaxed by its least slack, reported, and the tool is not driven into either."""
    q = ROBOT.home.copy()
    ROBOT.update(q)
    tool = ROBOT.ee_pose(q)[:3, 3]
    obstacles = np.array([tool + np.array([0.12, 0.0, 0.0]), tool - np.array([0.12, 0.0, 0.0])])
    velocities = np.array([[-0.8, 0.0, 0.0], [0.8, 0.0, 0.0]])
    cmd = _command(q, np.zeros(ROBOT.nu), obstacles, velocities)
    assert cmd.status == Status.DAMPERS_RELAXED
    assert cmd.info["damper_slack"] > 0.0
    assert "dampers relaxed" in cmd.reason
    assert np.all(np.isfinite(cmd.u))


def test_every_qp_failure_brakes_within_the_acceleration_limits() -> None:
    """A user equality no command can meet: every QP fails, and the stop brakes from u_prev."""
    import mink

    class Impossible(mink.Task):
        def __init__(self) -> None:
            super().__init__(cost=np.zeros(1), gain=1.0)
            self.k = 1

        def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
            return np.array([-50.0])  # 50/dt m/s of the base's x

        def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
            row = np.zeros((1, configuration.model.nv))
            row[0, 0] = 1.0
            return row

    controller = Controller(ROBOT, Params(), solver="qp", constraints=[Impossible()])
    u_prev = np.r_[0.3, 0.5, 0.2 * np.ones(ROBOT.n_arm)]
    controller.reset(u_prev)
    cmd = controller.step(ROBOT.home, 0.0, np.zeros((0, 3)))
    assert cmd.status == Status.FALLBACK_STOP
    a = Params().u_dot_max(ROBOT.n_arm)
    assert np.all(np.abs(cmd.u - u_prev) <= a * controller.dt * (1 + 1e-12))
    assert np.all(np.abs(cmd.u) < np.abs(u_prev))  # slowing down, never an instant zero


def test_qp_commands_stay_within_the_acceleration_limits_in_a_run() -> None:
    from mmqp import load_scenario, simulate

    scenario = dataclasses.replace(load_scenario("head_on_arm"), duration=1.5)
    result = simulate(scenario, solver="qp")
    u = result.log["u"]
    limit = scenario.params.u_dot_max(ROBOT.n_arm) * scenario.dt
    steps = np.abs(np.diff(np.vstack([np.zeros(ROBOT.nu), u]), axis=0))
    assert np.max(steps / limit) <= 1.0 + 1e-9


def test_reset_checks_the_command() -> None:
    controller = Controller(ROBOT, Params(), solver="qp")
    with pytest.raises(InvalidInputError, match="u"):
        controller.reset(np.ones(3))
    with pytest.raises(InvalidInputError, match="velocity limits"):
        controller.reset(np.r_[1.0, np.zeros(ROBOT.nu - 1)])
    controller.reset(np.r_[0.2, np.zeros(ROBOT.nu - 1)])
    cmd = controller.step(ROBOT.home, 0.0, np.zeros((0, 3)))
    assert abs(cmd.v - 0.2) <= Params().v_dot_max * controller.dt + 1e-12


def test_a_joint_outside_its_range_is_refused_in_the_qp_mode() -> None:
    controller = Controller(ROBOT, Params(), solver="qp")
    q = ROBOT.home.copy()
    q[3 + 2] = ROBOT.joint_range[2, 1] + 0.1
    with pytest.raises(InvalidInputError, match="outside its range"):
        controller.step(q, 0.0, np.zeros((0, 3)))


def _allowance(obstacle, velocity) -> float:
    """The reverse allowance [m/s] of one qp tick at the home pose, from rest."""
    controller = Controller(ROBOT, Params(), solver="qp")
    controller.step(ROBOT.home, 0.0, np.array([obstacle]), np.array([velocity]))
    return float(controller._solver.allowance)


def test_the_base_may_reverse_only_as_far_as_an_obstacle_needs_and_continuously() -> None:
    """Head-on at the base's front at 0.8 m/s: the allowance grows from 0 far away (more than
    EXIT_HORIZON from its arrival: the obstacle is faster than the base reverses, so its
    crossing exits ask the base not to drive into it once it is nearer) to nearly v_max near,
    in small steps; a static obstacle at the same places asks for no reverse (braking
    suffices) until it is inside r_min."""
    params = Params()
    # Towards the base's pointed front, 0.3 m high, off its bisector (on it, the closest
    # point's normal jumps from the apex to a face: geometry, not the allowance).
    xs = np.arange(5.2, 0.5, -0.005)
    moving = np.array([_allowance([x, 0.15, 0.3], [-0.8, 0.0, 0.0]) for x in xs])
    # At most v_max times how much a reverse opens the distance (the pointed front's faces
    # are oblique: a cosine below 1).
    assert moving[0] == 0.0 and moving[-1] >= 0.7 * params.v_max
    assert np.max(np.abs(np.diff(moving))) <= 0.2 * params.v_max  # per 5 mm: no switch
    static = [_allowance([x, 0.15, 0.3], [0.0, 0.0, 0.0]) for x in xs[::20]]
    ROBOT.update(ROBOT.home)
    outside = [
        proximity(
            ROBOT,
            ROBOT.home,
            ROBOT.map_at(0.0),
            np.zeros(ROBOT.nu),
            np.array([[x, 0.0, 0.3]]),
            np.zeros((1, 3)),
            params,
        ).margin[0, -1]
        > 0.0
        for x in xs[::20]
    ]
    assert all(a == 0.0 for a, out in zip(static, outside, strict=True) if out)


@pytest.mark.parametrize(
    "shift, expected",
    [((0.05, 0.0), 1.0), ((0.02, 0.0), 0.352), ((-0.05, 0.0), 0.0), ((0.0, 0.05), 0.0)],
)
def test_the_base_may_reverse_as_far_as_the_tools_error_lies_behind_it(shift, expected) -> None:
    """No obstacle; the tool's target held from a first tick at the home pose, then the base
    moved by ``shift`` [m] (along, across its heading of 30°): the allowance is v_max times
    the smooth step 3x² − 2x³ of the error's part against the heading over REVERSE_LAG's
    0.05 m (0.352 at 2 cm), so a base that ended up beyond its target backs towards it, and
    one behind its target, or beside it, keeps driving forward only."""
    from mmqp.control.dampers import REVERSE_LAG

    assert REVERSE_LAG == 0.05  # the figures below are the smooth step over it [m]
    theta = np.radians(30.0)
    heading = np.array([np.cos(theta), np.sin(theta)])
    across = np.array([-np.sin(theta), np.cos(theta)])
    controller = Controller(ROBOT, Params(), solver="qp")
    q = ROBOT.home.copy()
    q[2] = theta
    controller.step(q, 0.0, np.zeros((0, 3)))
    moved = q.copy()
    moved[:2] += shift[0] * heading + shift[1] * across
    controller.reset()
    controller.step(moved, 0.002, np.zeros((0, 3)))
    assert controller._solver.allowance == pytest.approx(expected * Params().v_max, abs=1e-3)


@pytest.mark.parametrize("beyond_turn", [False, True])
@pytest.mark.parametrize("shift", [(0.0, 0.05), (0.0, -0.05), (0.0, 0.012)])
def test_the_base_may_reverse_as_far_as_its_own_two_inputs_need(shift, beyond_turn, monkeypatch):
    """The arm's pan turned 0.6 rad, so the tool stands ahead and to the left of the base; its
    target held from a first tick, then the base moved across its heading by ``shift`` [m].
    The base alone moves the tool by v along its heading and by ω about its centre; the (v, ω)
    that closes the error — found here from the tool's positions with the base driven and
    turned by 1e-6 — backs the base while it turns when the base was moved to the left. The
    allowance is v_max times the smooth step of that reverse over REVERSE_LAG; the bare
    heading (``beyond_turn`` off, the rule before) reads no lag across it."""
    from mmqp.control import dampers

    monkeypatch.setattr(dampers, "REVERSE_LAG_BEYOND_TURN", beyond_turn)
    q = ROBOT.home.copy()
    q[3] += 0.6
    controller = Controller(ROBOT, Params(), solver="qp")
    controller.step(q, 0.0, np.zeros((0, 3)))
    moved = q.copy()
    moved[:2] += shift
    controller.reset()
    controller.step(moved, 0.002, np.zeros((0, 3)))
    tool = ROBOT.ee_pose(moved)[:2, 3]
    error = ROBOT.ee_pose(q)[:2, 3] - tool
    eps = 1e-6
    driven, turned = moved.copy(), moved.copy()
    driven[0] += eps  # heading 0: v moves the base along x
    turned[2] += eps  # ω turns it about its centre
    columns = np.column_stack(
        [(ROBOT.ee_pose(driven)[:2, 3] - tool) / eps, (ROBOT.ee_pose(turned)[:2, 3] - tool) / eps]
    )
    sine = abs(np.linalg.det(columns)) / np.prod(np.linalg.norm(columns, axis=0))
    assert sine > dampers.REVERSE_LAG_SIN  # the two move the tool apart: the exact reverse
    v, _ = np.linalg.solve(columns, error)
    lag = -v if beyond_turn else -float(error @ [1.0, 0.0])
    expected = Params().v_max * smooth_step(lag / dampers.REVERSE_LAG)
    assert controller._solver.allowance == pytest.approx(expected, abs=1e-4)
    assert (controller._solver.allowance > 0.0) == (beyond_turn and shift[1] > 0.0)


def test_an_edge_ahead_in_its_lane_keeps_an_obstacle_from_having_passed() -> None:
    """A triangle beside an obstacle's line (along ŵ from its centre, clearance from its line,
    in metres): its one vertex in the lane (clearance below r = 0.2) is behind the obstacle,
    and the edge from it to a vertex ahead of the obstacle but out of the lane leaves the lane
    behind the obstacle (along −0.07 at clearance r) or ahead of it (+0.4)."""
    from mmqp.control.dampers import _lane_passed

    def passed(along: list[float], clear: list[float], rho: float) -> bool:
        return _lane_passed(np.array(along), np.array(clear), rho, 0.2)

    assert passed([-1.0, 1.0, -1.0], [-0.5, 1.0, 1.0], 0.0)
    assert not passed([-1.0, 2.0, -1.0], [-0.5, 1.0, 1.0], 0.0)
    assert not passed([-1.0, 2.0, -1.0], [-0.5, 1.0, 1.0], 0.5)  # ρ: its front
    assert not passed([-1.0, -1.0, 0.1], [-0.5, 1.0, 0.1], 0.0)  # a vertex ahead


@pytest.mark.parametrize("in_lane", [False, True])
@pytest.mark.parametrize("away", [False, True])
def test_an_obstacle_that_has_passed_the_bases_lane_gives_no_crossing_exit(
    away, in_lane, monkeypatch
) -> None:
    """The stress suite's start_inside-0004 (seed 0) at 8 s, in the base's frame: a point
    obstacle 0.30 m off the base's left side at 0.09 m/s along a line 6 cm from the rear-left
    corner, which it has passed; the front corners are still ahead of it along the line but
    0.5–0.9 m off it. Moving away it gets no crossing exit; the rule before (``in_lane``
    off: passed once every vertex is behind it) gave three, which held the base still for
    5 s while the obstacle went and the tool waited 0.9 m from its target. Coming the other
    way, the same three exits either way."""
    from mmqp.control import dampers
    from mmqp.control.solvers import qp as qp_solver

    monkeypatch.setattr(dampers, "CROSSING_PASSED_IN_LANE", in_lane)
    seen: list[list] = []

    def spy(sit, q, robot, params, u_max, xi, dt, jerk_time, crossing):  # the tick's
        seen.append(dampers.crossing_exits(sit, q, robot, params, u_max, xi, dt, jerk_time))
        return dampers.base_exits(sit, q, robot, params, u_max, xi, dt, jerk_time, crossing)

    monkeypatch.setattr(qp_solver, "base_exits", spy)
    path = np.array([0.87, 0.49]) / np.hypot(0.87, 0.49) * (1.0 if away else -1.0)
    obstacle, velocity = np.array([[-0.04, 0.59, 0.317]]), np.array([[*(0.091 * path), -0.103]])
    command = Controller(ROBOT, Params(), solver="qp").step(ROBOT.home, 0.0, obstacle, velocity)
    assert command.status is Status.OK, command.reason
    assert len(seen) == 1 and len(seen[0]) == (0 if away and in_lane else 3)


@pytest.mark.parametrize("turn", [False, True])
@pytest.mark.parametrize("y", [0.30, 0.311, 0.33])
def test_a_crossing_exit_that_needs_nothing_holds_and_stays_feasible(y, turn, monkeypatch) -> None:
    """An obstacle 3 m ahead coming straight down a line 1–4 cm beside the base's left side at
    0.46 m/s (heading 1e-9 rad off that line: its vertex exits fade to a hold): the two side
    vertices' exits ask ṡ ≥ 0, which ω = 0 meets, and the tick's QP is solved as it is. They
    asked for a least rate of 1e-9 m/s (ω ≥ 2e-9 and ω ≤ −2e-9 rad/s), and three QPs failed on
    every tick before the dampers were relaxed by 1e-9 m/s (stress suite base_front-0005:
    4 297 ticks). With the turn exit the holds hand over to it (a leeway), and the tick is
    solved as it is too."""
    from mmqp.control import dampers

    monkeypatch.setattr(dampers, "TURN_EXITS", turn)
    q = ROBOT.home.copy()
    q[2] = 1e-9
    controller = Controller(ROBOT, Params(), solver="qp")
    command = controller.step(q, 0.0, np.array([[3.0, y, 0.49]]), np.array([[-0.46, 0.0, 0.0]]))
    exits = [p for p in controller._solver.dampers.pairs if p.exit_time < np.inf]
    vertices = [p for p in exits if abs(p.normal[1]) == 1.0 and p.normal[0] == 0.0]
    assert len(vertices) == 2
    if turn:  # the vertices, the turn exit and the base's centre kept from driving into it
        assert len(exits) == 4 and all(p.allowed_approach(0.5) > 0.0 for p in vertices)
    else:
        assert len(exits) == 2 and all(abs(p.allowed_approach(0.5)) < 1e-300 for p in vertices)
    assert command.status is Status.OK, command.reason


def test_a_slow_obstacle_walking_into_the_parked_base_is_given_way() -> None:
    """The stress suite's base_front-0033 (seed 0): the base is at its target when an obstacle
    at 0.18 m/s comes along its lane, 0.2 m off its centre line. The base could outrun it, so
    it had no crossing exit: the nearest-point repulsion on its pointed front turned it, the
    way that made backing carry it into the obstacle's line, and the obstacle ended 140 mm
    inside r_min of the base's side, where neither v nor ω could open the distance any more.
    With the exits of slow obstacles too, the base backs out of the lane (to t = 11 s)."""
    scene = scenes.generate("base_front", 34, 0, ROBOT)[33]
    scenario = dataclasses.replace(scene.scenario, settle=11.0 - scene.scenario.duration)
    result = mmqp.simulate(scenario, solver="qp", robot=ROBOT)
    assert scene.avoidable and "closing 0.18 m/s" in scene.why
    assert result.metrics["min_margin_to_r_min"] > 0.0
    assert result.metrics["chatter_ticks"] == 0


def test_two_parts_that_pull_a_joint_apart_share_it_in_their_braking_plans() -> None:
    """The stress suite's crossing_elbow-0017 (seed 0, to T = 4 s): an obstacle crossing at
    0.78 m/s closes on the upper arm and the elbow at once, whose escapes pull the shoulder
    lift joint opposite ways. Each planned alone with half of every joint's acceleration, the
    two dampers together asked more than the limits give, were relaxed, and the elbow entered
    r_min by 4.4 mm; each leaving the other the joints it needs, neither does."""
    scene = scenes.generate("crossing_elbow", 18, 0, ROBOT)[17]
    scenario = dataclasses.replace(scene.scenario, settle=0.0)
    result = mmqp.simulate(scenario, solver="qp", robot=ROBOT)
    assert scene.avoidable and "closing 0.78 m/s" in scene.why
    assert result.metrics["min_margin_to_r_min"] > 0.0
    assert result.metrics["chatter_ticks"] == 0


def test_the_reverse_allowance_never_costs_a_damper_its_hold(monkeypatch) -> None:
    """An obstacle head-on at the base's front at 0.55 m/s while the base drives towards it
    (the stress suite's base_front-0000, to the reference's end): the run keeps the margin of
    a controller free to reverse at v_max throughout (the allowance is a comfort bound; a
    tick it makes infeasible opens it, and says so). It entered r_min by 72 mm before."""
    from mmqp.control.solvers import qp as qp_solver

    scene = scenes.generate("base_front", 1, 0, ROBOT)[0]
    scenario = dataclasses.replace(scene.scenario, settle=0.0)
    limited = mmqp.simulate(scenario, solver="qp", robot=ROBOT)
    monkeypatch.setattr(qp_solver, "reverse_allowance", lambda *args: Params().v_max)
    free = mmqp.simulate(scenario, solver="qp", robot=ROBOT)
    margin = limited.metrics["min_margin_to_r_min"]
    assert margin >= free.metrics["min_margin_to_r_min"] - 1e-4
    # Within 3 mm of r_min: the base reverses and turns away in time (measured −2.3 mm with
    # the crossing exits, which hold the base's clearance from the obstacle's path).
    assert margin > -3e-3
    assert np.min(limited.log["u"][:, 0]) < -0.3  # it does reverse


def _assert_escaped_calmly(family: str, index: int) -> None:
    """The stress suite's scene ``family-index`` (seed 0), avoidable, run with ``qp``: no entry
    into r_min, the target reached, no chatter."""
    scene = scenes.generate(family, index + 1, 0, ROBOT)[index]
    result = mmqp.simulate(scene.scenario, solver="qp", robot=ROBOT)
    assert scene.avoidable
    assert result.metrics["min_margin_to_r_min"] > 0.0
    assert result.metrics["final_position_error"] <= scene.scenario.goal_tolerance
    assert result.metrics["chatter_ticks"] == 0


def test_a_forearm_escaping_a_fast_crossing_brakes_within_its_joints_velocity_limits() -> None:
    """An obstacle crossing the forearm's path at 0.79 m/s (the stress suite's
    crossing_forearm-0028): the escape spends the joints' speed within a few hundredths of a
    second and must take the rest from a base braking at 1 m/s²; dampers that count each
    component until its velocity limit start braking in time. With the braking curve of the
    joints' accelerations alone the forearm went 5.4 mm into r_min, its dampers relaxed for 80
    ticks."""
    _assert_escaped_calmly("crossing_forearm", 28)


def test_a_squeeze_the_bisector_outruns_at_first_gets_its_exit_from_the_horizon() -> None:
    """Two obstacles closing on the forearm from nearly opposite sides at 0.32 m/s (the stress
    suite's pinch-0005): at first the bisector of their normals could outrun them, but its
    share of the forearm's speed falls to 0 as they close in. Gated on that, the lateral exit
    appeared 0.2 s before the squeeze with a need out of nothing and the forearm went 2.6 mm
    into r_min; faded in from the horizon, it keeps the forearm out."""
    _assert_escaped_calmly("pinch", 5)


@pytest.mark.parametrize("start, bound", [(0.3, "upper"), (-0.05, "reverse")])
def test_a_velocity_reaches_its_bound_without_a_jump_of_its_acceleration(start, bound) -> None:
    """A task that always asks for more: v follows its bound tick by tick; its acceleration
    changes by at most the jerk limit's step at every tick, the velocity bound included."""
    limit = AccelerationLimit.from_params(ROBOT, Params())
    limit.jerk_time, dt = 0.02, 0.002
    a_max = limit.u_dot_max[0]
    sign = 1.0 if bound == "upper" else -1.0
    if bound == "reverse":
        limit.reverse_max = 0.2
    u, a = np.zeros(ROBOT.nu), np.zeros(ROBOT.nu)
    u[0], a[0] = start, sign * a_max
    accelerations = [a[0]]
    for _ in range(2000):
        limit.set_previous(u, a)
        lower, upper = limit.bounds(dt)
        nxt = u.copy()
        nxt[0] = upper[0] if bound == "upper" else lower[0]
        a, u = (nxt - u) / dt, nxt
        accelerations.append(a[0])
    target = limit.u_max[0] if bound == "upper" else -0.2
    assert u[0] == pytest.approx(target, abs=1e-9)
    assert np.max(np.abs(np.diff(accelerations))) <= a_max * dt / limit.jerk_time * (1 + 1e-9)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_a_velocity_that_reaches_its_bound_too_fast_keeps_its_acceleration_sign(side) -> None:
    """A joint 4 mrad/s from its velocity limit, accelerating towards it at 0.8 of its limit
    (the jerk limit can no longer ease it in): the bounds are the box's end nearest the jerk
    window, so the next acceleration stays on the same side, never swinging across to the
    other's (the plain box allowed up to the opposite limit: a chatter tick in the stress
    suite, two_equidistant-0003)."""
    limit = AccelerationLimit.from_params(ROBOT, Params())
    limit.jerk_time, dt = 0.02, 0.002
    i = 3  # the second arm joint
    u, a = np.zeros(ROBOT.nu), np.zeros(ROBOT.nu)
    a_max, u_max = limit.u_dot_max[i], limit.u_max[i]
    u[i], a[i] = side * (u_max - 0.004), side * 0.8 * a_max
    limit.set_previous(u, a)
    lower, upper = limit.bounds(dt)
    reach = a_max / limit.jerk_time * dt * dt  # the jerk window's half-width [rad/s]
    width = min(2.0 * reach, BOX_END_SHARE * a_max * dt)
    near = upper[i] if side > 0 else -lower[i]
    far = lower[i] if side > 0 else -upper[i]
    assert near == pytest.approx(u_max)  # the bound itself
    assert far == pytest.approx(u_max - width)  # at most the window's width
    accelerations = (np.array([lower[i], upper[i]]) - u[i]) / dt
    assert np.all(side * accelerations > -0.5 * a_max)  # never beyond half the opposite limit
    # The plain box (no jerk limit) still allows the whole swing.
    lower, upper = limit.bounds(dt, jerk=False)
    assert side * ((lower[i] if side > 0 else upper[i]) - u[i]) / dt == pytest.approx(-a_max)


def test_the_reverse_easing_never_allows_more_than_the_velocity_limit() -> None:
    """A base reversing at v_max while still decelerating, when the allowance closes: the
    easing keeps v's acceleration within the jerk limit but never lets v past −v_max (it did by
    0.3 mm/s, and the guard then stopped the robot: a fallback_stop tick in base_front-0003)."""
    limit = AccelerationLimit.from_params(ROBOT, Params())
    limit.jerk_time, dt = 0.02, 0.002
    v_max, a_max = limit.u_max[0], limit.u_dot_max[0]
    for v, a in [(-0.4997, -a_max), (-v_max, -0.5 * a_max), (-0.49, -a_max)]:
        u, acc = np.zeros(ROBOT.nu), np.zeros(ROBOT.nu)
        u[0], acc[0] = v, a
        limit.reverse_max = 0.1
        limit.set_previous(u, acc)
        lower, upper = limit.bounds(dt)
        assert lower[0] >= -v_max - 1e-15, (v, a, lower[0])
        assert lower[0] <= upper[0]


def test_the_one_tick_jerk_window_never_swings_an_acceleration_across() -> None:
    """The fallbacks' one-tick jerk window (``jerk_time = dt/WINDOW_SWING``): from any previous
    acceleration, every acceleration the bounds allow is within WINDOW_SWING of its limit of
    the previous one, so no fallback tick reverses an acceleration from above half its limit
    to above half the other way (a chatter tick)."""
    from mmqp.control.solvers.qp import WINDOW_SWING

    limit = AccelerationLimit.from_params(ROBOT, Params())
    dt = 0.002
    limit.jerk_time = dt / WINDOW_SWING
    rng = np.random.default_rng(5)
    a_max = limit.u_dot_max
    for k in range(600):
        # Half the states within one tick's acceleration of a velocity bound, moving towards it.
        u = rng.uniform(-1.0, 1.0, ROBOT.nu) * limit.u_max
        a = rng.uniform(-1.0, 1.0, ROBOT.nu) * a_max
        if k % 2:
            u = np.sign(a) * (limit.u_max - rng.uniform(0.0, 1.0, ROBOT.nu) * a_max * dt)
        limit.set_previous(u, a)
        lower, upper = limit.bounds(dt)
        for bound in (lower, upper):
            new = (bound - u) / dt
            across = (np.abs(a) > 0.5 * a_max) & (np.abs(new) > 0.5 * a_max)
            assert not np.any(across & (np.sign(new) != np.sign(a)))


def test_an_obstacle_coming_down_over_the_front_of_the_deck_gets_an_exit_damper() -> None:
    """Over the deck's front part, descending: one exit pair along the heading (the base must
    reverse out), its gap the way out through the front, its time the time to come down to
    r_min; the base reverses, and in a run the obstacle never gets inside r_min."""
    from mmqp.control.dampers import EXIT_HORIZON, exit_pairs

    params = Params()
    controller = Controller(ROBOT, params, solver="qp")
    q = ROBOT.home.copy()
    obstacle, velocity = np.array([[0.3, -0.1, 1.2]]), np.array([[0.0, 0.0, -0.4]])
    _, sit, _, _ = controller._observe(q, 0.0, obstacle, velocity)
    pairs = exit_pairs(sit, q, ROBOT, params, 0.5, 0.002)
    assert len(pairs) == 1
    pair = pairs[0]
    np.testing.assert_allclose(pair.normal, [-1.0, 0.0, 0.0])  # reverse out
    front = 0.445 + (0.68833889 - 0.445) * (1 - 0.1 / 0.29)  # the pointed front at y = −0.1
    assert pair.distance == pytest.approx(0.3 - front, abs=1e-6)
    h = 1.2 - ROBOT.base.height
    tau = (h - pair.r_min) / 0.4
    assert 1.0 / pair.exit_time == pytest.approx(1.0 / tau - 1.0 / EXIT_HORIZON)
    # Rising, or beside the outline: none.
    _, rising, _, _ = controller._observe(q, 0.0, obstacle, -velocity)
    assert exit_pairs(rising, q, ROBOT, params, 0.5, 0.002) == []
    _, beside, _, _ = controller._observe(q, 0.0, obstacle + np.array([0.0, -0.5, 0.0]), velocity)
    assert exit_pairs(beside, q, ROBOT, params, 0.5, 0.002) == []
    # In closed loop the base backs out from under it before it is down.
    u = np.zeros(ROBOT.nu)
    for k in range(900):  # 1.8 s: the obstacle comes down to 0.05 m above the deck and stays
        t = k * 0.002
        z = max(1.2 - 0.4 * t, ROBOT.base.height + 0.05)
        vz = -0.4 if z > ROBOT.base.height + 0.05 else 0.0
        cmd = controller.step(q, t, np.array([[0.3, -0.1, z]]), np.array([[0.0, 0.0, vz]]))
        u = cmd.u
        q = ROBOT.integrate(q, u, 0.002)
        ROBOT.update(q)
        prox = proximity(
            ROBOT,
            q,
            ROBOT.map_at(float(q[2])),
            u,
            np.array([[0.3, -0.1, z]]),
            np.zeros((1, 3)),
            params,
        )
        assert prox.distance[0, -1] >= params.r_inf - 1e-3, (t, prox.distance[0, -1])
    assert q[0] < -0.1  # it backed out


def test_a_part_squeezed_between_two_obstacles_gets_a_lateral_exit() -> None:
    """Two obstacles closing on the tool along y from both sides: exit pairs across that line,
    timed by when the gap is down to the two r_min, faded in without a jump (a need from 0
    inside the band, an allowed approach from unbounded outside it); moving apart: none."""
    from mmqp.control.dampers import SQUEEZE_HORIZON, squeeze_pairs

    params = Params()
    controller = Controller(ROBOT, params, solver="qp")
    q = ROBOT.home.copy()
    tool = ROBOT.site_positions(q)[ROBOT.ee_site_id].copy()
    obstacles = tool + np.array([[0.02, -0.4, 0.0], [0.02, 0.4, 0.0]])  # 2 cm ahead of the tool
    closing = np.array([[0.0, 0.5, 0.0], [0.0, -0.5, 0.0]])
    _, sit, _, _ = controller._observe(q, 0.0, obstacles, closing)
    u_max = params.u_max(ROBOT.n_arm)
    pairs = squeeze_pairs(sit, q, ROBOT, u_max, 0.5, 0.002)
    assert pairs  # at least the parts near the tool
    for pair in pairs:
        offset = pair.point - obstacles[0]
        offset[1] = 0.0  # the line runs along y
        assert abs(pair.normal[1]) < 1e-9  # across the line, never along it
        assert pair.normal @ offset > 0.0  # away from the line, on the part's side
        assert pair.distance == pytest.approx(np.linalg.norm(offset), abs=1e-9)
        prox = sit.proximity
        tau = (0.8 - prox.r_min[0, pair.part] - prox.r_min[1, pair.part]) / 1.0
        if pair.distance <= pair.r_min:  # inside the band: the need fades in from 0
            rate = 1.0 / tau - 1.0 / SQUEEZE_HORIZON
        else:  # outside: the allowed approach fades in from unbounded
            rate = 1.0 / tau + 1.0 / (SQUEEZE_HORIZON - tau)
        assert 1.0 / pair.exit_time == pytest.approx(rate)
    assert any(p.distance <= p.r_min for p in pairs)
    _, apart, _, _ = controller._observe(q, 0.0, obstacles, -closing)
    assert squeeze_pairs(apart, q, ROBOT, u_max, 0.5, 0.002) == []


def test_the_lateral_exits_found_together_are_each_builders_own() -> None:
    """:func:`~mmqp.control.dampers.lateral_exits` stacks the squeeze and path exits' points
    for one Jacobian pass and one normals call: each pair has the bits it has when its builder
    runs on its own (two obstacles closing on the tool from both sides, both kinds present)."""
    from dataclasses import fields

    from mmqp.control.dampers import lateral_exits, path_exits, squeeze_pairs

    params = Params()
    controller = Controller(ROBOT, params, solver="qp")
    q = ROBOT.home.copy()
    tool = ROBOT.site_positions(q)[ROBOT.ee_site_id].copy()
    obstacles = tool + np.array([[0.02, -0.4, 0.0], [0.02, 0.4, 0.0]])
    closing = np.array([[0.0, 0.5, 0.0], [0.0, -0.5, 0.0]])
    _, sit, _, _ = controller._observe(q, 0.0, obstacles, closing)
    u_max, u_dot_max = params.u_max(ROBOT.n_arm), params.u_dot_max(ROBOT.n_arm)
    both = lateral_exits(sit, q, ROBOT, u_max, 0.5, 0.002)
    for alone, together in (
        (
            squeeze_pairs(sit, q, ROBOT, u_max, 0.5, 0.002),
            squeeze_pairs(sit, q, ROBOT, u_max, 0.5, 0.002, both),
        ),
        (
            path_exits(sit, q, ROBOT, u_max, u_dot_max, 0.5, 0.5, 0.002),
            path_exits(sit, q, ROBOT, u_max, u_dot_max, 0.5, 0.5, 0.002, both),
        ),
    ):
        assert alone and len(alone) == len(together)
        for a, b in zip(alone, together, strict=True):
            for f in fields(a):
                x, y = getattr(a, f.name), getattr(b, f.name)
                assert np.array_equal(x, y) and np.asarray(x).tobytes() == np.asarray(y).tobytes()


def test_the_shipped_pinch_is_escaped_across_the_squeeze_and_not_without_it(monkeypatch) -> None:
    """stress_pinch (two obstacles closing on the forearm from both sides at 0.75 m/s each):
    no entry into r_min with the lateral exits, the squeeze's or the paths' (each obstacle's
    path runs through the forearm: either way out is across both); without both the forearm
    is squeezed in."""
    import mmqp.control.solvers.qp as qp_solver

    scenario = mmqp.load_scenario("stress_pinch")
    result = mmqp.simulate(scenario, solver="qp")
    assert not [f for f in result.failures if f.startswith("entered r_min")], result.failures
    assert result.metrics["min_margin_to_r_min"] > 0.0
    monkeypatch.setattr(qp_solver, "PATH_EXITS", False)
    assert mmqp.simulate(scenario, solver="qp").metrics["min_margin_to_r_min"] > 0.0
    monkeypatch.setattr(qp_solver, "squeeze_pairs", lambda *args: [])
    squeezed = mmqp.simulate(scenario, solver="qp")
    assert squeezed.metrics["min_margin_to_r_min"] < 0.0


def test_an_obstacle_coming_along_a_line_at_the_forearm_gets_path_exits() -> None:
    """An obstacle coming at the forearm along a line 3 cm beside it: exit pairs across that
    line (never along it), away from it on the part's side, their distance the part's offset
    from the line, timed by when the obstacle is r_min short of the part and faded in over
    the horizon, the need capped by what half a tick's acceleration reaches (from rest, what
    binds here); moving away, at rest or beyond the horizon: none."""
    from mmqp.control.dampers import PATH_HORIZON, path_exits

    params = Params()
    controller = Controller(ROBOT, params, solver="qp")
    q = ROBOT.home.copy()
    segment = ROBOT.segment_sites[4]  # the forearm: elbow offset to wrist 1
    sites = ROBOT.site_positions(q)
    forearm = 0.5 * (sites[segment[0]] + sites[segment[1]])
    along = sites[segment[1]] - sites[segment[0]]
    w = np.cross(along, [0.0, 0.0, 1.0])
    w /= np.linalg.norm(w)  # horizontal, across the forearm
    side = np.cross(w, along)
    side /= np.linalg.norm(side)
    start = forearm - 0.6 * w + 0.03 * side  # its line passes 3 cm from the forearm's middle
    velocity = 0.4 * w[None]
    _, sit, _, _ = controller._observe(q, 0.0, start[None], velocity)
    u_max, u_dot_max = params.u_max(ROBOT.n_arm), params.u_dot_max(ROBOT.n_arm)
    share = params.braking_share
    pairs = path_exits(sit, q, ROBOT, u_max, u_dot_max, share, 0.5, 0.002)
    assert 4 in {p.part for p in pairs}
    prox = sit.proximity
    for pair in pairs:
        delta = pair.point - start
        offset = delta - (delta @ w) * w
        assert abs(pair.normal @ w) < 1e-12  # across the line
        assert pair.normal @ offset > 0.0  # away from it, on the part's side
        assert pair.distance == pytest.approx(np.linalg.norm(offset), abs=1e-12)
        assert pair.distance < prox.r[0, pair.part] + 1e-3
        r_lat = prox.r_min[0, pair.part] + 1e-3
        tau = max((delta @ w - r_lat) / 0.4, (prox.r[0, pair.part] + 1e-3 - r_lat) / 0.5, 0.002)
        assert pair.r_min == pytest.approx(r_lat)
        if pair.distance <= pair.r_min:  # in the path's band: the need fades in from 0
            row = pair.normal @ ROBOT.jacobian_u(q, pair.body_id, pair.point)
            faded = (r_lat - pair.distance) * (1.0 / tau - 1.0 / PATH_HORIZON)
            reach = 0.5 * 0.002 * np.abs(row) @ u_dot_max  # from rest
            need = min(faded, share * np.abs(row) @ u_max, reach)
            assert need == reach < faded  # the cap binds: the arm accelerates out
            assert pair.exit_time == pytest.approx((r_lat - pair.distance) / need)
        else:  # beside it: the allowed approach fades in from unbounded
            rate = 1.0 / tau + 1.0 / (PATH_HORIZON - tau)
            assert 1.0 / pair.exit_time == pytest.approx(rate)
    assert any(p.part == 4 and p.distance <= p.r_min for p in pairs)  # the forearm is in it
    for xyz, v in ((start, -velocity), (start, 0.0 * velocity), (forearm - 3.0 * w, velocity)):
        _, other, _, _ = controller._observe(q, 0.0, np.array([xyz]), v)
        assert path_exits(other, q, ROBOT, u_max, u_dot_max, share, 0.5, 0.002) == []


def _kept_out_only_with(monkeypatch, family: str, index: int, *switches: tuple) -> None:
    """Stress scene ``family-index`` (seed 0): its `qp` run keeps every part out of every
    r_min, and with each ``(module, flag)`` of ``switches`` turned off a part is caught."""
    scenario = scenes.generate(family, index + 1, 0)[index].scenario
    result = mmqp.simulate(scenario, solver="qp")
    assert result.metrics["min_margin_to_r_min"] > 0.0, result.failures
    for module, flag in switches:
        monkeypatch.setattr(module, flag, False)
    caught = mmqp.simulate(scenario, solver="qp")
    assert caught.metrics["min_margin_to_r_min"] < 0.0


def test_a_forearm_leaves_the_path_of_an_obstacle_it_cannot_outrun(monkeypatch) -> None:
    """crossing_elbow-0037 of the stress suite (an obstacle crossing at the elbow at 0.39 m/s):
    with the path exits no part enters r_min; without them the forearm races the obstacle
    along its path, its best escape there shrinking 0.95 → 0.42 m/s, and is caught (with the
    base braking's v and ω summed: split, they alone keep it 1.3 mm out)."""
    import mmqp.control.dampers as dampers
    import mmqp.control.solvers.qp as qp_solver

    _kept_out_only_with(
        monkeypatch,
        "crossing_elbow",
        37,
        (qp_solver, "PATH_EXITS"),
        (dampers, "BASE_BRAKING_SPLIT"),
    )


def test_a_base_turned_sideways_past_a_hanging_load_closes_its_last_centimetres(
    monkeypatch,
) -> None:
    """down_onto_deck-0011 of the stress suite: a load lowered towards the deck and lifted off
    again stops 0.5 m above it, between the base and the tool's target; going round it the
    base turns 110–125° away from its target, the arm stretched across. The tool's last
    centimetres then need the base to back while it turns: with the reverse its two inputs
    need (``REVERSE_LAG_BEYOND_TURN``) and the yaw cost fading near a load at rest
    (``YAW_CLEAR_BY_SPEED``) it reaches its target (measured 4.7 mm); with both rules as
    before it ends 7.3 cm short (4.4 cm with the first alone, 2.0 cm with the second)."""
    import mmqp.control.dampers as dampers
    import mmqp.control.solvers.qp as qp_solver

    scenario = scenes.generate("down_onto_deck", 12, 0)[11].scenario
    result = mmqp.simulate(scenario, solver="qp")
    assert result.metrics["final_position_error"] < scenario.goal_tolerance, result.failures
    assert result.metrics["min_margin_to_r_min"] > 0.0
    assert result.metrics["chatter_ticks"] == 0
    monkeypatch.setattr(dampers, "REVERSE_LAG_BEYOND_TURN", False)
    monkeypatch.setattr(qp_solver, "YAW_CLEAR_BY_SPEED", False)
    short = mmqp.simulate(scenario, solver="qp")
    assert short.metrics["final_position_error"] > 3.0 * scenario.goal_tolerance


def test_the_base_brakes_alone_for_what_it_adds_to_an_arm_parts_approach() -> None:
    """The base driving at 0.5 m/s and turning at −1.5 rad/s with an obstacle 45 cm ahead of
    the forearm's middle: base braking pairs on the forearm, one per base input (v, ω) whose
    bound the box reaches, each row that input's columns of n̂ᵀJ_P alone (v: x and y, ω: θ)
    and its bound √(2·a·gap) with a the braking share of that input's own deceleration along
    n̂ where the box reaches it (v in a box of 0.2 s of acceleration here), else the least approach
    the box reaches (this tick's: the input brakes as hard as it may); the command's share of
    the approach of each within it; at rest, or with the obstacle a metre away, none (the box
    cannot reach the bound)."""
    from mmqp.control.dampers import DAMPER_BUFFER, MOVABLE, base_braking_pairs

    params = Params()
    controller = Controller(ROBOT, params, solver="qp")
    q = ROBOT.home.copy()
    dt, share = 0.002, params.braking_share
    u_dot_max, n_seg = params.u_dot_max(ROBOT.n_arm), len(ROBOT.segment_specs)
    segment = ROBOT.segment_sites[4]
    sites = ROBOT.site_positions(q)
    forearm = 0.5 * (sites[segment[0]] + sites[segment[1]])
    ahead = forearm + 0.45 * np.array([np.cos(q[2]), np.sin(q[2]), 0.0])
    u_prev = np.zeros(ROBOT.nu)
    u_prev[:2] = 0.5, -1.5  # both drive the forearm towards the obstacle

    # A box of `window` of acceleration about u: no velocity limit or jerk limit within it.
    wide = AccelerationLimit(ROBOT.n_arm, 1e9, 1e9, 1e9, 1.0, 1.0, 1e9, u_dot_max)

    def forearm_pairs(obstacle, u, window):
        controller.reset(u)
        _, sit, _, _ = controller._observe(q, 0.0, obstacle[None], np.zeros((1, 3)))
        wide.set_previous(u)
        box = wide.bounds(window)
        np.testing.assert_array_equal(box, (u - u_dot_max * window, u + u_dot_max * window))
        pairs = base_braking_pairs(sit, n_seg, share, wide, window)
        return sit.proximity, box, [p for p in pairs if p.part == 4]

    columns = {0: [0, 1], 1: [2]}  # the base's columns in q of v and ω
    for window in (0.2, dt):
        prox, box, pairs = forearm_pairs(ahead, u_prev, window)
        gap = prox.distance[0, 4] - prox.r_min[0, 4] - DAMPER_BUFFER
        expected = []
        for c in (0, 1):
            rc = prox.rows[0, 4, c]
            curve = np.sqrt(2.0 * share * abs(rc) * u_dot_max[c] * gap)
            most, least = -min(rc * box[0][c], rc * box[1][c]), -max(rc * box[0][c], rc * box[1][c])
            if most > curve:
                expected.append((c, max(curve, least + MOVABLE), curve > least))
        assert [c for c, _, _ in expected] == [0, 1]
        assert len(pairs) == len(expected)
        for pair, (c, bound, _) in zip(pairs, expected, strict=True):
            assert pair.exit_time < np.inf  # relaxed as the exits are
            row = np.zeros(ROBOT.model.nv)
            row[columns[c]] = prox.rows_q[0, 4, columns[c]]
            np.testing.assert_array_equal(pair.row, row)
            assert pair.allowed_approach(controller._solver.dampers.xi) == pytest.approx(
                bound, rel=1e-12, abs=1e-15
            )
            assert bound < -prox.rows[0, 4, c] * u_prev[c]  # it binds
        assert expected[0][2] == (window == 0.2)  # v: on its curve in the wide box alone
    rv = prox.rows[0, 4, 0]
    v_bound = expected[0][1]
    controller.reset(u_prev)  # in the QP: v's share of the approach within its bound
    cmd = controller.step(q, 0.0, ahead[None], np.zeros((1, 3)))
    (held,) = [
        p
        for p in controller._solver.dampers.pairs
        if p.part == 4 and p.row is not None and not p.row[2:].any()
    ]
    tick_bound = held.allowed_approach(controller._solver.dampers.xi)
    assert v_bound <= tick_bound < -rv * u_prev[0]  # its box: the jerk's too
    assert -rv * cmd.u[0] <= tick_bound + 1e-9
    for obstacle, u in ((ahead, np.zeros(ROBOT.nu)), (forearm + np.r_[1.0, 0.0, 0.0], u_prev)):
        assert forearm_pairs(obstacle, u, dt)[2] == []


def test_a_base_that_brakes_alone_keeps_a_racing_forearm_out(monkeypatch) -> None:
    """two_equidistant-0012 of the stress suite (two obstacles crossing at the forearm): with
    the base braking dampers no part enters r_min; without them the base drove on at
    0.3–0.5 m/s while the forearm raced the first obstacle with its joints at their limits,
    and the second caught it (25 mm inside r_min)."""
    import mmqp.control.solvers.qp as qp_solver

    _kept_out_only_with(monkeypatch, "two_equidistant", 12, (qp_solver, "BASE_BRAKING"))


def test_a_turn_that_opens_the_gap_does_not_pay_for_driving_on(monkeypatch) -> None:
    """head_on-0018 of the stress suite (an obstacle at 0.92 m/s meets the forearm head-on):
    with v and ω each braking alone for its own share of the approach no part enters r_min;
    with their sum bounded, the turn (ω at 1 rad/s) that first took the forearm away let v
    drive on at 0.4 m/s, then the turn's lever changed sign and the forearm was caught
    (10 mm inside r_min)."""
    import mmqp.control.dampers as dampers

    _kept_out_only_with(monkeypatch, "head_on", 18, (dampers, "BASE_BRAKING_SPLIT"))


def test_an_obstacle_crossing_into_the_side_of_the_base_gets_crossing_exits() -> None:
    """From the side at deck height: one exit pair per outline vertex within r, pushing along
    ±the heading (the only way out of its path), their clearance from its line of motion
    (negative across it), the nearer side chosen; none for an obstacle above the deck, one
    the base can outrun head-on, or one whose line is r beyond the outline. In closed loop
    the base drives out of its path and the obstacle never gets inside r_min."""
    from mmqp.control.dampers import crossing_exits

    params = Params()
    u_max = params.u_max(ROBOT.n_arm)
    controller = Controller(ROBOT, params, solver="qp")
    q = ROBOT.home.copy()
    q[:3] = 0.0
    # 0.5 m to the right of the base, its line of motion (+y) 0.3 m ahead of the base's centre.
    obstacle, velocity = np.array([[0.3, -0.8, 0.3]]), np.array([[0.0, 0.3, 0.0]])
    _, sit, _, _ = controller._observe(q, 0.0, obstacle, velocity)
    pairs = crossing_exits(sit, q, ROBOT, params, u_max, 0.5, 0.002)
    assert pairs
    vertices = ROBOT.outline_edges(params.pointed, params.alpha_mp)[:, 0]
    front = float(np.max(vertices[:, 0]))
    for pair in pairs:
        # Back: the front end behind the line (0.39 m) is nearer than the rear beyond (0.75 m).
        np.testing.assert_allclose(pair.normal, [-1.0, 0.0, 0.0], atol=1e-12)
        assert pair.distance == pytest.approx(0.3 - pair.point[0], abs=1e-9)
        assert pair.distance < pair.r and pair.exit_time < np.inf
    assert min(p.distance for p in pairs) == pytest.approx(0.3 - front, abs=1e-9)
    # Above the deck, slow and head-on, or far beside: none.
    for xyz, v in (
        ([0.3, -0.8, 1.0], [0.0, 0.3, 0.0]),
        ([2.0, 0.1, 0.3], [-0.2, 0.0, 0.0]),
        ([0.3, -1.5, 0.3], [1.0, 0.0, 0.0]),
    ):
        _, other, _, _ = controller._observe(q, 0.0, np.array([xyz]), np.array([v]))
        assert crossing_exits(other, q, ROBOT, params, u_max, 0.5, 0.002) == [], xyz
    # In closed loop, the tool held: the base drives out of the obstacle's path in time.
    least = np.inf
    for k in range(2500):  # 5 s: the obstacle crosses the whole base line
        t = k * 0.002
        xyz = obstacle + velocity * t
        cmd = controller.step(q, t, xyz, velocity)
        q = ROBOT.integrate(q, cmd.u, 0.002)
        sit = cmd.info["situation"]
        least = min(least, float(np.min(sit.obstacle_margin)))
    assert least > 0.0


@pytest.mark.parametrize("y", [-0.08, 0.08])
def test_an_obstacle_faster_than_the_base_head_on_gets_a_turn_exit(y, monkeypatch) -> None:
    """An obstacle at 0.7 m/s (faster than the base reverses) coming straight down a line 8 cm
    beside the base's centre line: the base turns first, the way that makes reversing carry it
    to the nearer side (clockwise for a line to its right), and it does not turn without the
    turn exit (``TURN_EXITS`` off), its crossing exits then only holding the clearance."""
    from mmqp.control import dampers

    def heading_after(ticks: int) -> float:
        controller = Controller(ROBOT, Params(), solver="qp")
        q = ROBOT.home.copy()
        for k in range(ticks):
            t = 0.002 * k
            obstacle = np.array([[2.5 - 0.7 * t, y, 0.4]])
            command = controller.step(q, t, obstacle, np.array([[-0.7, 0.0, 0.0]]))
            q = ROBOT.integrate(q, command.u, 0.002)
        return float(q[2])

    turned = heading_after(200)
    assert np.sign(turned) == np.sign(y) and abs(turned) > np.radians(2.0)
    monkeypatch.setattr(dampers, "TURN_EXITS", False)
    assert abs(heading_after(200)) < 1e-6


@pytest.mark.parametrize("a0", [-1.0, -0.99, 0.0])
def test_the_base_centre_kept_from_driving_into_an_obstacle_never_asks_beyond_v_dot_max(
    a0,
) -> None:
    """A head-on obstacle at 0.7 m/s (faster than the base reverses) while the base already
    reverses at 0.1 m/s, its reverse accelerating at a0 [m/s²]: the pair that keeps the base's
    centre from driving into it asks at most the rate v̇_max lets v reach this tick, however
    the jerk window swings. At a0 = −v̇_max it asked 1e-4 m/s beyond (a0 minus half the jerk
    window's swing), a relaxed QP on every such tick."""
    from mmqp.control.dampers import crossing_exits
    from mmqp.control.solvers.qp import JERK_TIME

    params = Params()
    u_max = params.u_max(ROBOT.n_arm)
    controller = Controller(ROBOT, params, solver="qp")
    q = ROBOT.home.copy()
    q[:3] = 0.0
    _, sit, _, _ = controller._observe(
        q, 0.0, np.array([[2.0, 0.08, 0.4]]), np.array([[-0.7, 0.0, 0.0]])
    )
    u_prev, a_prev = np.zeros(ROBOT.nu), np.zeros(ROBOT.nu)
    u_prev[0], a_prev[0] = -0.1, a0 * params.v_dot_max
    sit = sit.replace(u_prev=u_prev, a_prev=a_prev)
    pairs = crossing_exits(sit, q, ROBOT, params, u_max, 0.5, 0.002, JERK_TIME)
    centre = [p for p in pairs if np.allclose(p.point[:2], 0.0) and p.normal[0] == -1.0]
    assert len(centre) == 1
    need = -centre[0].allowed_approach(0.5)  # the least rate away along the obstacle's motion
    swing = 0.5 * params.v_dot_max * 0.002 / JERK_TIME  # half the jerk window's
    reach = 0.1 + 0.002 * min(-a0 * params.v_dot_max + swing, params.v_dot_max)
    assert 0.0 < need <= reach + 1e-12, (need, reach)


def test_the_squeeze_exits_best_direction_is_the_eight_direction_search() -> None:
    """The vectorised search of the squeeze exit's direction across the line, for many exits
    at once, gives each the plain loop's answer exactly (the eight directions over half a
    turn, the first fastest within 1e-12, signed as the offset), on random Jacobians, lines
    and offsets."""
    import math

    from mmqp.control.dampers import _best_across

    def reference(jac, w, u_max, offset):
        helper = np.array([0.0, 0.0, 1.0]) if abs(w[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        e1 = np.cross(w, helper)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(w, e1)
        best, speed = e1, -1.0
        for angle in np.arange(8) * (np.pi / 8):
            e = math.cos(angle) * e1 + math.sin(angle) * e2
            v = float(np.sum(np.abs(e @ jac) * u_max))
            if v > speed + 1e-12:
                best, speed = e, v
        return -best if float(best @ offset) < 0.0 else best

    rng = np.random.default_rng(3)
    u_max = Params().u_max(ROBOT.n_arm)
    jac = rng.normal(size=(300, 3, ROBOT.nu))
    w = rng.normal(size=(300, 3))
    w[::3] = [0.0, 0.1, 1.0]  # both helper axes
    w /= np.linalg.norm(w, axis=1)[:, None]
    offset = rng.normal(size=(300, 3))
    best = _best_across(jac, w, u_max, offset)  # all at once, each as on its own
    for k in range(300):
        assert np.array_equal(best[k], reference(jac[k], w[k], u_max, offset[k]))
        assert np.array_equal(
            _best_across(jac[k : k + 1], w[k : k + 1], u_max, offset[k : k + 1])[0], best[k]
        )
