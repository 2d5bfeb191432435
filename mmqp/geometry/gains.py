"""Safety radii and the smooth activation gains a_v, a_e, a_h (Section 3, ref. [45] of the paper)."""

from __future__ import annotations

import math
from typing import NamedTuple


class Radii(NamedTuple):
    """The three distances of the safety zone, all in [m]: r_min < r_m < r."""

    r_min: float
    r_m: float
    r: float


def safety_radii(
    v_obstacle: float, r_inf: float, r_sup: float, v_inf: float, v_sup: float
) -> Radii:
    """r_min grows linearly with the obstacle speed from r_inf to r_sup; r = 4/3·r_min.

    Args:
        v_obstacle: Speed of the nearest obstacle relative to the robot in [m/s].
        r_inf: r_min for ``v_obstacle <= v_inf`` in [m].
        r_sup: r_min for ``v_obstacle >= v_sup`` in [m].
        v_inf: Lower speed breakpoint in [m/s].
        v_sup: Upper speed breakpoint in [m/s].
    """
    ratio = (v_obstacle - v_inf) / (v_sup - v_inf)
    # min(max(ratio, 0.0), 1.0) without the builtins' calls (the same object, NaN kept)
    ratio = 0.0 if 0.0 > ratio else (1.0 if 1.0 < ratio else ratio)
    r_min = float(r_inf + ratio * (r_sup - r_inf))
    r = 4.0 / 3.0 * r_min
    return Radii(r_min, 0.5 * (r_min + r), r)


def _cosine_step(d: float, r_m: float, r: float) -> float:
    """1 for d ≤ r_m, 0 for d ≥ r, ½(1 + cos(π(d − r_m)/(r − r_m))) in between."""
    if d <= r_m:
        return 1.0
    if d >= r:
        return 0.0
    return 0.5 * (1.0 + math.cos(math.pi * (d - r_m) / (r - r_m)))


def gain_repulsion(d: float, radii: Radii) -> float:
    """a_v: 0 for d ≥ r, 1 for d ≤ r_min, ((d − r)/(r_min − r))² in between.

    Args:
        d: Distance from the nearest obstacle to the robot's links or base in [m].
        radii: The safety radii.
    """
    if d >= radii.r:
        return 0.0
    if d <= radii.r_min:
        return 1.0
    return float(((d - radii.r) / (radii.r_min - radii.r)) ** 2)


def gain_end_effector(d_ee: float, radii: Radii) -> float:
    """a_e: 1 for d_ee ≤ r_m, 0 for d_ee ≥ r, a raised cosine in between.

    Args:
        d_ee: Distance from the nearest obstacle to the end effector in [m].
        radii: The safety radii.
    """
    return _cosine_step(d_ee, radii.r_m, radii.r)


def gain_homogeneous(d: float, d_ee: float, radii: Radii) -> float:
    """a_h: 0 when the end effector is within r_m; else the raised cosine of d.

    Args:
        d: Distance from the nearest obstacle to the links or base in [m].
        d_ee: Distance from the nearest obstacle to the end effector in [m].
        radii: The safety radii.
    """
    if d_ee <= radii.r_m:
        return 0.0
    return _cosine_step(d, radii.r_m, radii.r)
