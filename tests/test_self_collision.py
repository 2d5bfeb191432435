"""Self-collision dampers: the rows are the distance's rate, dt scaling, and the fold scenario."""

from __future__ import annotations

import dataclasses

import mink
import numpy as np
import pytest

import mmqp
from mmqp.errors import UnknownNameError
from mmqp.scenario import load_scenario
from mmqp.simulation import simulate
from mmqp.tasks.self_collision_limit import (
    CUTOFF,
    UR10_SELF_PAIRS,
    SelfCollisionLimit,
    self_collision_limits,
)

#: A posture with the wrist folded down near the deck and the upper arm (several pairs < r).
FOLDED = (0.0, -0.2, 2.4, -0.6, 1.57, 0.0)


def _folded(robot):
    q = robot.home.copy()
    q[3:] = FOLDED
    return q


def _limit(robot, r=1.0, reachable_only=False):
    return SelfCollisionLimit(
        robot.model, mmqp.Params().u_dot_max(robot.n_arm), r=r, reachable_only=reachable_only
    )


def test_rows_are_the_distance_rate_by_finite_differences(robot):
    """-G·Δq = the change of each pair's distance for a small Δq (to first order)."""
    limit = _limit(robot)
    q = _folded(robot)
    robot.update(q)
    constraint = limit.compute_qp_inequalities(robot.configuration, 0.01)
    d0 = limit.distances(robot.model, robot.data)
    active = d0 < CUTOFF
    assert constraint.G is not None and constraint.G.shape[0] == int(active.sum()) >= 3
    rng = np.random.default_rng(0)
    for _ in range(3):
        dq = 1e-6 * rng.normal(size=robot.nq)
        robot.update(q + dq)
        d1 = limit.distances(robot.model, robot.data)
        np.testing.assert_allclose(-constraint.G @ dq, (d1 - d0)[active], atol=2e-9)


def test_bounds_are_velocities_times_dt(robot):
    limit = _limit(robot)
    robot.update(_folded(robot))
    slow = limit.compute_qp_inequalities(robot.configuration, 0.002)
    fast = limit.compute_qp_inequalities(robot.configuration, 0.02)
    np.testing.assert_allclose(fast.h, 10.0 * slow.h, rtol=1e-12)
    np.testing.assert_allclose(fast.G, slow.G, rtol=1e-12)


def test_a_row_only_where_a_command_can_reach_its_bound(robot):
    """At rest in the paper's start posture (every pair farther than r) no command within one
    tick's acceleration reaches a bound: no row. Folding fast towards the base, the pairs
    whose distance falls faster than their bound allows get theirs."""
    limit = _limit(robot, r=0.25, reachable_only=True)
    robot.update(robot.home)
    assert limit.compute_qp_inequalities(robot.configuration, 0.002).G is None
    q = _folded(robot)
    robot.update(q)
    every = _limit(robot, r=0.25).compute_qp_inequalities(robot.configuration, 0.002)
    assert limit.compute_qp_inequalities(robot.configuration, 0.002).G is None  # at rest
    S = robot.map_at(float(q[2]))
    rates = -(every.G @ S)  # each pair's distance rate per unit of u
    u_prev = -np.sign(rates[int(np.argmin(every.h))]) * mmqp.Params().u_max(robot.n_arm)
    u_prev[:2] = 0.0
    limit.set_previous(u_prev)
    moving = limit.compute_qp_inequalities(robot.configuration, 0.002)
    assert moving.G is not None and 1 <= moving.G.shape[0] <= every.G.shape[0]


def test_unknown_geom_named(robot):
    with pytest.raises(UnknownNameError, match="no_such_geom"):
        SelfCollisionLimit(robot.model, np.ones(robot.nu), [("no_such_geom", "col_forearm")])


def test_bad_radii_refused(robot):
    with pytest.raises(mink.exceptions.LimitDefinitionError, match="r_min"):
        SelfCollisionLimit(robot.model, np.ones(robot.nu), UR10_SELF_PAIRS, r_min=0.3, r=0.2)
    with pytest.raises(mmqp.InvalidInputError, match="self_r_min"):
        mmqp.Params(self_r_min=0.3, self_r=0.2)


def test_on_by_default_and_switchable(robot):
    assert len(self_collision_limits(robot.model, mmqp.Params(), robot.n_arm, 0.5)) == 1
    off = mmqp.Params(self_collision=False)
    assert self_collision_limits(robot.model, off, robot.n_arm, 0.5) == ()


@pytest.fixture(scope="module")
def fold():
    return load_scenario("self_fold").with_dt(0.01)


def test_the_closed_form_folds_the_arm_into_itself(fold):
    result = simulate(fold, solver="closed_form")
    assert result.metrics["min_self_distance"] < -0.03
    assert any(reason.startswith("self-collision") for reason in result.failures)


def test_the_qp_mode_keeps_the_self_collision_margin(fold):
    result = simulate(fold, solver="qp")
    r_min = fold.params.self_r_min
    assert result.metrics["min_self_distance"] >= r_min - 1e-3
    assert result.metrics["fallback_ticks"] == 0
    off = dataclasses.replace(fold, params=dataclasses.replace(fold.params, self_collision=False))
    assert simulate(off, solver="qp").metrics["min_self_distance"] < 0.0  # the switch works


def test_a_failed_tick_relaxes_the_self_collision_dampers_too(robot):
    """The degraded QP gives every damper row a slack, the self-collision rows included: with
    the folded arm driven towards itself faster than the acceleration limits can undo (the
    previous command), the tick relaxes the dampers and keeps moving them apart instead of
    braking blind."""
    from mmqp.control.solvers.qp import damper_rows

    params = dataclasses.replace(mmqp.Params(), self_r=0.6)
    controller = mmqp.Controller(robot, params, solver="qp", dt=0.002)
    q = _folded(robot)
    # The previous command folds the arm further at its speed limit: no command within one
    # tick's acceleration can satisfy every self-collision damper.
    limit = SelfCollisionLimit(
        robot.model, params.u_dot_max(robot.n_arm), r=0.6, reachable_only=False
    )
    robot.update(q)
    every = limit.compute_qp_inequalities(robot.configuration, 0.002)
    rates = -(every.G @ robot.map_at(float(q[2])))  # each pair's distance rate per unit of u
    u_prev = -np.sign(rates[int(np.argmin(every.h))]) * params.u_max(robot.n_arm)
    u_prev[:2] = 0.0
    controller.reset(u_prev)
    problem = controller.build_problem(q, 0.0, np.zeros((0, 3)))
    self_rows = problem.term("SelfCollisionLimit").rows
    assert self_rows is not None and self_rows.stop > self_rows.start  # pairs that can bind
    np.testing.assert_array_equal(damper_rows(problem), np.arange(self_rows.start, self_rows.stop))
    command = controller.step(q, 0.0, np.zeros((0, 3)))
    assert np.all(np.isfinite(command.u))
    assert command.status == mmqp.Status.DAMPERS_RELAXED, command.reason
    assert command.info["damper_slack"] > 0.0


def test_pairs_left_unmeasured_could_not_have_come_within_the_cutoff(robot):
    """A pair measured far away is measured again only once its geoms could have come within
    the cut-off: along a random arm motion the rows equal those of measuring every pair."""
    skipping, every = _limit(robot), _limit(robot)
    every._skip = False
    rng = np.random.default_rng(7)
    q = _folded(robot)
    skipped = 0
    for _ in range(300):
        q = q.copy()
        q[3:] += rng.normal(0.0, 0.02, robot.n_arm)  # up to a few degrees a tick
        q[2] += 0.01
        robot.update(q)
        before = skipping._seen_d.copy()
        a = skipping.compute_qp_inequalities(robot.configuration, 0.002)
        b = every.compute_qp_inequalities(robot.configuration, 0.002)
        skipped += int(np.sum((before >= CUTOFF) & (skipping._seen_d == before)))
        assert (a.G is None) == (b.G is None)
        if a.G is not None:
            np.testing.assert_array_equal(a.G, b.G)
            np.testing.assert_array_equal(a.h, b.h)
    assert skipped > 0  # the skip did happen


@pytest.mark.parametrize("r", [0.1, 0.25])
def test_pairs_left_unmeasured_could_not_have_got_a_row(robot, r):
    """A pair whose last distance and levers leave no command within one tick's acceleration
    a way to its bound is not measured: along random arm motions and previous commands, slow
    and fast, the rows equal those of measuring every pair every tick."""
    skipping = _limit(robot, r=r, reachable_only=True)
    every = _limit(robot, r=r, reachable_only=True)
    every._skip = False
    u_max = mmqp.Params().u_max(robot.n_arm)
    rng = np.random.default_rng(11)
    q = _folded(robot)
    skipped = rows = 0
    for tick in range(600):
        q = q.copy()
        q[3:] += rng.normal(0.0, 0.01, robot.n_arm)
        q[2] += 0.01
        robot.update(q)
        scale = (0.02, 0.3, 1.0)[tick // 200]  # slow, then faster previous commands
        u_prev = rng.uniform(-scale, scale, robot.nu) * u_max
        for limit in (skipping, every):
            limit.set_previous(u_prev)
        before = skipping._seen_d.copy()
        a = skipping.compute_qp_inequalities(robot.configuration, 0.002)
        b = every.compute_qp_inequalities(robot.configuration, 0.002)
        near = every._seen_d < CUTOFF  # (every pair near enough to measure is measured)
        skipped += int(np.sum(near & (skipping._seen_d == before)))
        assert (a.G is None) == (b.G is None)
        if a.G is not None:
            rows += a.G.shape[0]
            np.testing.assert_array_equal(a.G, b.G)
            np.testing.assert_array_equal(a.h, b.h)
    assert skipped > 0 and rows > 0  # both happened


@pytest.mark.parametrize("copy_of", ["deepcopy", "pickle"])
def test_a_copied_limit_reads_its_own_configuration(robot, copy_of):
    """The limit keeps views of its MjData's arrays; a copy taken with its configuration
    must read the copy's data, not arrays frozen at the time of the copy."""
    import copy
    import pickle

    limit = _limit(robot)
    robot.update(robot.home)
    limit.compute_qp_inequalities(robot.configuration, 0.01)  # views of robot.data made
    pair = (limit, robot.configuration)
    twin, configuration = (
        copy.deepcopy(pair) if copy_of == "deepcopy" else pickle.loads(pickle.dumps(pair))
    )
    configuration.update(_folded(robot))
    robot.update(_folded(robot))
    expected = _limit(robot).compute_qp_inequalities(robot.configuration, 0.01)
    got = twin.compute_qp_inequalities(configuration, 0.01)
    assert expected.G is not None and got.G is not None
    np.testing.assert_array_equal(got.G, expected.G)
    np.testing.assert_array_equal(got.h, expected.h)


def _every_tick(robot, q_log):
    """min_self_distance as every tick's every pair measured."""
    import mujoco

    limit = SelfCollisionLimit(robot.model, np.ones(robot.nu), UR10_SELF_PAIRS, 0.05, 1e3)
    data, least = mujoco.MjData(robot.model), np.inf
    for q in q_log:
        data.qpos[:] = q
        mujoco.mj_kinematics(robot.model, data)
        least = min(least, float(limit.distances(robot.model, data).min()))
    return least


def test_min_self_distance_is_every_ticks_least_bit_for_bit(robot):
    """The pairs left unmeasured between the strided ticks change nothing: slow and fast
    paths, the fold into itself, a single tick and a still arm."""
    from mmqp.simulation import min_self_distance

    rng = np.random.default_rng(3)
    home, folded = robot.home, _folded(robot)
    s = np.linspace(0.0, 1.0, 700)[:, None]
    slow = home + s * (folded - home) + 0.02 * np.sin(40 * s)
    jumps = home + rng.uniform(-0.6, 0.6, (300, robot.nq)) * (np.arange(robot.nq) >= 2)
    still = np.repeat(folded[None], 100, axis=0)
    still[:, 0] = np.linspace(0.0, 3.0, 100)  # the base alone moves
    for q_log in (slow, jumps, still, home[None], folded[None]):
        assert min_self_distance(robot, q_log) == _every_tick(robot, q_log)


def test_self_collision_levers_bound_the_distance_change(robot):
    """|d(q₁) − d(q₂)| ≤ |q₁ − q₂|·levers for each pair, for random pairs of postures."""
    import mujoco

    model = robot.model
    limit = SelfCollisionLimit(model, np.ones(robot.nu), UR10_SELF_PAIRS, 0.05, 1e3)
    levers = limit.levers
    assert not levers[:3].any()  # the base moves every pair's two geoms alike
    data, rng = mujoco.MjData(model), np.random.default_rng(4)
    for _ in range(300):
        q1 = robot.home + rng.uniform(-1.0, 1.0, robot.nq)
        q2 = q1 + rng.uniform(-0.3, 0.3, robot.nq) * rng.integers(0, 2, robot.nq)
        d = []
        for q in (q1, q2):
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            d.append(limit.distances(model, data))
        assert np.all(np.abs(d[0] - d[1]) <= np.abs(q1 - q2) @ levers + 1e-9)
