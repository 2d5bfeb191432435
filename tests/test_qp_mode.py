"""The constrained controller (``solver="qp"``): hard limits, velocity dampers, the fallbacks.

Closed-loop runs check the invariants after integration (non-holonomic residual, every
velocity bound, r_min); single ticks with a monkeypatched solve force every fallback of the
chain and an infeasible situation; the backend name and the CLI are checked at the boundary.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import mmqp
import mmqp.control.qp_equivalent
import mmqp.control.solvers.qp
from mmqp.cli import EXIT_BAD_INPUT, EXIT_OK, main
from mmqp.control.solution import Solution, Status
from mmqp.controller import Command, initial_configuration
from mmqp.geometry.gains import Radii, gain_end_effector
from mmqp.scenes import generate
from mmqp.simulation import STATUS_CODES

PAPER_SCENARIOS = (
    "example1_equal",
    "example1_base",
    "example1_arm",
    "example2_nullspace",
    "example3_zones",
)
#: Control period of each closed-loop run [s]: the scenario's 2 ms, except Example 3 (30 s of
#: motion, ~17 s of CPU at 2 ms) at 10 ms; ξ·dt = 5 mm stays below r − r_min = 33 mm.
RUN_DT = {name: 0.002 for name in (*PAPER_SCENARIOS, "head_on_arm")} | {"example3_zones": 0.01}
LATERAL_ATOL = 1e-9  # non-holonomic residual [m/s]
LIMIT_RTOL = 1e-9  # relative slack on every bound (the controller clips round-off)
FALLBACKS = ("hold_relaxed", "exits_relaxed", "dampers_relaxed", "fallback_stop")


# ----------------------------------------------------------------------------- closed-loop runs
@pytest.fixture(scope="module")
def qp_runs():
    """simulate(name at dt, solver="qp", backend), each run once per module."""
    cache: dict[tuple[str, float, str], mmqp.Result] = {}

    def run(name: str, dt: float, backend: str = "daqp") -> mmqp.Result:
        key = (name, dt, backend)
        if key not in cache:
            scenario = mmqp.load_scenario(name).with_dt(dt)
            cache[key] = mmqp.simulate(scenario, solver="qp", backend=backend)
        return cache[key]

    return run


LATERAL_CASES = [
    ("example1_equal", 0.002, "daqp"),
    ("example2_nullspace", 0.002, "daqp"),
    ("example1_equal", 0.01, "quadprog"),
    ("example2_nullspace", 0.01, "quadprog"),
]


@pytest.mark.parametrize(("name", "dt", "backend"), LATERAL_CASES)
def test_nonholonomic_residual_is_zero_in_every_tick(qp_runs, name, dt, backend):
    if backend not in mmqp.available_backends():
        pytest.skip(f"{backend} is not installed")
    result = qp_runs(name, dt, backend)
    lateral = np.abs(result.log["lateral_residual"])
    assert lateral.max() <= LATERAL_ATOL, f"{name}/{backend}: max residual {lateral.max():.2e}"
    assert result.metrics["lateral_residual_max"] <= LATERAL_ATOL


def realised_velocities(q: np.ndarray, dt: float) -> np.ndarray:
    """(n − 1, nu) [v, ω, q̇] recovered from successive configurations of the exact integrator."""
    dq = np.diff(q, axis=0)
    omega = dq[:, 2] / dt
    half = 0.5 * dq[:, 2]
    chord = np.where(np.abs(half) < 1e-8, 1.0, np.sin(half) / np.where(half == 0.0, 1.0, half))
    heading = q[:-1, 2] + half
    along = dq[:, 0] * np.cos(heading) + dq[:, 1] * np.sin(heading)
    v = along / (dt * chord)
    return np.column_stack([v, omega, dq[:, 3:] / dt])


@pytest.mark.parametrize("name", [*PAPER_SCENARIOS, "head_on_arm"])
def test_qp_runs_meet_every_bound_and_r_min(robot, qp_runs, name):
    dt = RUN_DT[name]
    result = qp_runs(name, dt)
    params = mmqp.load_scenario(name).params
    log = result.log
    u_max = np.concatenate(
        [[params.v_max, params.omega_max], np.full(robot.n_arm, params.qdot_max)]
    )
    # The commands, and the velocities the integrated states actually had.
    realised = realised_velocities(log["q"], dt)
    np.testing.assert_allclose(realised, log["u"][:-1], rtol=0, atol=1e-9)
    for label, u in (("commanded", log["u"]), ("realised", realised)):
        ratio = np.max(np.abs(u) / u_max, axis=0)
        assert np.all(ratio <= 1.0 + LIMIT_RTOL), f"{name}: {label} |u|/u_max = {ratio}"
        wheels = np.array([robot.wheel_speeds(v, w) for v, w in u[:, :2]])
        assert np.max(np.abs(wheels)) <= params.wheel_speed_max * (1.0 + LIMIT_RTOL), label
    # The lateral velocity of the base along the run (the integrator cannot create one).
    lateral = -np.sin(log["q"][:-1, 2] + 0.5 * np.diff(log["q"][:, 2])) * np.diff(log["q"][:, 0])
    lateral += np.cos(log["q"][:-1, 2] + 0.5 * np.diff(log["q"][:, 2])) * np.diff(log["q"][:, 1])
    assert np.max(np.abs(lateral)) / dt <= LATERAL_ATOL
    # Every obstacle against its own r_min, on the 3-D body.
    margin = log["margin"]
    assert np.all(margin >= 0.0), f"{name}: inside r_min at ticks {np.flatnonzero(margin < 0)[:5]}"
    assert result.metrics["stop_ticks"] == 0
    # Within the acceleration limits of the previous command (from rest), to 1e-9.
    steps = np.abs(np.diff(np.vstack([np.zeros(robot.nu), log["u"]]), axis=0))
    assert np.max(steps / (params.u_dot_max(robot.n_arm) * dt)) <= 1.0 + 1e-9
    codes = {v: k for k, v in STATUS_CODES.items()}
    statuses = {codes[int(s)] for s in log["status"]}
    # Example 2 relaxes its base damper on a few ticks where the crossing obstacle's normal
    # speed grows faster than the base can turn away (measured: 6 ticks, 1.5e-4 m/s).
    assert statuses <= {"ok", "exits_relaxed", "dampers_relaxed"}, f"{name}: statuses {statuses}"
    # Braking dampers relaxed by at most 1 mm/s; an exit (which anticipates, every braking
    # damper held: head_on_arm's forearm path exit on one tick, 3.9 mm/s) by at most 1 cm/s.
    slack, status = log["damper_slack"], log["status"]
    relaxed = status == Status.DAMPERS_RELAXED.code
    assert np.max(slack[relaxed], initial=0.0) <= 1e-3
    assert np.max(slack[status == Status.EXITS_RELAXED.code], initial=0.0) <= 1e-2
    assert result.metrics["damper_slack_max"] == np.max(slack, initial=0.0)
    assert np.all(np.abs(log["lateral_residual"]) <= LATERAL_ATOL)


# ----------------------------------------------------------------------------- single ticks
def arm_obstacle(
    robot: mmqp.Robot, q: np.ndarray, distance: float, segment: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """(1, 3) obstacle at ``distance`` [m] from the middle of an arm segment (4: the forearm),
    and the unit vector n̂ from the obstacle to that point."""
    start, end = robot.segments(q)[segment]
    point = 0.5 * (start + end)
    axis = (end - start) / np.linalg.norm(end - start)
    normal = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(normal) < 1e-6:
        normal = np.cross(axis, [1.0, 0.0, 0.0])
    normal /= np.linalg.norm(normal)
    return (point - distance * normal)[None, :], normal


def controller_at(name: str, solver: str = "qp", backend: str = "daqp"):
    scenario = mmqp.load_scenario(name)
    controller = mmqp.Controller.from_scenario(scenario, solver=solver, backend=backend)
    return controller, initial_configuration(controller.robot, scenario)


def check_command(robot: mmqp.Robot, params: mmqp.Params, cmd: Command) -> None:
    """Finite and within every limit (boxes and wheels)."""
    assert np.all(np.isfinite(cmd.u)), cmd.u
    u_max = np.concatenate(
        [[params.v_max, params.omega_max], np.full(robot.n_arm, params.qdot_max)]
    )
    assert np.all(np.abs(cmd.u) <= u_max * (1.0 + LIMIT_RTOL)), cmd.u / u_max
    wheels = robot.wheel_speeds(cmd.u[0], cmd.u[1])
    np.testing.assert_allclose(cmd.wheel_speeds, wheels, rtol=0, atol=1e-12)
    assert np.all(np.abs(wheels) <= params.wheel_speed_max * (1.0 + LIMIT_RTOL))
    np.testing.assert_allclose(cmd.u, [cmd.v, cmd.omega, *cmd.qdot], rtol=0, atol=0)


def failing_first(monkeypatch, module, k: float) -> dict[str, int]:
    """Make ``module.solve`` return (None, "forced") for its first k calls."""
    real = module.solve
    calls = {"n": 0}

    def solve(problem, backend, scale=None):
        calls["n"] += 1
        if calls["n"] <= k:
            return None, "forced"
        return real(problem, backend, scale)

    monkeypatch.setattr(module, "solve", solve)
    return calls


OPENED, WIDENED, RELAXED, RELEASED = (
    "the reverse allowance opened",
    "jerk limit widened to one tick",
    "dampers relaxed",
    "jerk limit released",
)
FORCED = [
    # (scenario, first k solves forced to fail, status, solves, what the reason reports): the
    # QP with the reverse allowance and the jerk limit, the reverse allowance opened, the jerk
    # widened to one tick; hold_relaxed (null_space: its QP, then widened); dampers_relaxed
    # within the one-tick window (daqp, then quadprog); the jerk limit released (the last
    # attempt's QP, then its dampers relaxed); a braking stop.
    ("example2_nullspace", 1, "ok", 2, (OPENED,)),
    ("example2_nullspace", 2, "ok", 3, (OPENED, WIDENED)),
    ("example2_nullspace", 3, "hold_relaxed", 4, (OPENED, WIDENED)),
    ("example2_nullspace", 4, "hold_relaxed", 5, (WIDENED,)),
    ("example2_nullspace", 5, "dampers_relaxed", 6, (WIDENED, RELAXED)),
    ("example2_nullspace", 6, "dampers_relaxed", 7, (RELAXED,)),
    ("example2_nullspace", 7, "hold_relaxed", 8, (RELEASED,)),
    ("example2_nullspace", 8, "dampers_relaxed", 9, (RELEASED, RELAXED)),
    ("example2_nullspace", np.inf, "fallback_stop", 10, (RELEASED,)),
    ("example1_equal", 1, "ok", 2, (OPENED,)),
    ("example1_equal", 3, "dampers_relaxed", 4, (WIDENED, RELAXED)),
    ("example1_equal", 4, "dampers_relaxed", 5, (RELAXED,)),
    ("example1_equal", 5, "ok", 6, (RELEASED,)),
    ("example1_equal", 6, "dampers_relaxed", 7, (RELEASED, RELAXED)),
    ("example1_equal", np.inf, "fallback_stop", 8, (RELEASED,)),
]


def approaching(controller, q):
    """A static obstacle 1.1 mm beyond the forearm's r_min (0.1 mm beyond its damper's stop
    distance): a damper that binds on a robot at rest."""
    obstacles, normal = arm_obstacle(controller.robot, q, 0.1011)
    return obstacles, np.zeros((1, 3)), normal


@pytest.mark.parametrize(("name", "k", "expected", "n_calls", "reported"), FORCED)
def test_every_fallback_of_the_qp_mode_is_taken_and_reported(
    monkeypatch, name, k, expected, n_calls, reported
):
    controller, q = controller_at(name)
    obstacles, velocity, normal = approaching(controller, q)
    baseline = controller.step(q, 0.5, obstacles, velocity)
    assert baseline.status == "ok", baseline.reason
    assert baseline.info["n_dampers"] > 0
    calls = failing_first(monkeypatch, mmqp.control.solvers.qp, k)
    cmd = controller.step(q, 0.5, obstacles, velocity)
    assert cmd.status == expected, (cmd.status, cmd.reason)
    assert "forced" in cmd.reason, cmd.reason
    assert calls["n"] == n_calls
    check_command(controller.robot, controller.params, cmd)
    for step in reported:
        assert step in cmd.reason, (step, cmd.reason)
    if RELEASED not in reported:  # the jerk limit is released only when nothing else solves
        assert RELEASED not in cmd.reason, cmd.reason
    if expected == "dampers_relaxed":  # the forearm point does not move towards the obstacle
        assert "dampers relaxed" in cmd.reason
        start, end = controller.robot.segments(q)[4]
        jac = controller.robot.point_jacobian(q, "forearm_link", 0.5 * (start + end))
        assert normal @ jac @ cmd.u >= normal @ jac @ baseline.u - 1e-9
    if expected == "fallback_stop":  # braking from the previous command at the limits
        a = controller.params.u_dot_max(controller.robot.n_arm)
        assert np.all(np.abs(cmd.u - baseline.u) <= a * controller.dt * (1 + 1e-12))
        assert np.all(np.abs(cmd.u) <= np.abs(baseline.u))


def _impossible_exit(brake):
    """An exit pair on ``brake``'s point asking it towards the obstacle: its gap r_min − d = 1 m
    to cover in 0.1 s (10 m/s, which no joint can)."""
    return dataclasses.replace(
        brake, normal=-brake.normal, distance=brake.r_min - 1.0, exit_time=0.1, row=None
    )


def test_an_exit_the_limits_cannot_meet_gives_way_before_any_braking_damper(monkeypatch):
    """When the dampers cannot all hold, the exit pairs are relaxed alone first: a braking
    damper that can hold keeps its row exactly. An exit on the forearm's damper point asking it
    towards the obstacle at 10 m/s (no joint can): relaxing every damper at once shares that
    deficit with the braking damper (its row off by 5 mm/s here), relaxing the exit first does
    not."""
    controller, q = controller_at("example1_equal")
    obstacles, velocity, _ = approaching(controller, q)
    real = mmqp.control.solvers.qp.braking_pairs

    def with_impossible_exit(sit, bounds):
        pairs = real(sit, bounds)
        return [*pairs, _impossible_exit(pairs[0])]  # on the forearm's binding damper point

    monkeypatch.setattr(mmqp.control.solvers.qp, "braking_pairs", with_impossible_exit)
    problem = controller.build_problem(q, 0.5, obstacles, velocity)
    cmd = controller.step(q, 0.5, obstacles, velocity)
    assert cmd.status == "exits_relaxed", cmd.reason
    assert "exit dampers relaxed by up to" in cmd.reason, cmd.reason
    assert "every other held" in cmd.reason, cmd.reason
    check_command(controller.robot, controller.params, cmd)
    term = problem.term("ObstacleDamperLimit")
    assert problem.G is not None and problem.h is not None and term.rows is not None
    brake_row, exit_row = problem.G[term.rows] @ cmd.u - problem.h[term.rows]
    assert brake_row <= 1e-9, brake_row  # held
    assert exit_row > 1.0, exit_row  # given way: about 10 m/s short


def _impossible_brake(brake):
    """``brake`` 1 m inside a raised r_min: its damper asks the point away at ξ·1 m/(r − r_min),
    metres a second, which no joint can."""
    return dataclasses.replace(brake, r_min=brake.distance + 1.0, r=brake.distance + 1.1)


@pytest.mark.parametrize("exit_cost", ["cheap", "as_a_brake"])
def test_when_every_damper_is_relaxed_the_exits_give_way_first(monkeypatch, exit_cost):
    """A braking damper no command can meet relaxes every damper (``dampers_relaxed``); an
    impossible exit beside it then takes the violation before the braking damper: with the
    exits' slack cheaper (:data:`EXIT_SLACK_COST`), the braking damper's violation is what it
    is without the exit; with one cost for both, the exit pulls it further off."""
    solver = mmqp.control.solvers.qp
    if exit_cost == "as_a_brake":
        monkeypatch.setattr(solver, "EXIT_SLACK_COST", solver.SLACK_COST)
    controller, q = controller_at("example1_equal")
    obstacles, velocity, _ = approaching(controller, q)
    real = solver.braking_pairs
    violations = {}
    for with_exit in (False, True):

        def pairs(sit, bounds, with_exit=with_exit):
            brake = real(sit, bounds)[0]
            return [_impossible_brake(brake), *([_impossible_exit(brake)] if with_exit else [])]

        monkeypatch.setattr(solver, "braking_pairs", pairs)
        controller.reset()
        problem = controller.build_problem(q, 0.5, obstacles, velocity)
        controller.reset()
        cmd = controller.step(q, 0.5, obstacles, velocity)
        assert cmd.status == "dampers_relaxed", cmd.reason
        check_command(controller.robot, controller.params, cmd)
        rows = problem.term("ObstacleDamperLimit").rows
        assert problem.G is not None and problem.h is not None and rows is not None
        violations[with_exit] = float(problem.G[rows.start] @ cmd.u - problem.h[rows.start])
    assert violations[False] > 0.1  # the braking damper cannot hold
    if exit_cost == "cheap":
        assert violations[True] == pytest.approx(violations[False], rel=1e-3, abs=1e-4)
    else:
        assert violations[True] > violations[False] + 1e-3


def test_a_tick_whose_only_dampers_are_exits_reports_its_exits_relaxed(monkeypatch):
    """Relaxing every damper when every damper is an exit pair is relaxing the exits alone: its
    status says so (``exits_relaxed``, not ``dampers_relaxed``), from a single relaxed QP."""
    controller, q = controller_at("example1_equal")
    obstacles, velocity, _ = approaching(controller, q)
    real = mmqp.control.solvers.qp.braking_pairs

    def only_an_impossible_exit(sit, bounds):
        return [_impossible_exit(real(sit, bounds)[0])]

    monkeypatch.setattr(mmqp.control.solvers.qp, "braking_pairs", only_an_impossible_exit)
    cmd = controller.step(q, 0.5, obstacles, velocity)
    assert cmd.status == "exits_relaxed", cmd.reason
    assert cmd.reason.count("relaxed by up to") == 1, cmd.reason
    check_command(controller.robot, controller.params, cmd)


@pytest.mark.parametrize(
    ("also_qp", "expected"), [(False, "dampers_relaxed"), (True, "fallback_stop")]
)
def test_qp_equivalent_failure_uses_the_fallback_chain(monkeypatch, also_qp, expected):
    controller, q = controller_at("example1_equal", solver="qp_equivalent")
    obstacles, velocity, _ = approaching(controller, q)
    assert controller.step(q, 0.5, obstacles, velocity).status in ("ok", "stop")
    controller.reset()  # from rest again: the paper's law jumped to its limits on that tick
    failing_first(monkeypatch, mmqp.control.qp_equivalent, np.inf)
    if also_qp:
        failing_first(monkeypatch, mmqp.control.solvers.qp, np.inf)
    cmd = controller.step(q, 0.5, obstacles, velocity)
    assert cmd.status == expected, (cmd.status, cmd.reason)
    assert "qp_equivalent" in cmd.reason and "forced" in cmd.reason
    check_command(controller.robot, controller.params, cmd)
    if expected == "fallback_stop":  # qp_equivalent has no acceleration limits: a zero command
        np.testing.assert_array_equal(cmd.u, np.zeros(controller.robot.nu))


@pytest.mark.parametrize(
    "backend", [b for b in ("daqp", "quadprog") if b in mmqp.available_backends()]
)
@pytest.mark.parametrize("solver", ["qp", "qp_equivalent"])
@pytest.mark.parametrize("name", ["example1_equal", "example2_nullspace"])
def test_obstacle_faster_than_any_retreat_is_handled(robot, name, solver, backend):
    """5 m/s at the forearm from d = r_min + 5 mm: no exception, a bounded command, a reason.

    Then 25 ticks of closed loop with the obstacle going on through the arm.
    """
    controller, q = controller_at(name, solver, backend)
    speed = 5.0
    obstacles, normal = arm_obstacle(controller.robot, q, 0.13 + 0.005)  # r_min = r_sup at 5 m/s
    velocity = speed * normal[None, :]  # towards P
    cmd = controller.step(q, 0.5, obstacles, velocity)
    sit = cmd.info["situation"]
    assert sit.radii.r_min == pytest.approx(0.13, abs=1e-12)
    assert sit.distance == pytest.approx(0.135, abs=1e-9)
    assert cmd.status in ("ok", *FALLBACKS), cmd.status
    if cmd.status != "ok":
        assert cmd.reason, cmd.status
    if solver == "qp":
        assert cmd.status != "ok", "a damper at 5 m/s cannot be met within the limits"
    check_command(controller.robot, controller.params, cmd)
    dt = controller.dt
    for k in range(1, 26):
        q = controller.robot.integrate(q, cmd.u, dt)
        cmd = controller.step(q, 0.5 + k * dt, obstacles + velocity * k * dt, velocity)
        assert cmd.status in ("ok", "stop", *FALLBACKS), cmd.status
        if cmd.status not in ("ok", "stop"):
            assert cmd.reason, cmd.status
        check_command(controller.robot, controller.params, cmd)


# ----------------------------------------------------------------------------- backends and CLI
def test_unknown_backend_lists_the_installed_ones(robot):
    with pytest.raises(mmqp.UnknownNameError, match="QP backend 'nope' does not exist") as info:
        mmqp.Controller(robot, backend="nope")
    for name in mmqp.available_backends():
        assert name in str(info.value)
    assert isinstance(info.value, KeyError) and isinstance(info.value, mmqp.MmqpError)


def test_available_backends_start_with_daqp():
    backends = mmqp.available_backends()
    assert backends[0] == "daqp"
    assert len(set(backends)) == len(backends)


def test_cli_runs_the_qp_solver(capsys):
    code = main(["run", "example1_equal", "--solver", "qp", "--json", "--quiet", "--dt", "0.01"])
    out = capsys.readouterr().out
    assert code == EXIT_OK
    payload = json.loads(out)
    assert payload["solver"] == "qp" and payload["backend"] == "daqp"
    metrics = payload["metrics"]  # the one run schema: {"scenario", ..., "metrics": {...}}
    assert metrics["stop_ticks"] == 0
    assert metrics["lateral_residual_max"] <= LATERAL_ATOL
    assert metrics["min_margin_to_r_min"] > 0.0


def test_cli_unknown_backend_exits_2_listing_the_installed(capsys):
    code = main(["run", "example1_equal", "--solver", "qp", "--backend", "nope", "--quiet"])
    err = capsys.readouterr().err
    assert code == EXIT_BAD_INPUT == 2
    assert "nope" in err
    for name in mmqp.available_backends():
        assert name in err


def test_shortened_scenario_keeps_the_obstacle_timing():
    """``dataclasses.replace(scenario, duration=...)`` shortens a run without moving obstacles."""
    scenario = mmqp.load_scenario("example1_equal")
    short = dataclasses.replace(scenario, duration=0.5)
    for t in (0.0, 0.25, 0.5):
        np.testing.assert_array_equal(short.obstacle_state(t)[0], scenario.obstacle_state(t)[0])


def test_guard_stops_a_non_finite_command_without_raising(robot):
    """The last guard turns a NaN command (from any solver) into a reported stop."""
    controller = mmqp.Controller(robot, solver="qp")
    q = robot.home.copy()
    sit = controller._observe(q, 0.0, np.zeros((0, 3)), None)[1]
    cmd, acceleration = controller._guard(Solution(np.full(robot.nu, np.nan), Status.OK), sit)
    assert cmd.status is Status.FALLBACK_STOP
    np.testing.assert_array_equal(acceleration, np.zeros(robot.nu))  # (from rest to rest)
    assert np.array_equal(cmd.u, np.zeros(robot.nu))
    assert np.array_equal(cmd.wheel_speeds, np.zeros(2))
    assert "not finite" in cmd.reason


def test_guard_reports_the_round_off_it_clips(robot):
    """A command a hair above a limit (solver round-off) is clipped to it, and the reason says so."""
    controller = mmqp.Controller(robot, solver="qp")
    u = np.zeros(robot.nu)
    u[3] = controller.params.qdot_max
    controller.reset(u)  # at the limit already: the acceleration limits allow the hair above
    sit = controller._observe(robot.home.copy(), 0.0, np.zeros((0, 3)), None)[1]
    u = u.copy()
    u[3] = controller.params.qdot_max * (1.0 + 1e-8)
    cmd, acceleration = controller._guard(Solution(u, Status.OK), sit)
    assert cmd.status is Status.OK
    assert cmd.u[3] == controller.params.qdot_max
    assert "guard: clipped round-off" in cmd.reason
    # A jump the acceleration limits forbid is not round-off: the guard brakes instead.
    assert np.array_equal(acceleration, np.zeros(robot.nu))  # the clipped command's: none
    controller.reset()
    cmd, acceleration = controller._guard(Solution(u, Status.OK), sit)
    assert cmd.status is Status.FALLBACK_STOP
    np.testing.assert_array_equal(cmd.u, np.zeros(robot.nu))


@pytest.mark.parametrize("solver", ["qp", "closed_form"])
def test_guard_sends_the_wheel_speeds_of_its_command_and_stops_above_their_limit(robot, solver):
    """The guard's wheel speeds are Robot.wheel_speeds' of the command it sends (the same bits),
    its v and ω the command's, its acceleration (u − u_prev)/dt's; a command whose wheels exceed wheel_speed_max (to LIMIT_RTOL)
    stops the qp mode's tick (the closed form, the paper's law, has no wheel limit)."""
    params = mmqp.Params(wheel_speed_max=10.0)  # below the wheels' speed at v_max and ω_max
    controller = mmqp.Controller(robot, params, solver=solver)
    sit = controller._observe(robot.home.copy(), 0.0, np.zeros((0, 3)), None)[1]
    rng, u_max, stops = np.random.default_rng(3), params.u_max(robot.n_arm), 0
    for _ in range(300):
        u_prev = rng.uniform(-1.0, 1.0, robot.nu) * u_max
        controller.reset(u_prev)
        u = u_prev + rng.uniform(-1.0, 1.0, robot.nu) * controller._u_step
        u = np.clip(u, -u_max, u_max)
        cmd, acceleration = controller._guard(Solution(u, Status.OK), sit)
        wheels = robot.wheel_speeds(float(u[0]), float(u[1]))
        if solver == "qp" and np.abs(wheels).max() > params.wheel_speed_max * (1.0 + 1e-6):
            assert cmd.status is Status.FALLBACK_STOP
            stops += 1
            continue
        assert cmd.status is Status.OK and cmd.u.tobytes() == u.tobytes()
        assert (cmd.v, cmd.omega) == (float(u[0]), float(u[1]))
        assert cmd.wheel_speeds.tobytes() == wheels.tobytes()
        assert cmd.qdot.tobytes() == u[2:].tobytes()
        # the acceleration the next tick is limited from: (command − previous) / dt, as numpy
        assert acceleration.tobytes() == ((u - u_prev) / controller.dt).tobytes()
    assert (stops > 0) == (solver == "qp")


def test_the_joint_check_finds_the_first_joint_outside_its_widened_range(robot):
    """_first_outside is the first arm joint with not low ≤ q ≤ high (−1: none), on random
    configurations and on the widened range's edges."""
    from mmqp.controller import JOINT_TOLERANCE, _first_outside

    lower, upper = robot.joint_range.T
    lower, upper = lower - JOINT_TOLERANCE, upper + JOINT_TOLERANCE
    rng = np.random.default_rng(5)
    for k in range(3000):
        q = robot.home.copy()
        q[3:] = rng.uniform(lower - 0.01, upper + 0.01)
        if k % 3 == 0:  # exactly on an edge
            i = int(rng.integers(robot.n_arm))
            q[3 + i] = (lower if k % 2 else upper)[i]
        outside = [i for i in range(robot.n_arm) if not lower[i] <= q[3 + i] <= upper[i]]
        assert _first_outside(q, lower, upper) == (outside[0] if outside else -1)


def test_an_iterative_backends_no_solution_is_checked_by_an_exact_one(monkeypatch):
    """clarabel (or osqp, proxqp) reporting no solution on a QP that quadprog solves: the tick
    takes quadprog's solution, says so, and does not relax its dampers."""
    reference, q = controller_at("example1_equal", backend="quadprog")
    obstacles, velocity, _ = approaching(reference, q)
    expected = reference.step(q, 0.5, obstacles, velocity)
    real = mmqp.control.solvers.qp.solve

    def solve(problem, backend, scale=None):
        return (None, "forced") if backend == "clarabel" else real(problem, backend, scale)

    monkeypatch.setattr(mmqp.control.solvers.qp, "solve", solve)
    controller, _ = controller_at("example1_equal", backend="clarabel")
    cmd = controller.step(q, 0.5, obstacles, velocity)
    assert cmd.status == "ok" and cmd.info["n_dampers"] > 0
    assert "clarabel: forced; quadprog solved it" in cmd.reason
    np.testing.assert_allclose(cmd.u, expected.u, atol=1e-9)


def _frozen_arm_problem():
    """Zone 1's shape: the base's objective of order one, the arm frozen by a cost 1e9 times
    larger, an acceleration box active on v; the preconditioner (from W) knows of no freeze."""
    import qpsolvers

    n = 8
    P = np.diag([1.587, 1.021] + [9.0e8] * (n - 2))
    c = np.zeros(n)
    c[0] = -1.587 * 0.05  # v wants 0.05 m/s
    G = np.vstack([np.eye(n), -np.eye(n)])
    h = np.full(2 * n, 2e-3)
    h[0] = 1e-3  # v ≤ 1 mm/s: active, with a multiplier of ~0.08
    scale = np.array([2.37, 2.37] + [0.42] * (n - 2))
    expected = np.zeros(n)
    expected[0] = 1e-3
    return qpsolvers.Problem(P, c, G, h), scale, expected


@pytest.mark.parametrize("backend", mmqp.available_backends())
def test_every_backend_solves_a_frozen_arm_tick_exactly(backend):
    """Without the Jacobi correction of the preconditioner the iterative backends stopped up to
    4e-4 m/s away from this optimum (the base's objective ~1e-8 after the normalisation)."""
    from mmqp.control.backends import equilibrated, solve

    problem, scale, expected = _frozen_arm_problem()
    D = equilibrated(problem, scale)
    np.testing.assert_allclose(np.diag(problem.P) * D * D, 1.0, rtol=1e-12)
    x, note = solve(problem, backend, scale)
    assert x is not None, note
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    "backend", [b for b in ("osqp", "proxqp") if b in mmqp.available_backends()]
)
def test_an_iterative_point_outside_the_unscaled_bounds_is_not_taken(backend, monkeypatch):
    """An iterative backend meets its tolerance in the preconditioned rows: its point may miss
    a bound of the problem itself by more than the controller's guard allows (example 2 with
    osqp and proxqp: v's acceleration limit by 1.65e-5 of its step, the guard braked, a chatter
    tick). Such a point is not taken: the raw problem is solved instead, and the note says so."""
    from mmqp.control import backends

    problem, scale, expected = _frozen_arm_problem()
    real, calls = backends._solve_once, []

    def first_outside(target, name):
        calls.append(name)
        if len(calls) == 1:  # the preconditioned problem: v 2e-5 of its bound beyond it
            return expected * (1.0 + 2e-5) / backends.equilibrated(problem, scale), ""
        return real(target, name)

    monkeypatch.setattr(backends, "_solve_once", first_outside)
    x, note = backends.solve(problem, backend, scale)
    assert x is not None and len(calls) == 2, note
    assert f"{backend} returned a point outside the unscaled bounds" in note
    assert backends.feasible(problem, x)
    np.testing.assert_allclose(x, expected, rtol=0, atol=1e-9)


def test_example2_with_an_iterative_backend_never_brakes_on_its_tolerance():
    """Example 2 with osqp: every tick's command within its acceleration limits as the QP set
    them, no guard stop, no chatter, the dampers relaxed no more than with daqp (a tick's
    osqp point 1.65e-5 of a step beyond v's limit had made the guard brake, then 2.3e-3 m/s of
    relaxation and a chatter tick)."""
    if "osqp" not in mmqp.available_backends():
        pytest.skip("osqp is not installed")
    result = mmqp.simulate("example2_nullspace", solver="qp", backend="osqp")
    codes = {v: k for k, v in mmqp.simulation.STATUS_CODES.items()}
    assert "fallback_stop" not in {codes[int(s)] for s in result.log["status"]}
    assert result.metrics["chatter_ticks"] == 0
    assert result.metrics["damper_slack_max"] <= 1e-4


def test_refine_takes_the_active_set_from_the_multipliers():
    """An interior point 1 mm inside a constraint along which the objective is flat (its
    multiplier 5e-9): the primal guess misses the active set, the multipliers find it."""
    import qpsolvers

    from mmqp.control.backends import refine

    P = np.diag([1.0, 1e-8])
    c = np.array([0.0, -1e-8])  # x₁ wants 1
    G, h = np.array([[0.0, 1.0], [-1.0, 0.0]]), np.array([0.5, 1.0])  # x₁ ≤ 0.5 binds
    problem = qpsolvers.Problem(P, c, G, h)
    inside = np.array([0.0, 0.499])
    assert refine(problem, inside) == (pytest.approx(inside), False)
    x, verified = refine(problem, inside, duals=np.array([5e-9, 1e-12]))
    assert verified
    np.testing.assert_allclose(x, [0.0, 0.5], rtol=0, atol=1e-12)


def test_the_arms_singularity_damping_starts_below_its_threshold() -> None:
    """λ = 0 at the home pose (the arm's σ_min 0.35 > ε); at a nearly straight elbow,
    √((1 − (σ/ε)²))·λ_max with σ the arm's smallest singular value there."""
    from mmqp.control.solvers.qp import ARM_SINGULAR_DAMPING, ARM_SINGULAR_EPSILON, arm_damping

    robot = mmqp.Robot.mir100_ur10()
    assert arm_damping(robot.ee_jacobian(robot.home)) == 0.0
    q = robot.home.copy()
    q[3 + 2] = 0.3
    jac = robot.ee_jacobian(q)
    sigma = np.linalg.svd(jac[:, 2:], compute_uv=False)[-1]
    assert sigma < ARM_SINGULAR_EPSILON
    expected = ARM_SINGULAR_DAMPING * np.sqrt(1.0 - (sigma / ARM_SINGULAR_EPSILON) ** 2)
    assert arm_damping(jac) == pytest.approx(expected, rel=1e-9)


def _stretched_towards_an_unreachable_target(monkeypatch, damping: float | None) -> np.ndarray:
    """The arm pointing to the base's left, its elbow 0.15 rad from straight; the tool's target
    held 3 cm beyond its reach beside the base (where the base cannot go). The commands of 4 s,
    with the arm's singularity damping λ_max ``damping`` (None: the default)."""
    if damping is not None:
        monkeypatch.setattr(mmqp.control.solvers.qp, "ARM_SINGULAR_DAMPING", damping)
    # The yaw cost at full weight (no rest fade): the base does not turn the arm's reach to
    # the target, which stays beyond it (with the fade, the base turns and reaches it).
    repulsion = mmqp.control.solvers.qp.repulsion
    monkeypatch.setattr(
        mmqp.control.solvers.qp,
        "repulsion",
        lambda sit, v_rep: repulsion(sit, v_rep)._replace(yaw_rest=0.0),
    )
    robot = mmqp.Robot.mir100_ur10()
    q = robot.home.copy()
    q[3:] = [np.pi / 2, 1.13, 0.0, 0.34, np.pi / 2, -1.56]
    controller = mmqp.Controller(robot, mmqp.Params(), solver="qp")
    beside = q.copy()
    beside[1] += 0.03
    controller.step(beside, 0.0, np.zeros((0, 3)))  # holds the straight arm's tool pose there
    controller.reset()
    q[3 + 2] = 0.15
    commands = []
    for k in range(2000):
        command = controller.step(q, 0.002 * (k + 1), np.zeros((0, 3)))
        commands.append(command.u)
        q = robot.integrate(q, command.u, 0.002)
    return np.array(commands)


def test_a_stretched_arm_comes_to_rest_instead_of_swinging_its_elbow(monkeypatch) -> None:
    """Towards a target beyond the arm's reach the undamped QP swings the elbow through its
    singularity and back at the acceleration limits for ever (measured ±1.56 rad/s); with the
    arm's singularity damping every joint comes to rest (measured 0.014 rad/s)."""
    damped = _stretched_towards_an_unreachable_target(monkeypatch, None)
    assert np.abs(damped[-500:, 2:]).max() < 0.05
    undamped = _stretched_towards_an_unreachable_target(monkeypatch, 0.0)
    assert np.abs(undamped[-500:, 2:]).max() > 1.0  # the swing the damping removes


@pytest.mark.parametrize("speed", [0.0, 0.05, 0.1])
def test_the_yaw_cost_fades_while_the_reference_rests_with_nothing_near(robot, speed) -> None:
    """yaw_rest is 1 for a reference at rest with nothing within YAW_CLEAR_MARGIN, ½ at
    YAW_REST_SPEED; an obstacle nearer, moving across at ``speed`` [m/s], scales it by the
    smooth step of its margin over YAW_CLEAR_MARGIN times the smooth step of its speed over
    YAW_CLEAR_SPEED (at rest: over YAW_CLEAR_LEAST), one inside the tool's influence
    distance also by 1 − a_e, a link repulsion at full gain to 0."""
    from mmqp.control.situation import smooth_step
    from mmqp.control.solvers.qp import (
        YAW_CLEAR_LEAST,
        YAW_CLEAR_MARGIN,
        YAW_CLEAR_SPEED,
        YAW_REST_SPEED,
        repulsion,
    )

    def yaw_rest(sit):
        return repulsion(sit, sit.v_rep).yaw_rest

    controller = mmqp.Controller(robot, solver="qp")
    q = robot.home.copy()
    sit = controller._observe(q, 0.0, np.zeros((0, 3)), None)[1]
    assert yaw_rest(sit) == 1.0
    moving = dataclasses.replace(sit, xdot_d=np.r_[YAW_REST_SPEED, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert yaw_rest(moving) == pytest.approx(0.5, rel=1e-12)
    p_ee = sit.T_ee[:3, 3]
    velocity = [[0.0, speed, 0.0]]
    far = controller._observe(q, 0.0, [p_ee + np.array([0.0, 0.0, 2.0])], velocity)[1]
    assert yaw_rest(far) == 1.0
    # below the tool (above it, the wrist is nearer)
    near = controller._observe(q, 0.0, [p_ee + np.array([0.0, 0.0, -0.125])], velocity)[1]
    r_min, r_m, r = near.ee_radii[0].tolist()
    a_e = gain_end_effector(float(near.ee_distance[0]), Radii(0.0, r_m, r))
    assert 0.0 < a_e < 1.0
    margin = min(
        float(np.min(near.obstacle_distance - near.obstacle_r_min)),
        float(near.ee_distance[0]) - r_min,
    )
    width = max(YAW_CLEAR_MARGIN * smooth_step(speed / YAW_CLEAR_SPEED), YAW_CLEAR_LEAST)
    assert (
        width == {0.0: YAW_CLEAR_LEAST, 0.05: 0.5 * YAW_CLEAR_MARGIN, 0.1: YAW_CLEAR_MARGIN}[speed]
    )
    expected = (1.0 - a_e) * smooth_step(margin / width)
    assert 0.0 < expected < 1.0
    assert yaw_rest(near) == pytest.approx(expected, rel=1e-12)
    prox = near.proximity
    distance = prox.distance.copy()
    distance[0, 0] = prox.r_m[0, 0]  # a link repulsion at 1 (the tool beyond its r)
    linked = dataclasses.replace(
        near, proximity=prox._replace(distance=distance), ee_distance=near.ee_radii[:, 2] + 0.1
    )
    assert yaw_rest(linked) == 0.0


def test_a_base_turned_away_during_an_escape_closes_the_last_centimetres() -> None:
    """overtaking-0000 of the stress suite (seed 0): the base ends turned by ~100°, its arm
    stretched, the tool a few cm short with nothing near; with the yaw cost at full weight
    the tool closed them at a fifth of the task's rate and ended 3.5 cm short (measured)."""
    scene = generate("overtaking", 1, 0)[0]
    result = mmqp.simulate(scene.scenario, solver="qp")
    assert result.metrics["final_position_error"] <= scene.scenario.goal_tolerance
    assert result.metrics["min_margin_to_r_min"] > 0.0


@pytest.mark.parametrize("copy_of", ["deepcopy", "pickle"])
def test_a_copied_controller_commands_what_the_original_does(copy_of):
    """The tick hands out read-only views of buffers it rewrites at every heading; a copy's views
    must show the copy's own buffers (a stale view would keep the heading it was copied at)."""
    import copy
    import pickle

    scenario = mmqp.load_scenario("example3_zones")
    controller = mmqp.Controller.from_scenario(scenario, solver="qp")
    q, dt = initial_configuration(controller.robot, scenario), controller.dt
    controller.step(q, 0.0, *scenario.obstacle_state(0.0))
    twin = (
        copy.deepcopy(controller)
        if copy_of == "deepcopy"
        else pickle.loads(pickle.dumps(controller))
    )
    for k in range(1, 200):  # the base turned by hand, ±0.5 rad: every heading's buffers
        q = q.copy()
        q[2] = 0.5 * np.sin(k / 20.0)
        state = (q, k * dt, *scenario.obstacle_state(k * dt))
        np.testing.assert_array_equal(twin.step(*state).u, controller.step(*state).u)


def test_example3_in_qp_mode_resolves_its_redundancy_calmly() -> None:
    """Example 3 at its 2 ms in `qp` mode: the base neither spins nor reverses — heading range
    at most 45° (measured 23°; the paper's hard-switched law turned it 161° before the
    acceleration limits and the yaw cost), v never below zero beyond round-off (no base
    damper asks for a reverse in this run) — its effective path within 3 % of the paper's
    4.728 m, no part inside any obstacle's r_min, no chatter tick, and the target reached."""
    result = mmqp.simulate(mmqp.load_scenario("example3_zones"), solver="qp")
    metrics = result.metrics
    assert metrics["heading_range"] <= 45.0
    assert np.min(result.log["u"][:, 0]) >= -1e-12
    assert metrics["L_effective"] == pytest.approx(4.728, rel=0.03)
    assert metrics["min_margin_to_r_min"] > 0.0
    assert metrics["chatter_ticks"] == 0
    assert result.ok, result.failures
