"""Tests of the pure-numpy geometry of mmqp.geometry: rotations, distances, trajectories, gains."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mmqp.errors import InvalidInputError
from mmqp.geometry import (
    Radii,
    base_map,
    base_reference,
    dls_damping_sq,
    dls_pinv,
    ee_reference,
    gain_end_effector,
    gain_homogeneous,
    gain_repulsion,
    integrate_base,
    kanayama,
    matrix_to_zyz,
    nearest_to_point,
    orientation_error,
    part_distances,
    point_in_polygon,
    point_polygon_distances,
    point_segment_distances,
    polygon_edges,
    pose_to_vector,
    quintic,
    safety_radii,
    vector_to_pose,
    weighted_dls_pinv,
    wheel_matrix,
    zyz_rate_matrix,
    zyz_to_matrix,
)
from mmqp.geometry.unicycle import base_step

finite = {"allow_nan": False, "allow_infinity": False}
angle = st.floats(-np.pi, np.pi, **finite)


def _wrap(a):
    return np.angle(np.exp(1j * np.asarray(a)))


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _vee(W: np.ndarray) -> np.ndarray:
    S = 0.5 * (W - W.T)
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def _rotvec(phi: np.ndarray) -> np.ndarray:
    """Rodrigues' formula."""
    theta = float(np.linalg.norm(phi))
    if theta == 0.0:
        return np.eye(3)
    K = _skew(phi / theta)
    return np.eye(3) + np.sin(theta) * K + (1.0 - np.cos(theta)) * K @ K


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    return Q if np.linalg.det(Q) > 0 else -Q


# --------------------------------------------------------------------------- rotations
@settings(max_examples=300, deadline=None)
@given(alpha=angle, beta=st.floats(0.0, np.pi, **finite), gamma=angle)
def test_zyz_round_trip_matrix(alpha, beta, gamma):
    R = zyz_to_matrix([alpha, beta, gamma])
    angles = matrix_to_zyz(R)
    assert 0.0 <= angles[1] <= np.pi
    # Within 1e-9 of a singularity the angles are only defined up to α ± γ (error O(β)).
    np.testing.assert_allclose(zyz_to_matrix(angles), R, rtol=0, atol=1e-8)


@settings(max_examples=300, deadline=None)
@given(alpha=angle, beta=st.floats(0.01, np.pi - 0.01, **finite), gamma=angle)
def test_zyz_round_trip_angles_away_from_singularities(alpha, beta, gamma):
    angles = matrix_to_zyz(zyz_to_matrix([alpha, beta, gamma]))
    np.testing.assert_allclose(_wrap(angles - [alpha, beta, gamma]), 0.0, rtol=0, atol=1e-9)


def test_zyz_round_trip_random_rotations():
    rng = np.random.default_rng(0)
    for _ in range(100):
        R = _random_rotation(rng)
        np.testing.assert_allclose(zyz_to_matrix(matrix_to_zyz(R)), R, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("alpha", "gamma"), [(0.3, 0.5), (-2.0, 2.9), (np.pi, np.pi), (0.0, 0.0)])
def test_zyz_singularity_beta_zero(alpha, gamma):
    """β = 0: R = Rz(α + γ); γ is reported as 0."""
    R = zyz_to_matrix([alpha, 0.0, gamma])
    angles = matrix_to_zyz(R)
    np.testing.assert_allclose(_wrap(angles - [alpha + gamma, 0.0, 0.0]), 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(zyz_to_matrix(angles), R, rtol=0, atol=1e-12)


@pytest.mark.parametrize(("alpha", "gamma"), [(0.3, 0.5), (-2.0, 2.9), (np.pi, 0.0), (0.0, -1.0)])
def test_zyz_singularity_beta_pi(alpha, gamma):
    """β = π: R = Rz(α − γ)·Ry(π); γ is reported as 0."""
    R = zyz_to_matrix([alpha, np.pi, gamma])
    angles = matrix_to_zyz(R)
    np.testing.assert_allclose(_wrap(angles - [alpha - gamma, np.pi, 0.0]), 0.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(zyz_to_matrix(angles), R, rtol=0, atol=1e-12)


def test_zyz_home_orientation():
    """The paper's start orientation ZYZ (π, π, 0) is diag(1, −1, −1)."""
    R = zyz_to_matrix([np.pi, np.pi, 0.0])
    np.testing.assert_allclose(R, np.diag([1.0, -1.0, -1.0]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(zyz_to_matrix(matrix_to_zyz(R)), R, rtol=0, atol=1e-15)


def test_pose_vector_round_trip():
    x = np.array([0.5, -0.2, 1.1, 0.4, 1.2, -2.0])
    T = vector_to_pose(x)
    np.testing.assert_allclose(T[3], [0, 0, 0, 1], rtol=0, atol=0)
    np.testing.assert_allclose(pose_to_vector(T), x, rtol=0, atol=1e-12)


def test_orientation_error_zero_for_equal_rotations():
    rng = np.random.default_rng(1)
    for _ in range(20):
        R = _random_rotation(rng)
        np.testing.assert_allclose(orientation_error(R, R), 0.0, rtol=0, atol=1e-15)


@pytest.mark.parametrize("magnitude", [1e-6, 1e-4, 0.3, 1.5, 3.0])
def test_orientation_error_is_sin_angle_times_axis(magnitude):
    """Eq. (18): for R_d = Rot(n, φ)·R, e_r = sin φ · n (≈ the rotation vector when small)."""
    rng = np.random.default_rng(2)
    for _ in range(10):
        R = _random_rotation(rng)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        Rd = _rotvec(magnitude * axis) @ R
        error = orientation_error(R, Rd)
        np.testing.assert_allclose(error, np.sin(magnitude) * axis, rtol=0, atol=1e-14)
        if magnitude <= 1e-4:
            np.testing.assert_allclose(error, magnitude * axis, rtol=0, atol=magnitude**3 + 1e-15)


@settings(max_examples=100, deadline=None)
@given(
    angles=arrays(np.float64, 3, elements=st.floats(-3.0, 3.0, **finite)),
    rates=arrays(np.float64, 3, elements=st.floats(-2.0, 2.0, **finite)),
)
def test_zyz_rate_matrix_matches_finite_differences(angles, rates):
    h = 1e-6
    R = zyz_to_matrix(angles)
    W = (zyz_to_matrix(angles + h * rates) - zyz_to_matrix(angles - h * rates)) @ R.T / (2 * h)
    np.testing.assert_allclose(zyz_rate_matrix(angles) @ rates, _vee(W), rtol=0, atol=1e-8)


# --------------------------------------------------------------------------- distances
def _brute_force_distance(point: np.ndarray, segment: np.ndarray, n: int = 20001) -> float:
    s = np.linspace(0.0, 1.0, n)[:, None]
    samples = segment[0] + s * (segment[1] - segment[0])
    return float(np.min(np.linalg.norm(samples - point, axis=1)))


@pytest.mark.parametrize("dim", [2, 3])
def test_point_segment_distances_vs_brute_force(dim):
    rng = np.random.default_rng(dim)
    points = rng.uniform(-2, 2, (6, dim))
    segments = rng.uniform(-1, 1, (5, 2, dim))
    result = point_segment_distances(points, segments)
    assert result.distance.shape == (6, 5)
    assert result.fraction.shape == (6, 5)
    assert result.closest.shape == (6, 5, dim)
    for i, point in enumerate(points):
        for j, segment in enumerate(segments):
            assert result.distance[i, j] == pytest.approx(
                _brute_force_distance(point, segment), abs=1e-4
            )
    assert np.all((result.fraction >= 0.0) & (result.fraction <= 1.0))
    expected_closest = segments[None, :, 0] + result.fraction[..., None] * (
        segments[None, :, 1] - segments[None, :, 0]
    )
    np.testing.assert_allclose(result.closest, expected_closest, rtol=0, atol=1e-14)
    np.testing.assert_allclose(
        np.linalg.norm(result.closest - points[:, None], axis=-1),
        result.distance,
        rtol=0,
        atol=1e-14,
    )


SEGMENT_X = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]])


@pytest.mark.parametrize(
    ("point", "fraction", "distance"),
    [
        ((-1.0, 1.0, 0.0), 0.0, np.sqrt(2.0)),  # Eq. (16): cos α < 0, the proximal end
        ((0.0, 1.0, 0.0), 0.0, 1.0),  # on the boundary of Eqs. (15)/(16)
        ((0.3, 2.0, 0.0), 0.3, 2.0),  # Eq. (15): the orthogonal foot
        ((0.75, 0.0, -0.5), 0.75, 0.5),
        ((1.0, 0.0, 3.0), 1.0, 3.0),  # on the boundary of Eqs. (14)/(15)
        ((2.5, 0.0, 1.0), 1.0, np.hypot(1.5, 1.0)),  # Eq. (14): cos β < 0, the distal end
        ((0.4, 0.0, 0.0), 0.4, 0.0),  # on the segment
    ],
)
def test_point_segment_cases_of_eqs_14_to_16(point, fraction, distance):
    result = point_segment_distances(np.array([point]), SEGMENT_X)
    assert result.fraction[0, 0] == pytest.approx(fraction, abs=1e-15)
    assert result.distance[0, 0] == pytest.approx(distance, abs=1e-15)
    np.testing.assert_allclose(result.closest[0, 0], [fraction, 0.0, 0.0], rtol=0, atol=1e-15)


def test_point_segment_zero_length_segment_is_a_point():
    segments = np.array([[[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]], [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]])
    points = np.array([[2.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    result = point_segment_distances(points, segments)
    assert np.all(np.isfinite(result.distance)) and np.all(np.isfinite(result.closest))
    np.testing.assert_allclose(result.distance[:, 0], [1.0, 0.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(result.fraction[:, 0], 0.0, rtol=0, atol=0)
    np.testing.assert_allclose(result.closest[:, 0], [[1, 1, 1], [1, 1, 1]], rtol=0, atol=0)
    np.testing.assert_allclose(
        result.distance[:, 1], [np.sqrt(5.0), np.sqrt(2.0)], rtol=0, atol=1e-15
    )


def test_point_segment_no_obstacles():
    result = point_segment_distances(np.zeros((0, 3)), SEGMENT_X)
    assert result.distance.shape == (0, 1)


def test_polygon_edges_and_point_in_polygon():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])  # CCW
    edges = polygon_edges(square)
    assert edges.shape == (4, 2, 2)
    np.testing.assert_allclose(edges[-1], [[0.0, 1.0], [0.0, 0.0]], rtol=0, atol=0)
    inside = point_in_polygon(np.array([[0.5, 0.5], [1.5, 0.5], [0.0, 0.5], [-0.1, -0.1]]), square)
    np.testing.assert_array_equal(inside, [True, False, True, False])


@settings(max_examples=100, deadline=None)
@given(
    points=arrays(np.float64, (6, 2), elements=st.floats(-2.0, 2.0)),
    angle=st.floats(-np.pi, np.pi),
    alpha=st.floats(np.radians(34.0), np.radians(80.0)),
)
def test_point_polygon_distances_is_the_two_separate_tests(points, angle, alpha):
    """The fused pass equals point_segment_distances + point_in_polygon on a base footprint."""
    from mmqp.geometry.footprint import BaseGeometry

    c, s = np.cos(angle), np.sin(angle)
    vertices = BaseGeometry().outline(True, alpha) @ np.array([[c, s], [-s, c]])
    edges = polygon_edges(vertices)
    fused, inside = point_polygon_distances(points, edges)
    separate = point_segment_distances(points, edges)
    for a, b in zip(fused, separate, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(inside, point_in_polygon(points, vertices))


@settings(max_examples=100, deadline=None)
@given(
    points=arrays(np.float64, (5, 3), elements=st.floats(-2.0, 2.0)),
    segments=arrays(np.float64, (4, 2, 3), elements=st.floats(-1.0, 1.0)),
    pose=arrays(np.float64, 3, elements=st.floats(-1.0, 1.0)),
    sees=arrays(np.bool_, 5),
)
def test_part_distances_is_the_segment_and_polygon_passes(points, segments, pose, sees):
    """The compiled pass equals the numpy passes on the segments and the placed footprint."""
    from mmqp.geometry.footprint import BaseGeometry

    outline = polygon_edges(BaseGeometry().outline())
    c, s = np.cos(pose[2]), np.sin(pose[2])
    edges = outline @ np.array([[c, s], [-s, c]]) + pose[:2]
    fused = part_distances(points, segments, outline, pose, sees)
    arm = point_segment_distances(points, segments)
    planar, inside = point_polygon_distances(points[:, :2], edges)
    np.testing.assert_allclose(fused.distance[:, :4], arm.distance, rtol=0, atol=1e-15)
    np.testing.assert_allclose(fused.closest[:, :4], arm.closest, rtol=0, atol=1e-15)
    expected = np.where(sees[:, None], planar.distance, np.inf)
    np.testing.assert_allclose(fused.distance[:, 4:], expected, rtol=0, atol=1e-14)
    np.testing.assert_allclose(fused.closest[:, 4:, :2], planar.closest, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(fused.closest[:, 4:, 2], np.repeat(points[:, 2:], 5, axis=1))
    np.testing.assert_array_equal(fused.inside, inside & sees)
    assert fused.n_segments == 4
    # nearest: the first minimum, the footprint at distance 0 from a point inside it
    effective = fused.distance.copy()
    effective[fused.inside, 4:] = 0.0
    assert fused.nearest == int(np.argmin(effective))
    assert fused.nearest_distance == effective.min()
    everything = part_distances(points, segments, outline, pose)  # the footprint sees all
    np.testing.assert_array_equal(everything.inside, inside)
    assert np.all(np.isfinite(everything.distance))


def test_part_distances_without_points_or_footprint():
    segments = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]])
    none = part_distances(np.zeros((0, 3)), segments, np.zeros((0, 2, 2)), [0, 0, 0])
    assert none.distance.shape == (0, 1) and none.nearest == -1
    assert none.nearest_distance == np.inf
    arm_only = part_distances(np.array([[0.5, 2.0, 0.0]]), segments, np.zeros((0, 2, 2)), [0, 0, 0])
    assert arm_only.distance.shape == (1, 1) and arm_only.distance[0, 0] == 2.0
    assert not arm_only.inside[0] and arm_only.nearest == 0


@pytest.mark.parametrize(
    ("points", "segments", "outline", "pose", "sees", "match"),
    [
        (np.zeros((2, 2)), np.zeros((1, 2, 3)), np.zeros((0, 2, 2)), [0, 0, 0], None, "points"),
        (np.zeros((2, 3)), np.zeros((1, 3)), np.zeros((0, 2, 2)), [0, 0, 0], None, "segments"),
        (np.zeros((2, 3)), np.zeros((1, 2, 3)), np.zeros((4, 2)), [0, 0, 0], None, "outline"),
        (np.zeros((2, 3)), np.zeros((1, 2, 3)), np.zeros((0, 2, 2)), [0, 0, 0], [True], "sees"),
    ],
)
def test_part_distances_rejects_bad_shapes(points, segments, outline, pose, sees, match):
    with pytest.raises(ValueError, match=match):
        part_distances(points, segments, outline, pose, sees)


def test_nearest_to_point_distance_direction_and_coincidence():
    obstacles = np.array([[3.0, 0.0, 0.0], [0.0, 0.0, -2.0], [0.0, 2.0, 0.0]])
    d, direction = nearest_to_point(np.zeros(3), obstacles)
    assert d == 2.0  # the first of the two at 2 m
    np.testing.assert_array_equal(direction, [0.0, 0.0, 1.0])
    d, direction = nearest_to_point(np.array([0.0, 1.5, 0.0]), obstacles)
    assert d == 0.5
    np.testing.assert_allclose(direction, [0.0, -1.0, 0.0], rtol=0, atol=0)
    d, direction = nearest_to_point(np.array([3.0, 0.0, 0.0]), obstacles)  # on an obstacle
    assert d == 0.0
    np.testing.assert_array_equal(direction, [0.0, 0.0, 1.0])


# --------------------------------------------------------------------------- trajectories
@pytest.mark.parametrize("duration", [0.5, 4.0])
def test_quintic_boundary_values(duration):
    assert quintic(0.0, duration) == pytest.approx((0.0, 0.0), abs=1e-15)
    assert quintic(duration, duration) == pytest.approx((1.0, 0.0), abs=1e-15)
    assert quintic(0.5 * duration, duration)[0] == pytest.approx(0.5, abs=1e-15)
    assert quintic(-1.0, duration) == pytest.approx((0.0, 0.0), abs=1e-15)  # clipped
    assert quintic(duration + 1.0, duration) == pytest.approx((1.0, 0.0), abs=1e-15)
    # zero acceleration at both ends: ṡ(h)/h = 30·h/T³ → 0.
    h = 1e-6 * duration
    assert quintic(h, duration)[1] / h == pytest.approx(0.0, abs=1e-3)
    assert quintic(duration - h, duration)[1] / h == pytest.approx(0.0, abs=1e-3)


@pytest.mark.parametrize("fraction", [0.05, 0.3, 0.5, 0.77, 0.95])
def test_quintic_velocity_matches_finite_differences(fraction):
    duration, h = 3.0, 1e-6
    t = fraction * duration
    fd = (quintic(t + h, duration)[0] - quintic(t - h, duration)[0]) / (2 * h)
    assert quintic(t, duration)[1] == pytest.approx(fd, abs=1e-8)


POSE_I = np.array([0.0, 0.0, 0.3])
POSE_F = np.array([3.0, 2.0, 1.2])
BASE_T, BASE_K = 5.0, 4.0


def test_base_reference_starts_and_ends_at_the_poses():
    start = base_reference(POSE_I, POSE_F, BASE_K, 0.0, BASE_T)
    end = base_reference(POSE_I, POSE_F, BASE_K, BASE_T, BASE_T)
    np.testing.assert_allclose(start.pose[:2], POSE_I[:2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(end.pose[:2], POSE_F[:2], rtol=0, atol=1e-12)
    assert _wrap(start.pose[2] - POSE_I[2]) == pytest.approx(0.0, abs=1e-12)
    assert _wrap(end.pose[2] - POSE_F[2]) == pytest.approx(0.0, abs=1e-12)
    assert (start.v, start.omega, end.v, end.omega) == pytest.approx((0, 0, 0, 0), abs=1e-15)


@pytest.mark.parametrize("fraction", [0.02, 0.2, 0.5, 0.7, 0.98])
def test_base_reference_velocities_match_finite_differences(fraction):
    """Heading tangent to the path; v_r, ω_r the time derivatives of position and heading."""
    t, h = fraction * BASE_T, 1e-5
    ref = base_reference(POSE_I, POSE_F, BASE_K, t, BASE_T)
    plus = base_reference(POSE_I, POSE_F, BASE_K, t + h, BASE_T).pose
    minus = base_reference(POSE_I, POSE_F, BASE_K, t - h, BASE_T).pose
    velocity = (plus[:2] - minus[:2]) / (2 * h)
    heading = np.array([np.cos(ref.pose[2]), np.sin(ref.pose[2])])
    np.testing.assert_allclose(velocity, ref.v * heading, rtol=0, atol=1e-6)
    assert ref.v > 0.0
    assert ref.omega == pytest.approx(_wrap(plus[2] - minus[2]) / (2 * h), abs=1e-6)


def test_ee_reference_line_and_velocity():
    x_start = np.array([0.5, 0.0, 1.1, np.pi, np.pi, 0.0])
    x_goal = np.array([1.5, 0.8, 0.9, 2.5, 2.8, 0.4])
    duration, h = 4.0, 1e-6
    start, goal = (
        ee_reference(x_start, x_goal, 0.0, duration),
        ee_reference(x_start, x_goal, duration, duration),
    )
    np.testing.assert_allclose(start.position, x_start[:3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(goal.rotation, zyz_to_matrix(x_goal[3:]), rtol=0, atol=1e-15)
    np.testing.assert_allclose(start.velocity, 0.0, rtol=0, atol=1e-15)
    t = 1.3
    ref = ee_reference(x_start, x_goal, t, duration)
    plus, minus = (
        ee_reference(x_start, x_goal, t + h, duration),
        ee_reference(x_start, x_goal, t - h, duration),
    )
    linear = (plus.position - minus.position) / (2 * h)
    angular = _vee((plus.rotation - minus.rotation) @ ref.rotation.T / (2 * h))
    np.testing.assert_allclose(ref.velocity[:3], linear, rtol=0, atol=1e-8)
    np.testing.assert_allclose(ref.velocity[3:], angular, rtol=0, atol=1e-8)


# --------------------------------------------------------------------------- unicycle
@pytest.mark.parametrize("form", ["paper", "original"])
@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (1.5, -2.0, 2.8), (-3.0, 0.4, -1.1)])
def test_kanayama_zero_error_returns_the_reference(form, pose):
    pose = np.array(pose)
    v, omega = kanayama(pose, pose, 0.7, -0.3, 1.0, 2.0, 3.0, form=form)
    assert (v, omega) == pytest.approx((0.7, -0.3), abs=1e-15)


def test_kanayama_both_forms():
    """Eq. (8) in the robot frame: θ = π/2, so the world offset (−2, 1) is e_x = 1, e_y = 2."""
    pose = np.array([1.0, 1.0, np.pi / 2])
    pose_ref = np.array([-1.0, 2.0, np.pi / 2 + 0.5])
    v_r, w_r, k_x, k_y, k_t = 0.8, 0.2, 1.5, 2.0, 3.0
    v_p, w_p = kanayama(pose, pose_ref, v_r, w_r, k_x, k_y, k_t, form="paper")
    v_o, w_o = kanayama(pose, pose_ref, v_r, w_r, k_x, k_y, k_t, form="original")
    v_expected = v_r * np.cos(0.5) + k_x * 1.0
    assert v_p == pytest.approx(v_expected, abs=1e-12)
    assert v_o == pytest.approx(v_expected, abs=1e-12)
    assert w_p == pytest.approx(w_r + v_r * k_y * 2.0 + k_t * np.sin(0.5), abs=1e-12)
    assert w_o == pytest.approx(w_r + v_r * (k_y * 2.0 + k_t * np.sin(0.5)), abs=1e-12)


def test_kanayama_wraps_the_heading_error():
    pose = np.array([0.0, 0.0, -np.pi + 0.1])
    pose_ref = np.array([0.0, 0.0, np.pi - 0.1])  # e_θ = −0.2, not 2π − 0.2
    v, omega = kanayama(pose, pose_ref, 1.0, 0.0, 0.0, 0.0, 1.0, form="paper")
    assert v == pytest.approx(np.cos(0.2), abs=1e-12)
    assert omega == pytest.approx(np.sin(-0.2), abs=1e-12)


def _kanayama_in_python(pose, pose_ref, v_ref, omega_ref, k_x, k_y, k_theta, paper):
    """Eq. (8) as the Python of mmqp 7b61082 computed it (CPython's math): the oracle of the
    compiled law."""
    (x, y, theta), (x_r, y_r, theta_r) = pose, pose_ref
    c, s = math.cos(theta), math.sin(theta)
    dx, dy = x_r - x, y_r - y
    e_x, e_y = c * dx + s * dy, -s * dx + c * dy
    e_theta = math.atan2(math.sin(theta_r - theta), math.cos(theta_r - theta))
    v = v_ref * math.cos(e_theta) + k_x * e_x
    if paper:
        return v, omega_ref + v_ref * k_y * e_y + k_theta * math.sin(e_theta)
    return v, omega_ref + v_ref * (k_y * e_y + k_theta * math.sin(e_theta))


@pytest.mark.parametrize("form", ["paper", "original"])
def test_kanayama_is_bit_for_bit_the_python_law(form):
    """The compiled law (libm's sin, cos and atan2, as CPython's math) gives the same floats
    as the Python it replaced, on random poses, references and gains."""
    rng = np.random.default_rng(8)
    edges = [
        (np.zeros(3), np.zeros(3)),
        (np.array([1.0, -2.0, np.pi]), np.array([1.0, -2.0, -np.pi])),
    ]
    for k in range(20_000):
        pose, pose_ref = rng.uniform(-10.0, 10.0, 3), rng.uniform(-10.0, 10.0, 3)
        pose[2], pose_ref[2] = rng.uniform(-4.0, 4.0, 2)
        if k < len(edges):  # no error, and a heading error of exactly 2π
            pose, pose_ref = edges[k]
        args = rng.uniform(-2.0, 2.0, 2).tolist() + rng.uniform(0.0, 5.0, 3).tolist()
        expected = _kanayama_in_python(pose.tolist(), pose_ref.tolist(), *args, form == "paper")
        assert kanayama(pose, pose_ref, *args, form=form) == expected


def test_kanayama_refuses_poses_of_another_size():
    with pytest.raises(ValueError, match="poses"):
        kanayama(np.zeros(4), np.zeros(3), 1.0, 0.0, 1.0, 1.0, 1.0)


def test_base_map_structure():
    theta = 0.9
    S = base_map(theta, 6)
    assert S.shape == (9, 8)
    np.testing.assert_allclose(
        S[:3, :2], [[np.cos(theta), 0], [np.sin(theta), 0], [0, 1]], rtol=0, atol=0
    )
    np.testing.assert_allclose(S[3:, 2:], np.eye(6), rtol=0, atol=0)
    np.testing.assert_allclose(S[:3, 2:], 0.0, rtol=0, atol=0)
    np.testing.assert_allclose(S[3:, :2], 0.0, rtol=0, atol=0)


def test_wheel_matrix_eq_3():
    M = wheel_matrix(0.1, 0.5)
    np.testing.assert_allclose(M, [[0.05, 0.05], [-0.2, 0.2]], rtol=0, atol=1e-15)


@pytest.mark.parametrize("bad", ["v", "omega", "dt", "pose"])
def test_integrate_base_refuses_a_value_that_is_not_finite(bad):
    args = {"pose": np.zeros(3), "v": 1.0, "omega": 0.5, "dt": 0.01}
    args[bad] = np.array([0.0, math.nan, 0.0]) if bad == "pose" else math.inf
    with pytest.raises(InvalidInputError, match="integrate_base needs a finite pose"):
        integrate_base(args["pose"], args["v"], args["omega"], args["dt"])


def test_integrate_base_quarter_circle():
    """v = 1, ω = π/2 for 1 s from the origin heading +x: a quarter circle of radius 2/π."""
    out = integrate_base(np.zeros(3), 1.0, np.pi / 2, 1.0)
    r = 2.0 / np.pi
    np.testing.assert_allclose(out, [r, r, np.pi / 2], rtol=0, atol=1e-15)


def test_base_step_is_the_exact_arc_of_a_unicycle():
    """base_step moves the pose along the arc of radius v/ω: the chord 2·(v/ω)·sin(Δθ/2) at
    heading θ + Δθ/2, to rounding, over random speeds, turn rates and headings (and the
    straight line for ω = 0)."""
    rng = np.random.default_rng(7)
    for _ in range(2000):
        x, y, theta = rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0), rng.uniform(-4.0, 4.0)
        v, omega, dt = rng.uniform(-1.0, 1.0), rng.uniform(-2.0, 2.0), rng.uniform(1e-3, 0.5)
        if rng.random() < 0.1:
            omega = 0.0
        out = base_step(x, y, theta, v, omega, dt)
        dtheta = omega * dt
        chord = v * dt if omega == 0.0 else 2.0 * (v / omega) * math.sin(0.5 * dtheta)
        heading = theta + 0.5 * dtheta
        expected = (x + chord * math.cos(heading), y + chord * math.sin(heading), theta + dtheta)
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e-14)


# --------------------------------------------------------------------------- gains
R_INF, R_SUP, V_INF, V_SUP = 0.3, 0.6, 0.1, 0.5


@pytest.mark.parametrize(
    ("v", "r_min"),
    [(0.0, R_INF), (V_INF, R_INF), (0.3, 0.45), (V_SUP, R_SUP), (2.0, R_SUP), (-1.0, R_INF)],
)
def test_safety_radii_breakpoints(v, r_min):
    radii = safety_radii(v, R_INF, R_SUP, V_INF, V_SUP)
    assert radii.r_min == pytest.approx(r_min, abs=1e-15)
    assert radii.r == pytest.approx(4.0 / 3.0 * r_min, abs=1e-15)
    assert radii.r_m == pytest.approx(0.5 * (radii.r_min + radii.r), abs=1e-15)
    assert radii.r_min < radii.r_m < radii.r


def test_safety_radii_continuous_at_breakpoints():
    for v in (V_INF, V_SUP):
        below = safety_radii(v - 1e-9, R_INF, R_SUP, V_INF, V_SUP)
        above = safety_radii(v + 1e-9, R_INF, R_SUP, V_INF, V_SUP)
        np.testing.assert_allclose(below, above, rtol=0, atol=1e-6)


RADII = Radii(r_min=0.3, r_m=0.35, r=0.4)
EPS = 1e-9


def _assert_continuous(f, x: float) -> None:
    assert abs(f(x - EPS) - f(x + EPS)) < 1e-6
    assert abs(f(x) - f(x + EPS)) < 1e-6


def test_gain_repulsion_breakpoints_and_continuity():
    assert gain_repulsion(RADII.r, RADII) == 0.0
    assert gain_repulsion(1.0, RADII) == 0.0
    assert gain_repulsion(RADII.r_min, RADII) == 1.0
    assert gain_repulsion(0.0, RADII) == 1.0
    assert gain_repulsion(0.35, RADII) == pytest.approx(0.25, abs=1e-12)
    for x in (RADII.r_min, RADII.r):
        _assert_continuous(lambda d: gain_repulsion(d, RADII), x)
    values = [gain_repulsion(d, RADII) for d in np.linspace(0.2, 0.5, 301)]
    assert np.all(np.diff(values) <= 0.0)


def test_gain_end_effector_breakpoints_and_continuity():
    assert gain_end_effector(RADII.r_m, RADII) == 1.0
    assert gain_end_effector(0.1, RADII) == 1.0
    assert gain_end_effector(RADII.r, RADII) == 0.0
    assert gain_end_effector(2.0, RADII) == 0.0
    assert gain_end_effector(0.375, RADII) == pytest.approx(0.5, abs=1e-12)
    for x in (RADII.r_m, RADII.r):
        _assert_continuous(lambda d: gain_end_effector(d, RADII), x)
    values = [gain_end_effector(d, RADII) for d in np.linspace(0.2, 0.5, 301)]
    assert np.all(np.diff(values) <= 0.0)


def test_gain_homogeneous_breakpoints_and_continuity():
    far = 1.0  # end effector far from the obstacle
    assert gain_homogeneous(0.1, RADII.r_m, RADII) == 0.0  # end effector within r_m
    assert gain_homogeneous(0.1, 0.2, RADII) == 0.0
    assert gain_homogeneous(RADII.r_m, far, RADII) == 1.0
    assert gain_homogeneous(RADII.r, far, RADII) == 0.0
    assert gain_homogeneous(0.375, far, RADII) == pytest.approx(0.5, abs=1e-12)
    for x in (RADII.r_m, RADII.r):
        _assert_continuous(lambda d: gain_homogeneous(d, far, RADII), x)
    # in d_ee at r_m, with the links out of range (d ≥ r) both sides are 0.
    _assert_continuous(lambda d_ee: gain_homogeneous(0.5, d_ee, RADII), RADII.r_m)


# --------------------------------------------------------------------------- pseudo-inverses
def test_dls_damping_sq_breakpoint():
    eps, lam = 0.05, 0.2
    assert dls_damping_sq(eps, eps, lam) == 0.0
    assert dls_damping_sq(1.0, eps, lam) == 0.0
    assert dls_damping_sq(0.0, eps, lam) == pytest.approx(lam**2, abs=1e-15)
    assert dls_damping_sq(eps / 2, eps, lam) == pytest.approx(0.75 * lam**2, abs=1e-15)
    assert dls_damping_sq(eps * (1 - EPS), eps, lam) < 1e-6


def _matrix_with_singular_values(sigma, m: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    k = len(sigma)
    U, _ = np.linalg.qr(rng.normal(size=(k, k)))
    V, _ = np.linalg.qr(rng.normal(size=(m, k)))
    return U @ np.diag(sigma) @ V.T


def test_dls_pinv_is_pinv_when_well_conditioned():
    J = _matrix_with_singular_values([3.0, 1.0, 0.5], 6, seed=0)
    np.testing.assert_allclose(dls_pinv(J, 0.05, 0.2), np.linalg.pinv(J), rtol=0, atol=1e-12)


def test_dls_pinv_damped_formula_below_epsilon():
    sigma = np.array([2.0, 0.5, 0.01])
    J = _matrix_with_singular_values(sigma, 6, seed=1)
    eps, lam_max = 0.05, 0.2
    lam_sq = (1 - (0.01 / eps) ** 2) * lam_max**2
    expected = J.T @ np.linalg.inv(J @ J.T + lam_sq * np.eye(3))
    result = dls_pinv(J, eps, lam_max)
    np.testing.assert_allclose(result, expected, rtol=0, atol=1e-12)
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    np.testing.assert_allclose(
        result, Vt.T @ np.diag(s / (s**2 + lam_sq)) @ U.T, rtol=0, atol=1e-12
    )
    assert np.linalg.norm(result, 2) < 1.0 / sigma[-1]  # bounded by the damping


WEIGHT_SETS = {
    "tiny": np.full(7, 1e-5),
    "huge": np.full(7, 1e5),
    "log_spread": np.logspace(-5, 5, 7),
    "shuffled": np.random.default_rng(7).permutation(np.logspace(-5, 5, 7)),
    "mixed": np.array([1e-5, 1.0, 1e5, 1e-5, 1.0, 1e5, 3.0]),
}


@pytest.mark.parametrize("name", list(WEIGHT_SETS))
def test_weighted_pinv_is_the_weighted_minimum_norm_solution(name):
    weights = WEIGHT_SETS[name]
    rng = np.random.default_rng(3)
    J = rng.normal(size=(3, 7))
    W_inv = np.diag(1.0 / weights)
    expected = W_inv @ J.T @ np.linalg.inv(J @ W_inv @ J.T)
    result = weighted_dls_pinv(J, weights, 1e-12, 0.2)  # σ_min ≫ ε: undamped
    scale = np.abs(expected).max()
    np.testing.assert_allclose(result, expected, rtol=1e-8, atol=1e-10 * scale)
    np.testing.assert_allclose(J @ result, np.eye(3), rtol=0, atol=1e-9)
    # Minimum W-norm: adding any null-space motion costs more.
    x_dot = rng.normal(size=3)
    u = result @ x_dot
    null = np.eye(7) - np.linalg.pinv(J) @ J
    for _ in range(5):
        other = u + null @ rng.normal(size=7)
        assert u @ (weights * u) <= other @ (weights * other) * (1 + 1e-12)


def test_weighted_pinv_unit_weights_is_dls_pinv():
    J = _matrix_with_singular_values([2.0, 0.5, 0.01], 6, seed=4)
    np.testing.assert_allclose(
        weighted_dls_pinv(J, np.ones(6), 0.05, 0.2), dls_pinv(J, 0.05, 0.2), rtol=0, atol=1e-15
    )


def test_weighted_pinv_damping_follows_sigma_min_of_the_jacobian():
    """The documented choice: λ from σ_min of J itself, not of J·W^(−1/2)."""
    weights = np.array([1.0, 4.0, 9.0, 16.0, 25.0])
    J = _matrix_with_singular_values([1.0, 0.02], 5, seed=6)
    eps, lam_max = 0.1, 0.3
    lam_sq = (1 - (0.02 / eps) ** 2) * lam_max**2
    W_inv = np.diag(1.0 / weights)
    expected = W_inv @ J.T @ np.linalg.inv(J @ W_inv @ J.T + lam_sq * np.eye(2))
    np.testing.assert_allclose(
        weighted_dls_pinv(J, weights, eps, lam_max), expected, rtol=0, atol=1e-12
    )
    # Heavy weights alone do not damp a well-conditioned J.
    J_good = _matrix_with_singular_values([1.0, 0.8], 5, seed=8)
    heavy = np.full(5, 1e5)
    undamped = (J_good.T / heavy[:, None]) @ np.linalg.inv(J_good @ (J_good.T / heavy[:, None]))
    np.testing.assert_allclose(
        weighted_dls_pinv(J_good, heavy, eps, lam_max), undamped, rtol=1e-9, atol=1e-12
    )


def test_a_kernel_not_yet_in_the_cache_is_told_apart(tmp_path, monkeypatch):
    """The compile notice's check: a compiled mmqp kernel is in numba's cache, a function of a
    module numba has never compiled is not."""
    import importlib

    from mmqp._jit import is_cached
    from mmqp.geometry import distances

    assert is_cached(distances._prism_distances.py_func)
    (tmp_path / "fresh_module.py").write_text("def twice(x):\n    return 2.0 * x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    fresh = importlib.import_module("fresh_module")
    assert not is_cached(fresh.twice)


def test_the_compiled_least_singular_value_is_numpys() -> None:
    """σ_min² of random (6, m) matrices, m = 3…8 (both Gram sides), and of a rank-deficient
    one: the compiled kernel against numpy's SVD, to 1e-12."""
    from mmqp.geometry.pinv import least_singular_sq

    rng = np.random.default_rng(7)
    for _ in range(200):
        matrix = rng.normal(size=(6, int(rng.integers(3, 9))))
        expected = np.linalg.svd(matrix, compute_uv=False)[-1] ** 2
        assert least_singular_sq(matrix) == pytest.approx(expected, abs=1e-12)
    deficient = rng.normal(size=(6, 2)) @ rng.normal(size=(2, 6))
    assert least_singular_sq(deficient) == pytest.approx(0.0, abs=1e-12)
    assert least_singular_sq(matrix[:, ::2]) >= 0.0  # a strided view, as the tick passes


def test_the_least_singular_value_precheck_never_claims_too_much() -> None:
    """least_singular_sq_above is True only where least_singular_sq reaches the bound, and
    True for a matrix well clear of it; False for a rank-deficient or non-finite one."""
    from mmqp.geometry.pinv import least_singular_sq, least_singular_sq_above

    rng = np.random.default_rng(11)
    bound, claimed = 0.01, 0
    for _ in range(2000):
        u, sigma, vt = np.linalg.svd(rng.normal(size=(6, int(rng.integers(3, 9)))), False)
        sigma[-1] = rng.uniform(0.0, 0.2)  # σ_min on both sides of √bound = 0.1
        matrix = (u * sigma) @ vt
        if least_singular_sq_above(matrix, bound):
            claimed += 1
            assert least_singular_sq(matrix) >= bound
        elif sigma[-1] > 0.1001:
            raise AssertionError(f"σ_min = {sigma[-1]} is clear of 0.1")
    assert claimed > 0
    deficient = rng.normal(size=(6, 2)) @ rng.normal(size=(2, 6))
    assert not least_singular_sq_above(deficient, 0.0)
    assert not least_singular_sq_above(np.full((6, 6), np.nan), bound)
    assert least_singular_sq_above(np.eye(6)[:, ::2].T, 0.5)  # a strided view, k < m


def test_the_weighted_inverse_is_exact_to_rounding_with_weights_of_1e5() -> None:
    """weighted_dls_pinv (one Householder QR) is within 1e-13 of the exact (50-digit) damped
    inverse of Eq. (20), undamped and damped, with weights of 1e±5 (cond(J W^{-1/2}) up to
    ~1e6), where an SVD of J W^{-1/2} is ~cond·1e-16 off."""
    import mpmath

    mpmath.mp.dps = 50
    rng = np.random.default_rng(21)
    for trial in range(40):
        k = int(rng.integers(2, 7))
        J = rng.normal(size=(k, 8))
        weights = np.array([1e-5, 1e-5] + [1e5] * 6) if trial % 2 else 10.0 ** rng.uniform(-5, 5, 8)
        lam_sq = 0.0 if trial % 4 < 2 else float(rng.uniform(0.0, 1e-2))
        A = mpmath.matrix(J.tolist())
        W_inv = mpmath.diag([1 / mpmath.mpf(w) for w in weights.tolist()])
        exact = W_inv * A.T * (A * W_inv * A.T + lam_sq * mpmath.eye(k)) ** -1
        expected = np.array(exact.tolist(), dtype=float)
        result = weighted_dls_pinv(J, weights, 1e-3, 1e-3, lam_sq)
        assert np.max(np.abs(result - expected)) <= 1e-13 * np.max(np.abs(expected))


def test_the_qr_kernel_takes_w_inverse_root_to_numpys_bits() -> None:
    """_weighted_dls_pinv_qr forms W^{-1/2} itself (1/sqrt, IEEE: the same floats as numpy's
    1/np.sqrt(w) scaling J's columns); a J not finite or weights of another size make it
    return False, so weighted_dls_pinv goes to the SVD form and raises as numpy's SVD does."""
    from mmqp.geometry.pinv import _weighted_dls_pinv_qr

    def qr(J, weights, lam_sq):
        out = np.empty((J.shape[1], J.shape[0]))
        return out if _weighted_dls_pinv_qr(J, weights, lam_sq, 0.0, out) else None

    rng = np.random.default_rng(23)
    for _ in range(50):
        weights = 10.0 ** rng.uniform(-5, 5, 8)
        J = rng.normal(size=(6, 8))
        root = 1.0 / np.sqrt(weights)
        scaled = qr(J * root[None, :], np.ones(8), 0.0) * root[:, None]
        np.testing.assert_array_equal(qr(J, weights, 0.0), scaled)
    J[0, 1] = np.nan
    assert qr(J, np.ones(8), 1e-6) is None
    assert qr(J[:, :7], np.ones(8), 1e-6) is None
    with pytest.raises(np.linalg.LinAlgError):
        weighted_dls_pinv(J, np.ones(8), 1e-3, 1e-3, 0.0)


def test_the_inverse_decides_its_damping_as_damping_sq_to_the_bit() -> None:
    """weighted_dls_pinv without λ² (decided in its QR call where damping_sq's precheck can,
    else by damping_sq) gives the same floats as with damping_sq's λ² given: far from a
    singularity, near one (σ_min on both sides of ε) and exactly at one."""
    from mmqp.geometry.pinv import damping_sq

    rng = np.random.default_rng(24)
    for trial in range(300):
        k = int(rng.integers(1, 7))
        U, _ = np.linalg.qr(rng.normal(size=(k, k)))
        V, _ = np.linalg.qr(rng.normal(size=(8, k)))
        sigma = np.sort(rng.uniform(0.5, 3.0, k))[::-1]
        sigma[-1] = [0.0, 1e-4, 9.9e-4, 1.01e-3, 0.5][trial % 5]
        J = (U * sigma) @ V.T
        weights = 10.0 ** rng.uniform(-3, 3, 8)
        given = weighted_dls_pinv(J, weights, 1e-3, 1e-2, damping_sq(J, 1e-3, 1e-2))
        np.testing.assert_array_equal(weighted_dls_pinv(J, weights, 1e-3, 1e-2), given)


def test_an_undamped_rank_deficient_inverse_is_the_pseudo_inverse() -> None:
    """Undamped (ε = 0) and rank-deficient (a zero row: σ = 0 exactly), the weighted inverse
    is W^{-1/2}(J W^{-1/2})⁺ (the SVD with 1/σ zeroed: the QR form cannot be formed there)."""
    rng = np.random.default_rng(22)
    J = rng.normal(size=(4, 8))
    J[2] = 0.0
    weights = rng.uniform(0.5, 2.0, 8)
    root = 1.0 / np.sqrt(weights)
    expected = root[:, None] * np.linalg.pinv(J * root[None, :], rcond=1e-12)
    np.testing.assert_allclose(weighted_dls_pinv(J, weights, 0.0, 0.0), expected, atol=1e-10)


def test_the_damping_is_the_svds_to_the_bit_with_or_without_the_precheck() -> None:
    """damping_sq (a Cholesky precheck, then the SVD only where it cannot tell) gives exactly
    dls_damping_sq of the SVD's σ_min: 0 far from a singularity, the same λ² near one (σ_min on
    both sides of ε), and λ_max² for a matrix with more rows than columns."""
    from mmqp.geometry.pinv import damping_sq, dls_damping_sq, smallest_singular_value

    rng = np.random.default_rng(12)
    eps, lam, damped = 1e-3, 1e-3, 0
    for _ in range(2000):
        k, m = int(rng.integers(1, 7)), 8
        u, sigma, vt = np.linalg.svd(rng.normal(size=(k, m)), False)
        sigma[-1] = rng.choice([rng.uniform(0.0, 2e-3), rng.uniform(0.0, 1.0)])
        matrix = (u * sigma) @ vt
        expected = dls_damping_sq(smallest_singular_value(matrix), eps, lam)
        assert damping_sq(matrix, eps, lam) == expected
        damped += expected > 0.0
    assert 100 < damped < 1900  # both branches taken
    tall = rng.normal(size=(8, 3))
    assert damping_sq(tall, eps, lam) == lam**2 == dls_damping_sq(0.0, eps, lam)


def test_the_pseudo_inverses_svd_is_numpys_to_the_bit_and_fails_as_it_does():
    """pinv's SVD calls numpy's LAPACK gufuncs directly (no dispatch, no error state): the same
    factors bit for bit, full or thin, and a matrix numpy cannot factor raises as numpy does."""
    from mmqp.geometry.pinv import _singular_values, _svd

    rng = np.random.default_rng(3)
    for shape in [(6, 8), (3, 8), (1, 8), (8, 8), (6, 6)]:
        a = rng.normal(size=shape) * rng.choice([1e-6, 1.0, 1e5], size=shape)
        for full in (False, True):
            for ours, theirs in zip(
                _svd(a, full), np.linalg.svd(a, full_matrices=full), strict=True
            ):
                np.testing.assert_array_equal(ours, theirs)
        np.testing.assert_array_equal(_singular_values(a), np.linalg.svd(a, compute_uv=False))
        np.testing.assert_array_equal(_svd(a[:, ::2])[1], np.linalg.svd(a[:, ::2])[1])  # strided
    bad = np.full((6, 8), np.nan)
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.svd(bad)
    with pytest.raises(np.linalg.LinAlgError):
        _svd(bad)
    with pytest.raises(np.linalg.LinAlgError):
        _singular_values(bad)
