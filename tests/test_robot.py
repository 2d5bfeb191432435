"""Tests of mmqp.Robot: kinematics against an independent UR10 chain, Jacobians, the base."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import mmqp
from mmqp.geometry.rotations import vector_to_pose
from mmqp.robot import UR10_HOME_SEED, BaseGeometry, Segment

MODEL_PATH = Path(mmqp.__file__).parent / "models" / "mir100_ur10.xml"

# Table 1 of the paper, in [m].
H, L_MOUNT = 0.667, 0.227
D1, S1, A2, S3, A3, D4, D5, D6 = 0.128, 0.176, 0.6127, 0.1278, 0.5716, 0.1157, 0.1157, 0.0922
# The MiR100 footprint, in [m].
BASE_L, BASE_D = 0.890, 0.580

ARM_BODIES = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)

FK_ATOL = 1e-9  # [m], and for unit vectors
JAC_ATOL = 1e-6  # finite-difference agreement of Jacobians
FD_STEP = 1e-5

finite = {"allow_nan": False, "allow_infinity": False}
configurations = arrays(np.float64, 9, elements=st.floats(-2 * np.pi, 2 * np.pi, **finite))
velocities = arrays(np.float64, 8, elements=st.floats(-3.0, 3.0, **finite))


# --------------------------------------------------------------------------- reference model
def _trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    return T


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(4)
    T[0, 0], T[0, 2], T[2, 0], T[2, 2] = c, s, -s, c
    return T


def reference_ur10(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Independent forward kinematics from Table 1, zero arm posture = arm straight up.

    Returns:
        The (9, 3) control points (mount, joint 1, shoulder, elbow, elbow offset, wrists 1–3,
        tool tip) and the 4×4 tool-tip frame of wrist 3 (its −y axis is the d6 direction).
    """
    chain = [
        _trans(q[0], q[1], 0.0) @ _rot_z(q[2]) @ _trans(-L_MOUNT, 0.0, H),  # mount
        _trans(0.0, 0.0, D1) @ _rot_z(q[3]),  # joint 1 (vertical axis)
        _trans(0.0, -S1, 0.0) @ _rot_y(q[4]),  # shoulder, s1 sideways
        _trans(0.0, 0.0, A2) @ _rot_y(q[5]),  # elbow, upper arm a2
        _trans(0.0, S3, 0.0),  # elbow offset, back sideways s3
        _trans(0.0, 0.0, A3) @ _rot_y(q[6]),  # wrist 1, forearm a3
        _trans(0.0, -D4, 0.0) @ _rot_z(q[7]),  # wrist 2
        _trans(0.0, 0.0, D5) @ _rot_y(q[8]),  # wrist 3
        _trans(0.0, -D6, 0.0),  # tool tip
    ]
    T = np.eye(4)
    points = []
    for link in chain:
        T = T @ link
        points.append(T[:3, 3].copy())
    return np.array(points), T


def control_points(robot: mmqp.Robot, q: np.ndarray) -> np.ndarray:
    """(9, 3) segment endpoints: every start point, then the last end point."""
    seg = robot.segments(q)
    return np.vstack([seg[:, 0], seg[-1:, 1]])


# --------------------------------------------------------------------------- finite differences
def _unit(n: int, i: int) -> np.ndarray:
    e = np.zeros(n)
    e[i] = 1.0
    return e


def _vee(W: np.ndarray) -> np.ndarray:
    S = 0.5 * (W - W.T)
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def fd_linear(robot: mmqp.Robot, q: np.ndarray, point_of_q, h: float = FD_STEP) -> np.ndarray:
    """(3, nu) central differences of a point along each u = e_i, through ``integrate``."""
    cols = []
    for i in range(robot.nu):
        e = _unit(robot.nu, i)
        plus = point_of_q(robot.integrate(q, e, h))
        minus = point_of_q(robot.integrate(q, -e, h))
        cols.append((plus - minus) / (2.0 * h))
    return np.stack(cols, axis=1)


def fd_angular(robot: mmqp.Robot, q: np.ndarray, rotation_of_q, h: float = FD_STEP) -> np.ndarray:
    """(3, nu) angular velocity from the rotation FD: vee of (R(+h) − R(−h)) Rᵀ / 2h."""
    R = rotation_of_q(q)
    cols = []
    for i in range(robot.nu):
        e = _unit(robot.nu, i)
        plus = rotation_of_q(robot.integrate(q, e, h))
        minus = rotation_of_q(robot.integrate(q, -e, h))
        cols.append(_vee((plus - minus) @ R.T / (2.0 * h)))
    return np.stack(cols, axis=1)


def body_frame(robot: mmqp.Robot, q: np.ndarray, body: str) -> tuple[np.ndarray, np.ndarray]:
    """World position and rotation of ``body`` at q (updating the kinematics first)."""
    robot.ee_pose(q)
    body_id = robot.body_id(body)
    return robot.data.xpos[body_id].copy(), robot.data.xmat[body_id].reshape(3, 3).copy()


def random_q(rng: np.random.Generator) -> np.ndarray:
    return np.concatenate(
        [rng.uniform(-3, 3, 2), rng.uniform(-np.pi, np.pi, 1), rng.uniform(-3, 3, 6)]
    )


# --------------------------------------------------------------------------- 1. kinematics
@settings(max_examples=150, deadline=None)
@given(q=configurations)
def test_control_points_match_independent_ur10_chain(robot, q):
    expected, _ = reference_ur10(q)
    np.testing.assert_allclose(control_points(robot, q), expected, rtol=0, atol=FK_ATOL)


@settings(max_examples=150, deadline=None)
@given(q=configurations)
def test_ee_pose_matches_independent_ur10_chain(robot, q):
    points, T_tool = reference_ur10(q)
    T = robot.ee_pose(q)
    np.testing.assert_allclose(T[:3, 3], points[-1], rtol=0, atol=FK_ATOL)
    z_expected = T_tool[:3, :3] @ np.array([0.0, -1.0, 0.0])  # along d6
    np.testing.assert_allclose(T[:3, 2], z_expected, rtol=0, atol=FK_ATOL)
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), rtol=0, atol=1e-12)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(T[3], [0, 0, 0, 1], rtol=0, atol=0)


def test_segments_are_a_connected_chain(robot):
    seg = robot.segments(random_q(np.random.default_rng(3)))
    assert seg.shape == (8, 2, 3)
    np.testing.assert_allclose(seg[1:, 0], seg[:-1, 1], rtol=0, atol=0)


def test_zero_posture_is_the_candle(robot):
    """Arm straight up: every point above the mount, tool tip at h + d1 + a2 + a3 + d5."""
    points = control_points(robot, np.zeros(9))
    np.testing.assert_allclose(points[0], [-0.227, 0.0, 0.667], rtol=0, atol=FK_ATOL)
    np.testing.assert_allclose(points[-1], [-0.227, -0.2561, 2.0950], rtol=0, atol=FK_ATOL)
    np.testing.assert_allclose(robot.ee_pose(np.zeros(9))[:3, 2], [0, -1, 0], rtol=0, atol=FK_ATOL)


def _mjcf_chain() -> dict[str, tuple[np.ndarray, str | None]]:
    """Body or site name -> (pos, joint axis) read straight from the shipped XML."""
    out = {}
    for element in ET.parse(MODEL_PATH).getroot().iter():
        if element.tag not in ("body", "site"):
            continue
        pos = np.array([float(v) for v in element.get("pos", "0 0 0").split()])
        joint = element.find("joint")
        out[element.get("name")] = (pos, None if joint is None else joint.get("axis"))
    return out


def test_mjcf_offsets_are_table_1():
    """Confirms the reference chain reads the MJCF the same way: offsets and joint axes."""
    chain = _mjcf_chain()
    expected = {
        "cp_mount": ((-L_MOUNT, 0, H), None),
        "shoulder_link": ((-L_MOUNT, 0, H + D1), "0 0 1"),
        "upper_arm_link": ((0, -S1, 0), "0 1 0"),
        "forearm_link": ((0, 0, A2), "0 1 0"),
        "cp_elbow_offset": ((0, S3, 0), None),
        "wrist_1_link": ((0, S3, A3), "0 1 0"),
        "wrist_2_link": ((0, -D4, 0), "0 0 1"),
        "wrist_3_link": ((0, 0, D5), "0 1 0"),
        "cp_tool": ((0, -D6, 0), None),
    }
    for name, (pos, axis) in expected.items():
        np.testing.assert_allclose(chain[name][0], pos, rtol=0, atol=1e-12, err_msg=name)
        assert chain[name][1] == axis, name


# --------------------------------------------------------------------------- 2. Jacobians
@settings(max_examples=30, deadline=None)
@given(q=configurations)
def test_ee_jacobian_matches_finite_differences(robot, q):
    jac = robot.ee_jacobian(q)
    assert jac.shape == (6, robot.nu)
    lin = fd_linear(robot, q, lambda qq: robot.ee_pose(qq)[:3, 3])
    ang = fd_angular(robot, q, lambda qq: robot.ee_pose(qq)[:3, :3])
    np.testing.assert_allclose(jac[:3], lin, rtol=0, atol=JAC_ATOL)
    np.testing.assert_allclose(jac[3:], ang, rtol=0, atol=JAC_ATOL)


@pytest.mark.parametrize("body", ["base", *ARM_BODIES])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_point_jacobian_matches_finite_differences(robot, body, seed):
    rng = np.random.default_rng(seed)
    q = random_q(rng)
    p_body = rng.uniform(-0.5, 0.5, 3)  # a point rigidly attached to the body

    def p_world(qq: np.ndarray) -> np.ndarray:
        pos, rot = body_frame(robot, qq, body)
        return pos + rot @ p_body

    jac = robot.point_jacobian(q, body, p_world(q))
    assert jac.shape == (3, robot.nu)
    np.testing.assert_allclose(jac, fd_linear(robot, q, p_world), rtol=0, atol=JAC_ATOL)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobians_of_many_points_are_each_points_own(robot, seed):
    """``jacobians_qu`` of k points at once gives each point :meth:`Robot.jacobian_u`'s bits
    in u, and MuJoCo's own J_P in q̇."""
    rng = np.random.default_rng(seed)
    q = random_q(rng)
    bodies = [robot.body_id(b) for b in rng.choice(["base", *ARM_BODIES], size=5)]
    points = list(rng.uniform(-1.5, 1.5, (5, 3)))
    jac_q, jac = robot.jacobians_qu(q, bodies, points)
    assert jac_q.shape == (5, 3, robot.model.nv) and jac.shape == (5, 3, robot.nu)
    for i, (body, point) in enumerate(zip(bodies, points, strict=True)):
        assert np.array_equal(jac[i], robot.jacobian_u(q, body, point))
        assert np.array_equal(jac_q[i], robot._jacp)  # the buffer jacobian_u filled


@settings(max_examples=50, deadline=None)
@given(q=configurations, p=arrays(np.float64, 3, elements=st.floats(-3, 3, **finite)))
def test_base_point_jacobian_is_eq_6(robot, q, p):
    """A base point moves with v along the heading plus ω × (p − p_base); the arm is idle."""
    jac = robot.point_jacobian(q, "base", p)
    c, s = np.cos(q[2]), np.sin(q[2])
    expected = np.zeros((3, robot.nu))
    expected[:2, 0] = (c, s)
    expected[:2, 1] = (-(p[1] - q[1]), p[0] - q[0])
    np.testing.assert_allclose(jac, expected, rtol=0, atol=1e-12)


# Regression: Robot.from_mjcf once tagged a (start_site, end_site) segment with the end site's
# body, which rotates about the end site but does not carry the segment (a spurious Jacobian
# column for the next joint on segments 2, 4, 5 and 6 of the UR10).
@pytest.mark.parametrize("index", range(8))
def test_segment_body_carries_its_segment(robot, index):
    q = random_q(np.random.default_rng(11))

    def midpoint(qq: np.ndarray) -> np.ndarray:
        return robot.segments(qq)[index].mean(axis=0)

    body = robot.segment_bodies[index]
    jac = robot.point_jacobian(q, body, midpoint(q))
    np.testing.assert_allclose(
        jac,
        fd_linear(robot, q, midpoint),
        rtol=0,
        atol=JAC_ATOL,
        err_msg=f"segment {robot.segment_specs[index].name} tagged with body '{body}'",
    )


# --------------------------------------------------------------------------- 3. the base
@settings(max_examples=200, deadline=None)
@given(q=configurations, u=velocities)
def test_base_velocity_has_no_lateral_component(robot, q, u):
    qdot = robot.base_map(q) @ u
    theta = q[2]
    assert abs(-np.sin(theta) * qdot[0] + np.cos(theta) * qdot[1]) <= 1e-12
    assert np.hypot(qdot[0], qdot[1]) == pytest.approx(abs(u[0]), abs=1e-12)
    np.testing.assert_allclose(qdot[2:], u[1:], rtol=0, atol=0)


@settings(max_examples=200, deadline=None)
@given(v=st.floats(-3, 3, **finite), omega=st.floats(-10, 10, **finite))
def test_wheel_speed_round_trip(robot, v, omega):
    np.testing.assert_allclose(
        robot.base_twist(*robot.wheel_speeds(v, omega)), [v, omega], rtol=0, atol=1e-12
    )


def test_wheel_speeds_known_values(robot):
    """Eq. (3): equal wheels drive straight, opposite wheels spin in place."""
    R, D = robot.base.wheel_radius, robot.base.wheel_separation
    np.testing.assert_allclose(robot.wheel_speeds(1.0, 0.0), [1 / R, 1 / R], rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        robot.wheel_speeds(0.0, 1.0), [-D / (2 * R), D / (2 * R)], rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(robot.base_twist(-1.0, 1.0), [0.0, 2 * R / D], rtol=0, atol=1e-15)


def fine_integration(pose: np.ndarray, v: float, omega: float, dt: float, n: int = 20000):
    """The unicycle over n substeps, each advanced along the heading at its midpoint.

    θ is linear in time, so the midpoint heading is exact; the scheme is second order (plain
    Euler, first order, would need ~10⁸ substeps to reach 1e-6 at large ω).
    """
    h = dt / n
    theta_mid = pose[2] + omega * h * (np.arange(n) + 0.5)
    return np.array(
        [
            pose[0] + h * v * np.sum(np.cos(theta_mid)),
            pose[1] + h * v * np.sum(np.sin(theta_mid)),
            pose[2] + omega * dt,
        ]
    )


@pytest.mark.parametrize(
    ("v", "omega", "dt"),
    [
        (0.8, 1e-12, 1.0),
        (0.8, -1e-12, 0.5),
        (1.2, 0.4, 1.0),
        (-0.6, -3.0, -0.9),
        (1.5, 25.0, 0.7),
        (0.0, 2.0, 1.0),
    ],
)
def test_integrate_matches_fine_integration(robot, v, omega, dt):
    q = np.r_[0.4, -1.3, 2.5, np.linspace(-1, 1, 6)]
    u = np.r_[v, omega, np.linspace(0.3, -0.5, 6)]
    out = robot.integrate(q, u, dt)
    np.testing.assert_allclose(out[:3], fine_integration(q[:3], v, omega, dt), rtol=0, atol=1e-6)
    np.testing.assert_allclose(out[3:], q[3:] + u[2:] * dt, rtol=0, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(
    q=configurations,
    u=velocities,
    omega=st.floats(-30, 30, **finite),
    dt=st.floats(-1, 1, **finite),
)
def test_integrate_matches_fine_integration_random(robot, q, u, omega, dt):
    u = u.copy()
    u[1] = omega
    out = robot.integrate(q, u, dt)
    np.testing.assert_allclose(out[:3], fine_integration(q[:3], u[0], omega, dt), rtol=0, atol=1e-6)


@settings(max_examples=100, deadline=None)
@given(q=configurations, v=st.floats(-3, 3, **finite), dt=st.floats(-2, 2, **finite))
def test_integrate_without_rotation_is_a_straight_line(robot, q, v, dt):
    u = np.zeros(robot.nu)
    u[0] = v
    out = robot.integrate(q, u, dt)
    assert out[2] == q[2]
    heading = np.array([np.cos(q[2]), np.sin(q[2])])
    np.testing.assert_allclose(out[:2], q[:2] + v * dt * heading, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[3:], q[3:], rtol=0, atol=0)


@pytest.mark.parametrize("factor", [1 - 1e-6, 1 + 1e-6, 0.5, 3.0])
def test_integrate_is_the_exact_arc_near_the_series_switch(robot, factor):
    """The chord factor switches to its series at |ω·dt/2| = 1e-4; both sides are the arc."""
    dt, v, theta = 1.0, 1.3, 0.7
    omega = 2e-4 * factor / dt
    q = np.r_[0.1, 0.2, theta, np.zeros(6)]
    u = np.r_[v, omega, np.zeros(6)]
    r = v / omega
    expected = [
        0.1 + r * (np.sin(theta + omega * dt) - np.sin(theta)),
        0.2 - r * (np.cos(theta + omega * dt) - np.cos(theta)),
        theta + omega * dt,
    ]
    np.testing.assert_allclose(robot.integrate(q, u, dt)[:3], expected, rtol=0, atol=1e-11)


def test_integrate_forward_then_backward_returns(robot):
    q = random_q(np.random.default_rng(5))
    u = np.r_[0.7, 1.9, np.full(6, 0.2)]
    back = robot.integrate(robot.integrate(q, u, 0.3), u, -0.3)
    np.testing.assert_allclose(back, q, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- 4. from_mjcf
ARM7_XML = """
<mujoco model="cart_with_7dof_arm">
  <compiler angle="radian"/>
  <option><flag contact="disable" gravity="disable"/></option>
  <worldbody>
    <body name="cart">
      <joint name="cart_x" type="slide" axis="1 0 0"/>
      <joint name="cart_y" type="slide" axis="0 1 0"/>
      <joint name="cart_yaw" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.3 0.2 0.1" pos="0 0 0.1"/>
      <site name="s0" pos="0.1 0 0.2"/>
      <body name="link1" pos="0.1 0 0.3">
        <joint name="j1" axis="0 0 1"/>
        <geom type="sphere" size="0.04"/>
        <site name="s1"/>
        <body name="link2" pos="0 0 0.2">
          <joint name="j2" axis="0 1 0" range="-2 2"/>
          <geom type="sphere" size="0.04"/>
          <site name="s2"/>
          <body name="link3" pos="0 0 0.3">
            <joint name="j3" axis="0 0 1"/>
            <geom type="sphere" size="0.04"/>
            <site name="s3"/>
            <body name="link4" pos="0 0 0.3">
              <joint name="j4" axis="0 1 0"/>
              <geom type="sphere" size="0.04"/>
              <site name="s4"/>
              <body name="link5" pos="0 0 0.25">
                <joint name="j5" axis="0 0 1"/>
                <geom type="sphere" size="0.04"/>
                <site name="s5"/>
                <body name="link6" pos="0 0 0.25">
                  <joint name="j6" axis="0 1 0"/>
                  <geom type="sphere" size="0.04"/>
                  <site name="s6"/>
                  <body name="link7" pos="0 0 0.1">
                    <joint name="j7" axis="0 0 1"/>
                    <geom type="sphere" size="0.03"/>
                    <site name="s7"/>
                    <site name="tip" pos="0 0 0.08" quat="0 1 0 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
ARM7_JOINTS = tuple(f"j{i}" for i in range(1, 8))
ARM7_BASE = ("cart_x", "cart_y", "cart_yaw")
ARM7_SEGMENTS = [(f"s{i}", f"s{i + 1}") for i in range(7)] + [("s7", "tip")]


@pytest.fixture(scope="module")
def arm7_path(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("arm7") / "arm7.xml"
    path.write_text(ARM7_XML)
    return path


@pytest.fixture(scope="module")
def arm7(arm7_path) -> mmqp.Robot:
    return mmqp.Robot.from_mjcf(arm7_path, ARM7_BASE, ARM7_JOINTS, "tip", ARM7_SEGMENTS)


Q7 = np.array([0.3, -0.2, 0.6, 0.2, -0.4, 0.3, 0.9, -0.2, 0.5, 0.1])


def test_from_mjcf_sizes(arm7):
    assert (arm7.nq, arm7.nu, arm7.n_arm) == (10, 9, 7)
    assert arm7.ee_jacobian(Q7).shape == (6, 9)
    assert arm7.base_map(Q7).shape == (10, 9)
    assert arm7.segments(Q7).shape == (8, 2, 3)
    assert len(arm7.segment_bodies) == 8
    np.testing.assert_allclose(arm7.home, np.zeros(10), rtol=0, atol=0)
    np.testing.assert_allclose(arm7.joint_range[1], [-2, 2], rtol=0, atol=0)
    assert np.all(np.isinf(arm7.joint_range[0]))
    assert "nq=10, nu=9" in repr(arm7)


def test_from_mjcf_ee_jacobian_matches_finite_differences(arm7):
    lin = fd_linear(arm7, Q7, lambda qq: arm7.ee_pose(qq)[:3, 3])
    ang = fd_angular(arm7, Q7, lambda qq: arm7.ee_pose(qq)[:3, :3])
    jac = arm7.ee_jacobian(Q7)
    np.testing.assert_allclose(jac[:3], lin, rtol=0, atol=JAC_ATOL)
    np.testing.assert_allclose(jac[3:], ang, rtol=0, atol=JAC_ATOL)


def test_from_mjcf_point_jacobian_matches_finite_differences(arm7):
    p_body = np.array([0.05, -0.02, 0.1])

    def p_world(qq: np.ndarray) -> np.ndarray:
        pos, rot = body_frame(arm7, qq, "link5")
        return pos + rot @ p_body

    jac = arm7.point_jacobian(Q7, "link5", p_world(Q7))
    np.testing.assert_allclose(jac, fd_linear(arm7, Q7, p_world), rtol=0, atol=JAC_ATOL)
    np.testing.assert_allclose(jac[:, 7:], 0.0, rtol=0, atol=0)  # j6, j7 are downstream


def test_from_mjcf_default_footprint_and_custom_geometry(arm7, arm7_path):
    assert arm7.footprint(Q7).shape == (5, 2, 2)
    assert arm7.footprint(Q7, pointed=False).shape == (4, 2, 2)
    custom = mmqp.Robot.from_mjcf(
        arm7_path,
        ARM7_BASE,
        ARM7_JOINTS,
        "tip",
        [Segment("s0", "s1", "link1"), ("s1", "s2", "link1"), ("s2", "s3")],
        footprint=BaseGeometry(length=1.0, width=0.4),
        home=Q7,
    )
    assert custom.segment_bodies[:2] == ("link1", "link1")  # given explicitly
    # s2 -> s3 lies on j3's axis, so both link2 and link3 carry it.
    assert custom.segment_bodies[2] in ("link2", "link3")
    np.testing.assert_allclose(custom.home, Q7, rtol=0, atol=0)
    corners = custom.footprint(np.zeros(10), pointed=False)[:, 0]
    np.testing.assert_allclose(np.abs(corners), np.tile([0.5, 0.2], (4, 1)), rtol=0, atol=1e-15)


def test_from_mjcf_integrate(arm7):
    u = np.r_[0.5, 0.0, np.arange(7) * 0.1]
    out = arm7.integrate(Q7, u, 0.2)
    assert out.shape == (10,)
    heading = np.array([np.cos(Q7[2]), np.sin(Q7[2])])
    np.testing.assert_allclose(out[:2], Q7[:2] + 0.1 * heading, rtol=0, atol=1e-15)
    np.testing.assert_allclose(out[3:], Q7[3:] + 0.2 * u[2:], rtol=0, atol=1e-15)


def test_from_mjcf_inverse_kinematics_reaches_a_reachable_pose(arm7):
    target = arm7.ee_pose(Q7)
    seed = Q7.copy()
    seed[3:] += np.array([0.2, -0.15, 0.1, 0.2, -0.1, 0.15, -0.2])
    q = arm7.inverse_kinematics(target, seed)
    np.testing.assert_allclose(q[:3], Q7[:3], rtol=0, atol=0)  # the base is kept
    np.testing.assert_allclose(arm7.ee_pose(q), target, rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- 5. home posture
HOME_POSE = vector_to_pose([0.5, 0.0, 1.1, np.pi, np.pi, 0.0])


def test_home_end_effector_pose(robot):
    T = robot.ee_pose(robot.home)
    np.testing.assert_allclose(T[:3, 3], [0.5, 0.0, 1.1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(T[:3, :3], np.diag([1.0, -1.0, -1.0]), rtol=0, atol=1e-9)
    np.testing.assert_allclose(robot.home[:3], 0.0, rtol=0, atol=0)


def test_home_posture_is_elbow_up(robot):
    seg = robot.segments(robot.home)
    assert robot.segment_specs[3].start_site == "cp_elbow"
    assert seg[3, 0, 2] == pytest.approx(1.40, abs=0.02)
    np.testing.assert_allclose(seg[5, 0], [0.36, 0.09, 1.19], rtol=0, atol=0.02)  # wrist 1
    wrist3, tool = seg[7]
    np.testing.assert_allclose(wrist3[:2], tool[:2], rtol=0, atol=1e-6)
    assert wrist3[2] > tool[2]


def test_home_is_found_from_the_default_seed(robot):
    q = robot.inverse_kinematics(HOME_POSE, np.r_[0.0, 0.0, 0.0, UR10_HOME_SEED])
    np.testing.assert_allclose(robot.ee_pose(q), HOME_POSE, rtol=0, atol=1e-9)
    np.testing.assert_allclose(q, robot.home, rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- 6. footprint
def test_sizes(robot):
    assert (robot.nq, robot.nu) == (9, 8)
    assert robot.base_map(robot.home).shape == (9, 8)
    assert robot.arm_joints == (
        "shoulder_pan",
        "shoulder_lift",
        "elbow",
        "wrist_1",
        "wrist_2",
        "wrist_3",
    )


def test_footprint_edge_counts_and_closure(robot):
    q = np.r_[1.3, -2.1, 0.7, np.zeros(6)]
    for pointed, count in ((False, 4), (True, 5)):
        edges = robot.footprint(q, pointed=pointed)
        assert edges.shape == (count, 2, 2)
        np.testing.assert_allclose(edges[:, 1], np.roll(edges[:, 0], -1, axis=0), rtol=0, atol=0)


@pytest.mark.parametrize("pointed", [False, True])
def test_outline_edges_placed_at_the_base_pose_are_the_footprint(robot, pointed):
    q = np.r_[1.3, -2.1, 0.7, np.zeros(6)]
    outline = robot.outline_edges(pointed=pointed)
    c, s = np.cos(q[2]), np.sin(q[2])
    placed = outline @ np.array([[c, s], [-s, c]]) + q[:2]
    np.testing.assert_allclose(placed, robot.footprint(q, pointed=pointed), rtol=0, atol=1e-15)
    assert not outline.flags.writeable  # cached and shared by every tick
    assert robot.outline_edges(pointed=pointed) is outline


def test_rectangle_corners_in_world(robot):
    q = np.r_[1.3, -2.1, 0.7, np.zeros(6)]
    c, s = np.cos(0.7), np.sin(0.7)
    forward, left = np.array([c, s]), np.array([-s, c])
    corners = robot.footprint(q, pointed=False)[:, 0]
    for sx in (-1, 1):
        for sy in (-1, 1):
            corner = q[:2] + sx * BASE_L / 2 * forward + sy * BASE_D / 2 * left
            assert np.min(np.linalg.norm(corners - corner, axis=1)) < 1e-12


@pytest.mark.parametrize("alpha_deg", [40.0, 50.0, 33.2, 89.0])
@pytest.mark.parametrize("q_base", [(0.0, 0.0, 0.0), (1.3, -2.1, 0.7), (-4.0, 2.5, -2.9)])
def test_pointed_tip_position(robot, alpha_deg, q_base):
    q = np.r_[q_base, np.zeros(6)]
    alpha = np.radians(alpha_deg)
    vertices = robot.footprint(q, pointed=True, alpha_mp=alpha)[:, 0]
    heading = np.array([np.cos(q[2]), np.sin(q[2])])
    tip = vertices[np.argmax((vertices - q[:2]) @ heading)]
    ahead = BASE_D / 2 * np.tan(alpha) + BASE_L / 2
    np.testing.assert_allclose(tip, q[:2] + ahead * heading, rtol=0, atol=1e-12)


def test_default_alpha_is_40_degrees(robot):
    q = np.r_[0.5, 0.5, 1.0, np.zeros(6)]
    np.testing.assert_allclose(
        robot.footprint(q), robot.footprint(q, True, np.radians(40.0)), rtol=0, atol=0
    )


def test_alpha_min_is_atan_d_over_l(robot):
    assert np.degrees(robot.base.alpha_min) == pytest.approx(33.09, abs=0.01)


@pytest.mark.parametrize("alpha", [np.radians(30.0), np.arctan2(BASE_D, BASE_L), np.radians(33.0)])
def test_too_small_alpha_raises_eq_10(robot, alpha):
    with pytest.raises(mmqp.InvalidInputError, match=r"Eq\. \(?10") as info:
        robot.footprint(robot.home, pointed=True, alpha_mp=alpha)
    assert isinstance(info.value, ValueError)
    with pytest.raises(mmqp.InvalidInputError, match=r"Eq\. \(?10"):
        robot.base.outline(pointed=True, alpha_mp=alpha)


# The message cites the equation in the house style (STYLE.md: "Eq. (17)").
def test_too_small_alpha_message_cites_eq_10_in_house_style(robot):
    with pytest.raises(mmqp.InvalidInputError, match=re.escape("Eq. (10)")):
        robot.footprint(robot.home, pointed=True, alpha_mp=np.radians(30.0))


def test_too_small_alpha_raises_naming_the_bound(robot):
    with pytest.raises(mmqp.InvalidInputError, match=r"atan\(D/L\) = 33\.09 deg"):
        robot.footprint(robot.home, alpha_mp=np.radians(30.0))
    with pytest.raises(mmqp.InvalidInputError, match=r"alpha_mp = 90\.00 deg"):
        robot.footprint(robot.home, alpha_mp=np.pi / 2)


def test_rectangle_ignores_alpha(robot):
    assert robot.footprint(robot.home, pointed=False, alpha_mp=0.1).shape == (4, 2, 2)


# --------------------------------------------------------------------------- 7. bad input
@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda r: r.ee_pose(np.zeros(8)), r"q must have shape \(9,\), got \(8,\)"),
        (lambda r: r.ee_pose(np.zeros((1, 9))), r"q must have shape \(9,\), got \(1, 9\)"),
        (lambda r: r.segments(np.r_[np.nan, np.zeros(8)]), "q must be finite"),
        (lambda r: r.ee_jacobian(np.r_[np.inf, np.zeros(8)]), "q must be finite"),
        (lambda r: r.integrate(np.zeros(9), np.zeros(9), 0.1), r"u must have shape \(8,\)"),
        (lambda r: r.integrate(np.zeros(9), np.r_[np.nan, np.zeros(7)], 0.1), "u must be finite"),
        (lambda r: r.integrate(np.zeros(9), np.r_[np.inf, np.zeros(7)], 0.1), "u must be finite"),
        (lambda r: r.check_u(np.full(8, -np.inf)), "u must be finite"),
        (
            lambda r: r.point_jacobian(np.zeros(9), "base", [0, 0]),
            r"p_world must have shape \(3,\)",
        ),
        (lambda r: r.point_jacobian(np.zeros(9), "base", [0, np.nan, 0]), "p_world must be finite"),
        (lambda r: r.wheel_speeds(np.nan, 0.0), "must be finite"),
        (lambda r: r.base_twist(0.0, np.inf), "must be finite"),
        (lambda r: r.base_map(np.zeros(3)), r"q must have shape \(9,\)"),
        (lambda r: r.footprint(np.zeros(2)), r"q must have shape \(9,\)"),
        (lambda r: r.inverse_kinematics(np.eye(3)), "pose_target must be a finite 4x4 matrix"),
        (lambda r: r.inverse_kinematics(np.full((4, 4), np.nan)), "pose_target must be a finite"),
    ],
)
def test_bad_arrays_raise_invalid_input(robot, call, match):
    with pytest.raises(mmqp.InvalidInputError, match=match) as info:
        call(robot)
    assert isinstance(info.value, mmqp.MmqpError)
    assert isinstance(info.value, ValueError)


def test_unknown_body_lists_alternatives(robot):
    with pytest.raises(mmqp.UnknownNameError, match="body 'nope' does not exist") as info:
        robot.point_jacobian(robot.home, "nope", [0.0, 0.0, 1.0])
    message = str(info.value)
    assert "Available body names" in message
    for body in ("base", *ARM_BODIES):
        assert f"'{body}'" in message
    assert isinstance(info.value, mmqp.MmqpError)
    assert isinstance(info.value, KeyError)
    with pytest.raises(mmqp.UnknownNameError, match="body 'wrist4' does not exist"):
        robot.body_id("wrist4")


UR10_BASE = ("base_x", "base_y", "base_yaw")
UR10_ARM = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
UR10_SEGMENTS = [("cp_mount", "cp_joint1"), ("cp_joint1", "cp_shoulder")]


def test_from_mjcf_unknown_ee_site_lists_alternatives():
    with pytest.raises(mmqp.UnknownNameError, match="site 'flange' does not exist") as info:
        mmqp.Robot.from_mjcf(MODEL_PATH, UR10_BASE, UR10_ARM, "flange", UR10_SEGMENTS)
    assert "Available site names" in str(info.value)
    assert "'cp_tool'" in str(info.value) and "'ee'" in str(info.value)


def test_from_mjcf_unknown_arm_joint_lists_alternatives():
    arm = ("shoulder_pan", "shoulder_lift", "elbw", "wrist_1", "wrist_2", "wrist_3")
    with pytest.raises(mmqp.UnknownNameError, match="joint 'elbw' does not exist") as info:
        mmqp.Robot.from_mjcf(MODEL_PATH, UR10_BASE, arm, "ee", UR10_SEGMENTS)
    assert "Available joint names" in str(info.value)
    assert "'elbow'" in str(info.value)


@pytest.mark.parametrize(
    ("segments", "match"),
    [
        ([("cp_mount", "cp_nope")], "site 'cp_nope' does not exist"),
        ([("cp_nope", "cp_mount")], "site 'cp_nope' does not exist"),
        ([("cp_mount", "cp_joint1", "no_body")], "body 'no_body' does not exist"),
    ],
)
def test_from_mjcf_unknown_segment_names(segments, match):
    with pytest.raises(mmqp.UnknownNameError, match=match):
        mmqp.Robot.from_mjcf(MODEL_PATH, UR10_BASE, UR10_ARM, "ee", segments)


def test_from_mjcf_missing_file(tmp_path):
    missing = tmp_path / "no_such_robot.xml"
    with pytest.raises(mmqp.InvalidInputError, match=r"no_such_robot\.xml' does not exist"):
        mmqp.Robot.from_mjcf(missing, UR10_BASE, UR10_ARM, "ee", UR10_SEGMENTS)


def test_from_mjcf_malformed_file(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(mmqp.InvalidInputError, match="MuJoCo could not load"):
        mmqp.Robot.from_mjcf(bad, UR10_BASE, UR10_ARM, "ee", UR10_SEGMENTS)


def test_from_mjcf_wrong_joint_layout():
    with pytest.raises(mmqp.InvalidInputError, match="base_joints must name 3 joints"):
        mmqp.Robot.from_mjcf(MODEL_PATH, ("base_x", "base_y"), UR10_ARM, "ee", UR10_SEGMENTS)
    with pytest.raises(mmqp.InvalidInputError, match="exactly base_joints \\+ arm_joints"):
        mmqp.Robot.from_mjcf(MODEL_PATH, UR10_BASE, UR10_ARM[::-1], "ee", UR10_SEGMENTS)
    with pytest.raises(mmqp.InvalidInputError, match="exactly base_joints \\+ arm_joints"):
        mmqp.Robot.from_mjcf(MODEL_PATH, UR10_BASE, UR10_ARM[:5], "ee", UR10_SEGMENTS)


def test_from_mjcf_bad_home():
    with pytest.raises(mmqp.InvalidInputError, match=r"home must have shape \(9,\)"):
        mmqp.Robot.from_mjcf(MODEL_PATH, UR10_BASE, UR10_ARM, "ee", UR10_SEGMENTS, home=np.zeros(3))


@pytest.mark.parametrize("field", ["length", "width", "height", "wheel_radius", "wheel_separation"])
@pytest.mark.parametrize("value", [0.0, -0.5, np.nan, np.inf])
def test_base_geometry_rejects_bad_dimensions(field, value):
    with pytest.raises(mmqp.InvalidInputError, match=f"BaseGeometry.{field} must be a finite"):
        BaseGeometry(**{field: value})


def test_inverse_kinematics_unreachable_raises(robot):
    far = vector_to_pose([5.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    with pytest.raises(mmqp.MmqpError, match=r"did not converge .* within 20 iterations"):
        robot.inverse_kinematics(far, robot.home, max_iter=20)


def test_integrate_is_python_floats_bit_for_bit(robot):
    """The compiled step gives the floats of the same step in Python's floats (CPython's
    math.sin/cos and ``** 2``, its products and sums), on the arc and on the series side of
    the chord factor's switch."""

    def python_step(q, u, dt):
        (x, y, theta, *arm), (v, omega, *rates) = q.tolist(), u.tolist()
        half = 0.5 * (omega * dt)
        chord = 1.0 - half**2 / 6.0 if abs(half) < 1e-4 else math.sin(half) / half
        heading, dist = theta + half, v * dt * chord
        base = [x + dist * math.cos(heading), y + dist * math.sin(heading), theta + omega * dt]
        return base + [a + rate * dt for a, rate in zip(arm, rates, strict=True)]

    rng = np.random.default_rng(11)
    for _ in range(20000):
        q, u = rng.uniform(-6.0, 6.0, robot.nq), rng.uniform(-2.0, 2.0, robot.nu)
        u[1] *= 10.0 ** -float(rng.integers(0, 8))  # both sides of |ω·dt/2| = 1e-4
        dt = 0.002 if rng.random() < 0.5 else float(rng.uniform(-1.0, 1.0))
        assert robot.integrate(q, u, dt).tolist() == python_step(q, u, dt)
    with pytest.raises(ValueError):
        robot.integrate(np.zeros(robot.nq), np.zeros(robot.nq), 0.1, check=False)


def _with(q: np.ndarray, value: float) -> np.ndarray:
    bad = q.copy()
    bad[3] = value
    return bad


@pytest.mark.parametrize(
    "change",
    [lambda q: np.append(q, 0.0), lambda q: q[:-1], lambda q: _with(q, np.nan),
     lambda q: _with(q, -np.inf)],
)  # fmt: skip
def test_update_refuses_a_float64_q_as_check_q(change):
    """Robot.update's fast path (a float64 vector) refuses what check_q refuses, with its
    message, and leaves the kinematics where they were."""
    robot = mmqp.Robot.mir100_ur10()
    q = np.linspace(0.1, 0.5, robot.nq)
    robot.update(q)
    before = robot.data.site_xpos.copy()
    bad = change(q)
    with pytest.raises(mmqp.errors.InvalidInputError) as expected:
        robot.check_q(bad)
    with pytest.raises(mmqp.errors.InvalidInputError, match=re.escape(str(expected.value))):
        robot.update(bad)
    np.testing.assert_array_equal(robot.data.site_xpos, before)
