"""The tick's glue takes shortcuts that must give the same bits as the general calls."""

import dataclasses
import math
import pickle

import numpy as np
import pytest

from mmqp.control.situation import Reference, observe, smooth_step
from mmqp.control.solution import Status
from mmqp.controller import Command, Controller
from mmqp.geometry.rotations import orientation_error
from mmqp.geometry.trajectories import BaseReference
from mmqp.params import Params
from mmqp.robot import Robot


def test_ee_jacobian_at_is_ee_jacobian_bit_for_bit():
    robot = Robot.mir100_ur10()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = robot.home + rng.uniform(-1.0, 1.0, robot.nq)
        expected = robot.ee_jacobian(q).copy()
        robot.kinematics_views(q)
        got = robot.ee_jacobian_at(robot.map_at(float(q[2])))
        assert got.tobytes() == expected.tobytes()


def test_smooth_step_is_the_clamped_polynomial_bit_for_bit():
    rng = np.random.default_rng(1)
    xs = [*rng.uniform(-0.5, 1.5, 20000).tolist(), 0.0, -0.0, 1.0, float("inf"), -float("inf")]
    for x in xs:
        clamped = min(max(x, 0.0), 1.0)
        expected = clamped * clamped * (3.0 - 2.0 * clamped)
        assert np.float64(smooth_step(x)).tobytes() == np.float64(expected).tobytes()
    assert np.isnan(smooth_step(float("nan")))


def test_tick_references_are_the_python_chain_bit_for_bit():
    """observe's one compiled call for the references against the calls it replaced: the
    end-effector reference and pose error, math.hypot of the planar offset, the zone and the
    blend's smooth steps (in CPython), and the base reference where zone 1 or its blend needs
    it (zeros elsewhere), at random postures, times and zone parameters."""
    robot = Robot.mir100_ur10()
    rng = np.random.default_rng(2)
    for i in range(300):
        zone2 = rng.uniform(0.2, 0.8)
        zone1 = zone2 + rng.uniform(0.2, 2.0)
        blend = rng.uniform(0.01, 0.49) * (zone1 - zone2)
        params = Params(
            zones=i % 5 != 0, zone1_distance=zone1, zone2_distance=zone2, zone_blend=blend
        )
        q = robot.home + rng.uniform(-1.0, 1.0, robot.nq)
        target = rng.uniform(-1.0, 1.0, 6) * [3.0, 3.0, 1.0, 3.0, 3.0, 3.0]
        reference = Reference(
            rng.uniform(-1.0, 1.0, 6), target, q[:3] + 0.1, rng.uniform(-2.0, 2.0, 3), 10.0
        )
        t = rng.uniform(-1.0, 12.0)
        sit = observe(robot, params, reference, q, t, np.zeros((0, 3)), np.zeros((0, 3)))
        T_ee = robot.ee_pose(q)
        ref = reference.ee(t)
        planar = math.hypot(target[0] - T_ee[0, 3], target[1] - T_ee[1, 3])
        zone = 3 if not params.zones else (1 if planar > params.zone1_distance else
                                           (2 if planar > params.zone2_distance else 3))  # fmt: skip
        b = params.zone_blend
        shares = (
            (smooth_step((planar - params.zone1_distance + b) / (2.0 * b)),
             smooth_step((planar - params.zone2_distance + b) / (2.0 * b)))
            if params.zones else (0.0, 0.0)
        )  # fmt: skip
        assert (sit.zone, sit.blend_base, sit.blend_priority) == (zone, *shares)
        assert sit.T_ee.tobytes() == T_ee.tobytes()
        assert sit.xdot_d.tobytes() == ref.velocity.tobytes()
        error = np.concatenate(
            [ref.position - T_ee[:3, 3], orientation_error(T_ee[:3, :3], ref.rotation)]
        )
        assert sit.error.tobytes() == error.tobytes()
        if zone == 1 or shares[0] > 0.0:
            expected = reference.base(t, params.k_path)
        else:
            expected = BaseReference(np.zeros(3), 0.0, 0.0)
        got = sit.base_ref
        assert (got.pose.tobytes(), got.v, got.omega) == (
            expected.pose.tobytes(),
            expected.v,
            expected.omega,
        )


def test_pair_constants_unpack_to_the_robots_and_params_arrays():
    """The pairs' kernel reads the robot's and the parameters' constants packed in two arrays
    (pair_constants): unpacked, they are the arrays and numbers it took one by one, for both
    outlines."""
    from mmqp.control.proximity import _unpacked, pair_constants

    robot = Robot.mir100_ur10()
    for params in (Params(), Params(pointed=False)):
        ints, floats, m = pair_constants(robot, params)
        assert not ints.flags.writeable and not floats.flags.writeable
        segment_sites, roots, bodies, dofs, u_dot_max, outline = _unpacked(ints, floats)
        assert m == len(robot.part_body_ids)
        assert np.array_equal(segment_sites, robot.segment_sites)
        assert np.array_equal(roots, robot.part_roots)
        assert np.array_equal(bodies, robot.part_body_ids)
        assert dofs.dtype == np.bool_ and np.array_equal(dofs, robot.part_dofs)
        expected = params.u_dot_max(robot.n_arm)
        assert u_dot_max.tobytes() == expected.tobytes()
        edges = robot.outline_edges(params.pointed, params.alpha_mp)
        assert outline.tobytes() == np.ascontiguousarray(edges).tobytes()
        assert floats[:5].tolist() == [
            robot.base.height,
            params.r_inf,
            params.r_sup,
            params.v_inf,
            params.v_sup,
        ]


def test_floor_fall_in_the_kernel_is_released_bit_for_bit():
    """observe's floors given as the last tick's r_min with ``r_min_fall`` (subtracted in the
    pairs' kernel) bound r_min as the floors released() makes (subtracted before), to the bit,
    on random states, floors and falls (no floor: -inf rows, as rekey leaves them)."""
    robot = Robot.mir100_ur10()
    params = Params()
    rng = np.random.default_rng(3)
    m = len(robot.part_body_ids)
    for _ in range(40):
        q = robot.home + rng.uniform(-0.3, 0.3, robot.nq)
        n = int(rng.integers(1, 5))
        points = q[:3] * [1.0, 1.0, 0.0] + rng.uniform([-1.5, -1.5, 0.0], [1.5, 1.5, 1.5], (n, 3))
        speeds = rng.uniform(-0.5, 0.5, (n, 3))
        pairs, ee = rng.uniform(0.1, 0.6, (n, m)), rng.uniform(0.1, 0.6, n)
        pairs[rng.random((n, m)) < 0.2], ee[rng.random(n) < 0.2] = -np.inf, -np.inf
        fall = float(rng.uniform(0.0, 0.01))
        ref = Reference(robot.ee_pose(q)[:3, 3].tolist() + [0.0] * 3, [0.0] * 6, q[:3], q[:3], 5.0)
        args = (robot, params, ref, q, 0.5, points, speeds, rng.uniform(-0.2, 0.2, robot.nu))
        inside = observe(*args, (pairs, ee), r_min_fall=fall)
        before = observe(*args, (pairs - fall, ee - fall))
        for a, b in zip(inside.proximity, before.proximity, strict=True):
            assert a.tobytes() == b.tobytes()
        assert inside.ee_radii.tobytes() == before.ee_radii.tobytes()


def test_the_guards_command_is_the_one_its_constructor_builds() -> None:
    """The guard fills the frozen Command without its __init__: the result must be the same
    object a constructor call builds (fields, order, equality, repr, pickle, frozen)."""
    robot = Robot.mir100_ur10()
    controller = Controller(robot, Params(), solver="qp")
    fast = controller.step(robot.home, 0.0, np.array([[1.0, 0.3, 0.5]]))
    assert fast.status is not Status.FALLBACK_STOP  # built by the guard, not by _stop
    values = {f.name: getattr(fast, f.name) for f in dataclasses.fields(Command)}
    built = Command(**values)
    assert list(vars(fast)) == list(vars(built)) == list(values)
    assert all(vars(fast)[k] is vars(built)[k] for k in values)
    assert fast == built and repr(fast) == repr(built)
    assert repr(pickle.loads(pickle.dumps(fast))) == repr(pickle.loads(pickle.dumps(built)))
    assert dataclasses.asdict(fast).keys() == dataclasses.asdict(built).keys()
    assert dataclasses.replace(fast, reason="x") == dataclasses.replace(built, reason="x")
    for command in (fast, built):
        with pytest.raises(dataclasses.FrozenInstanceError):
            command.reason = "changed"  # type: ignore[misc]
