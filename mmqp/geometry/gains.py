"""Safety radii and the smooth activation gains a_v, a_e, a_h (Section 3, ref. [45] of the paper)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numba

from .._jit import kernel

_F8 = numba.float64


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
    return Radii(*radii_of(v_obstacle, r_inf, r_sup, v_inf, v_sup))


@kernel(numba.types.UniTuple(_F8, 3)(_F8, _F8, _F8, _F8, _F8))
def radii_of(
    v_obstacle: float, r_inf: float, r_sup: float, v_inf: float, v_sup: float
) -> tuple[float, float, float]:  # pragma: no cover (compiled)
    """:func:`safety_radii` as plain floats ``(r_min, r_m, r)`` [m], compiled (also called
    from the tick's kernels)."""
    ratio = (v_obstacle - v_inf) / (v_sup - v_inf)
    ratio = 0.0 if 0.0 > ratio else (1.0 if 1.0 < ratio else ratio)  # NaN kept
    r_min = r_inf + ratio * (r_sup - r_inf)
    r = 4.0 / 3.0 * r_min
    return r_min, 0.5 * (r_min + r), r


@kernel(_F8(_F8))
def libm_square(x: float) -> float:  # pragma: no cover (compiled)
    """x², as CPython's ``x ** 2`` computes it (libm's ``pow(x, 2.0)``), in a kernel: LLVM
    turns a constant exponent 2.0 into x·x, which differs from pow by an ulp for about one
    input in a thousand; an exponent it cannot fold (2 for any finite x, NaN with x) keeps
    the call."""
    return x ** (2.0 + 0.0 * x)


#: Veltkamp's splitting constant 2**27 + 1 (a double's 53 bits into two halves of 26).
_SPLIT = 134217729.0


@kernel(_F8(_F8, _F8))
def cpython_hypot(x: float, y: float) -> float:  # pragma: no cover (compiled)
    """√(x² + y²) as CPython 3.11's ``math.hypot(x, y)`` computes it (``vector_norm`` of
    Modules/mathmodule.c, step for step), in a kernel: numba's ``math.hypot`` is libm's,
    which differs from it in the last bit for some inputs. Exact squares and sums (Dekker's
    products, Neumaier's sums) and one differential correction of the square root."""
    x, y = abs(x), abs(y)
    top = max(x, y)
    if math.isinf(x) or math.isinf(y):
        return math.inf
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if top == 0.0:
        return top
    max_e = math.frexp(top)[1]
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    if max_e < -1023:  # a subnormal largest: divided by it, not scaled (no overflow)
        for value in (x, y):
            value = value / top
            value = value * value
            old = csum
            csum += value
            frac1 += (old - csum) + value
        return top * math.sqrt(csum - 1.0 + frac1)
    scale = math.ldexp(1.0, -max_e)  # exact: into [0.5, 1)
    for value in (x, y):
        value *= scale
        t = value * _SPLIT
        hi = t - (t - value)
        lo = value - hi
        square = hi * hi
        old = csum
        csum += square
        frac1 += (old - csum) + square
        square = 2.0 * hi * lo
        old = csum
        csum += square
        frac2 += (old - csum) + square
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    t = h * _SPLIT
    hi = t - (t - h)
    lo = h - hi
    square = -hi * hi
    old = csum
    csum += square
    frac1 += (old - csum) + square
    square = -2.0 * hi * lo
    old = csum
    csum += square
    frac2 += (old - csum) + square
    square = -lo * lo
    old = csum
    csum += square
    frac3 += (old - csum) + square
    residual = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + residual / (2.0 * h)) / scale


@kernel(_F8(_F8, _F8, _F8))
def cosine_step(d: float, r_m: float, r: float) -> float:  # pragma: no cover (compiled)
    """1 for d ≤ r_m, 0 for d ≥ r, ½(1 + cos(π(d − r_m)/(r − r_m))) in between (compiled:
    also called from the tick's kernels)."""
    if d <= r_m:
        return 1.0
    if d >= r:
        return 0.0
    return 0.5 * (1.0 + math.cos(math.pi * (d - r_m) / (r - r_m)))


@kernel(_F8(_F8, _F8, _F8))
def repulsion_gain(d: float, r_min: float, r: float) -> float:  # pragma: no cover (compiled)
    """:func:`gain_repulsion` of the radii r_min, r [m] (compiled: also called from the
    tick's kernels)."""
    if d >= r:
        return 0.0
    if d <= r_min:
        return 1.0
    return libm_square((d - r) / (r_min - r))


@kernel(_F8(_F8, _F8, _F8, _F8))
def homogeneous_gain(
    d: float, d_ee: float, r_m: float, r: float
) -> float:  # pragma: no cover (compiled)
    """:func:`gain_homogeneous` of the radii r_m, r [m] (compiled: also called from the
    tick's kernels)."""
    if d_ee <= r_m:
        return 0.0
    return cosine_step(d, r_m, r)


def gain_repulsion(d: float, radii: Radii) -> float:
    """a_v: 0 for d ≥ r, 1 for d ≤ r_min, ((d − r)/(r_min − r))² in between.

    Args:
        d: Distance from the nearest obstacle to the robot's links or base in [m].
        radii: The safety radii.
    """
    return repulsion_gain(d, radii.r_min, radii.r)


def gain_end_effector(d_ee: float, radii: Radii) -> float:
    """a_e: 1 for d_ee ≤ r_m, 0 for d_ee ≥ r, a raised cosine in between.

    Args:
        d_ee: Distance from the nearest obstacle to the end effector in [m].
        radii: The safety radii.
    """
    return cosine_step(d_ee, radii.r_m, radii.r)


def gain_homogeneous(d: float, d_ee: float, radii: Radii) -> float:
    """a_h: 0 when the end effector is within r_m; else the raised cosine of d.

    Args:
        d: Distance from the nearest obstacle to the links or base in [m].
        d_ee: Distance from the nearest obstacle to the end effector in [m].
        radii: The safety radii.
    """
    return homogeneous_gain(d, d_ee, radii.r_m, radii.r)
