"""The verdict on a run (mmqp.verdict) on constructed logs, the motion-quality metrics, and one real run."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import mmqp
from mmqp.control.solution import Status
from mmqp.geometry.trajectories import quintic
from mmqp.motion import chatter_mask, command_accelerations, motion_metrics
from mmqp.scenario import Obstacle, ScenarioError, load_scenario
from mmqp.verdict import STALL_PROGRESS, stalled_seconds, verdict

DT = 0.01  # [s]
START = np.array([0.5, 0.0, 1.1, np.pi, np.pi, 0.0])
TARGET = np.array([1.5, 0.0, 1.1, np.pi, np.pi, 0.0])


def _scenario(duration: float = 4.0, names: tuple[str, ...] = ("", "")) -> mmqp.Scenario:
    obstacles = tuple(
        Obstacle(np.zeros((1, 3)), np.zeros(1), name or f"obstacle {i + 1}")
        for i, name in enumerate(names)
    )
    return mmqp.Scenario(
        "constructed", "", duration, DT, START, TARGET, np.zeros(3), mmqp.Params(), obstacles
    )


def _log(scenario: mmqp.Scenario, ee_x: np.ndarray, margin: np.ndarray | None = None) -> dict:
    """A log whose tool moves along x (positions ee_x [m]), with the given margins [m]."""
    n = len(ee_x)
    ee_pose = np.tile(START, (n, 1))
    ee_pose[:, 0] = ee_x
    n_obs = len(scenario.obstacles)
    return {
        "t": np.arange(n) * DT,
        "ee_pose": ee_pose,
        "margin": np.full((n, n_obs), 0.05) if margin is None else margin,
        "status": np.zeros(n, dtype=int),
    }


def _metrics(log: dict) -> dict:
    return {"final_position_error": float(np.linalg.norm(log["ee_pose"][-1, :3] - TARGET[:3]))}


def _reaching(scenario: mmqp.Scenario) -> np.ndarray:
    """Tool x [m] that follows the quintic reference to the target exactly."""
    t = np.arange(round(scenario.duration / DT) + 1) * DT
    s = np.array([quintic(ti, scenario.duration)[0] for ti in t])
    return START[0] + s * (TARGET[0] - START[0])


def test_a_clean_run_has_no_failure():
    scenario = _scenario()
    log = _log(scenario, _reaching(scenario))
    assert verdict(scenario, log, _metrics(log)) == ()


def test_an_entry_into_r_min_names_the_obstacle_the_time_and_the_deepest_depth():
    scenario = _scenario(names=("", "person"))
    log = _log(scenario, _reaching(scenario))
    log["margin"][100:120, 1] = -0.004
    log["margin"][110, 1] = -0.013  # deepest at t = 1.1 s
    log["margin"][50, 0] = -0.0004
    assert verdict(scenario, log, _metrics(log)) == (
        "entered r_min of obstacle 0 at t = 0.5 s by 0.4 mm",
        'entered r_min of obstacle 1 ("person") at t = 1.1 s by 13 mm',
    )


def test_a_missed_target_reports_the_final_error_and_the_tolerance():
    scenario = dataclasses.replace(_scenario(), goal_tolerance=0.02)
    x = _reaching(scenario)
    x[-40:] = x[-40] - 0.19  # stops 0.19 m short in the last 0.4 s (no 5 s window)
    log = _log(scenario, x)
    (reason,) = verdict(scenario, log, _metrics(log))
    error = TARGET[0] - x[-1]
    assert reason == f"did not reach the target: final error {error:.3g} m > 0.02 m"


def test_a_stalled_run_reports_the_longest_stretch_without_progress():
    scenario = _scenario(duration=10.0)
    x = np.full(1001, START[0])
    x[:300] = np.linspace(START[0], 0.8, 300)  # 30 cm in 3 s, then stuck at 0.8 m for 7 s
    x[300:] = 0.8
    log = _log(scenario, x)
    # windows starting at 2.9 s … 5.0 s gain < 1 cm (the last 1 cm of the ramp took 0.1 s):
    # 2.1 s of window starts plus the 5 s window
    assert stalled_seconds(scenario, log) == pytest.approx(7.1, abs=1e-9)
    reasons = verdict(scenario, log, _metrics(log))
    assert reasons[1] == "stalled: no progress towards the target for 7.1 s"
    assert reasons[0].startswith("did not reach the target: final error 0.7 m")


def test_converging_on_the_target_from_near_it_is_not_a_stall_but_being_held_there_is():
    """2.2 cm from the target, 1.2 cm beyond the tolerance: a tool closing in at k_ep = 1/s gains
    less than 1 cm in 5 s and is not stalled; one held there is (two-equidistant stress scenes
    were reported stalled while converging after their detour)."""
    scenario = _scenario(duration=2.0)
    t = np.arange(1001) * DT  # 10 s: the reference ends at 2 s
    converging = TARGET[0] - 0.022 * np.exp(-0.1 * t)
    w = round(5.0 / DT)
    assert np.all(converging[w:] - converging[:-w] < STALL_PROGRESS)  # < 1 cm in any 5 s
    assert stalled_seconds(scenario, _log(scenario, converging)) == 0.0
    held = np.full(1001, TARGET[0] - 0.022)
    assert stalled_seconds(scenario, _log(scenario, held)) == pytest.approx(10.0, abs=DT)


def test_a_tool_pushed_away_after_reaching_its_target_has_not_stalled():
    """Within the tolerance at 1 s, pushed 17 cm away by an obstacle and back by 6.5 s: no
    window improves the closest approach, yet the tool was not stuck (the final error
    judges whether it came back)."""
    scenario = _scenario(duration=1.0)
    t = np.arange(1001) * DT
    x = TARGET[0] - (0.005 + 0.17 * np.sin(np.pi * np.clip((t - 1.5) / 5.0, 0.0, 1.0)))
    assert stalled_seconds(scenario, _log(scenario, x)) == 0.0


def test_following_a_slow_reference_is_not_a_stall():
    scenario = _scenario(duration=20.0)
    log = _log(scenario, _reaching(scenario))
    assert stalled_seconds(scenario, log) == 0.0


def test_fallback_stop_ticks_are_counted():
    scenario = _scenario()
    log = _log(scenario, _reaching(scenario))
    log["status"][10:130] = Status.FALLBACK_STOP.code
    log["status"][200:210] = Status.DAMPERS_RELAXED.code  # a fallback, not a stop
    assert verdict(scenario, log, _metrics(log)) == ("fallback_stop for 120 ticks",)


def test_target_tolerance_is_read_and_validated(tmp_path):
    text = "duration = 1.0\n[start]\nposition = [0.5, 0.0, 1.1]\n[target]\nposition = [0.5, 0.0, 1.1]\n"
    path = tmp_path / "tol.toml"
    path.write_text(text + "tolerance = 0.05\n")
    assert load_scenario(path).goal_tolerance == 0.05
    path.write_text(text)
    assert load_scenario(path).goal_tolerance == 0.01
    path.write_text(text + "tolerance = 0.0\n")
    with pytest.raises(ScenarioError, match=r"target.tolerance must be > 0, got 0.0"):
        load_scenario(path)


def test_accelerations_from_rest_and_chatter_on_alternating_commands():
    limits = np.array([1.0, 2.0, 10.0])
    u = np.zeros((6, 3))
    u[:, 1] = [0.0, 0.01, -0.01, 0.01, -0.01, -0.01]  # ω alternates by 0.02 rad/s per 10 ms
    u[0, 0] = 0.005  # v from rest in the first tick: 0.5 m/s²
    acc = command_accelerations(u, DT)
    assert acc[0, 0] == pytest.approx(0.5)
    assert acc[:, 1] == pytest.approx([0.0, 1.0, -2.0, 2.0, -2.0, 0.0])  # [rad/s²]
    # reversals at ticks 2, 3 and 4; tick 2 reverses from 1 rad/s², not above half the limit
    assert chatter_mask(acc, limits).tolist() == [False, False, False, True, True, False]
    m = motion_metrics(np.pad(u, ((0, 0), (0, 1))), np.zeros(6), DT, mmqp.Params())
    assert m["acc_v_max"] == pytest.approx(0.5)
    assert m["acc_omega_max"] == pytest.approx(2.0)
    assert m["chatter_ticks"] == 2


def test_heading_range_is_unwrapped():
    theta = np.linspace(3.0, 3.4, 50)  # crosses π
    wrapped = np.arctan2(np.sin(theta), np.cos(theta))
    m = motion_metrics(np.zeros((50, 3)), wrapped, DT, mmqp.Params())
    assert m["heading_range"] == pytest.approx(np.degrees(0.4), abs=1e-9)
    assert m["jerk_rms"] == 0.0 and m["chatter_ticks"] == 0


def test_a_real_run_fills_the_verdict_from_its_metrics(robot):
    scenario = load_scenario("head_on_arm").with_dt(0.01)
    result = mmqp.simulate(scenario, solver="qp", robot=robot)
    m, log = result.metrics, result.log
    assert log["margin"].shape == log["obstacle_r_min"].shape == (m["ticks"], 1)
    assert m["min_margin_to_r_min"] == pytest.approx(float(np.min(log["margin"])))
    assert m["damper_slack_max"] == pytest.approx(float(np.max(log["damper_slack"])))
    assert result.ok == (result.failures == ())
    entered = any(f.startswith("entered r_min") for f in result.failures)
    assert entered == (m["min_margin_to_r_min"] < 0.0)
    missed = any(f.startswith("did not reach the target") for f in result.failures)
    assert missed == (m["final_position_error"] > scenario.goal_tolerance)
    assert missed  # the intruder parks on the held tool's target: the tool must give way
