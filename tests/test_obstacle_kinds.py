"""Spheres with a radius and point clouds: the same distances as points, the kernel as brute force."""

from __future__ import annotations

import numpy as np
import pytest

import mmqp
from mmqp.control.situation import Reference, observe
from mmqp.environment.clouds import person_points
from mmqp.environment.surroundings import CLOUD_KEYS, SCENE_KEYS, Surroundings, rekey
from mmqp.errors import InvalidInputError
from mmqp.geometry.cloud import nearest_cloud_points, voxel_downsample
from mmqp.geometry.distances import point_segment_distances, prism_distances
from mmqp.geometry.rotations import pose_to_vector

ATOL = 1e-12  # [m]
OBSTACLES = np.array([[1.2, 0.4, 1.0], [0.9, -0.5, 0.4], [-0.9, 0.1, 0.3], [0.5, 0.0, 1.5]])
RADII = np.array([0.15, 0.05, 0.3, 0.0])


def _situation(robot, q, radius=None, obstacles=OBSTACLES):
    x0 = pose_to_vector(robot.ee_pose(q))
    reference = Reference(x0, x0, q[:3].copy(), q[:3].copy(), 1.0)
    velocity = np.zeros_like(obstacles)
    return observe(
        robot, mmqp.Params(), reference, robot.update(q), 0.0, obstacles, velocity, radius=radius
    )


@pytest.fixture(params=[0, 1, 2])
def q(request, robot):
    q = robot.home.copy()
    q[2] = 0.4 * request.param
    q[3:] += 0.3 * np.sin(np.arange(robot.n_arm) + request.param)
    return q


def test_sphere_distances_are_the_centre_distances_less_the_radius(robot, q):
    point, sphere = _situation(robot, q), _situation(robot, q, RADII)
    np.testing.assert_allclose(
        sphere.proximity.distance, point.proximity.distance - RADII[:, None], atol=ATOL
    )
    np.testing.assert_allclose(sphere.ee_distance, point.ee_distance - RADII, atol=ATOL)
    np.testing.assert_allclose(sphere.proximity.normal, point.proximity.normal, atol=ATOL)
    np.testing.assert_allclose(sphere.proximity.rows, point.proximity.rows, atol=ATOL)
    assert sphere.distance_ee == pytest.approx(float(np.min(point.ee_distance - RADII)), abs=ATOL)


def test_the_nearest_pair_is_chosen_on_the_surfaces(robot):
    """A large sphere farther away is nearer by its surface: the closed form's pair is it."""
    q = robot.home.copy()
    far_but_large = np.array([[0.5, 0.0, 1.1 + 0.7], [0.5, 0.45, 1.1]])  # above the deck
    point = _situation(robot, q, None, far_but_large)
    sphere = _situation(robot, q, np.array([0.3, 0.0]), far_but_large)
    d_point = point.distances.distance
    d_sphere = d_point - np.array([0.3, 0.0])[:, None]
    assert sphere.distance == pytest.approx(float(np.min(d_sphere)), abs=ATOL)
    assert sphere.distance < point.distance - 0.05


def test_controller_radius_zero_equals_points(robot):
    a = mmqp.Controller(robot, solver="qp")
    b = mmqp.Controller(robot, solver="qp")
    q = robot.home
    u_a = a.step(q, 0.0, OBSTACLES[:2]).u
    u_b = b.step(q, 0.0, OBSTACLES[:2], obstacles_radius=0.0).u
    np.testing.assert_allclose(u_a, u_b, atol=1e-12)


@pytest.mark.parametrize(
    "radius, match", [([0.1], "one radius per obstacle"), ([-0.1, 0.1], ">= 0"), (np.nan, "finite")]
)
def test_bad_radius_refused(robot, radius, match):
    controller = mmqp.Controller(robot, solver="qp")
    with pytest.raises(InvalidInputError, match=match):
        controller.step(robot.home, 0.0, OBSTACLES[:2], obstacles_radius=radius)


# ---------------------------------------------------------------------------------- clouds
def _brute_force(robot, q, points, cutoff):
    params = mmqp.Params()
    robot.update(q)
    segments = np.ascontiguousarray(robot.segments(q))
    outline = robot.outline_edges(params.pointed, params.alpha_mp)
    d_seg = point_segment_distances(points, segments).distance
    d_base = prism_distances(points, outline, *q[:3].tolist(), robot.base.height).distance
    d_ee = np.linalg.norm(points - robot.ee_pose(q)[:3, 3], axis=1)
    distance = np.column_stack([d_seg, d_base, d_ee])  # (n, parts)
    best = np.argmin(distance, axis=0)
    found = distance[best, np.arange(distance.shape[1])] < cutoff
    return np.where(found, best, -1), np.where(found, distance.min(axis=0), np.inf)


def _cloud(kind, rng, centre):
    """(n, 3) a test cloud [m] around the base at ``centre`` (x, y): a box of uniform points
    reaching below the floor and into the base, a person, a wall (flat: no extent in x), one
    point repeated, or a shuffled cloud of every point twice (exact ties)."""
    offset = np.array([*centre, 0.0])
    if kind == "box":
        return rng.uniform([-1.5, -1.5, -0.2], [1.5, 1.5, 2.0], (3000, 3)) + offset
    if kind == "person":
        return person_points(5000) + offset + [0.8, 0.2, 0.0]
    if kind == "wall":
        return np.c_[np.full(4000, 0.9), rng.uniform(-2, 2, 4000), rng.uniform(0, 2, 4000)] + offset
    if kind == "one point":
        return np.tile([0.6, 0.1, 1.0], (50, 1)) + offset
    twice = np.repeat(rng.uniform([-1.5, -1.5, 0.0], [1.5, 1.5, 2.0], (1500, 3)), 2, axis=0)
    return twice[rng.permutation(len(twice))] + offset


@pytest.mark.parametrize("kind", ["box", "person", "wall", "one point", "twice"])
@pytest.mark.parametrize("seed", range(3))
def test_cloud_kernel_equals_brute_force(robot, seed, kind):
    """The grid search finds each part's nearest point, the first on a tie, in any cloud."""
    rng = np.random.default_rng(seed)
    q = robot.home.copy()
    q[:3] = rng.uniform(-0.5, 0.5, 3)
    q[3:] += rng.uniform(-0.5, 0.5, robot.n_arm)
    points = np.ascontiguousarray(_cloud(kind, rng, q[:2]))
    cutoff = 0.4
    params = mmqp.Params()
    robot.update(q)
    near = nearest_cloud_points(
        points,
        robot.segments(q),
        robot.outline_edges(params.pointed, params.alpha_mp),
        tuple(q[:3].tolist()),
        robot.base.height,
        robot.ee_pose(q)[:3, 3],
        cutoff,
    )
    index, distance = _brute_force(robot, q, points, cutoff)
    np.testing.assert_array_equal(near.point, index)
    np.testing.assert_allclose(near.distance, distance, atol=1e-12)
    assert (near.distance[: len(robot.segment_sites)] >= 0.0).all()
    if kind == "box":
        assert near.distance[len(robot.segment_sites)] < 0.0  # points inside the base prism
    assert (near.point >= 0).sum() >= 1


def test_cloud_points_far_away_are_not_seen(robot):
    near = Surroundings(robot, mmqp.Params()).cloud(
        robot.update(robot.home), np.array([[5.0, 5.0, 1.0]]), None
    )
    assert near[0].xyz.shape == (0, 3)


def test_a_one_point_cloud_acts_as_that_point(robot):
    """The cloud's witness joins the obstacles: the tick is that of the point at rest."""
    point = np.array([[0.9, 0.2, 1.0]])
    a = mmqp.Controller(robot, solver="qp")
    b = mmqp.Controller(robot, solver="qp")
    q = robot.home
    for k in range(3):
        u_a = a.step(q, 0.002 * k, point, np.zeros((1, 3))).u
        u_b = b.step(q, 0.002 * k, np.zeros((0, 3)), points=point).u
        np.testing.assert_allclose(u_a, u_b, atol=1e-12)


def test_cloud_witnesses_are_distinct_and_keyed_by_part(robot):
    surroundings = Surroundings(robot, mmqp.Params())
    q = robot.update(robot.home)
    cloud = person_points(2000) + np.array([0.9, 0.0, 0.0])
    found, velocity = surroundings.cloud(q, cloud, np.array([-0.5, 0.0, 0.0]))
    assert len(found.xyz) == len(np.unique(found.xyz, axis=0)) >= 2
    assert (found.keys >= CLOUD_KEYS).all()
    np.testing.assert_array_equal(velocity, np.tile([-0.5, 0.0, 0.0], (len(found.xyz), 1)))


def test_voxel_downsampling_averages_each_cube():
    points = np.array([[0.01, 0.01, 0.01], [0.03, 0.03, 0.03], [0.51, 0.0, 0.0]])
    out = voxel_downsample(points, 0.1)
    np.testing.assert_allclose(sorted(out.tolist()), [[0.02, 0.02, 0.02], [0.51, 0.0, 0.0]])


def test_rekey_moves_each_floor_to_its_key():
    pairs = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    ee = np.array([1.0, 3.0, 5.0])
    moved = rekey((pairs, ee), np.array([0, 7, 9]), np.array([0, 9, 8]))
    assert moved is not None
    np.testing.assert_array_equal(moved[0], [[1.0, 2.0], [5.0, 6.0], [-np.inf, -np.inf]])
    np.testing.assert_array_equal(moved[1], [1.0, 5.0, -np.inf])


def test_rekey_agrees_with_a_lookup_by_key_on_random_ticks():
    """The compiled scan against a dict from each old key to its row: the caller's, scene and
    cloud keys mixed, in any order, some kept, some new, none at all."""
    rng = np.random.default_rng(7)
    pool = np.r_[np.arange(40), SCENE_KEYS + np.arange(40), CLOUD_KEYS + np.arange(10)]
    for _ in range(300):
        keys = rng.choice(pool, 50, replace=False)
        n_old, n_kept, n_new = rng.integers(0, 20), rng.integers(0, 20), rng.integers(0, 20)
        old = keys[:n_old]
        new = rng.permutation(np.r_[old[: min(n_kept, n_old)], keys[30 : 30 + n_new]])
        pairs, ee = rng.normal(size=(n_old, 9)), rng.normal(size=n_old)
        moved = rekey((pairs, ee), old, new)
        assert moved is not None
        row = {k: i for i, k in enumerate(old.tolist())}
        for j, key in enumerate(new.tolist()):
            i = row.get(key)
            np.testing.assert_array_equal(moved[0][j], pairs[i] if i is not None else -np.inf)
            assert moved[1][j] == (ee[i] if i is not None else -np.inf)


@pytest.mark.parametrize(
    "points, velocity, match",
    [([[0.0, 0.0]], None, r"shape \(n, 3\)"), ([[0.0, 0.0, 0.0]], [1.0, 0.0], "points_velocity")],
)
def test_bad_cloud_refused(robot, points, velocity, match):
    controller = mmqp.Controller(robot, solver="qp")
    with pytest.raises(InvalidInputError, match=match):
        controller.step(robot.home, 0.0, [], points=points, points_velocity=velocity)
