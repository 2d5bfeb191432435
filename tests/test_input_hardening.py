"""Bad input through the API and the scenario files: InvalidInputError / ScenarioError naming it."""

from __future__ import annotations

import numpy as np
import pytest

import mmqp
from mmqp.errors import InvalidInputError, ScenarioError, as_finite, as_points, as_vector
from mmqp.scenario import DAMPER_SPEED, dt_bound, load_scenario

MINIMAL = """
duration = 1.0
dt = 0.01
[start]
position = [0.5, 0.0, 1.1]
[target]
position = [0.5, 0.0, 1.1]
"""


@pytest.mark.parametrize(
    "value",
    ["abc", [[0.1, 0.2, 0.3], [0.1, 0.2]], np.zeros((0, 5)), [["1", "2", "3"]], None, [[1j, 0, 0]]],
    ids=["string", "ragged", "empty-wrong-width", "strings-inside", "none", "complex"],
)
def test_as_points_refuses_non_numeric_and_wrong_width(value):
    with pytest.raises(InvalidInputError, match="obstacles_xyz"):
        as_points(value, "obstacles_xyz")


@pytest.mark.parametrize(
    ("value", "shape"), [([], (0, 3)), (np.zeros((0, 3)), (0, 3)), ([1, 2, 3], (1, 3))]
)
def test_as_points_accepts_empty_and_single_points(value, shape):
    assert as_points(value, "obstacles_xyz").shape == shape


def test_an_accepted_array_forms_no_error_message(monkeypatch):
    """A float64 array whose dtype is numpy's equal but not the same object (an unpickled
    one's) is accepted without forming a message: repr of a large array costs ~0.3 ms, a tick's
    budget is 2 ms."""
    import pickle

    import mmqp.errors

    def refuse(*_):
        raise AssertionError("an error message was formed for a valid input")

    monkeypatch.setattr(mmqp.errors, "_short", refuse)
    points = pickle.loads(pickle.dumps(np.arange(600.0).reshape(200, 3)))
    assert points.dtype == np.float64 and points.dtype is not np.dtype(np.float64)
    np.testing.assert_array_equal(as_points(points, "obstacles_xyz"), points)
    np.testing.assert_array_equal(as_vector(points[:, 0], 200, "q"), points[:, 0])
    np.testing.assert_array_equal(as_points([[1, 2, 3]], "obstacles_xyz"), [[1.0, 2.0, 3.0]])


@pytest.mark.parametrize("value", ["0.1", [0.1, "x"], [[0.1], [0.2, 0.3]], [np.nan, 0.0]])
def test_as_vector_refuses_and_names(value):
    with pytest.raises(InvalidInputError, match=r"^q must"):
        as_vector(value, 2, "q")


@pytest.mark.parametrize(
    "value", ["1.0", None, float("inf"), True, np.float64("nan"), np.float64("-inf")]
)
def test_as_finite_refuses_and_names(value):
    with pytest.raises(InvalidInputError, match=r"^t must be a finite number"):
        as_finite(value, "t")


@pytest.mark.parametrize("value", [0.25, np.float64(0.25), np.float32(0.25), 1, np.int64(1)])
def test_as_finite_gives_a_python_float_of_the_same_value(value):
    t = as_finite(value, "t")
    assert type(t) is float and t == float(value)


@pytest.fixture(scope="module")
def controller_and_q():
    scenario = load_scenario("example1_equal")
    controller = mmqp.Controller.from_scenario(scenario)
    return controller, mmqp.controller.initial_configuration(controller.robot, scenario)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"q": "q"}, "q"),
        ({"q": [0.0, 0.0]}, "q"),
        ({"obstacles_xyz": "far away"}, "obstacles_xyz"),
        ({"obstacles_xyz": [[0.5, 0.0, 1.0], [0.5]]}, "obstacles_xyz"),
        ({"obstacles_xyz": np.zeros((0, 5))}, "obstacles_xyz"),
        ({"obstacles_velocity": [["a", "b", "c"]]}, "obstacles_velocity"),
    ],
)
def test_controller_step_names_the_bad_argument(controller_and_q, kwargs, name):
    controller, q = controller_and_q
    args = {"q": q, "t": 0.0, "obstacles_xyz": [[2.0, 2.0, 1.0]], "obstacles_velocity": None}
    args |= kwargs
    with pytest.raises(InvalidInputError, match=f"^{name} must"):
        controller.step(**args)


# ----------------------------------------------------------------------------- scenario files
def _load(tmp_path, text, name="mine.toml"):
    path = tmp_path / name
    path.write_text(text)
    return load_scenario(path)


def test_dt_bound_follows_r_inf(tmp_path):
    """The bound is r_inf/(3·ξ): tripling r_inf admits a dt the default radii refuse."""
    assert dt_bound(mmqp.Params()) == pytest.approx(0.1 / 3 / DAMPER_SPEED)
    assert dt_bound(mmqp.Params()) == pytest.approx(0.0667, abs=1e-4)  # theory.md: 66 ms
    with pytest.raises(ScenarioError, match=r"mine.toml: dt = 0.1 s is too long.*66.7 ms"):
        _load(tmp_path, MINIMAL.replace("dt = 0.01", "dt = 0.1"))
    wide = MINIMAL.replace("dt = 0.01", "dt = 0.1") + "[controller]\nr_inf = 0.3\nr_sup = 0.4\n"
    assert _load(tmp_path, wide).dt == 0.1  # bound 200 ms
    scenario = _load(tmp_path, MINIMAL)
    with pytest.raises(ScenarioError, match="too long"):
        scenario.with_dt(dt_bound(scenario.params))  # strict: ξ·dt < r − r_min


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("description = 3\n", "description must be a string, got 3"),
        (
            "[controller]\nalpha_mp_deg = 20.0\n",
            r"alpha_mp_deg = 20.0 must lie in \(atan\(D/L\) = 33.09, 90\)",
        ),
        ("[controller]\nalpha_mp_deg = 95.0\n", "alpha_mp_deg = 95.0 must lie in"),
        ("[controller]\nw_mp = 1e-300\n", r"w_mp = 1e-300 must lie in \[1e-06, 1e\+06\]"),
        ("[zones]\nw_a = 1e9\n", "zone2_w_a = 1000000000.0 must lie in"),
        (
            "[[obstacles]]\nstart = [1.0, 0.0, 1.0]\nname = 7\n",
            r"obstacles\[0\].name must be a string",
        ),
    ],
)
def test_values_outside_their_ranges_are_refused_at_load(tmp_path, extra, message):
    text = extra + MINIMAL if extra.startswith("description") else MINIMAL + extra
    with pytest.raises(ScenarioError, match=message):
        _load(tmp_path, text)


def test_alpha_mp_needs_no_check_with_the_rectangle(tmp_path):
    scenario = _load(tmp_path, MINIMAL + "[controller]\npointed = false\nalpha_mp_deg = 20.0\n")
    assert scenario.params.alpha_mp_deg == 20.0


def test_arm_q_is_read_in_rad_and_checked(tmp_path):
    home = mmqp.Robot.mir100_ur10().home[3:]
    text = MINIMAL.replace("[target]", f"arm_q = {home.tolist()}\n[target]")
    np.testing.assert_array_equal(_load(tmp_path, text).arm_q, home)
    assert _load(tmp_path, MINIMAL).arm_q is None
    with pytest.raises(ScenarioError, match="list of 6 joint angles in rad, got 2 values"):
        _load(tmp_path, MINIMAL.replace("[target]", "arm_q = [0.0, 1.0]\n[target]"))
    bad = [0.0, 7.0, 0.0, 0.0, 0.0, 0.0]
    with pytest.raises(ScenarioError, match=r"shoulder_lift = 7 rad not in \[-6.28319, 6.28319\]"):
        _load(tmp_path, MINIMAL.replace("[target]", f"arm_q = {bad}\n[target]"))


def test_a_reference_of_lists_and_integers_steers_as_its_float_twin():
    """The tick's kernels read the reference's poses as float64 arrays: a Reference given as
    lists and integer arrays is converted, and commands what the float one does."""
    from mmqp.control.situation import Reference
    from mmqp.controller import Controller, initial_configuration

    scenario = load_scenario("example1_equal")
    q = initial_configuration(Controller.from_scenario(scenario).robot, scenario)
    reference = Controller.from_scenario(scenario).reference
    assert reference is not None
    start, target = np.round(reference.ee_start, 1), np.round(reference.ee_target, 1)
    given = Reference(start.tolist(), target.tolist(), [0, 0, 0], [1, 0, 0], 10)
    twin = Reference(start, target, np.zeros(3), np.array([1.0, 0.0, 0.0]), 10.0)
    assert given.ee_start.dtype == given.base_goal.dtype == np.float64
    obstacles, velocities = scenario.obstacle_state(0.5)
    commands = []
    for ref in (given, twin):
        controller = Controller.from_scenario(scenario, solver="qp")
        controller.reference = ref
        commands.append(controller.step(q, 0.5, obstacles, velocities).u)
    np.testing.assert_array_equal(commands[0], commands[1])


@pytest.mark.parametrize(
    ("field", "value"), [("ee_start", np.zeros(5)), ("base_goal", [0.0, np.nan, 0.0])]
)
def test_a_reference_pose_of_the_wrong_size_or_not_finite_is_refused(field, value):
    from mmqp.control.situation import Reference

    poses = {"ee_start": np.zeros(6), "ee_target": np.zeros(6), "base_start": np.zeros(3)}
    poses["base_goal"] = np.zeros(3)
    poses[field] = value
    with pytest.raises(InvalidInputError, match=field):
        Reference(**poses, duration=1.0)
