"""The ``qp_equivalent`` solver: the paper's closed form restated as QPs over mink tasks.

When no limit is active, :func:`mmqp.control.qp_equivalent.solve_equivalent` must return the
closed form's velocity (Eqs. 17–21). The reference is the closed form evaluated in 50-digit
arithmetic (:func:`closed_form_mp`): the float64 closed form of the ``null_space`` variant
(Eq. 19) is itself inaccurate at extreme weights with J undamped, because J_0p·N is
rank-deficient by construction (null(J) is 2-D) and its damped inverse amplifies the rounding
of N = I − J*J by 1/λ_max² = 1e6 (with J damped, ``weighted_dls_null_projector`` forms N
accurately in the weighted frame, for the closed form and the QP alike).

Over whole runs the QP solver reproduces the closed form until the closed form first clips
a component; past that, the QP stays within the limits without bending the tool path.
"""

from __future__ import annotations

import dataclasses

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

import mmqp
from mmqp.control.closed_form import closed_form_velocity, saturate
from mmqp.control.qp_equivalent import (
    QPWorkspace,
    solve_equivalent,
)
from mmqp.control.situation import Reference, Situation, observe
from mmqp.controller import Controller
from mmqp.geometry.gains import safety_radii
from mmqp.geometry.pinv import (
    dls_damping_sq,
    smallest_singular_value,
    weighted_dls_null_projector,
    weighted_dls_pinv,
)
from mmqp.geometry.rotations import pose_to_vector
from mmqp.params import AVOIDANCE_MODES, Params

#: |u_qp − u_ref|∞ ≤ rtol·max(1, |u_ref|∞), per backend.
AGREEMENT_RTOL = {"daqp": 1e-8, "quadprog": 1e-8, "osqp": 1e-6, "proxqp": 1e-6, "clarabel": 1e-6}
BACKENDS = [b for b in AGREEMENT_RTOL if b in mmqp.available_backends()]
EXACT_BACKENDS = [b for b in ("daqp", "quadprog") if b in BACKENDS]
N_STATES = 200  # hypothesis examples per backend
MP_DPS = 50  # digits of the reference
DT = 0.002  # control period [s]
N_ARM = 6
EPSILON = 1e-3  # ε of Eq. (12): below it the DLS damping is on
#: Limits no state reaches: nothing saturates, the QPs' velocity rows are all inactive.
UNLIMITED = Params(v_max=1e6, omega_max=1e6, qdot_max=1e6, wheel_speed_max=1e8)
#: Relative perturbation of the float inputs J, J_0p used to measure the reference's conditioning.
INPUT_ROUNDING = 1e-15
PAPER_SCENARIOS = (
    "example1_equal",
    "example1_base",
    "example1_arm",
    "example2_nullspace",
    "example3_zones",
)
#: Metrics that must match between the solvers, with their atol (SI units).
RUN_METRICS_ATOL = {
    "L_effective": 1e-6,
    "delta_L": 1e-6,
    "ee_speed_max": 1e-6,
    "v_max": 1e-6,
    "omega_max": 1e-6,
    "qdot_max": 1e-6,
    "path_deviation_max": 1e-6,
    "min_distance": 1e-6,
    "min_margin_to_r_min": 1e-6,
    "final_position_error": 1e-6,
    "stop_ticks": 0,
}


# ----------------------------------------------------------------------------- the mp reference
def _mp(array: np.ndarray) -> mpmath.matrix:
    return mpmath.matrix(np.asarray(array, dtype=float).tolist())


def weighted_dls_pinv_mp(
    jac: mpmath.matrix, jac_float: np.ndarray, weights: np.ndarray, params: Params
) -> mpmath.matrix:
    """J_W* = W⁻¹Jᵀ(JW⁻¹Jᵀ + λ²I)⁻¹ in mp; λ² decided from ``jac_float`` as the float code does."""
    lam_sq = dls_damping_sq(smallest_singular_value(jac_float), params.epsilon, params.lambda_max)
    rows, cols = jac.rows, jac.cols
    w_inv_jt = mpmath.matrix(cols, rows)
    for i in range(cols):
        for j in range(rows):
            w_inv_jt[i, j] = jac[j, i] / mpmath.mpf(float(weights[i]))
    gram = jac * w_inv_jt
    for i in range(rows):
        gram[i, i] += mpmath.mpf(lam_sq)
    return w_inv_jt * mpmath.inverse(gram)


def closed_form_terms_mp(sit: Situation, params: Params) -> list[np.ndarray]:
    """The terms of :func:`mmqp.control.closed_form.clik_velocity`, each in 50-digit arithmetic."""
    with mpmath.workdps(MP_DPS):
        w = sit.weights
        J_f = sit.jac_ee
        J = _mp(J_f)
        J_star = weighted_dls_pinv_mp(J, J_f, w, params)
        terms = [J_star * _mp(sit.xdot_d + params.gains * sit.error)]
        if sit.a_e > 0.0:
            J_p_star = weighted_dls_pinv_mp(_mp(J_f[:3]), J_f[:3], w, params)
            terms.append(J_p_star * _mp(sit.a_e * params.v_rep * sit.d_hat_ee))
        if sit.a_h > 0.0:
            x0 = _mp(sit.a_v * params.v_rep * sit.d_hat)
            J_0p = _mp(sit.jac_pr)
            if params.avoidance == "null_space":
                n = J.cols
                N = mpmath.eye(n) - J_star * J
                # λ² from the float J_0p·N, exactly as the float closed form decides it.
                JN_f = sit.jac_pr @ weighted_dls_null_projector(
                    J_f, w, params.epsilon, params.lambda_max
                )
                JN_star = weighted_dls_pinv_mp(J_0p * N, JN_f, w, params)
                target = x0 - J_0p * (J_star * _mp(sit.xdot_d))
                terms.append(JN_star * target * mpmath.mpf(sit.a_h))
            else:
                J_0p_star = weighted_dls_pinv_mp(J_0p, sit.jac_pr, w, params)
                terms.append(J_0p_star * x0 * mpmath.mpf(sit.a_h))
        total = terms[0]
        for term in terms[1:]:
            total += term
        return [np.array([float(x) for x in t]) for t in [total, *terms]]


def closed_form_mp(sit: Situation, params: Params) -> np.ndarray:
    """The closed-form u of zones 2–3 (Eq. 19 or the additive variant), 50 digits, as float."""
    return closed_form_terms_mp(sit, params)[0]


def reference_sensitivity(sit: Situation, params: Params, u_ref: np.ndarray, seed: int) -> float:
    """|Δu_ref|∞ when J and J_0p are perturbed by INPUT_ROUNDING (relative, random).

    Where this exceeds the tolerance, the float inputs do not determine u to that tolerance
    and no float64 solver can be asked to agree with the reference.
    """
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(2):
        noisy = sit.replace(
            jac_ee=sit.jac_ee * (1.0 + INPUT_ROUNDING * rng.normal(size=sit.jac_ee.shape)),
            jac_pr=sit.jac_pr * (1.0 + INPUT_ROUNDING * rng.normal(size=sit.jac_pr.shape)),
        )
        worst = max(worst, float(np.max(np.abs(closed_form_mp(noisy, params) - u_ref))))
    return worst


# ----------------------------------------------------------------------------- states
def stretched_arm(rng: np.random.Generator) -> np.ndarray:
    """Arm straight up with the wrist aligned, up to 2e-4 rad: σ_min(J) ≪ ε (damping on)."""
    n = rng.normal(0.0, 2e-4, 4)
    pan, wrist3 = rng.uniform(-np.pi, np.pi, 2)
    return np.array([pan, -np.pi / 2 + n[0], n[1], -np.pi / 2 + n[2], n[3], wrist3])


def random_state(
    robot: mmqp.Robot,
    seed: int,
    w_mp: float,
    w_a: float,
    avoidance: str,
    singular: bool,
    within_r: bool = False,
) -> tuple[np.ndarray, Situation, Params]:
    """A zone-3 tick with ẋ_d ≠ 0 and an obstacle within [r_min + 5 mm, r + 1 cm] of a link
    (``within_r``: [r_min + 5 mm, r − 5 mm], so that a_v > 0 and a repulsion term is on).

    Random base pose; arm = the start posture + N(0, 0.3) rad, or stretched (near-singular);
    a target ~5 cm (and ~0.02 rad) away, observed half-way through a 2 s motion.
    """
    rng = np.random.default_rng(seed)
    params = dataclasses.replace(UNLIMITED, w_mp=w_mp, w_a=w_a, avoidance=avoidance)
    q = robot.home.copy()
    q[:2] = rng.uniform(-2.0, 2.0, 2)
    q[2] = rng.uniform(-np.pi, np.pi)
    if singular:
        q[3:] = stretched_arm(rng)
        assert smallest_singular_value(robot.ee_jacobian(q)) < EPSILON
    else:
        q[3:] += rng.normal(0.0, 0.3, N_ARM)
    x0 = pose_to_vector(robot.ee_pose(q))
    xt = x0.copy()
    step = rng.normal(size=3)
    xt[:3] += 0.05 * step / np.linalg.norm(step)
    xt[3:] += rng.normal(0.0, 0.02, 3)
    duration = 2.0
    reference = Reference(x0, xt, q[:3].copy(), q[:3].copy(), duration)
    segments = robot.segments(q)
    start, end = segments[rng.integers(len(segments))]
    point = start + rng.uniform(0.1, 0.9) * (end - start)
    axis = (end - start) / np.linalg.norm(end - start)
    normal = rng.normal(size=3)
    normal -= (normal @ axis) * axis
    normal /= np.linalg.norm(normal)
    velocity = rng.normal(size=3)
    velocity *= rng.uniform(0.0, 0.6) / np.linalg.norm(velocity)
    radii = safety_radii(
        float(np.linalg.norm(velocity)), params.r_inf, params.r_sup, params.v_inf, params.v_sup
    )
    distance = rng.uniform(radii.r_min + 0.005, radii.r - 0.005 if within_r else radii.r + 0.01)
    obstacles = (point + distance * normal)[None, :]
    sit = observe(robot, params, reference, q, 0.5 * duration, obstacles, velocity[None, :])
    assert sit.zone == 3 and np.linalg.norm(sit.xdot_d) > 0.0
    return q, sit, params


def joint_limits_inactive(robot: mmqp.Robot, q: np.ndarray, terms: list[np.ndarray]) -> bool:
    """No term, nor any partial sum, reaches mink's ConfigurationLimit (gain 0.95) in one tick."""
    lower, upper = robot.joint_range[:, 0], robot.joint_range[:, 1]
    room = 0.95 * np.minimum(upper - q[3:], q[3:] - lower)
    spent = sum(np.abs(t[2:]) for t in terms[1:]) * DT
    return bool(np.all(spent < 0.5 * room))


def relative_error(u: np.ndarray, u_ref: np.ndarray) -> float:
    return float(np.max(np.abs(u - u_ref)) / max(1.0, float(np.max(np.abs(u_ref)))))


@pytest.fixture
def workspace(robot: mmqp.Robot) -> QPWorkspace:
    """mink objects with the UNLIMITED limits (the weights come with each Situation), built
    for each test (4 ms): no test sees the targets and offsets another one left."""
    return QPWorkspace.build(robot, UNLIMITED)


# ----------------------------------------------------------------------------- property tests
def check_agreement(robot, key: tuple, closed_form_rtol: dict[str, float]) -> None:
    """Every backend's QP vs the mp reference at AGREEMENT_RTOL, and the float closed form vs
    the mp reference at ``closed_form_rtol[avoidance]``, at one state (one mp reference).

    States are dropped (``assume``) only where a joint limit could be active or where the
    float inputs do not determine u_ref to the tightest backend's tolerance: measured, 9 of
    209 (whole domain) and 1 of 201 (moderate weights) of the examples generated.
    """
    q, sit, params = random_state(robot, *key)
    terms = closed_form_terms_mp(sit, params)
    u_ref = terms[0]
    scale = max(1.0, float(np.max(np.abs(u_ref))))
    assume(joint_limits_inactive(robot, q, terms))  # then no limit of the QPs is active
    sensitivity = reference_sensitivity(sit, params, u_ref, key[0])
    # the float inputs determine u_ref to every tolerance asked for below
    assume(sensitivity <= 0.1 * min(AGREEMENT_RTOL[b] for b in BACKENDS) * scale)
    context = (
        f"w_mp = {params.w_mp:.1e}, w_a = {params.w_a:.1e}, {params.avoidance}, σ_min(J) = "
        f"{smallest_singular_value(sit.jac_ee):.1e}, a_e = {sit.a_e:.2f}, a_h = {sit.a_h:.2f}, "
        f"|u| = {np.max(np.abs(u_ref)):.2e}"
    )
    u_float = closed_form_velocity(q, sit, params, N_ARM)
    err_float = float(np.max(np.abs(u_float - u_ref)))
    tol_float = closed_form_rtol[params.avoidance] * scale
    assert err_float <= tol_float, (
        f"|u_closed_form − u_mp|∞ = {err_float:.3e} > {tol_float:.1e} ({context})"
    )
    workspace = QPWorkspace.build(robot, UNLIMITED)
    failures = []
    for backend in BACKENDS:
        tol = AGREEMENT_RTOL[backend] * scale
        u_qp, note = solve_equivalent(workspace, q, sit, params, N_ARM, DT, backend)
        assert u_qp is not None, f"{backend}: {note}"
        err = float(np.max(np.abs(u_qp - u_ref)))
        if err > tol:
            failures.append(f"{backend}: |u_qp − u_mp|∞ = {err:.3e} > {tol:.1e} (note: {note!r})")
    assert not failures, f"{'; '.join(failures)} ({context})"


PROPERTY_SETTINGS = settings(
    max_examples=N_STATES,
    deadline=None,
    derandomize=True,  # the same examples on every run
    database=None,
    phases=[Phase.explicit, Phase.generate],  # a failure reports its first example, unshrunk
    # filter_too_much is not suppressed: a generator whose states are mostly dropped fails.
    suppress_health_check=[HealthCheck.too_slow],
)

#: |u_closed_form − u_mp|∞ ≤ rtol·max(1, |u_mp|∞), weights in [1e-5, 1e5]. Additive: ≈ 3× the
#: measured worst over the 200 examples (4.2e-11). Null space: J undamped at weights of 1e±5
#: makes N = I − J*·J, whose round-off the damped inverse of J_0p·N amplifies by up to
#: 1/λ_max² = 1e6; seen 4.5e-7 in one run of the examples and 1.3e-5 in another (w_mp = 1e5,
#: w_a = 2e-5), and up to 1.6e-4 over the whole domain (docs/theory.md, "Numerics"): the
#: bound is that documented figure, not a measured worst of one run.
CLOSED_FORM_RTOL_WHOLE = {"additive": 1.5e-10, "null_space": 2e-4}
#: The same at weights in [1e-2, 1e5]: measured worst additive 1.4e-10, null-space 5.4e-9
#: (an undamped state). With the former N = I − J*·J at damped states the null-space mode was
#: off by up to 4.4e-8 here (400 states of random_state); weighted_dls_null_projector: 2.7e-10.
CLOSED_FORM_RTOL_MODERATE = {"additive": 5e-10, "null_space": 2e-8}


@PROPERTY_SETTINGS
@given(
    seed=st.integers(0, 2**32 - 1),
    log_w_mp=st.floats(-5.0, 5.0),
    log_w_a=st.floats(-5.0, 5.0),
    avoidance=st.sampled_from(AVOIDANCE_MODES),
    singular=st.booleans(),
)
def test_qp_equivalent_agrees_with_closed_form_over_the_whole_domain(
    robot, seed, log_w_mp, log_w_a, avoidance, singular
):
    """Weights in [1e-5, 1e5] independently, near-singular postures, both variants, at
    AGREEMENT_RTOL (1e-8 daqp/quadprog, 1e-6 the others).

    Regression: with a stretched arm (J damped) and a weight ≲ 1e-3 the null-space term was
    off by up to 2e-5 (every backend alike): N = I − J*·J rounded at ~1e-11 and (J_0p N)*
    amplified that by 1/λ_max² (``geometry.pinv.weighted_dls_null_projector``).
    """
    check_agreement(
        robot,
        (seed, 10.0**log_w_mp, 10.0**log_w_a, avoidance, singular),
        CLOSED_FORM_RTOL_WHOLE,
    )


@PROPERTY_SETTINGS
@given(
    seed=st.integers(0, 2**32 - 1),
    log_w_mp=st.floats(-2.0, 5.0),
    log_w_a=st.floats(-2.0, 5.0),
    avoidance=st.sampled_from(AVOIDANCE_MODES),
    singular=st.booleans(),
)
def test_qp_equivalent_agrees_with_closed_form_at_moderate_weights(
    robot, seed, log_w_mp, log_w_a, avoidance, singular
):
    """The agreement at AGREEMENT_RTOL (1e-8 daqp/quadprog, 1e-6 the others): weights in
    [1e-2, 1e5], near-singular postures (damping on) included."""
    check_agreement(
        robot,
        (seed, 10.0**log_w_mp, 10.0**log_w_a, avoidance, singular),
        CLOSED_FORM_RTOL_MODERATE,
    )


# ----------------------------------------------------------------------------- targeted states
#: (w_mp, w_a) = (1e5, 1e-5): the arm-priority weights of the paper's Example 1, case 3.
NULL_SPACE_FACT_SEEDS = (0, 2, 4, 6, 7, 11, 12, 13)  # states with a_h > 0


def test_damped_null_projector_is_exact_in_the_weighted_frame(robot):
    """N = I − J_W*·J with J damped is accurate as W^{1/2}·N·W^{-1/2} (the frame in which
    (J_0p N)_W* amplifies errors by 1/λ_max²), where the float subtraction is not."""
    new_errors, subtraction_errors = [], []
    for seed, (w_mp, w_a) in enumerate([(1e-5, 1e5), (1e5, 1e-5), (1e-5, 1e2), (1e-4, 1e-5)]):
        _, sit, params = random_state(robot, seed, w_mp, w_a, "null_space", True)
        J, w = sit.jac_ee, sit.weights
        assert dls_damping_sq(smallest_singular_value(J), params.epsilon, params.lambda_max) > 0
        with mpmath.workdps(MP_DPS):
            J_mp = _mp(J)
            N_mp = mpmath.eye(J.shape[1]) - weighted_dls_pinv_mp(J_mp, J, w, params) * J_mp
            N_ref = np.array(N_mp.tolist(), dtype=float)
        frame = np.sqrt(w)[:, None] / np.sqrt(w)[None, :]  # W^{1/2}(·)W^{-1/2}, entrywise
        N = weighted_dls_null_projector(J, w, params.epsilon, params.lambda_max)
        N_sub = np.eye(J.shape[1]) - weighted_dls_pinv(J, w, params.epsilon, params.lambda_max) @ J
        new_errors.append(float(np.max(np.abs((N - N_ref) * frame))))
        subtraction_errors.append(float(np.max(np.abs((N_sub - N_ref) * frame))))
    # Measured: SVD form ≤ 3e-13 (the SVD's normwise backward error on the columns of the
    # heavily weighted joints), subtraction up to 3.0e-11 (base-priority weights 1e-5, 1e5).
    assert max(new_errors) <= 1e-12, new_errors
    assert 10.0 * 1e-12 < max(subtraction_errors) <= 1e-10, subtraction_errors


@pytest.mark.parametrize("backend", EXACT_BACKENDS)
def test_null_space_float_closed_form_is_less_accurate_than_the_qp(robot, workspace, backend):
    """Eq. (19) at extreme weights: float64 closed form vs mp is worse than the QP vs mp."""
    float_errors, qp_errors = [], []
    for seed in NULL_SPACE_FACT_SEEDS:
        q, sit, params = random_state(robot, seed, 1e5, 1e-5, "null_space", False)
        assert sit.a_h > 0.0, f"seed {seed}: the null-space term must be active"
        u_ref = closed_form_mp(sit, params)
        u_float = closed_form_velocity(q, sit, params, N_ARM)
        u_qp, note = solve_equivalent(workspace, q, sit, params, N_ARM, DT, backend)
        assert u_qp is not None, note
        float_errors.append(relative_error(u_float, u_ref))
        qp_errors.append(relative_error(u_qp, u_ref))
    assert max(qp_errors) <= 1e-8, qp_errors
    assert max(float_errors) > 100.0 * max(qp_errors), (float_errors, qp_errors)
    # J is undamped at these postures, where weighted_dls_null_projector is I − J*·J: the
    # closed form's error is real (measured 7.2e-12 to 1.6e-4 over the 8 seeds) and bounded.
    assert 1e-7 < max(float_errors) <= 5e-4, float_errors


#: (w_mp, w_a) -> bound on the float closed form's relative error vs the mp reference, stretched
#: arm (J damped), null-space mode, the states of 10 seeds with a_h > 0; ≈ 3× the measured worst with N from
#: weighted_dls_null_projector (in brackets: the former N = I − J_W*·J).
DAMPED_NULL_SPACE_RTOL = {
    (1e-5, 1e5): 1e-9,  # measured 3.6e-10 (1.0e-4)
    (1e5, 1e-5): 5e-8,  # measured 1.4e-8 (5.8e-5)
    (1e-5, 1e2): 1e-11,  # measured 2.8e-12 (2.8e-6)
    (1e-4, 1e-5): 3e-7,  # measured 9.8e-8 (6.3e-6)
}


@pytest.mark.parametrize("w_mp, w_a", list(DAMPED_NULL_SPACE_RTOL))
def test_damped_null_space_closed_form_matches_the_mp_reference(robot, w_mp, w_a):
    """Eq. (19) with J damped at extreme weights: the float closed form, with N accurate in
    the weighted frame, is within DAMPED_NULL_SPACE_RTOL of the 50-digit closed form."""
    errors = {}
    for seed in range(10):
        q, sit, params = random_state(robot, seed, w_mp, w_a, "null_space", True, within_r=True)
        if sit.a_h == 0.0:
            continue  # the tool within r_m of the obstacle: no null-space term
        u_ref = closed_form_mp(sit, params)
        errors[seed] = relative_error(closed_form_velocity(q, sit, params, N_ARM), u_ref)
    assert len(errors) >= 8, f"only {len(errors)} of 10 states have a_h > 0"
    assert max(errors.values()) <= DAMPED_NULL_SPACE_RTOL[(w_mp, w_a)], errors


@pytest.mark.parametrize("backend", BACKENDS)
def test_qp_equivalent_at_base_priority_weights(robot, workspace, backend):
    """The paper's base-priority weights (w_mp, w_a) = (1e-5, 1e5) of Example 1, case 2.

    Regression: daqp once returned found = True at points violating their equality rows
    (|A·x − b| = 1.5e-4 for |b| ≈ 2.4e-4), accepted unchecked; solutions are now checked
    (``backends.feasible``) and the KKT fallback refined.
    """
    errors = {}
    for seed in range(6):
        q, sit, params = random_state(robot, seed, 1e-5, 1e5, "additive", False)
        terms = closed_form_terms_mp(sit, params)
        assert joint_limits_inactive(robot, q, terms)
        u_qp, note = solve_equivalent(workspace, q, sit, params, N_ARM, DT, backend)
        assert u_qp is not None, note
        errors[seed] = relative_error(u_qp, terms[0])
    worst = max(errors.values())
    assert worst <= AGREEMENT_RTOL[backend], f"{backend}: relative errors {errors}"


def zone1_state(
    robot: mmqp.Robot, seed: int
) -> tuple[np.ndarray, Situation, Params]:  # zone 1 with the rotation-only repulsion active
    """Base-only zone (d_t > 3 m) with a floor obstacle within r of a footprint edge (a_v > 0)."""
    rng = np.random.default_rng(seed)
    params = dataclasses.replace(UNLIMITED, zones=True)
    q = robot.home.copy()
    q[:2] = rng.uniform(-1.0, 1.0, 2)
    q[2] = rng.uniform(-np.pi, np.pi)
    x0 = pose_to_vector(robot.ee_pose(q))
    xt = x0.copy()
    xt[:2] += 4.0 * np.array([np.cos(q[2]), np.sin(q[2])])
    goal = q[:3].copy()
    goal[:2] += xt[:2] - x0[:2]
    reference = Reference(x0, xt, q[:3].copy(), goal, 20.0)
    edges = robot.footprint(q, params.pointed, params.alpha_mp)
    a, b = edges[rng.integers(len(edges))]
    tangent = (b - a) / np.linalg.norm(b - a)
    outward = np.array([tangent[1], -tangent[0]])  # counter-clockwise outline
    point = a + rng.uniform(0.3, 0.7) * (b - a) + rng.uniform(0.102, 0.13) * outward
    obstacles = np.array([[point[0], point[1], 0.1]])
    sit = observe(robot, params, reference, q, rng.uniform(2.0, 8.0), obstacles, np.zeros((1, 3)))
    assert sit.zone == 1 and sit.a_v > 0.0
    return q, sit, params


@pytest.mark.parametrize("backend", BACKENDS)
def test_zone1_qp_equals_the_base_law(robot, workspace, backend):
    """Zone 1 (Eqs. 8–9, arm frozen): the QP's u is the closed form's, ω ≠ 0 (a_v > 0).

    Regression: with a singular Hessian (S·Sᵀ, before the 1e-10 metric of commit 741b622)
    daqp was off by 1e-6..5e-6 here, which made example3_zones drift past 1e-6.
    """
    errors = {}
    for seed in range(8):
        q, sit, params = zone1_state(robot, seed)
        u_ref = closed_form_velocity(q, sit, params, N_ARM)
        u_qp, note = solve_equivalent(workspace, q, sit, params, N_ARM, DT, backend)
        assert u_qp is not None, note
        assert np.all(u_qp[2:] == 0.0)
        errors[seed] = relative_error(u_qp, u_ref)
    assert max(errors.values()) <= AGREEMENT_RTOL[backend], f"{backend}: {errors}"


# ----------------------------------------------------------------------------- an active limit
@pytest.mark.parametrize("backend", EXACT_BACKENDS)
def test_the_sum_of_the_terms_stays_within_the_joint_room(robot, workspace, backend):
    """A joint 20 µrad inside its limit, on the side the command drives it to: the terms are
    solved one after the other, and their sum (not each term) must keep within 0.95 of the
    room. Measured before the joint limit carried the spent displacement: 114 of 262 such
    states overshot, by up to 1.9 times the room. The obstacles lie within r (a_v > 0): all 60
    states have two or more terms (11 of 60 had one only with obstacles out to r + 1 cm)."""
    checked = 0
    for seed in range(60):
        q, sit, params = random_state(
            robot, seed, 1.0, 1.0, AVOIDANCE_MODES[seed % 2], False, within_r=True
        )
        if sit.a_h == 0.0 and sit.a_e == 0.0:
            continue  # one term only: nothing to sum
        u0, _ = solve_equivalent(workspace, q, sit, params, N_ARM, DT, backend)
        assert u0 is not None
        i = int(np.argmax(np.abs(u0[2:])))
        lower, upper = robot.joint_range[i]
        q_near = q.copy()
        q_near[3 + i] = upper - 2e-5 if u0[2 + i] > 0 else lower + 2e-5
        u, note = solve_equivalent(workspace, q_near, sit, params, N_ARM, DT, backend)
        assert u is not None, note
        step = u[2 + i] * DT
        assert (
            0.95 * (lower - q_near[3 + i]) - 1e-12 <= step <= 0.95 * (upper - q_near[3 + i]) + 1e-12
        )
        checked += 1
    assert checked >= 57, f"only {checked} of 60 states have two terms or more"


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("fraction", [0.9, 0.7, 0.5])
def test_active_limit_gives_a_feasible_point_not_the_clipped_vector(robot, backend, fraction):
    """qdot_max below the closed form's largest |q̇_i|: the QP stays within every limit and
    tracks the end-effector target at least as well as np.clip of the closed form."""
    q = robot.home.copy()
    x0 = pose_to_vector(robot.ee_pose(q))
    xt = x0.copy()
    xt[:3] += [0.0, 0.3, 0.3]
    reference = Reference(x0, xt, q[:3].copy(), q[:3].copy(), 1.0)
    free = Params()
    sit = observe(robot, free, reference, q, 0.5, np.zeros((0, 3)), np.zeros((0, 3)))
    u_free = closed_form_velocity(q, sit, free, N_ARM)
    params = dataclasses.replace(free, qdot_max=fraction * float(np.max(np.abs(u_free[2:]))))
    assert params.qdot_max < np.max(np.abs(u_free[2:]))
    u_qp, note = solve_equivalent(
        QPWorkspace.build(robot, params), q, sit, params, N_ARM, DT, backend
    )
    assert u_qp is not None, note
    u_max = np.concatenate([[params.v_max, params.omega_max], np.full(N_ARM, params.qdot_max)])
    assert np.all(np.abs(u_qp) <= u_max + 1e-9), u_qp / u_max
    wheels = robot.wheel_speeds(u_qp[0], u_qp[1])
    assert np.all(np.abs(wheels) <= params.wheel_speed_max + 1e-9)
    clipped, was_clipped = saturate(u_free, params)
    assert was_clipped
    assert np.max(np.abs(u_qp - clipped)) > 1e-3
    target = sit.xdot_d + params.gains * sit.error
    residual_qp = np.linalg.norm(sit.jac_ee @ u_qp - target)
    residual_clip = np.linalg.norm(sit.jac_ee @ clipped - target)
    assert residual_qp <= residual_clip + 1e-9, (residual_qp, residual_clip)


# ----------------------------------------------------------------------------- whole runs
@pytest.fixture(scope="module")
def runs():
    """simulate(name, solver, backend), each run once per module (example 3 takes ~10 s)."""
    cache: dict[tuple[str, str, str], mmqp.Result] = {}

    def run(name: str, solver: str = "closed_form", backend: str = "daqp") -> mmqp.Result:
        key = (name, solver, backend)
        if key not in cache:
            cache[key] = mmqp.simulate(name, solver=solver, backend=backend)
        return cache[key]

    return run


def first_saturated_tick(result: mmqp.Result) -> int:
    """Index of the first tick whose status is not ok (len(log) if none)."""
    bad = np.flatnonzero(result.log["status"] != 0)
    return int(bad[0]) if bad.size else len(result.log["status"])


@pytest.mark.parametrize(
    "name",
    [
        "example1_equal",
        "example1_base",  # once drifted 2.1e-2 from tick 778 (daqp's unchecked solutions)
        "example1_arm",
        "example2_nullspace",
        "example3_zones",
    ],
)
def test_runs_match_the_closed_form_until_it_saturates(runs, name):
    closed = runs(name)
    qp = runs(name, "qp_equivalent", "daqp")
    n = first_saturated_tick(closed)
    assert n > 0.1 * len(closed.log["t"])
    # q[k] is the state before tick k's command: q[:n + 1] saw only unsaturated commands.
    drift = np.max(np.abs(qp.log["q"][: n + 1] - closed.log["q"][: n + 1]), axis=1)
    assert drift.max() <= 1e-6, (
        f"{name}: max |Δq| = {drift.max():.3e} before the first saturated tick {n}; "
        f"|Δq| > 1e-6 from tick {int(np.argmax(drift > 1e-6))}"
    )
    assert np.all(qp.log["status"] == 0)
    for key, atol in RUN_METRICS_ATOL.items():
        assert qp.metrics[key] == pytest.approx(closed.metrics[key], rel=0, abs=atol), key


@pytest.mark.parametrize("backend", BACKENDS)
def test_example1_base_ticks_agree_per_backend(robot, runs, backend):
    """Ticks 765–800 of the closed-form run of Example 1, case 2 (w_mp = 1e-5, w_a = 1e5),
    where the link and end-effector repulsions switch on, solved by every backend.

    Regression: from tick 770 daqp fails the preconditioned QP of the first term and its
    found = True solution of the raw QP was once returned unchecked (8e-4 off at tick 783).
    """
    scenario = mmqp.load_scenario("example1_base")
    closed = runs("example1_base")
    controller = Controller.from_scenario(scenario, robot)
    ws = QPWorkspace.build(robot, scenario.params)
    errors = {}
    for k in range(765, 801):
        q, t = closed.log["q"][k], closed.log["t"][k]
        obstacles, velocities = scenario.obstacle_state(t)
        sit = observe(robot, scenario.params, controller.reference, q, t, obstacles, velocities)
        u_ref = closed_form_mp(sit, scenario.params)
        u_qp, note = solve_equivalent(ws, q, sit, scenario.params, N_ARM, scenario.dt, backend)
        assert u_qp is not None, note
        errors[k] = relative_error(u_qp, u_ref)
    worst = max(errors, key=errors.get)
    assert errors[worst] <= AGREEMENT_RTOL[backend], (
        f"{backend}: tick {worst}: relative error {errors[worst]:.2e}; "
        f"{sum(e > AGREEMENT_RTOL[backend] for e in errors.values())} of {len(errors)} ticks fail"
    )


def test_saturation_line_closed_form_bends_the_qps_keep_the_line(runs):
    closed = runs("saturation_line")
    equivalent = runs("saturation_line", "qp_equivalent", "daqp")
    constrained = runs("saturation_line", "qp", "daqp")
    deviation = closed.metrics["path_deviation_max"]
    final = closed.metrics["final_position_error"]
    assert closed.metrics["saturated_ticks"] > 0
    assert np.any(closed.log["status"] == mmqp.simulation.STATUS_CODES["saturated"])
    assert deviation > 0.1, f"closed form: path deviation {deviation:.4f} m"
    assert final > 0.1, f"closed form: final position error {final:.4f} m"
    for result in (equivalent, constrained):
        deviation = result.metrics["path_deviation_max"]
        final = result.metrics["final_position_error"]
        assert np.all(result.log["status"] == 0), result.solver
        assert deviation < 5e-3, f"{result.solver}: path deviation {deviation:.5f} m"
        assert final < 5e-3, f"{result.solver}: final position error {final:.5f} m"
        params = mmqp.load_scenario("saturation_line").params
        u = result.log["u"]
        assert np.max(np.abs(u[:, 2:])) <= params.qdot_max * (1 + 1e-9)
