"""The seeded stress-scene generator (mmqp.scenes): determinism, valid scenes, labels, a few runs."""

from __future__ import annotations

import numpy as np
import pytest

import mmqp
from mmqp import scenes as scenes_module
from mmqp.errors import InvalidInputError, UnknownNameError
from mmqp.scenes import FAMILIES, _Builder, _Nominal, generate, generate_suite, to_toml


@pytest.fixture(scope="module")
def suite(robot):
    return generate_suite(2, seed=3, robot=robot)


def _waypoints(scene):
    return [o.waypoints for o in scene.scenario.obstacles]


def test_the_same_seed_gives_the_same_scenes_and_another_seed_others(robot, suite):
    again = generate("pinch", 2, seed=3, robot=robot)
    pinches = [s for s in suite if s.family == "pinch"]
    for a, b in zip(again, pinches, strict=True):
        assert a.scenario.name == b.scenario.name
        assert all(np.array_equal(x, y) for x, y in zip(_waypoints(a), _waypoints(b), strict=True))
        assert np.array_equal(a.scenario.ee_target, b.scenario.ee_target)
        assert (a.avoidable, a.target_blocked, a.why) == (b.avoidable, b.target_blocked, b.why)
    other = generate("pinch", 1, seed=4, robot=robot)[0]
    assert not np.array_equal(other.scenario.ee_target, pinches[0].scenario.ee_target)


def test_every_family_gives_valid_scenes(suite):
    assert [s.family for s in suite] == [f for f in FAMILIES for _ in range(2)]
    for scene in suite:
        s = scene.scenario
        assert s.name == f"{scene.family}-{int(s.name[-4:]):04d}"
        assert 4.0 <= s.duration <= 6.0 and s.dt == 0.002
        assert 1 <= len(s.obstacles) <= 6, s.name
        length = np.linalg.norm(s.ee_target[:2] - s.ee_start[:2])
        assert 1.0 <= length <= 1.9, s.name
        for t in np.linspace(0.0, s.duration, 9):
            positions, velocities = s.obstacle_state(t)
            assert np.all((positions[:, 2] >= 0.05) & (positions[:, 2] <= 1.8)), s.name
            assert np.all(np.linalg.norm(velocities, axis=1) <= 1.0 + 1e-9), s.name


def test_labels_follow_the_families(suite):
    for scene in suite:
        if scene.family == "start_inside":
            assert not scene.avoidable and "inside r_min" in scene.why
        if scene.family == "target_blocked":
            assert scene.target_blocked
            assert scene.avoidable  # a static obstacle at the target: stop short of it
        assert scene.why.count(";") == len(scene.scenario.obstacles) - 1


def test_escape_speed_of_the_base_centre_is_zero_sideways_and_v_max_ahead(robot, suite):
    nominal = _Nominal(robot, suite[0].scenario)
    centre = nominal.q(0.0)[:3].copy()
    v_max = suite[0].scenario.params.v_max
    ahead = nominal.escape_speed(0.0, robot.base_body_id, centre, np.array([1.0, 0.0, 0.0]))
    side = nominal.escape_speed(0.0, robot.base_body_id, centre, np.array([0.0, 1.0, 0.0]))
    assert ahead == pytest.approx(v_max, abs=1e-12)
    assert side == pytest.approx(0.0, abs=1e-12)


def test_a_scene_round_trips_through_toml(tmp_path, suite):
    scene = suite[18]  # pinch-0000
    path = tmp_path / f"{scene.scenario.name}.toml"
    path.write_text(to_toml(scene))
    loaded = mmqp.load_scenario(path)
    assert loaded.name == scene.scenario.name and loaded.duration == scene.scenario.duration
    np.testing.assert_allclose(loaded.ee_target, scene.scenario.ee_target, atol=1e-4)
    for t in (0.0, 1.3, scene.scenario.duration):
        np.testing.assert_allclose(
            loaded.obstacle_state(t)[0], scene.scenario.obstacle_state(t)[0], atol=1e-4
        )


@pytest.mark.parametrize("index", [0, 9, 19])  # crossing_tool, down_onto_deck, two_equidistant
def test_a_few_scenes_run_a_short_qp_simulation(robot, suite, index):
    scene = suite[index]
    result = mmqp.simulate(scene.scenario.with_dt(0.01), solver="qp", robot=robot)
    assert np.all(np.isfinite(result.log["u"]))
    assert result.log["margin"].shape[1] == len(scene.scenario.obstacles)
    assert result.ok == (result.failures == ())


def test_bad_arguments_are_named(robot):
    with pytest.raises(UnknownNameError, match="crossing_tool"):
        generate("sideswipe", 1, 0, robot)
    with pytest.raises(InvalidInputError, match="count must be an integer >= 0, got -1"):
        generate("pinch", -1, 0, robot)


def test_moving_obstacles_pass_by_instead_of_stopping_beside_the_target(suite):
    """An obstacle that stopped at T would sit for the settling time wherever its line ended,
    often beside the robot at its target (a blocked target nobody labelled): the aimed
    obstacles of the passing families keep their velocity to the end of the run, the load
    lowered onto the deck is lifted off again."""
    passing = {"crossing_tool", "crossing_forearm", "crossing_elbow", "head_on", "overtaking"}
    passing |= {"base_front", "base_side", "two_equidistant", "pinch"}
    for scene in suite:
        s, (obstacle, *_) = scene.scenario, scene.scenario.obstacles
        end = s.duration + s.settle
        assert s.settle > 0.0
        if scene.family in passing:
            early, late = obstacle.velocity(0.1), obstacle.velocity(end - 1e-3)
            np.testing.assert_allclose(late[:2], early[:2], rtol=0, atol=1e-12, err_msg=s.name)
            at_bound = min(abs(obstacle.position(end)[2] - z) for z in (0.05, 1.8)) < 1e-9
            assert late[2] == pytest.approx(0.0 if at_bound else early[2], abs=1e-12), s.name
        if scene.family == "down_onto_deck":
            low, t_low = obstacle.waypoints[1], obstacle.times[1]
            assert obstacle.position(end)[2] == pytest.approx(obstacle.waypoints[0][2])
            assert obstacle.position(end)[2] > low[2] and 0.0 < t_low < s.duration


def test_every_run_lasts_until_its_obstacles_have_passed_the_robots_corridor(robot, suite):
    """An obstacle along the robot's lane pushes it back until it has gone by, a load over the
    deck holds the base off until lifted: the run goes on PASSED_SETTLE after every obstacle
    is r_sup clear of the nominal robot at every stage of its transfer (checked on the
    scenario's own obstacle motion), unless the wait reached PASS_WAIT or the obstacle rests
    in the corridor for good."""
    waited = 0
    for scene in suite:
        s = scene.scenario
        end = s.duration + s.settle
        assert s.settle >= scenes_module.SETTLE - 1e-9, s.name
        if s.settle > scenes_module.SETTLE + 1e-9:
            waited += 1
        if end >= s.duration + scenes_module.PASS_WAIT + scenes_module.PASSED_SETTLE - 0.01:
            continue  # the wait reached its cap: the obstacle is left where it is
        nominal = _Nominal(robot, s)
        times = np.arange(end - scenes_module.PASSED_SETTLE + 0.06, end, 0.05)
        stages = np.linspace(0.0, s.duration, 9)
        for o in s.obstacles:
            points = np.array([o.position(t) for t in times])
            gap = np.min([nominal.distances(float(stage), points) for stage in stages], axis=0)
            resting = np.linalg.norm(o.velocity(end - 1e-3)) < scenes_module.PASS_SPEED
            if resting and gap[-1] < s.params.r_sup:
                continue  # in the corridor for good: the robot goes around it, or is blocked
            assert np.all(gap >= s.params.r_sup), (s.name, o.name, float(np.min(gap)))
    assert waited >= 4  # the lane families wait (measured: 16 of the 24 scenes)


def test_a_longer_run_leaves_the_obstacles_motion_before_it_unchanged(monkeypatch, suite):
    """The wait only adds time at the end: over T + SETTLE every obstacle is where it was when
    the run ended there."""
    monkeypatch.setattr(_Builder, "pass_time", lambda self, obstacle: 0.0)
    monkeypatch.setattr(scenes_module, "PASSED_SETTLE", 0.0)
    for family in ("base_front", "head_on", "pinch", "two_equidistant"):
        short = generate(family, 2, seed=3)
        long_ = [s for s in suite if s.family == family]
        for a, b in zip(short, long_, strict=True):
            assert a.scenario.settle == scenes_module.SETTLE
            assert (a.avoidable, a.why) == (b.avoidable, b.why)
            for t in np.linspace(0.0, a.scenario.duration + a.scenario.settle, 23):
                np.testing.assert_allclose(
                    b.scenario.obstacle_state(t)[0], a.scenario.obstacle_state(t)[0], atol=1e-12
                )


def test_an_obstacle_where_the_base_stands_at_the_target_blocks_it(robot):
    """Blocked is not only an obstacle at the tool's target: one left where the nominal base
    stands at the target (> r_sup from the tool) blocks it too; one 1 m beside it does not."""
    builder = _Builder(robot, "target_blocked", 0, np.random.default_rng(0))
    base = builder.nominal.q(builder.base.duration)[:3].copy()
    base[2] = 0.3  # below the deck, at the base's centre
    assert np.linalg.norm(base - builder.base.ee_target[:3]) > builder.params.r_sup
    for offset, blocked in ((0.0, True), (1.0, False)):
        b = _Builder(robot, "target_blocked", 0, np.random.default_rng(0))
        p = base + np.array([0.0, offset, 0.0])
        b.add(scenes_module.Obstacle(p[None, :], np.array([0.0])), "base_center", 0.0, p)
        assert b.scene().target_blocked is blocked
