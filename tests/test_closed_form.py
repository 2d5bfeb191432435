"""Unit tests of the closed-form law, term by term: Eq. (9) in zone 1, Eqs. (17)–(21) in zones 2–3,
the saturation, the zone schedule of Section 3.3, the critical-pair search and the controller's
input validation and stop rule.

All situations are built with :func:`mmqp.control.situation.observe` on the paper's robot and, where
a single term is isolated, edited with :meth:`~mmqp.control.situation.Situation.replace`.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mmqp
from mmqp.control.closed_form import (
    LEVER_MIN,
    clik_undamped,
    clik_velocity,
    clip_to_limits,
    closed_form_velocity,
    rotation_lever,
    saturate,
    zone1_velocity,
)
from mmqp.control.situation import (
    Reference,
    Situation,
    footprint_sees,
    nearest_obstacle,
    observe,
    zone_of,
    zone_weights,
)
from mmqp.controller import Controller
from mmqp.geometry.pinv import (
    least_singular_sq_above,
    weighted_dls_null_projector,
    weighted_dls_pinv,
)
from mmqp.geometry.rotations import pose_to_vector
from mmqp.params import Params

ALPHA = np.radians(40.0)  # α_mp of the paper [rad]
LOW_Z = 0.1  # height of a floor obstacle, below h = 0.667 m [m]


# ----------------------------------------------------------------------------- helpers
@pytest.fixture(scope="module")
def q_home(robot: mmqp.Robot) -> np.ndarray:
    """The paper's start posture with the base at the origin facing +x."""
    q = robot.home.copy()
    q[:3] = 0.0
    return q


def hold_reference(robot: mmqp.Robot, q: np.ndarray, duration: float = 5.0) -> Reference:
    """Target = start (Examples 1 and 2)."""
    x0 = pose_to_vector(robot.ee_pose(q))
    return Reference(x0, x0.copy(), q[:3].copy(), q[:3].copy(), duration)


def far_reference(robot: mmqp.Robot, q: np.ndarray) -> Reference:
    """Target 10 m ahead of the end effector (d_t > 3 m: zone 1 when zones are on)."""
    x0 = pose_to_vector(robot.ee_pose(q))
    target = x0.copy()
    target[0] += 10.0
    goal = q[:3].copy()
    goal[0] += 10.0
    return Reference(x0, target, q[:3].copy(), goal, 30.0)


def situation(
    robot: mmqp.Robot,
    params: Params,
    reference: Reference,
    q: np.ndarray,
    obstacles: list[list[float]] | np.ndarray,
    t: float = 1.0,
) -> Situation:
    points = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    return observe(robot, params, reference, q, t, points, np.zeros_like(points))


def base_to_world(q: np.ndarray, p_base: np.ndarray) -> np.ndarray:
    """Planar point from the base frame of q[:3] to the world."""
    c, s = np.cos(q[2]), np.sin(q[2])
    return q[:2] + np.array([[c, -s], [s, c]]) @ p_base


def left_edge(robot: mmqp.Robot) -> tuple[np.ndarray, np.ndarray]:
    """Tip and front-left corner of the pointed footprint (Fig. 2b), base frame."""
    outline = robot.base.outline(pointed=True, alpha_mp=ALPHA)
    return outline[2], outline[3]


def obstacle_off_left_edge(robot: mmqp.Robot, gap: float, fraction: float = 0.5) -> np.ndarray:
    """Base-frame (x, y) at ``gap`` [m] outside the left pointed edge, ``fraction`` from the tip."""
    tip, corner = left_edge(robot)
    outward = np.array([np.cos(ALPHA), np.sin(ALPHA)])
    return tip + fraction * (corner - tip) + gap * outward


def omega_repulsion(q: np.ndarray, sit: Situation, params: Params, n_arm: int) -> float:
    """ω of Eq. (9) minus the Kanayama ω of Eq. (8) at the same tick."""
    u = zone1_velocity(q, sit, params, n_arm)
    u_track = zone1_velocity(q, sit.replace(a_v=0.0), params, n_arm)
    assert u[0] == pytest.approx(u_track[0], abs=1e-12)  # rotation only: v untouched
    return float(u[1] - u_track[1])


# ----------------------------------------------------------------------------- Eq. (9)
# The brief's example obstacle (0.75, 0.25, 0.1) lies 0.208 m from the left pointed edge, outside
# r = 4/3·r_min = 0.133 m, so a_v = 0 there; the tests put it 0.115 m off the edge (r_min < d < r).
GAP = 0.115


@pytest.mark.parametrize("side, sign", [("left", -1.0), ("right", +1.0)])
def test_eq9_rotation_turns_away_from_obstacle(robot, q_home, side, sign):
    params = Params(zones=True)
    xy = obstacle_off_left_edge(robot, GAP)
    if side == "right":
        xy = xy * np.array([1.0, -1.0])
    sit = situation(robot, params, far_reference(robot, q_home), q_home, [[*xy, LOW_Z]])
    assert sit.zone == 1
    assert sit.on_base
    assert sit.distance == pytest.approx(GAP, abs=1e-9)
    assert 0.0 < sit.a_v < 1.0
    # d̂ is the inward edge normal: −(cos α, sin α) on the left edge, −(cos α, −sin α) on the right.
    inward = -np.array([np.cos(ALPHA), np.sin(ALPHA) if side == "left" else -np.sin(ALPHA)])
    np.testing.assert_allclose(sit.d_hat[:2], inward, atol=1e-9)
    omega_rep = omega_repulsion(q_home, sit, params, robot.n_arm)
    # Ahead-left: clockwise (ω < 0) turns the pointed front away; mirrored: counter-clockwise.
    assert np.sign(omega_rep) == sign
    p_x, p_y = sit.p_r[0], sit.p_r[1]
    if side == "left":
        lever = p_y * np.cos(ALPHA) - p_x * np.sin(ALPHA)  # Eq. (9) as printed
    else:
        lever = p_y * np.cos(ALPHA) + p_x * np.sin(ALPHA)  # its mirror image
    expected = sit.a_v * params.v_rep / lever
    assert omega_rep == pytest.approx(expected, rel=1e-9, abs=1e-12)
    u = zone1_velocity(q_home, sit, params, robot.n_arm)
    assert np.all(u[2:] == 0.0)  # the arm is frozen in zone 1


def test_eq9_sign_is_frame_invariant(robot, q_home):
    """The same base-frame obstacle gives the same ω_rep for any base pose."""
    params = Params(zones=True)
    xy_base = obstacle_off_left_edge(robot, GAP)
    sit = situation(robot, params, far_reference(robot, q_home), q_home, [[*xy_base, LOW_Z]])
    reference_value = omega_repulsion(q_home, sit, params, robot.n_arm)
    q = q_home.copy()
    q[:3] = [1.3, -0.7, 2.2]
    xy_world = base_to_world(q, xy_base)
    sit_moved = situation(robot, params, far_reference(robot, q), q, [[*xy_world, LOW_Z]])
    assert sit_moved.zone == 1
    assert omega_repulsion(q, sit_moved, params, robot.n_arm) == pytest.approx(
        reference_value, rel=1e-9, abs=1e-12
    )


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.37, 0.5, 0.8, 1.0])
def test_rotation_lever_equals_printed_denominator_on_left_edge(robot, fraction):
    tip, corner = left_edge(robot)
    p = tip + fraction * (corner - tip)
    d_hat = -np.array([np.cos(ALPHA), np.sin(ALPHA)])  # inward normal of the left edge
    printed = p[1] * np.cos(ALPHA) - p[0] * np.sin(ALPHA)
    # Eq. (10) (α_mp > atan(D/L)) keeps the whole edge on one side: lever < 0, guard inactive.
    assert printed <= -LEVER_MIN
    assert rotation_lever(p, d_hat) == pytest.approx(printed, abs=1e-12)


@pytest.mark.parametrize(
    "p, d_hat, expected",
    [
        ((0.01, 0.0), (0.0, 1.0), LEVER_MIN),
        ((-0.01, 0.0), (0.0, 1.0), -LEVER_MIN),
        ((0.0, 0.0), (0.0, 1.0), LEVER_MIN),  # + at exactly 0
        ((0.0, 1e-17), (1.0, 0.0), -LEVER_MIN),  # sign kept for tiny negative levers
        ((LEVER_MIN, 0.0), (0.0, 1.0), LEVER_MIN),
        ((0.2, 0.0), (0.0, 1.0), 0.2),  # unchanged above the guard
        ((0.0, 0.3), (1.0, 0.0), -0.3),
    ],
)
def test_rotation_lever_guard(p, d_hat, expected):
    assert rotation_lever(np.array(p), np.array(d_hat)) == pytest.approx(expected, abs=1e-15)


def test_zone1_omega_finite_at_zero_lever(robot, q_home):
    """P_r at the base centre makes the lever 0: ω_rep = a_v·v_rep/LEVER_MIN, finite."""
    params = Params(zones=True)
    sit = situation(robot, params, far_reference(robot, q_home), q_home, [[0.9, 0.0, LOW_Z]])
    sit = sit.replace(
        a_v=1.0, p_r=np.array([q_home[0], q_home[1], LOW_Z]), d_hat=np.array([1.0, 0.0, 0.0])
    )
    omega_rep = omega_repulsion(q_home, sit, params, robot.n_arm)
    assert np.isfinite(omega_rep)
    assert omega_rep == pytest.approx(params.v_rep / LEVER_MIN, rel=1e-12)
    u, clipped = saturate(zone1_velocity(q_home, sit, params, robot.n_arm), params)
    assert clipped
    assert abs(u[1]) <= params.omega_max


def test_closed_form_velocity_dispatches_on_zone(robot, q_home):
    params = Params(zones=True)
    sit = situation(robot, params, far_reference(robot, q_home), q_home, [])
    np.testing.assert_array_equal(
        closed_form_velocity(q_home, sit, params, robot.n_arm),
        zone1_velocity(q_home, sit, params, robot.n_arm),
    )
    sit3 = sit.replace(zone=3)
    np.testing.assert_array_equal(
        closed_form_velocity(q_home, sit3, params, robot.n_arm), clik_velocity(sit3, params)
    )


# ----------------------------------------------------------------------------- saturation
def test_saturate_clips_per_component_and_reports():
    params = Params()
    u = np.array([1.0, -3.0, 0.1, 2.0, -2.0, 0.0, -0.3, 1.6])
    clipped, flag = saturate(u, params)
    expected = np.array([0.5, -np.pi / 2, 0.1, np.pi / 2, -np.pi / 2, 0.0, -0.3, np.pi / 2])
    np.testing.assert_allclose(clipped, expected, atol=1e-15)
    assert flag
    np.testing.assert_array_equal(u[[2, 5, 6]], clipped[[2, 5, 6]])  # untouched, not scaled


def test_params_u_max_is_table2_limits_per_component():
    params = Params(v_max=0.4, omega_max=1.2, qdot_max=0.9)
    np.testing.assert_array_equal(params.u_max(3), [0.4, 1.2, 0.9, 0.9, 0.9])
    assert params.u_max(0).shape == (2,)


def test_saturate_inside_limits_is_identity():
    params = Params()
    u = np.array([0.5, -np.pi / 2, 0.1, np.pi / 2, 0.0, 0.0, 0.0, -1.0])  # limits included
    clipped, flag = saturate(u, params)
    np.testing.assert_array_equal(clipped, u)
    assert not flag
    assert clipped is not u  # a new array: the caller may write its input


def test_saturate_reports_a_nan_as_clipped():
    clipped, flag = saturate(np.array([np.nan, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), Params())
    assert flag and np.isnan(clipped[0])


def test_clip_to_limits_is_np_clip_to_the_bit():
    """clip_to_limits (the solver's saturation, one compiled call) gives np.clip's floats,
    into a buffer or in place, whether they differ from u (NaN: yes) and whether u is
    finite, on random u with entries on, inside and beyond the limits, ±0, ±inf and NaN."""
    rng = np.random.default_rng(7)
    limits = Params().u_max(6)
    for _ in range(500):
        u = rng.normal(scale=2.0, size=8)
        picks = rng.integers(0, 8, size=3)
        u[picks] = rng.choice([np.nan, np.inf, -np.inf, 0.0, -0.0, 0.5, -0.5], size=3)
        clipped = np.empty(8)
        changed, finite = clip_to_limits(u, limits, clipped)
        expected = np.clip(u, -limits, limits)
        np.testing.assert_array_equal(clipped.view(np.int64), expected.view(np.int64))
        assert changed == bool(np.any(expected != u))
        assert finite == bool(np.all(np.isfinite(u)))
        in_place = u.copy()  # out = u, as the solver clips
        assert clip_to_limits(in_place, limits, in_place) == (changed, finite)
        np.testing.assert_array_equal(in_place.view(np.int64), expected.view(np.int64))


# ----------------------------------------------------------------------------- CLIK, Eqs. (17)–(21)
@pytest.fixture(scope="module")
def free_situation(robot, q_home) -> Situation:
    """Zone 3, no obstacle: a_v = a_e = a_h = 0."""
    sit = situation(robot, Params(), hold_reference(robot, q_home), q_home, [])
    assert (sit.a_v, sit.a_e, sit.a_h) == (0.0, 0.0, 0.0)
    return sit


def weights(w_mp: float, w_a: float, n_arm: int = 6) -> np.ndarray:
    return np.array([w_mp, w_mp] + [w_a] * n_arm)


def random_task(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return 0.1 * rng.normal(size=6), 0.01 * rng.normal(size=6)


@pytest.mark.parametrize("w_mp, w_a", [(1.0, 1.0), (1e5, 1e-5), (1e-5, 1e5)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clik_tracks_task_exactly_without_obstacle(free_situation, w_mp, w_a, seed):
    """J·u = ẋ_d + K·e whatever W (the SVD form of Eq. (20) keeps 1e-9 at weights of 1e±5)."""
    params = Params()
    xdot_d, error = random_task(seed)
    sit = free_situation.replace(weights=weights(w_mp, w_a), xdot_d=xdot_d, error=error)
    u = clik_velocity(sit, params)
    np.testing.assert_allclose(sit.jac_ee @ u, xdot_d + params.gains * error, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_arm_priority_keeps_base_still(free_situation, seed):
    """w_mp = 1e5, w_a = 1e-5 (Table 6): |v|, |ω| below 1e-6 of the arm's speeds."""
    params = Params()
    xdot_d, error = random_task(seed)
    sit = free_situation.replace(weights=weights(1e5, 1e-5), xdot_d=xdot_d, error=error)
    u = clik_velocity(sit, params)
    assert np.abs(u[:2]).max() < 1e-6 * np.abs(u[2:]).max()


def test_base_priority_moves_base_for_base_achievable_twist(free_situation):
    """w_mp = 1e-5, w_a = 1e5: a twist the base can make is made by the base alone."""
    params = Params()
    u_base = np.array([0.1, 0.05])
    twist = free_situation.jac_ee[:, :2] @ u_base
    sit = free_situation.replace(weights=weights(1e-5, 1e5), xdot_d=twist, error=np.zeros(6))
    u = clik_velocity(sit, params)
    np.testing.assert_allclose(u[:2], u_base, rtol=0, atol=1e-6)
    assert np.abs(u[2:]).max() < 1e-5 * np.abs(u_base).max()
    # Arm priority makes the same twist with the arm alone.
    sit_arm = sit.replace(weights=weights(1e5, 1e-5))
    u_arm = clik_velocity(sit_arm, params)
    assert np.abs(u_arm[:2]).max() < 1e-6 * np.abs(u_arm[2:]).max()


def test_end_effector_term_moves_tool_along_d_ee(free_situation):
    """Eq. (19), J_p*·a_e·v_rep·d̂_ee: the tool's linear velocity is exactly a_e·v_rep·d̂_ee."""
    params = Params()
    d_ee = np.array([0.0, 0.6, 0.8])
    sit = free_situation.replace(xdot_d=np.zeros(6), error=np.zeros(6), a_e=0.7, d_hat_ee=d_ee)
    u = clik_velocity(sit, params)
    np.testing.assert_allclose(sit.jac_ee[:3] @ u, 0.7 * params.v_rep * d_ee, rtol=0, atol=1e-9)


@pytest.fixture(scope="module")
def link_situation(robot, q_home) -> Situation:
    """An obstacle 0.12 m from the upper arm, far from the tool: a_v, a_h > 0, a_e = 0."""
    mid = robot.segments(q_home)[2].mean(axis=0)
    params = Params(avoidance="null_space")
    sit = situation(
        robot, params, hold_reference(robot, q_home), q_home, [mid + np.array([0.12, 0.0, 0.0])]
    )
    assert not sit.on_base
    assert sit.a_v > 0.0
    assert sit.a_h > 0.0
    assert sit.a_e == 0.0
    assert np.abs(sit.jac_pr).max() > 0.1
    return sit


# Bounds ≈ 3× the measured relative residuals |J·u − (ẋ_d + K·e)|∞ / |ẋ_d + K·e|∞ of the
# null-space mode, with N from geometry.pinv.weighted_dls_null_projector: 1.64e-10 (equal),
# 1.89e-4 (base priority), 1.73e-4 (arm priority). J is undamped at this posture, where the
# projector is I − J_W*·J as before (the same figures with the former subtraction; the bounds
# were 1e-8, 1e-3, 1e-3): round-off of N at weights of 1e±5, amplified by the damped inverse
# of the rank-deficient J_0p·N (its spurious third singular value is not ≪ λ_max).
NULL_SPACE_RTOL = {(1.0, 1.0): 5e-10, (1e-5, 1e5): 5e-4, (1e5, 1e-5): 5e-4}


@pytest.mark.parametrize("w_mp, w_a", list(NULL_SPACE_RTOL))
def test_null_space_term_keeps_end_effector_velocity(link_situation, w_mp, w_a):
    params = Params(avoidance="null_space")
    xdot_d, error = random_task(7)
    sit = link_situation.replace(
        weights=weights(w_mp, w_a), xdot_d=xdot_d, error=error, a_v=1.0, a_h=1.0
    )
    u = clik_velocity(sit, params)
    u_task = clik_velocity(sit.replace(a_h=0.0), params)
    assert np.abs(u - u_task).max() > 0.1  # the homogeneous term is active ...
    task = xdot_d + params.gains * error
    residual = np.abs(sit.jac_ee @ u - task).max()  # ... and invisible at the end effector
    assert residual <= NULL_SPACE_RTOL[(w_mp, w_a)] * np.abs(task).max()


def test_additive_term_moves_end_effector(link_situation):
    """Contrast: the additive variant does not project, so the tool feels the repulsion."""
    params = Params(avoidance="additive")
    sit = link_situation.replace(xdot_d=np.zeros(6), error=np.zeros(6), a_v=1.0)
    u = clik_velocity(sit, params)
    expected = sit.a_h * params.v_rep * sit.d_hat  # a_h·(J_0p)*·a_v·v_rep·d̂_0 with a_v = 1
    np.testing.assert_allclose(sit.jac_pr @ u, expected, rtol=0, atol=1e-6)
    assert np.linalg.norm(sit.jac_ee @ u) > 0.1


def clik_by_separate_inverses(sit: Situation, params: Params) -> np.ndarray:
    """clik_velocity term by term, each inverse its own weighted_dls_pinv (the reference for
    the bits)."""
    eps, lam = params.epsilon, params.lambda_max
    w, J = sit.weights, sit.jac_ee
    J_star = weighted_dls_pinv(J, w, eps, lam)
    u = J_star @ (sit.xdot_d + params.gains * sit.error)
    if sit.a_e > 0.0:
        u += weighted_dls_pinv(J[:3], w, eps, lam) @ sit.ee_repulsion
    if sit.a_h > 0.0:
        x0, J_0p = sit.repulsion, sit.jac_pr
        if params.avoidance == "null_space":
            JN = J_0p @ weighted_dls_null_projector(J, w, eps, lam, pinv=J_star)
            u += a_h_term(sit, weighted_dls_pinv(JN, w, eps, lam)) @ (
                x0 - J_0p @ J_star @ sit.xdot_d
            )
        else:
            u += a_h_term(sit, weighted_dls_pinv(J_0p, w, eps, lam)) @ x0
    return u


def a_h_term(sit: Situation, pinv: np.ndarray) -> np.ndarray:
    return sit.a_h * pinv


def test_clik_undamped_is_the_separate_inverses_to_rounding():
    """clik_undamped writes the additive law's u of each inverse computed on its own
    (weighted_dls_pinv) and numpy's products and sums, to a dot product's rounding (the same
    bits on this install), and writes it wherever every
    inverse the tick needs is undamped beyond doubt (λ² = 0 by damping_sq's Cholesky
    precheck); the others (σ_min near or below ε) and inputs of the wrong size are left to
    the caller."""
    rng = np.random.default_rng(11)
    params = Params()
    eps, lam = params.epsilon, params.lambda_max
    written = left = same_bits = 0
    for trial in range(800):
        J = rng.normal(size=(6, 8))
        if trial % 4 == 0:  # near a singularity: σ_min around ε
            J[5] = J[4] + rng.choice([1e-5, 1e-4, 1e-3, 1e-2]) * rng.normal(size=8)
        w = rng.choice([1.0, 1e-5, 1e5, 0.3], size=8)
        J_0p = rng.normal(size=(3, 8))
        if trial % 8 == 1:  # J_0p near a singularity
            J_0p[2] = J_0p[1] + 1e-5 * rng.normal(size=8)
        xdot_d, error = rng.normal(size=6), rng.normal(size=6)
        d_hat_ee, d_hat = rng.normal(size=3), rng.normal(size=3)
        v_rep, a_v = rng.uniform(0.0, 2.0), rng.uniform(0.0, 1.0)
        a_e, a_h = rng.choice([0.0, rng.uniform()]), rng.choice([0.0, rng.uniform()])
        u = np.empty(8)
        formed = clik_undamped(
            J, w, eps * eps, xdot_d, params.gains, error, v_rep, a_e, d_hat_ee, a_h, a_v, d_hat,
            J_0p if a_h > 0.0 else J, u,  # (not read if a_h = 0: clik_velocity passes J)
        )  # fmt: skip
        needed = [J] + [J[:3]] * bool(a_e > 0.0) + [J_0p] * bool(a_h > 0.0)
        if not formed:
            left += 1
            assert not all(least_singular_sq_above(jac, eps * eps) for jac in needed)
            continue
        written += 1
        assert all(least_singular_sq_above(jac, eps * eps) for jac in needed)
        terms = [(weighted_dls_pinv(J, w, eps, lam), xdot_d + params.gains * error)]
        if a_e > 0.0:
            terms.append((weighted_dls_pinv(J[:3], w, eps, lam), (a_e * v_rep) * d_hat_ee))
        if a_h > 0.0:
            terms.append((a_h * weighted_dls_pinv(J_0p, w, eps, lam), (a_v * v_rep) * d_hat))
        expected = sum(P @ x for P, x in terms)
        # The bits here; a dot product's rounding bound γ·|P||x| (to 1e-13) elsewhere, where
        # numba's np.dot (scipy's BLAS) and numpy's may round differently.
        bound = 1e-13 * sum(np.abs(P) @ np.abs(x) for P, x in terms)
        assert np.all(np.abs(u - expected) <= bound), (u - expected, bound)
        same_bits += u.tobytes() == expected.tobytes()
    assert written > 500 and left > 100
    print(f"clik_undamped: {same_bits} of {written} the same bits")  # (all of them here)
    for wrong in (np.empty(7), np.empty(9)):  # inputs of the wrong size are not written
        assert not clik_undamped(
            J, w, eps * eps, xdot_d, params.gains, error, 1.0, 0.5, d_hat_ee, 0.5, 1.0, d_hat,
            J_0p, wrong,
        )  # fmt: skip
    assert not clik_undamped(
        J, w, eps * eps, xdot_d[:5], params.gains, error, 1.0, 0.5, d_hat_ee, 0.5, 1.0, d_hat,
        J_0p, u,
    )  # fmt: skip
    assert not clik_undamped(
        J, w, eps * eps, xdot_d, params.gains, error, 1.0, 0.5, d_hat_ee, 0.5, 1.0, d_hat,
        J_0p[:, :7], u,
    )  # fmt: skip


@pytest.mark.parametrize("avoidance", ["additive", "null_space"])
@pytest.mark.parametrize("seed", range(6))
def test_clik_velocity_is_the_separate_inverses_to_rounding(link_situation, avoidance, seed):
    """clik_velocity (one compiled call where undamped) gives the bits of the law with
    each inverse computed on its own, with and without a_e and a_h, at random weights and
    tasks, undamped and near a singularity (J damped)."""
    rng = np.random.default_rng(seed)
    params = Params(avoidance=avoidance)
    for a_e, a_h in [(0.0, 0.0), (0.6, 0.0), (0.0, 0.8), (0.3, 0.5)]:
        for scale in (1.0, 1e-4):  # 1e-4: J's last row nearly its fifth (damped)
            J = link_situation.jac_ee.copy()
            J[5] = J[4] + scale * rng.normal(size=J.shape[1])
            sit = link_situation.replace(
                weights=rng.choice([1.0, 1e-5, 1e5, 0.3], size=8),
                xdot_d=rng.normal(size=6),
                error=0.01 * rng.normal(size=6),
                jac_ee=J,
                a_v=1.0,
                a_e=a_e,
                a_h=a_h,
            )
            got, expected = clik_velocity(sit, params), clik_by_separate_inverses(sit, params)
            # the bits on this install (numba's np.dot is scipy's BLAS, numpy's its own: they
            # may round differently elsewhere), the law to 1e-12 everywhere
            scale = float(np.abs(expected).max())
            np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12 * scale)


# ----------------------------------------------------------------------------- zones
@pytest.mark.parametrize(
    "planar, expected",
    [
        (10.0, 1),
        (3.0 + 1e-9, 1),
        (3.0, 2),  # d_t ≤ 3 m is zone 2
        (2.0, 2),
        (1.5 + 1e-9, 2),
        (1.5, 3),  # d_t ≤ 1.5 m is zone 3
        (0.0, 3),
    ],
)
def test_zone_of_thresholds(planar, expected):
    assert zone_of(planar, Params(zones=True)) == expected


def test_zone_of_without_zones_is_always_3():
    params = Params(zones=False)
    assert [zone_of(d, params) for d in (0.0, 2.0, 10.0)] == [3, 3, 3]


def test_zone_of_custom_thresholds():
    params = Params(zones=True, zone1_distance=2.0, zone2_distance=0.5)
    assert [zone_of(d, params) for d in (2.5, 2.0, 0.6, 0.5)] == [1, 2, 2, 3]


@pytest.mark.parametrize(
    "zone, expected",
    [
        (1, [2.0, 2.0] + [3.0] * 6),
        (2, [1e-3, 1e-3] + [1e3] * 6),
        (3, [2.0, 2.0] + [3.0] * 6),
    ],
)
def test_zone_weights(zone, expected):
    params = Params(zones=True, w_mp=2.0, w_a=3.0)
    np.testing.assert_array_equal(zone_weights(zone, 6, params), expected)


def test_zone_weights_custom_zone2_and_n_arm():
    params = Params(zones=True, zone2_w_mp=0.5, zone2_w_a=4.0)
    np.testing.assert_array_equal(zone_weights(2, 7, params), [0.5, 0.5] + [4.0] * 7)


@pytest.mark.parametrize("zone", [2, 3])
def test_footprint_sees_obstacles_below_the_platform(zone):
    obstacles = np.array([[0, 0, 0.1], [0, 0, 0.667], [0, 0, 0.7], [0, 0, 0.5]])
    sees = footprint_sees(obstacles, 0.667, zone)
    np.testing.assert_array_equal(sees, [True, False, False, True])


@pytest.mark.parametrize("zone", [2, 3])
def test_footprint_sees_a_sphere_by_its_lowest_point(zone):
    """A sphere centred 0.1 m above the deck reaches below it with a radius of 0.15 m, not
    with 0.05 m (the paper's law took the centre's height)."""
    centres = np.array([[0, 0, 0.767], [0, 0, 0.767]])
    sees = footprint_sees(centres, 0.667, zone, np.array([0.15, 0.05]))
    np.testing.assert_array_equal(sees, [True, False])


def test_footprint_sees_everything_in_zone_1_and_nothing_without_obstacles():
    np.testing.assert_array_equal(footprint_sees(np.array([[0, 0, 5.0]]), 0.667, 1), [True])
    sees = footprint_sees(np.zeros((0, 3)), 0.667, 3)
    assert sees is not None and sees.size == 0


# ----------------------------------------------------------------------------- critical pair
def brute_point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = 0.0 if not ab.any() else min(max(float(np.dot(p - a, ab) / np.dot(ab, ab)), 0.0), 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


def brute_inside(p: np.ndarray, vertices: np.ndarray) -> bool:
    """Ray casting (even–odd rule), independent of the library's half-plane test."""
    inside = False
    n = len(vertices)
    for i in range(n):
        (x1, y1), (x2, y2) = vertices[i], vertices[(i + 1) % n]
        if (y1 > p[1]) != (y2 > p[1]):
            x_cross = x1 + (p[1] - y1) * (x2 - x1) / (y2 - y1)
            if p[0] < x_cross:
                inside = not inside
    return inside


def brute_distance(robot: mmqp.Robot, q: np.ndarray, obstacles: np.ndarray, zone: int) -> float:
    params = Params()
    best = np.inf
    for p in obstacles:
        for a, b in robot.segments(q):
            best = min(best, brute_point_segment(p, a, b))
        if zone == 1 or p[2] < robot.base.height:
            edges = robot.footprint(q, params.pointed, params.alpha_mp)
            if brute_inside(p[:2], edges[:, 0, :]):
                best = 0.0
            for a, b in edges:
                best = min(best, brute_point_segment(p[:2], a, b))
    return best


def random_configuration(robot: mmqp.Robot, rng: np.random.Generator) -> np.ndarray:
    q = robot.home.copy()
    q[:3] = [rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi)]
    q[3:] += rng.uniform(-0.5, 0.5, size=robot.n_arm)
    return q


def random_obstacles(q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    n = int(rng.integers(1, 6))
    centre = np.array([q[0], q[1], 0.0])
    return centre + rng.uniform([-1.2, -1.2, 0.0], [1.2, 1.2, 1.6], size=(n, 3))


@pytest.mark.parametrize("zone", [1, 3])
@pytest.mark.parametrize("seed", range(20))
def test_nearest_obstacle_matches_brute_force(robot, seed, zone):
    rng = np.random.default_rng(seed)
    params = Params()
    q = random_configuration(robot, rng)
    obstacles = random_obstacles(q, rng)
    d, p_r, p_o, on_base, index, _ = nearest_obstacle(robot, q, obstacles, zone, params)
    assert d == pytest.approx(brute_distance(robot, q, obstacles, zone), abs=1e-12)
    np.testing.assert_array_equal(p_o, obstacles[index])
    if on_base:
        assert p_r[2] == pytest.approx(p_o[2], abs=1e-15)  # P_r at the obstacle's height
        assert zone == 1 or p_o[2] < robot.base.height
    if d > 0.0:
        assert np.linalg.norm(p_r - p_o) == pytest.approx(d, abs=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_critical_pair_is_nearest_obstacles_pair(robot, seed):
    """The critical pair's P_r, footprint flag and body (from the compiled pass) are those of
    nearest_obstacle on its own distances, and its end-effector pair the row of the least
    ee_distance, bit for bit."""
    rng = np.random.default_rng(300 + seed)
    params = Params()
    q = random_configuration(robot, rng)
    obstacles = random_obstacles(q, rng)
    sit = situation(robot, params, far_reference(robot, q), q, obstacles)
    critical = sit.critical
    d, p_r, _, on_base, _, body_id = nearest_obstacle(
        robot, q, obstacles, sit.zone, params, sit.distances
    )
    assert (critical.distance, critical.on_base, critical.body_id) == (d, on_base, body_id)
    np.testing.assert_array_equal(critical.p_r, p_r)
    k = int(np.argmin(sit.ee_distance))
    assert critical.distance_ee == sit.ee_distance[k]
    np.testing.assert_array_equal(critical.d_hat_ee, sit.ee_normal[k])


@pytest.mark.parametrize("seed", range(10))
def test_observe_distance_and_directions(robot, seed):
    rng = np.random.default_rng(100 + seed)
    params = Params()
    q = random_configuration(robot, rng)
    obstacles = random_obstacles(q, rng)
    sit = situation(robot, params, hold_reference(robot, q), q, obstacles)
    assert sit.zone == 3
    assert sit.distance == pytest.approx(brute_distance(robot, q, obstacles, 3), abs=1e-12)
    _, _, p_o, _, _, _ = nearest_obstacle(robot, q, obstacles, 3, params)
    if sit.distance > 1e-9:
        # d̂ points from the obstacle to P_r
        np.testing.assert_allclose(sit.d_hat, (sit.p_r - p_o) / sit.distance, atol=1e-9)
    assert np.linalg.norm(sit.d_hat) == pytest.approx(1.0, abs=1e-12)
    ee = robot.ee_pose(q)[:3, 3]
    gaps = np.linalg.norm(ee - obstacles, axis=1)
    assert sit.distance_ee == pytest.approx(gaps.min(), abs=1e-12)
    np.testing.assert_allclose(
        sit.d_hat_ee, (ee - obstacles[np.argmin(gaps)]) / gaps.min(), atol=1e-12
    )


def test_segment_distance_against_dense_sampling(robot, q_home):
    """An implementation-free check: sample every segment densely."""
    rng = np.random.default_rng(5)
    obstacles = rng.uniform([-1, -1, 0.7], [1, 1, 1.6], size=(4, 3))
    samples = np.concatenate(
        [a + np.linspace(0, 1, 20001)[:, None] * (b - a) for a, b in robot.segments(q_home)]
    )
    expected = np.linalg.norm(obstacles[:, None, :] - samples[None], axis=-1).min()
    params = Params()
    d = nearest_obstacle(robot, q_home, obstacles, 3, params)[0]
    assert d == pytest.approx(expected, abs=1e-4)  # sampling step ≤ 0.62 m / 20000


@pytest.mark.parametrize(
    "zone, height, expect_on_base",
    [(3, 0.70, False), (2, 0.70, False), (1, 0.70, True), (3, 0.60, True)],
)
def test_high_obstacles_ignored_by_footprint_outside_zone1(
    robot, q_home, zone, height, expect_on_base
):
    params = Params()
    gap = 0.11  # beside the left side of the footprint (y = D/2 = 0.29 m)
    obstacle = np.array([[0.0, 0.29 + gap, height]])
    d, p_r, _, on_base, _, _ = nearest_obstacle(robot, q_home, obstacle, zone, params)
    assert on_base == expect_on_base
    if expect_on_base:
        assert d == pytest.approx(gap, abs=1e-12)
        np.testing.assert_allclose(p_r, [0.0, 0.29, height], atol=1e-12)
    else:
        arm = min(brute_point_segment(obstacle[0], a, b) for a, b in robot.segments(q_home))
        assert d == pytest.approx(arm, abs=1e-12)
        assert d > gap + 0.1


def test_observe_high_obstacle_zone1_vs_zone3(robot, q_home):
    obstacle = [[0.0, 0.40, 0.70]]
    zone1 = situation(robot, Params(zones=True), far_reference(robot, q_home), q_home, obstacle)
    zone3 = situation(robot, Params(zones=True), hold_reference(robot, q_home), q_home, obstacle)
    assert (zone1.zone, zone3.zone) == (1, 3)
    assert zone1.on_base and not zone3.on_base
    assert zone1.distance == pytest.approx(0.11, abs=1e-12)
    assert zone3.distance > 0.2


# ----------------------------------------------------------------------------- controller boundary
@pytest.fixture
def controller(robot) -> Controller:
    return Controller(robot)


def test_step_rejects_wrong_q_shape(controller, q_home):
    with pytest.raises(mmqp.InvalidInputError, match=r"q must have shape \(9,\), got \(8,\)"):
        controller.step(q_home[:8], 0.0, [])


def test_step_rejects_nan_q(controller, q_home):
    q = q_home.copy()
    q[4] = np.nan
    with pytest.raises(mmqp.InvalidInputError, match=r"q must be finite"):
        controller.step(q, 0.0, [])


def test_step_rejects_nan_time(controller, q_home):
    with pytest.raises(mmqp.InvalidInputError, match=r"t must be a finite number"):
        controller.step(q_home, float("nan"), [])


def test_step_rejects_planar_obstacles(controller, q_home):
    with pytest.raises(
        mmqp.InvalidInputError, match=r"obstacles_xyz must have shape \(n, 3\), got \(2, 2\)"
    ):
        controller.step(q_home, 0.0, np.zeros((2, 2)))


def test_step_rejects_nan_obstacles(controller, q_home):
    with pytest.raises(mmqp.InvalidInputError, match=r"obstacles_xyz must be finite"):
        controller.step(q_home, 0.0, [[1.0, np.nan, 1.0]])


def test_step_rejects_velocity_shape_mismatch(controller, q_home):
    with pytest.raises(
        mmqp.InvalidInputError,
        match=r"obstacles_velocity must have the shape of obstacles_xyz \(2, 3\), got \(1, 3\)",
    ):
        controller.step(q_home, 0.0, np.ones((2, 3)), np.zeros((1, 3)))


def test_input_errors_are_value_errors(controller, q_home):
    with pytest.raises(ValueError, match=r"q must have shape"):
        controller.step(np.zeros(3), 0.0, [])


def test_unknown_solver_lists_alternatives(robot):
    with pytest.raises(
        mmqp.UnknownNameError, match=r"solver 'simplex' does not exist.*\['closed_form'"
    ) as info:
        Controller(robot, solver="simplex")
    assert isinstance(info.value, KeyError)


def test_no_obstacle_holds_still(controller, q_home):
    cmd = controller.step(q_home, 0.0, [])
    assert cmd.status == "ok"
    np.testing.assert_allclose(cmd.u, 0.0, atol=1e-9)


@pytest.mark.parametrize("where", ["upper_arm", "tool", "footprint"])
def test_stop_rule_below_r_min(robot, q_home, where):
    segments = robot.segments(q_home)
    if where == "upper_arm":
        obstacle = segments[2].mean(axis=0) + np.array([0.05, 0.0, 0.0])
    elif where == "tool":
        obstacle = segments[-1][1] + np.array([0.0, 0.0, -0.05])
    else:
        obstacle = np.array([0.0, -0.29 - 0.05, LOW_Z])
    cmd = Controller(robot).step(q_home, 0.0, [obstacle], [[0.0, 0.0, 0.0]])
    assert cmd.info["situation"].distance < cmd.info["situation"].radii.r_min
    assert cmd.status == "stop"
    np.testing.assert_array_equal(cmd.u, np.zeros(robot.nu))
    np.testing.assert_array_equal(cmd.wheel_speeds, [0.0, 0.0])
    assert (cmd.v, cmd.omega) == (0.0, 0.0)


@settings(max_examples=60, deadline=None)
@given(
    segment=st.integers(0, 7),
    fraction=st.floats(0.0, 1.0),
    offset=st.tuples(*[st.floats(-0.3, 0.3)] * 3),
    velocity=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
    t=st.floats(0.0, 5.0),
    arm_shift=st.floats(-0.4, 0.4),
)
def test_command_is_finite_and_within_limits(
    robot, q_home, segment, fraction, offset, velocity, t, arm_shift
):
    q = q_home.copy()
    q[4] += arm_shift
    a, b = robot.segments(q)[segment]
    obstacle = a + fraction * (b - a) + np.array(offset)
    params = Params()
    controller = Controller(robot, params, hold_reference(robot, q_home))
    cmd = controller.step(q, t, [obstacle], [velocity])
    limits = np.array([params.v_max, params.omega_max] + [params.qdot_max] * robot.n_arm)
    assert np.all(np.isfinite(cmd.u))
    assert np.all(np.isfinite(cmd.wheel_speeds))
    assert np.all(np.abs(cmd.u) <= limits)
    sit = cmd.info["situation"]
    assert cmd.status in ("ok", "saturated", "stop")
    if sit.distance < sit.radii.r_min:
        assert cmd.status == "stop"
    if cmd.status == "stop":
        np.testing.assert_array_equal(cmd.u, 0.0)


def test_eq7_base_repulsion_gives_the_repulsive_velocity_at_p_r(robot):
    """Eq. (7): u_rep = J₀⁻¹ẋ₀ makes the footprint point P_r move at a_v·v_rep·d̂ (Eq. 6)."""
    from mmqp.control.closed_form import base_point_jacobian, base_repulsion
    from mmqp.control.situation import Reference, observe
    from mmqp.geometry.rotations import pose_to_vector

    q = robot.home.copy()
    q[2] = 0.3
    params = mmqp.Params(zones=True, base_avoidance="translation_rotation")
    x0 = pose_to_vector(robot.ee_pose(q))
    target = x0.copy()
    target[0] += 5.0  # far: zone 1
    reference = Reference(x0, target, q[:3], q[:3] + np.array([4.5, 0.0, 0.0]), 30.0)
    c, s = np.cos(0.3), np.sin(0.3)
    p_world = np.array([[c, -s], [s, c]]) @ np.array([0.1, 0.29 + 0.115])  # beside the left edge
    obstacles = np.array([[p_world[0], p_world[1], 0.1]])
    sit = observe(robot, params, reference, q, 1.0, obstacles, np.zeros((1, 3)))
    assert sit.zone == 1 and sit.on_base and sit.a_v > 0.0
    u_rep = base_repulsion(q, sit, params)
    p_base = np.array([[c, s], [-s, c]]) @ (sit.p_r[:2] - q[:2])
    np.testing.assert_allclose(
        base_point_jacobian(q[2], p_base) @ u_rep,
        sit.a_v * params.v_rep * sit.d_hat[:2],
        atol=1e-9,
    )
    with pytest.raises(mmqp.InvalidInputError, match="base_avoidance must be one of"):
        mmqp.Params(base_avoidance="sideways")


# ----------------------------------------------------------------------------- the lazy critical pair
@pytest.mark.parametrize("radius", [None, 0.1])
def test_critical_pair_is_that_of_its_own_tick_whenever_it_is_read(robot, q_home, radius):
    """The critical pair, computed on first access, is the tick's own even when it is read
    after the robot's kinematics have moved on to another q (as a log written later would)."""
    params = Params()
    q = q_home.copy()
    points = np.array([[0.9, 0.3, 0.4], [0.2, -0.7, 0.1]])
    speeds = np.array([[-0.3, 0.0, 0.0], [0.0, 0.2, 0.0]])
    radii = None if radius is None else np.full(2, radius)
    ref = hold_reference(robot, q)
    eager = observe(robot, params, ref, q, 0.0, points, speeds, radius=radii)
    first = eager.critical, eager.jac_pr.copy()  # read at once, at the tick's kinematics
    lazy = observe(robot, params, ref, q, 0.0, points, speeds, radius=radii)
    moved = q.copy()
    moved[:4] += [0.4, -0.2, 0.7, 0.5]
    robot.update(moved)  # the robot moves on before anything reads the critical pair
    q[:] = moved  # and the caller reuses its q buffer
    late = lazy.critical, lazy.jac_pr
    for a, b in zip(first[0], late[0], strict=True):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        elif a is not None and not isinstance(a, float | int | bool):
            for x, y in zip(a, b, strict=True):
                np.testing.assert_array_equal(x, y)
        else:
            assert a == b
    np.testing.assert_array_equal(first[1], late[1])
    assert lazy.distance < 1.0 and lazy.a_v >= 0.0  # a real pair, not the no-obstacle default


@pytest.mark.parametrize("zones", [False, True])
@pytest.mark.parametrize("radius", [None, 0.1])
def test_eager_critical_pair_is_the_lazy_one_bit_for_bit(robot, q_home, zones, radius):
    """The critical pair observe computes in the pairs' compiled call (``critical=True``, the
    closed forms' ticks: :func:`~mmqp.control.proximity._proximity_critical`) is the one
    :func:`critical_pair` computes on first access, and the pairs are those of the call
    without it, to the bit, on random states and obstacles, in zone 1 (the footprint sees every obstacle) and
    the others."""
    rng = np.random.default_rng(7)
    params = Params(zones=zones)
    for _ in range(40):
        q = q_home.copy()
        q[:3] += rng.uniform(-0.5, 0.5, 3)
        q[3:] += rng.uniform(-0.3, 0.3, robot.n_arm)
        n = int(rng.integers(1, 5))
        points = q[:3] * [1.0, 1.0, 0.0] + rng.uniform([-1.5, -1.5, 0.0], [1.5, 1.5, 1.5], (n, 3))
        speeds = rng.uniform(-0.5, 0.5, (n, 3))
        radii = None if radius is None else rng.uniform(0.0, radius, n)
        ref = far_reference(robot, q) if zones else hold_reference(robot, q)
        args = (robot, params, ref, q, 0.5, points, speeds, rng.uniform(-0.2, 0.2, robot.nu))
        eager = observe(*args, radius=radii, critical=True)
        lazy = observe(*args, radius=radii)
        assert eager._critical is not None and lazy._critical is None
        for a, b in zip(eager.critical, lazy.critical, strict=True):
            assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
        for a, b in zip(eager.proximity, lazy.proximity, strict=True):  # one call or two
            assert a.tobytes() == b.tobytes()
        assert eager.ee_distance.tobytes() == lazy.ee_distance.tobytes()
        assert eager.zone == lazy.zone == (1 if zones else 3)


def test_situation_replace_sets_fields_and_critical_names(robot, q_home):
    """``Situation.replace`` changes fields and the critical pair's names alike, leaves the
    original untouched, and names an unknown field."""
    params = Params()
    sit = observe(
        robot, params, hold_reference(robot, q_home), q_home, 0.0,
        np.array([[0.9, 0.3, 0.4]]), np.zeros((1, 3)),
    )  # fmt: skip
    variant = sit.replace(zone=1, a_e=0.7, d_hat_ee=np.array([0.0, 0.6, 0.8]))
    assert (variant.zone, variant.a_e) == (1, 0.7)
    np.testing.assert_array_equal(variant.d_hat_ee, [0.0, 0.6, 0.8])
    assert variant.distance == sit.distance  # the rest of the pair is the original's
    assert sit.a_e != 0.7 and sit.zone != 1
    with pytest.raises(TypeError, match="a_q"):
        sit.replace(a_q=1.0)


@pytest.mark.parametrize("zones", [False, True])
@pytest.mark.parametrize("radius", [None, 0.1])
def test_eager_critical_pair_reuses_the_segments_on_ties(robot, q_home, zones, radius):
    """:func:`~mmqp.control.proximity._proximity_critical` takes the segments' distances of
    the pairs it has just written; on ties (an obstacle repeated, obstacles inside the
    footprint, on an arm site) it picks the pair :func:`critical_pair` recomputes, to the bit."""
    rng = np.random.default_rng(11)
    params = Params(zones=zones)
    for _ in range(40):
        q = q_home.copy()
        q[:3] += rng.uniform(-0.5, 0.5, 3)
        q[3:] += rng.uniform(-0.3, 0.3, robot.n_arm)
        robot.update(q)
        n = int(rng.integers(1, 4))
        points = q[:3] * [1.0, 1.0, 0.0] + rng.uniform([-1.0, -1.0, 0.0], [1.0, 1.0, 1.5], (n, 3))
        under = q[:3] * [1.0, 1.0, 0.0] + rng.uniform([-0.1, -0.1, 0.0], [0.1, 0.1, 0.05], (2, 3))
        site = robot.data.site_xpos[rng.integers(len(robot.data.site_xpos))]
        extra = np.vstack([points[:1], under, site])
        points = np.vstack([points, extra[rng.random(4) < 0.5]])  # some ties, or none
        points = points[rng.permutation(len(points))]
        speeds = rng.uniform(-0.5, 0.5, (len(points), 3))
        radii = None if radius is None else rng.choice([0.0, radius], len(points))
        ref = far_reference(robot, q) if zones else hold_reference(robot, q)
        args = (robot, params, ref, q, 0.5, points, speeds, rng.uniform(-0.2, 0.2, robot.nu))
        eager = observe(*args, radius=radii, critical=True)
        lazy = observe(*args, radius=radii)
        for a, b in zip(eager.critical, lazy.critical, strict=True):
            assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
