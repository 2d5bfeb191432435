"""The damper stage's compiled helpers give the bits of the plain-float formulas they replace."""

from __future__ import annotations

import math

import numpy as np

from mmqp.control import dampers
from mmqp.control.situation import smooth_step


def _lag_reverse_in_floats(
    error: np.ndarray, jac_ee: np.ndarray, theta: float, beyond_turn: bool
) -> float:
    """:func:`mmqp.control.dampers._lag_reverse` in Python's floats (as it was written)."""
    hx, hy = math.cos(theta), math.sin(theta)
    ex, ey, _ = error[:3].tolist()
    if beyond_turn:
        wx, wy = jac_ee[:2, 1].tolist()
        ww = wx * wx + wy * wy
        if ww > 1e-12:
            k = (hx * wx + hy * wy) / ww
            hx, hy = hx - k * wx, hy - k * wy
            scale = 1.0 / max(hx * hx + hy * hy, dampers.REVERSE_LAG_SIN**2)
            hx, hy = scale * hx, scale * hy
    return smooth_step(-(ex * hx + ey * hy) / dampers.REVERSE_LAG)


def test_the_lag_reverse_kernel_has_the_bits_of_plain_floats() -> None:
    rng = np.random.default_rng(7)
    for i in range(20_000):
        error = rng.normal(size=6) * rng.choice([1e-3, 0.02, 0.1, 1.0])
        jac_ee = rng.normal(size=(6, 8)) * rng.choice([1e-7, 1e-3, 1.0])
        theta = float(rng.uniform(-50.0, 50.0) if i % 2 else rng.uniform(-4.0, 4.0))
        for beyond_turn in (True, False):
            c, s = math.cos(theta), math.sin(theta)
            got = dampers._lag_reverse(error, jac_ee, c, s, beyond_turn)
            want = _lag_reverse_in_floats(error, jac_ee, theta, beyond_turn)
            assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)
