"""The benchmark measures what the closed loop runs: the replay, the yardstick, the summary."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import mmqp
from mmqp.benchmark import Timing, Yardstick, profile_ticks, time_ticks
from mmqp.controller import Controller
from mmqp.scenario import load_scenario


@pytest.fixture(scope="module")
def scenario():
    return dataclasses.replace(load_scenario("example1_equal"), dt=0.01)


def test_the_replay_makes_the_closed_loop_calls(scenario):
    """Replaying the logged states through a fresh controller gives the closed loop's commands,
    so the timed ticks are the ticks of the run."""
    log = mmqp.simulate(scenario, solver="qp").log
    controller = Controller.from_scenario(scenario, solver="qp")
    for q, t, u in zip(log["q"], log["t"], log["u"], strict=True):
        command = controller.step(q, t, *scenario.obstacle_state(t))
        np.testing.assert_array_equal(command.u, u)


def test_time_ticks_pools_the_replays(scenario):
    timing = time_ticks(scenario, "qp", "daqp", repeat=2)
    ticks = round(scenario.duration / scenario.dt) + 1
    assert timing.tick_us.shape == timing.yardstick_us.shape == (2 * ticks,)
    assert np.all(timing.tick_us > 0) and np.all(timing.yardstick_us > 0)


def test_the_active_ticks_are_those_whose_command_had_dampers(scenario):
    """A tick counts as active iff its command reports an obstacle damper (Example 1's arm
    passes the obstacle, so some do and some do not); the closed form has none."""
    log = mmqp.simulate(scenario, solver="qp").log
    controller = Controller.from_scenario(scenario, solver="qp")
    expected = [
        controller.step(q, t, *scenario.obstacle_state(t)).info["n_dampers"] > 0
        for q, t in zip(log["q"], log["t"], strict=True)
    ]
    timing = time_ticks(scenario, "qp", "daqp", repeat=1)
    assert timing.active is not None
    assert timing.active.tolist() == expected
    assert 0 < timing.summary()["active_ticks"] < timing.tick_us.size
    closed = time_ticks(scenario, "closed_form", "daqp", repeat=1).summary()
    assert closed["active_ticks"] == 0 and math.isnan(closed["active_ratio"])


def test_the_stages_of_a_tick_add_up_to_the_tick(scenario):
    """Every stage is timed, none twice: observe + terms + backend + guard is the tick's wall
    time less the bookkeeping between them (a few µs), and the qp mode spends time in daqp."""
    timing = time_ticks(scenario, "qp", "daqp", repeat=1)
    stages = timing.stages_us
    assert stages is not None and stages.shape == (timing.tick_us.size, 4)
    assert np.all(stages >= 0.0)
    assert np.all(stages[:, 2] > 0.0)  # every qp tick solves at least one QP
    total = stages.sum(axis=1)
    assert np.all(total <= timing.tick_us)
    assert np.median(timing.tick_us - total) < 0.2 * np.median(timing.tick_us)
    summary = timing.summary()
    for name in ("observe", "terms", "backend", "guard"):
        assert summary[f"{name}_ratio"] == pytest.approx(
            summary[f"{name}_us_median"] / summary["yardstick_us_median"]
        )


def test_yardstick_solves_a_moving_target(robot):
    yardstick = Yardstick(robot)
    start = yardstick.configuration.q.copy()
    times = [yardstick.tick() for _ in range(50)]
    assert all(t > 0 for t in times)
    assert not np.allclose(yardstick.configuration.q, start)  # the arm follows the target
    assert np.all(np.isfinite(yardstick.configuration.q))


def test_summary_is_median_p99_max_and_the_ratio_of_medians():
    timing = Timing(np.arange(1.0, 101.0), np.full(100, 20.0))
    summary = timing.summary()
    assert summary["ticks"] == 100
    assert summary["tick_us_median"] == 50.5
    assert summary["tick_us_p99"] == pytest.approx(99.01)
    assert summary["tick_us_p999"] == pytest.approx(99.901)
    assert summary["tick_us_max"] == 100.0
    assert summary["yardstick_us_median"] == 20.0
    assert summary["ratio"] == pytest.approx(50.5 / 20.0)
    assert summary["active_ticks"] == 0 and math.isnan(summary["active_ratio"])


def test_the_active_ticks_ratio_is_over_those_ticks_alone():
    """The ticks with active dampers against the yardstick's solves right after them."""
    ticks, yardstick = np.arange(1.0, 101.0), np.full(100, 20.0)
    yardstick[90:] = 40.0
    active = np.zeros(100, bool)
    active[90:] = True  # ticks 91..100, their yardstick 40 µs
    summary = Timing(ticks, yardstick, active=active).summary()
    assert summary["active_ticks"] == 10
    assert summary["active_us_median"] == 95.5
    assert summary["active_ratio"] == pytest.approx(95.5 / 40.0)
    assert summary["ratio"] == pytest.approx(50.5 / 20.0)  # the whole run's, unchanged


def test_the_profile_counts_every_tick_once(scenario):
    """Each replayed tick calls Controller.step once: the profile's per-tick figures divide by
    the profiled ticks (the warm-up left out), and its top rows are in order of own time."""
    profile = profile_ticks(scenario, "closed_form", "daqp", top=200)
    steps = [row for row in profile.top if row[0].endswith("(step)") and "controller.py" in row[0]]
    assert [calls for _, calls, _ in steps] == [1.0]
    own = [row[2] for row in profile.top]
    assert own == sorted(own, reverse=True)
    assert profile.calls_per_tick > sum(calls for _, calls, _ in profile.top[:3])
    assert profile.ratio == profile.calls_per_tick / profile.yardstick_calls_per_tick
    assert len(profile_ticks(scenario, "closed_form", "daqp", top=3).top) == 3
