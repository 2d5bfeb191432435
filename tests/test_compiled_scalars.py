"""The compiled scalar laws (radii, gains, time law) have the bits of CPython's arithmetic on the same formulas."""

from __future__ import annotations

import math
import sys

import numpy as np

from mmqp.geometry.gains import (
    Radii,
    cosine_step,
    cpython_hypot,
    gain_end_effector,
    gain_homogeneous,
    gain_repulsion,
    homogeneous_gain,
    libm_square,
    radii_of,
    repulsion_gain,
    safety_radii,
)
from mmqp.geometry.trajectories import base_path_point, base_reference_at, quintic


def test_libm_square_is_cpythons_power_of_two():
    """x ** 2 in CPython is libm's pow(x, 2.0), an ulp away from x·x for some inputs."""
    xs = np.random.default_rng(0).uniform(-3.0, 3.0, 20_000).tolist()
    assert [libm_square(x) for x in xs] == [x**2 for x in xs]
    assert any(x * x != x**2 for x in xs)  # (the inputs do tell the two apart)
    assert math.isnan(libm_square(math.nan))


def test_radii_and_gains_have_cpythons_bits():
    """The compiled radii and gains against the same formulas in CPython, 20 000 inputs."""
    rng = np.random.default_rng(1)
    r_inf, r_sup, v_inf, v_sup = 0.3, 0.6, 0.1, 1.0
    for v, u, w in rng.uniform(0.0, 1.0, (20_000, 3)).tolist():
        v_obstacle = -0.5 + 2.5 * v
        ratio = (v_obstacle - v_inf) / (v_sup - v_inf)
        ratio = min(max(ratio, 0.0), 1.0)
        r_min = r_inf + ratio * (r_sup - r_inf)
        r = 4.0 / 3.0 * r_min
        expected = Radii(r_min, 0.5 * (r_min + r), r)
        assert radii_of(v_obstacle, r_inf, r_sup, v_inf, v_sup) == tuple(expected)
        assert safety_radii(v_obstacle, r_inf, r_sup, v_inf, v_sup) == expected
        r_m = expected.r_m
        d = r_min + (r - r_min) * (1.2 * u - 0.1)  # mostly between r_min and r
        d_ee = r_m + (r - r_m) * (1.2 * w - 0.1)
        a_v = 0.0 if d >= r else (1.0 if d <= r_min else ((d - r) / (r_min - r)) ** 2)

        a_h = 0.0 if d_ee <= r_m else _cosine_step(d, r_m, r)
        assert repulsion_gain(d, r_min, r) == gain_repulsion(d, expected) == a_v
        assert cosine_step(d_ee, r_m, r) == gain_end_effector(d_ee, expected)
        assert cosine_step(d_ee, r_m, r) == _cosine_step(d_ee, r_m, r)
        assert homogeneous_gain(d, d_ee, r_m, r) == gain_homogeneous(d, d_ee, expected) == a_h


def _cosine_step(x: float, r_m: float, r: float) -> float:
    if x <= r_m:
        return 1.0
    return 0.0 if x >= r else 0.5 * (1.0 + math.cos(math.pi * (x - r_m) / (r - r_m)))


def test_quintic_has_cpythons_bits():
    """The compiled time law against its formula in CPython (pow for the powers), 20 000
    times, the clipped ends included."""
    rng = np.random.default_rng(2)
    for duration, x in rng.uniform(0.0, 1.0, (20_000, 2)).tolist():
        duration = 0.5 + 40.0 * duration
        t = (1.2 * x - 0.1) * duration
        tau = min(max(t / duration, 0.0), 1.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        s_dot = 30.0 * tau**2 * (1.0 - tau) ** 2 / duration
        assert quintic(t, duration) == (s, s_dot)


def test_cpython_hypot_is_cpythons_math_hypot():
    """The compiled hypot against ``math.hypot`` (CPython 3.11's vector_norm; libm's hypot
    differs in the last bit for about one input in a thousand), 400 000 inputs over 16
    decades and the edge values (zeros, subnormals, the largest double, inf, NaN)."""
    rng = np.random.default_rng(3)
    n = 200_000
    scale = 10.0 ** rng.integers(-8, 8, (2, n))
    xs, ys = np.concatenate([rng.normal(size=(2, n)) * scale, rng.uniform(-3, 3, (2, n))], 1)
    pairs = list(zip(xs.tolist(), ys.tolist(), strict=True))
    got, expected = (np.array([f(x, y) for x, y in pairs]) for f in (cpython_hypot, math.hypot))
    if sys.version_info[:2] == (3, 11):  # the version whose vector_norm the kernel follows
        assert got.tolist() == expected.tolist()
    else:  # another CPython may round its own way: within one unit in the last place
        assert np.all(np.abs(got - expected) <= np.spacing(expected))
    assert any(np.hypot(x, y) != math.hypot(x, y) for x, y in pairs[:20_000])  # (told apart)
    edges = [0.0, -0.0, 5e-324, -5e-324, 3e-320, 1e-310, 2.2250738585072014e-308, 1e-300]
    edges += [1.0, -4.0, 1e300, 1.7976931348623157e308, -1.7976931348623157e308, math.inf]
    edges += [-math.inf, math.nan]
    for x in edges:
        for y in edges:
            expected = math.hypot(x, y)
            got = cpython_hypot(x, y)
            assert (
                got == expected
                or (math.isnan(got) and math.isnan(expected))
                or (sys.version_info[:2] != (3, 11) and abs(got - expected) <= math.ulp(expected))
            )


def _base_reference_python(
    pose_i: np.ndarray, pose_f: np.ndarray, k: float, s: float, s_dot: float
) -> tuple[list[float], list[float], float, float]:
    """Eqs. (4)–(5) and the base reference in CPython's arithmetic (the code the compiled
    one replaced): the path's six values, the pose, v_r, ω_r."""
    (xi, yi, thi), (xf, yf, thf) = pose_i.tolist(), pose_f.tolist()
    ax, bx = k * math.cos(thf) - 3.0 * xf, k * math.cos(thi) + 3.0 * xi
    ay, by = k * math.sin(thf) - 3.0 * yf, k * math.sin(thi) + 3.0 * yi
    r = s - 1.0
    p0, p1, p2, p3 = -(r**3), s**3, s * s * r, s * r * r
    d0, d1, d2, d3 = -3.0 * r * r, 3.0 * s * s, 3.0 * s * s - 2.0 * s, 3.0 * s * s - 4.0 * s + 1.0
    c0, c1, c2, c3 = -6.0 * r, 6.0 * s, 6.0 * s - 2.0, 6.0 * s - 4.0
    path = [
        p0 * xi + p1 * xf + p2 * ax + p3 * bx, p0 * yi + p1 * yf + p2 * ay + p3 * by,
        d0 * xi + d1 * xf + d2 * ax + d3 * bx, d0 * yi + d1 * yf + d2 * ay + d3 * by,
        c0 * xi + c1 * xf + c2 * ax + c3 * bx, c0 * yi + c1 * yf + c2 * ay + c3 * by,
    ]  # fmt: skip
    speed_s = math.hypot(path[2], path[3])
    if speed_s > 1e-12:
        theta = math.atan2(path[3], path[2])
        curvature = (path[2] * path[5] - path[3] * path[4]) / speed_s**3
    else:
        theta, curvature = float(pose_i[2] if s < 0.5 else pose_f[2]), 0.0
    v_r = speed_s * s_dot
    return path, [path[0], path[1], theta], v_r, curvature * v_r


def test_base_reference_has_cpythons_bits():
    """The compiled base path and reference against the same formulas in CPython (pow for
    the cubes, math.hypot), 20 000 random paths and times, the ends (s = 0, 1) and a path
    that stands still (the start and end headings kept)."""
    rng = np.random.default_rng(4)
    cases = []
    for row in rng.uniform(-1.0, 1.0, (20_000, 9)).tolist():
        pose_i = np.array([3.0 * row[0], 3.0 * row[1], math.pi * row[2]])
        pose_f = np.array([3.0 * row[3], 3.0 * row[4], math.pi * row[5]])
        cases.append((pose_i, pose_f, 1.0 + row[6], 0.5 + 0.6 * row[7], row[8]))
    still = np.array([1.0, 2.0, 0.3])
    cases += [(cases[0][0], cases[0][1], 1.2, s, 0.1) for s in (0.0, 1.0)]
    cases += [(still, np.array([1.0, 2.0, -0.4]), 0.0, s, 0.2) for s in (0.2, 0.8)]
    for pose_i, pose_f, k, s, s_dot in cases:
        path, pose, v_r, omega_r = _base_reference_python(pose_i, pose_f, k, s, s_dot)
        assert base_path_point(pose_i, pose_f, k, s).ravel().tolist() == path
        reference = base_reference_at(pose_i, pose_f, k, s, s_dot)
        assert (reference.pose.tolist(), reference.v, reference.omega) == (pose, v_r, omega_r)
