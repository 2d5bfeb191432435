"""The compiled scalar laws (radii, gains, time law) have the bits of CPython's arithmetic on the same formulas."""

from __future__ import annotations

import math

import numpy as np

from mmqp.geometry.gains import (
    Radii,
    cosine_step,
    gain_end_effector,
    gain_homogeneous,
    gain_repulsion,
    homogeneous_gain,
    libm_square,
    radii_of,
    repulsion_gain,
    safety_radii,
)
from mmqp.geometry.trajectories import quintic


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
