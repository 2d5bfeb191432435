"""Which (robot part, obstacle) pairs get a velocity damper in the qp mode: the braking-aware set."""

from __future__ import annotations

import math
import sys
from typing import NamedTuple

import numba
import numpy as np

from .._jit import array_in, kernel
from ..geometry.gains import cpython_hypot
from ..params import Params
from ..robot import Robot
from ..tasks.acceleration_limit import AccelerationLimit, acceleration_box
from ..tasks.damper_limit import AT_REST as _AT_REST
from ..tasks.damper_limit import DamperPair
from .proximity import Proximity
from .situation import Situation, _smooth_step, smooth_step

#: Least deceleration a braking damper plans with [m/s²]. Where a point can barely move along
#: the normal (the base's side beside its centre), the robot can neither approach nor escape
#: there; the floor keeps a slowly approaching obstacle far away from making the QP infeasible.
BRAKING_FLOOR = 0.1
#: Gap [m] beyond r_min within which a braking damper counts its command components'
#: velocity limits (:func:`_braking_speed`); beyond it the allowed approach grows at least as
#: the braking curve at every component's share of its acceleration, from that gap on. Every
#: component saturating before the relative stop caps the approach at the robot's whole escape
#: speed along the normal: a faster obstacle would otherwise ask for an escape, and make the
#: dampers jointly infeasible, metres away, before its path has passed the part.
BRAKING_REACH = 0.3
#: Distance the qp mode's dampers keep beyond each pair's r_min [m]: a tick's motion is
#: linearised, and a rotating part closes in by its second-order term (µm per tick) too.
DAMPER_BUFFER = 1e-3
#: Largest deceleration along a pair's normal [m/s²] below which no command moves its point
#: along that normal.
MOVABLE = 1e-9
#: Lag of the end effector behind its reference *against the base's heading* [m] (−ĥ·e, the
#: part of the error that reversing reduces) over which the base's reverse allowance grows
#: from 0 to v_max with no obstacle asking for it: a base turned away from its target after
#: an escape backs towards it instead of stretching the arm. A tool that lags along the
#: heading (around an obstacle) or beside it gives no allowance.
REVERSE_LAG = 0.05
#: Whether the lag is the reverse the base's own two inputs need for the tool's error: the v
#: of the (v, ω) that moves the tool by it in the plane, −ĥ⊥·e/‖ĥ⊥‖² (ĥ⊥ v's column of the
#: tool's Jacobian with ω's projected out; −ĥ·e when the tool is straight ahead of the base).
#: A base turned sideways to its target, arm stretched, closes the last centimetres only by
#: backing while it turns; the bare heading read a tenth of that lag or none, and the base
#: stood with the tool 5–7 cm short (stress suite down_onto_deck-0011, seed 0).
REVERSE_LAG_BEYOND_TURN = True
#: Sine of the angle between v's and ω's motions of the tool below which that reverse is
#: taken as at this angle: near 0 the two move the tool alike and v alone is not needed.
REVERSE_LAG_SIN = 0.5
#: Time to come down beyond which an obstacle over the deck gets no exit damper [s] (a slow
#: descent may stop). The exit rate 1/τ − 1/EXIT_HORIZON vanishes there and still closes the
#: gap by the time the obstacle is down.
EXIT_HORIZON = 5.0
#: Least width of the need over which a pair's reverse allowance grows from 0 to 1 [m/s].
REVERSE_WIDTH = 0.05


def braking_pairs(sit: Situation, bounds: DamperBounds) -> list[DamperPair]:
    """The qp mode's dampers: every (part, obstacle) pair whose braking-aware bound can bind.

    Each pair carries its own radii (its obstacle's speed relative to the threatened point,
    :class:`~mmqp.control.proximity.Proximity`), both moved out by :data:`DAMPER_BUFFER`,
    and brakes with each command component at ``share`` of its acceleration limit until that
    component's velocity limit (:func:`damper_bounds`). A pair is left out only when no command
    within the acceleration limits of the previous one can reach its bound, so leaving it out
    changes nothing (the dampers switch on and off without a jump). A pair no command can move
    along its normal (an obstacle over the deck: the base cannot rise) carries no damper: its
    bound would hold or fail whatever the command; its margin is still measured and judged.
    The same point reached through two parts (a joint shared by two segments) gets one damper.

    Args:
        sit: The tick's situation (with :attr:`~Situation.proximity`).
        bounds: :func:`damper_bounds` of its proximity (computed once per tick).
    """
    prox = sit.proximity
    if prox is None:
        return []
    pairs: list[DamperPair] = []
    seen: list[tuple[int, list[float]]] = []  # each pair's obstacle and point, as plain floats
    for o, part in bounds.binding:
        point = prox.point[o, part]
        xyz = point.tolist()
        if any(k == o and _close(other, xyz) for k, other in seen):
            continue
        seen.append((o, xyz))
        pairs.append(
            DamperPair(
                int(prox.body[part]),
                point,
                prox.normal[o, part],
                float(prox.distance[o, part]),
                sit.velocities[o],
                float(bounds.r_min[o, part]),
                float(prox.r[o, part] + DAMPER_BUFFER),
                o,
                float(bounds.deceleration[o, part]),
                part,
                row=prox.rows_q[o, part],
            )
        )
    return pairs


class DamperBounds(NamedTuple):
    """Each (obstacle, part) pair's braking-aware damper, (n, m) arrays (:func:`damper_bounds`).

    Attributes:
        r_min: r_min with :data:`DAMPER_BUFFER` in [m].
        deceleration: The deceleration the damper plans with in [m/s²]: outside r_min, the
            constant one whose braking curve √(2·a·gap) is the pair's braking speed.
        bound: The bound on −(rows·u) in [m/s]: the approach the damper allows less the
            obstacle's own (negative: the point must move away that fast).
        binds: Whether a command within the acceleration limits of the previous one can
            reach the bound (the pairs that get a damper; never a pair no command moves).
        reverse: Over the pairs, the largest share in [0, 1] of v_max at which their need
            asks the base to reverse (:func:`reverse_allowance`).
        binding: The (obstacle, part) index pairs where ``binds``, in row order (as
            :func:`~mmqp.control.proximity.pairs_where`).
    """

    r_min: np.ndarray
    deceleration: np.ndarray
    bound: np.ndarray
    binds: np.ndarray
    reverse: float
    binding: list[tuple[int, int]]


def damper_bounds(
    prox: Proximity,
    velocities: np.ndarray,
    xi: float,
    share: float,
    u_prev: np.ndarray,
    u_max: np.ndarray,
    dt: float,
    u_dot_max: np.ndarray,
    shared: bool = False,
) -> DamperBounds:
    """Every pair's braking-aware damper: the band ξ·gap/(r − r_min) of the pair, outside
    r_min also the braking speed of :func:`_braking_speed` (each command component
    accelerating from ``u_prev`` at its share of its limit ``u_dot_max`` (nu,) until its
    velocity limit ``u_max`` (nu,); at least the curve √(2·a·gap) at a =
    :data:`BRAKING_FLOOR`, and beyond :data:`BRAKING_REACH` the curve at the pair's capacity
    from that gap on), less the obstacle's approach; whether it can bind from ``u_prev``
    within one period dt [s]; and the reverse need (:func:`reverse_allowance`). ξ in [m/s].

    Each pair's share of an arm joint is ``share``, unless, with ``shared``, other pairs
    closing in need that joint the other way: then less their reliance on it, weighted by
    how close each is to its own braking speed (:func:`_claims`, :func:`_shares`), so that
    the pairs' plans can be carried out together."""
    n, m = prox.distance.shape
    fields, binds = np.empty((3, n, m)), np.empty((n, m), np.bool_)
    binding = np.empty(n * m, np.int64)  # the binding pairs' flat indices, in row order
    reverse, count = _damper_bounds(
        prox.distance,
        prox.r_min,
        prox.r,
        prox.normal,
        prox.rows,
        prox.deceleration,
        prox.closing,
        velocities,
        u_prev,
        u_max,
        u_dot_max,
        xi,
        share,
        dt,
        shared,
        fields,
        binds,
        binding,
    )  # (the arrays written in place: no boxing of returned arrays)
    pairs = [divmod(k, m) for k in binding[:count].tolist()] if count else []
    return DamperBounds(fields[0], fields[1], fields[2], binds, reverse, pairs)


def exit_pairs(
    sit: Situation, q: np.ndarray, robot: Robot, params: Params, xi: float, dt: float
) -> list[DamperPair]:
    """The exit dampers: the base drives out from under every obstacle coming down onto its deck.

    An obstacle above the deck, descending at c = −v_z, reaches r_min above it in
    τ = (h − r_min)/c (h its height above the deck). No command changes h (the base cannot
    rise), so the pair that protects the deck is horizontal: the obstacle's signed distance s
    to the outline *along the heading* (negative over the deck: minus the way out through the
    nearer end, front or rear), and a damper ṡ ≥ (r_min − s)/τ that gets the outline r_min
    past it before it is down (:attr:`DamperPair.exit_time`; the rate is 1/τ less
    1/:data:`EXIT_HORIZON`, so that the damper fades in as the obstacle comes within that
    horizon). Its point P is where the line through the obstacle along the heading leaves the
    outline, its normal ∓ the heading (the base reverses from under an obstacle over its front
    part). Only along the heading: the base cannot slide sideways. An obstacle beside the outline (not on that line), rising, at rest,
    or farther than r beyond an end gets none. τ is at least (r − r_min)/ξ, the time
    constant of the plain damper (ξ [m/s] the damper speed), and dt [s].
    """
    # (an empty u_max: only the crossing exits read it)
    return base_exits(sit, q, robot, params, _NO_RADII, xi, dt, crossing=False)


#: The columns of a base exit written by :func:`_deck_exits` and :func:`_crossing_exits`:
#: obstacle, point (3,) [m], normal (3,), distance, r_min and r [m], exit time [s], leeway
#: [m/s], and 1 where the pair feeds forward no obstacle velocity (else 0).
_EXIT_COLUMNS = 13
#: No radii: every obstacle a point (a kernel's radii of length 0).
_NO_RADII = np.zeros(0)
_NO_RADII.setflags(write=False)


def _radii(sit: Situation) -> np.ndarray:
    """The tick's obstacle radii (n,) [m], or :data:`_NO_RADII` for point obstacles."""
    return _NO_RADII if sit.obstacle_radius is None else sit.obstacle_radius


def _base_exits(robot: Robot, sit: Situation, found: np.ndarray) -> list[DamperPair]:
    """The base's exit pairs (its prism's column of the proximity pairs) of a kernel's rows
    ``found`` (k, :data:`_EXIT_COLUMNS`), in order."""
    assert sit.proximity is not None
    body, part = robot.base_body_id, sit.proximity.distance.shape[1] - 1
    pairs = []
    for row, values in zip(found, found.tolist(), strict=True):
        o = int(values[0])
        velocity = _AT_REST if values[12] else sit.velocities[o]
        pairs.append(
            DamperPair(
                body, row[1:4], row[4:7], values[7], velocity, values[8], values[9], o, math.inf,
                part, values[10], None, values[11],
            )
        )  # fmt: skip
    return pairs


#: Whether an obstacle the base cannot outrun, coming along a line near its heading, gets a
#: turn exit (the heading turned off the line first), the vertex exits handing over to it.
TURN_EXITS = True
#: Exit time [s] of an exit pair that holds its gap (need 0: gap/HOLD_TIME is 0 to 1e-300).
HOLD_TIME = sys.float_info.max
#: Whether obstacles the base could outrun get crossing exits too (:func:`crossing_exits`):
#: outrunning one that keeps coming along the base's lane only postpones it. Without them, a
#: base parked at its target before an obstacle walking into it at 0.05–0.23 m/s was turned by
#: the nearest-point repulsion on its pointed front the way that made backing carry it into
#: the obstacle's line, until the obstacle pressed on its side, where neither v nor ω opens
#: the distance (7 of 42 base_front scenes entered r_min by 7–140 mm).
SLOW_EXITS = True
#: Whether an obstacle stops giving crossing exits once it has passed every point of the
#: outline within r of its line (:func:`_lane_passed`), not only once it has passed every
#: vertex: a base left behind beside an obstacle's line, a far corner still ahead of it but
#: out of its lane, was held still for 5 s while the obstacle moved away (stress suite
#: start_inside-0004, seed 0).
CROSSING_PASSED_IN_LANE = True
#: Horizontal speed [m/s] below which an obstacle gets no crossing exit (:func:`crossing_exits`).
CROSSING_SPEED = 0.02
#: Angle between the heading and an obstacle's path [rad] from which its crossing exit is at
#: full rate (it fades in from 0 along the path, where no drive along the heading clears it).
CROSSING_ANGLE = math.radians(30.0)


def crossing_exits(
    sit: Situation,
    q: np.ndarray,
    robot: Robot,
    params: Params,
    u_max: np.ndarray,
    xi: float,
    dt: float,
    jerk_time: float = math.inf,
) -> list[DamperPair]:
    """The crossing exits: the base drives out of the path of every obstacle it cannot outrun.

    An obstacle at the base's height moving horizontally at c along ŵ sweeps the line
    through it along ŵ. Reversing along ŵ keeps the base ahead of it only if
    v_max·abs(ŵ·ĥ) > c (ĥ the heading); otherwise — an obstacle from the side, or one faster
    than the base head-on once the base has turned — the only sustained escape is to clear
    that line, which a damper on the nearest point cannot see (its distance grows only at
    second order as the base drives along the line's normal). The outline's clearance from
    the line is the least, over its vertices P, of s = ±n̂·(P − P_o) − ρ (n̂ ⊥ ŵ, ρ the
    obstacle's radius; negative for a vertex across the line): one exit pair per vertex
    within r, ṡ ≥ (r_min − s)/τ, cleared by r_min by the time τ the obstacle needs to reach
    the outline (as :func:`exit_pairs`: at least (r − r_min)/ξ and dt, faded out towards
    :data:`EXIT_HORIZON`). The side is the one nearer across the line. The exit rate fades
    in by a smooth step (1/τ scaled by it; at 0 the pair only holds the clearance) from a
    heading along the line (abs(n̂·ĥ) = 0: no drive clears it, nor, to first order, a turn) to
    one :data:`CROSSING_ANGLE` off it; with :data:`SLOW_EXITS` off, also from c =
    v_max·abs(ŵ·ĥ)/2 to c = v_max·abs(ŵ·ĥ) (an obstacle the base can outrun then keeps to the
    nearest-point dampers). The need is at most ``braking_share`` of what the vertex
    can do along the normal at the velocity limits, and at most its rate under the previous
    command plus half a tick's acceleration (at least 0: the clearance held), so that an
    exit asks the base to accelerate out of the path, not for a rate it cannot reach this
    tick. Only obstacles whose underside is below the deck get exits, and none once it has
    passed every point of the outline in its lane (:data:`CROSSING_PASSED_IN_LANE`).

    *Turn first* (:data:`TURN_EXITS`). Along the line (abs(n̂·ĥ) small) the vertex exits can
    only hold, and holding every vertex pins ω: the base could only back away, which an
    obstacle faster than its reverse speed outruns. So while the heading is within
    :data:`CROSSING_ANGLE` of the line, a *turn exit* asks the base to turn off it — the way
    that makes driving away from the obstacle (along ŵ) carry the base to the nearer side —
    until sin of the angle reaches sin(:data:`CROSSING_ANGLE`), within half the time τ left
    (scaled by the outrun fade; its rate capped as the vertices' are): a pair on the front end
    of the centre line along the base's lateral axis, rate arm·ω. The vertex exits hand over
    to it with a leeway of (1 − angle fade) times their largest rate on their approach, so
    that the turn is not pinned; past the angle they drive the base out of the lane. Meanwhile
    the base's centre is kept from driving into the obstacle: it moves away along ŵ at up to
    ``braking_share`` of its outrun v_max·abs(ŵ·ĥ) (with :data:`SLOW_EXITS`, at most at the
    obstacle's own speed c along ŵ, min(braking_share·v_max, c)·abs(ŵ·ĥ): a base giving way
    to a slow obstacle backs at its pace), faded in by the time left and out by the
    angle, its rate changed from the previous command's by at most half what the jerk window
    allows (``jerk_time`` [s], the qp mode's) and never beyond v's acceleration limit (a
    braking within the limits, never a jump).
    """
    return base_exits(sit, q, robot, params, u_max, xi, dt, jerk_time, deck=False)


def base_exits(
    sit: Situation,
    q: np.ndarray,
    robot: Robot,
    params: Params,
    u_max: np.ndarray,
    xi: float,
    dt: float,
    jerk_time: float = math.inf,
    crossing: bool = True,
    deck: bool = True,
) -> list[DamperPair]:
    """The base's exits: with ``deck`` :func:`exit_pairs`, then with ``crossing``
    :func:`crossing_exits` (the arguments theirs), found in one compiled call (the same
    pairs, in that order). Both of those are this call with the other kind off."""
    prox = sit.proximity
    if prox is None:
        return []
    edges = robot.outline_edges(params.pointed, params.alpha_mp)
    found = np.empty((sit.obstacles.shape[0] * (edges.shape[0] + 3), _EXIT_COLUMNS))
    k = _base_exit_rows(
        sit.obstacles, sit.velocities, _radii(sit), prox.r_min, prox.r, q, edges,
        robot.base.height, u_max, sit.u_prev, sit.a_prev, params.braking_share,
        params.v_dot_max, params.omega_dot_max, math.sin(CROSSING_ANGLE), xi, dt, jerk_time,
        deck, crossing, TURN_EXITS, SLOW_EXITS, CROSSING_PASSED_IN_LANE, found,
    )  # fmt: skip
    return _base_exits(robot, sit, found[:k]) if k else []


@numba.njit(cache=True, nogil=True, inline="always")
def _first_max(a: float, b: float) -> float:  # pragma: no cover (compiled)
    """Python's ``max(a, b)``: b only if b > a (the first of equals, 0.0 and −0.0 included)."""
    return b if b > a else a


@numba.njit(cache=True, nogil=True, inline="always")
def _first_min(a: float, b: float) -> float:  # pragma: no cover (compiled)
    """Python's ``min(a, b)``: b only if b < a (the first of equals, 0.0 and −0.0 included)."""
    return b if b < a else a


@numba.njit(cache=True, nogil=True)
def _lane_passed(
    along: np.ndarray, clear: np.ndarray, rho: float, r: float
) -> bool:  # pragma: no cover (compiled)
    """Whether an obstacle has passed every point of the outline in its lane: each point of
    the polygon (vertices ``along`` ŵ from its centre and ``clear`` of its line on the side
    cleared, (n,) in order [m]) whose clearance is below r lies behind it (along < −ρ). Along
    and clearance are linear on each edge, so an edge's farthest point ahead within the lane
    is a vertex or where the edge crosses the lane's border."""
    n = along.shape[0]
    for i in range(n):
        a0, c0, a1, c1 = along[i], clear[i], along[(i + 1) % n], clear[(i + 1) % n]
        if c0 < r and a0 >= -rho:
            return False
        if (c0 < r) != (c1 < r) and a0 + (r - c0) / (c1 - c0) * (a1 - a0) >= -rho:
            return False
    return True


@numba.njit(cache=True, nogil=True, inline="always")
def _exit_row(
    out: np.ndarray,
    k: int,
    o: int,
    px: float,
    py: float,
    pz: float,
    nx: float,
    ny: float,
    distance: float,
    r_min: float,
    r: float,
    time: float,
    leeway: float,
    at_rest: bool,
) -> int:  # pragma: no cover (compiled)
    """Row k of a base exit (:data:`_EXIT_COLUMNS`; its normal horizontal) into ``out``: k + 1."""
    out[k, 0], out[k, 1], out[k, 2], out[k, 3] = o, px, py, pz
    out[k, 4], out[k, 5], out[k, 6] = nx, ny, 0.0
    out[k, 7], out[k, 8], out[k, 9], out[k, 10], out[k, 11] = distance, r_min, r, time, leeway
    out[k, 12] = 1.0 if at_rest else 0.0
    return k + 1


@kernel(
    numba.int64(
        array_in(2),
        array_in(2),
        array_in(1),
        array_in(2),
        array_in(2),
        array_in(1),
        array_in(3),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64[:, ::1],
    )
)
def _deck_exits(
    obstacles: np.ndarray,
    velocities: np.ndarray,
    radii: np.ndarray,
    r_min: np.ndarray,
    r: np.ndarray,
    q: np.ndarray,
    edges: np.ndarray,
    deck: float,
    xi: float,
    dt: float,
    out: np.ndarray,
) -> int:  # pragma: no cover (compiled)
    """The number k of exit pairs of :func:`exit_pairs`, written into ``out[:k]`` ((n,
    :data:`_EXIT_COLUMNS`)) in obstacle order: the tick's obstacles (n, 3) [m], their
    ``velocities`` (n, 3) [m/s] and ``radii`` (n,) or (0,) [m], the proximity's r_min and r
    (n, m) [m] (the base their last column), q, the outline's ``edges`` (e, 2, 2) in the base
    frame [m] and the deck's height [m]. Python's floats step for step (its max and min)."""
    n, m = r_min.shape
    x, y = q[0], q[1]
    c, s = math.cos(q[2]), math.sin(q[2])
    k = 0
    for o in range(n):
        vz = velocities[o, 2]
        if not vz < 0.0:
            continue
        rho = radii[o] if radii.shape[0] else 0.0
        h = obstacles[o, 2] - deck - rho  # a sphere's underside
        if h <= 0.0:
            continue
        pair_r_min = r_min[o, m - 1] + DAMPER_BUFFER
        pair_r = r[o, m - 1] + DAMPER_BUFFER
        tau = _first_max(_first_max(h - pair_r_min, 0.0) / -vz, (pair_r - pair_r_min) / xi)
        tau = _first_max(tau, dt)
        if not tau < EXIT_HORIZON:
            continue
        dx, dy = obstacles[o, 0] - x, obstacles[o, 1] - y
        xl, yl = c * dx + s * dy, -s * dx + c * dy
        # Where the line y = yl (base frame) enters and leaves the convex outline.
        crossings, enter, leave = 0, 0.0, 0.0
        for i in range(edges.shape[0]):
            ax, ay, bx, by = edges[i, 0, 0], edges[i, 0, 1], edges[i, 1, 0], edges[i, 1, 1]
            if (ay - yl) * (by - yl) <= 0.0 and ay != by:
                at = ax + (yl - ay) * (bx - ax) / (by - ay)
                if crossings:
                    enter, leave = _first_min(enter, at), _first_max(leave, at)
                else:
                    enter, leave = at, at
                crossings += 1
        if crossings < 2 or leave - enter <= 0.0:
            continue  # beside the outline
        front, rear = xl - leave, enter - xl  # signed: positive beyond that end
        front, rear = front - rho, rear - rho
        distance, end, sign = (front, leave, -1.0) if front >= rear else (rear, enter, 1.0)
        if distance >= pair_r:
            continue
        tau = tau * EXIT_HORIZON / (EXIT_HORIZON - tau)  # 1/τ − 1/horizon: 0 at the horizon
        k = _exit_row(out, k, o, x + c * end - s * yl, y + s * end + c * yl, deck, sign * c,
                      sign * s, distance, pair_r_min, pair_r, tau, 0.0, False)  # fmt: skip
    return k


@kernel(
    numba.int64(
        array_in(2),
        array_in(2),
        array_in(1),
        array_in(2),
        array_in(2),
        array_in(1),
        array_in(3),
        numba.float64,
        array_in(1),
        array_in(1),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.boolean,
        numba.boolean,
        numba.boolean,
        numba.float64[:, ::1],
    )
)
def _crossing_exits(
    obstacles: np.ndarray,
    velocities: np.ndarray,
    radii: np.ndarray,
    pair_r_min: np.ndarray,
    pair_r: np.ndarray,
    q: np.ndarray,
    edges: np.ndarray,
    deck: float,
    u_max: np.ndarray,
    u_prev: np.ndarray,
    a_prev: np.ndarray,
    share: float,
    v_dot: float,
    omega_dot: float,
    lateral: float,
    xi: float,
    dt: float,
    jerk_time: float,
    turn_exits: bool,
    slow_exits: bool,
    passed_in_lane: bool,
    out: np.ndarray,
) -> int:  # pragma: no cover (compiled)
    """The number k of exit pairs of :func:`crossing_exits`, written into ``out[:k]`` ((n·(e +
    2), :data:`_EXIT_COLUMNS`)) in its order (per obstacle: the centre kept from driving into
    it, the turn exit, the vertex exits): the arguments as :func:`_deck_exits`' and
    :func:`crossing_exits`', ``share``, ``v_dot`` and ``omega_dot`` the parameters' braking
    share and base accelerations, ``lateral`` sin(:data:`CROSSING_ANGLE`) and the flags
    :data:`TURN_EXITS`, :data:`SLOW_EXITS` and :data:`CROSSING_PASSED_IN_LANE`. Python's
    floats step for step (CPython's hypot, its max and min)."""
    n, m = pair_r_min.shape
    e = edges.shape[0]
    along, across, clear = np.empty(e), np.empty(e), np.empty(e)
    x, y = q[0], q[1]
    c, s = math.cos(q[2]), math.sin(q[2])
    v_max, omega_max = u_max[0], u_max[1]
    k = 0
    for o in range(n):
        vx, vy = velocities[o, 0], velocities[o, 1]
        speed = cpython_hypot(vx, vy)
        if not speed >= CROSSING_SPEED:
            continue
        oz, rho = obstacles[o, 2], radii[o] if radii.shape[0] else 0.0
        if oz - rho >= deck or oz + rho <= 0.0:
            continue  # not at the base's height
        dx, dy = obstacles[o, 0] - x, obstacles[o, 1] - y
        oxl, oyl = c * dx + s * dy, -s * dx + c * dy  # the obstacle in the base frame
        wx, wy = (c * vx + s * vy) / speed, (-s * vx + c * vy) / speed  # ŵ, base frame
        ahead = wx * oxl + wy * oyl
        nx, ny = -wy, wx  # n̂ ⊥ ŵ
        line = nx * oxl + ny * oyl
        for i in range(e):
            px, py = edges[i, 0, 0], edges[i, 0, 1]
            along[i] = wx * px + wy * py - ahead
            across[i] = nx * px + ny * py - line
        first, last, low, high = along[0], along[0], across[0], across[0]
        for i in range(1, e):
            first, last = _first_min(first, along[i]), _first_max(last, along[i])
            low, high = _first_min(low, across[i]), _first_max(high, across[i])
        if last < -rho:
            continue  # the obstacle has passed the outline
        r_min = pair_r_min[o, m - 1] + DAMPER_BUFFER
        r = pair_r[o, m - 1] + DAMPER_BUFFER
        plus, minus = low - rho, -high - rho  # each side's clearance
        if _first_max(plus, minus) >= r:
            continue  # the line passes r beyond the outline: nothing to clear
        sign = 1.0 if plus >= minus else -1.0  # the side nearer across: cleared first
        if passed_in_lane:
            for i in range(e):
                clear[i] = sign * across[i] - rho
            if _lane_passed(along, clear, rho, r):
                continue
        arrival = _first_max(first - rho - r_min, 0.0) / speed
        tau = _first_max(_first_max(arrival, (r - r_min) / xi), dt)
        if tau >= EXIT_HORIZON:
            continue
        outrun = v_max * abs(wx)  # the base's sustained escape along ŵ
        if slow_exits or outrun <= 0.0:
            fade_run = 1.0
        else:
            fade_run = _smooth_step((speed - 0.5 * outrun) / (0.5 * outrun))
        fade_angle = _smooth_step(abs(wy) / lateral)  # abs(n̂·ĥ) = |ŵ_y|
        fade = fade_run * fade_angle
        if fade_run <= 0.0 or (fade <= 0.0 and not turn_exits):
            continue
        arm = edges[0, 0, 0]  # the outline's front end on its centre line [m]
        for i in range(1, e):
            arm = _first_max(arm, edges[i, 0, 0])
        v0, w0, a0 = u_prev[0], u_prev[1], a_prev[0]
        horizon_fade = 1.0 - tau / EXIT_HORIZON
        tau = tau * EXIT_HORIZON / (EXIT_HORIZON - tau)
        if turn_exits and fade_angle < 1.0 and wx != 0.0:
            # Do not drive into it (crossing_exits): the centre moves away along ŵ.
            row_v = wx  # ḋ along ŵ per unit v
            pace = _first_min(share * v_max, speed) if slow_exits else share * v_max * fade_run
            target = pace * abs(wx) * horizon_fade * (1.0 - fade_angle)
            # The next v within the jerk window: v0 + (a0 ± v̇_max·dt/jerk_time)·dt (half of it),
            # the acceleration along ŵ never beyond its limit v̇_max (already braking at it).
            swing = 0.5 * v_dot * _first_min(dt / jerk_time, 1.0)
            along_a = _first_min(math.copysign(a0, row_v) + swing, v_dot)
            need = _first_min(target, row_v * v0 + dt * abs(row_v) * along_a)
            time = HOLD_TIME if need <= MOVABLE else 1.0 / need
            k = _exit_row(out, k, o, x, y, 0.5 * deck, c * wx - s * wy, s * wx + c * wy,
                          r_min - 1.0, r_min, r, time, _first_max(-need, 0.0), True)  # fmt: skip
        if turn_exits and fade_angle < 1.0 and ny != 0.0:
            # Turn first (crossing_exits): the heading turned off the line by CROSSING_ANGLE
            # within half the time left; a pair on the front end of the centre line along the
            # base's lateral axis, its rate arm·ω, its gap the turn still to make.
            turn = sign
            gain = abs(wx)  # d(sin of the angle)/dt per rad/s
            angle = -turn * wy * math.copysign(1.0, wx)  # grows as the base turns by `turn`
            deficit = lateral - angle
            if deficit > 0.0 and gain > 0.0:
                t_turn = _first_max(0.5 * tau / fade_run, dt)
                need = _first_min(
                    _first_min(arm * deficit / (gain * t_turn), share * arm * omega_max),
                    _first_max(arm * turn * w0 + 0.5 * dt * arm * omega_dot, 0.0),
                )
                time = arm * deficit / gain / need if need > MOVABLE else HOLD_TIME
                k = _exit_row(out, k, o, x + c * arm, y + s * arm, 0.5 * deck, -s * turn,
                              c * turn, r_min - arm * deficit / gain, r_min, r, time, 0.0,
                              False)  # fmt: skip
        if fade <= 0.0:
            continue
        tau = tau / fade
        normal_x, normal_y = sign * (c * nx - s * ny), sign * (s * nx + c * ny)
        leeway_share = (1.0 - fade_angle) if turn_exits else 0.0
        for i in range(e):
            px, py = edges[i, 0, 0], edges[i, 0, 1]
            clearance = sign * across[i] - rho
            if clearance >= r:
                continue
            row_v, row_w = sign * nx, sign * (-nx * py + ny * px)  # ṡ per unit v, ω
            time = tau
            if clearance < r_min:
                # The need at most ``share`` of the most the vertex can do along n̂, and at
                # most its rate under the previous command plus half a tick's acceleration.
                capacity = share * (abs(row_v) * v_max + abs(row_w) * omega_max)
                reach = 0.5 * dt * (abs(row_v) * v_dot + abs(row_w) * omega_dot)
                need = _first_min(
                    _first_min((r_min - clearance) / tau, capacity),
                    row_v * v0 + row_w * w0 + reach,
                )
                # A need that vanishes holds the clearance (ṡ ≥ 0), never a least rate.
                time = (r_min - clearance) / need if need > MOVABLE else HOLD_TIME
            leeway = leeway_share * (abs(row_v) * v_max + abs(row_w) * omega_max)
            k = _exit_row(out, k, o, x + c * px - s * py, y + s * px + c * py, 0.5 * deck,
                          normal_x, normal_y, clearance, r_min, r, time, leeway, False)  # fmt: skip
    return k


@kernel(
    numba.int64(
        array_in(2),
        array_in(2),
        array_in(1),
        array_in(2),
        array_in(2),
        array_in(1),
        array_in(3),
        numba.float64,
        array_in(1),
        array_in(1),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.boolean,
        numba.boolean,
        numba.boolean,
        numba.boolean,
        numba.boolean,
        numba.float64[:, ::1],
    )
)
def _base_exit_rows(
    obstacles: np.ndarray,
    velocities: np.ndarray,
    radii: np.ndarray,
    pair_r_min: np.ndarray,
    pair_r: np.ndarray,
    q: np.ndarray,
    edges: np.ndarray,
    deck: float,
    u_max: np.ndarray,
    u_prev: np.ndarray,
    a_prev: np.ndarray,
    share: float,
    v_dot: float,
    omega_dot: float,
    lateral: float,
    xi: float,
    dt: float,
    jerk_time: float,
    deck_exits: bool,
    crossing: bool,
    turn_exits: bool,
    slow_exits: bool,
    passed_in_lane: bool,
    out: np.ndarray,
) -> int:  # pragma: no cover (compiled)
    """The number k of exit pairs of :func:`base_exits`, written into ``out[:k]`` ((n·(e +
    3), :data:`_EXIT_COLUMNS`)): with ``deck_exits`` :func:`_deck_exits`' rows, then with
    ``crossing`` :func:`_crossing_exits`' (the arguments theirs)."""
    k = 0
    if deck_exits:
        k = _deck_exits(obstacles, velocities, radii, pair_r_min, pair_r, q, edges, deck, xi, dt,
                        out)  # fmt: skip
    if crossing:
        k += _crossing_exits(obstacles, velocities, radii, pair_r_min, pair_r, q, edges, deck,
                             u_max, u_prev, a_prev, share, v_dot, omega_dot, lateral, xi, dt,
                             jerk_time, turn_exits, slow_exits, passed_in_lane,
                             out[k:])  # fmt: skip
    return k


#: Cosine between two pairs' normals below which their obstacles may squeeze the part between
#: them (normals more than 120° apart): :func:`squeeze_pairs`. Along the bisector of normals
#: φ apart the part still opens both distances, at cos(φ/2) of its speed (half at 120°, none
#: at 180°): a squeeze is a pair that closes faster than that.
SQUEEZE_COS = -0.5
#: Time for the squeeze to close beyond which a squeezed part gets no lateral exit [s]; the
#: exit rate 1/τ − 1/SQUEEZE_HORIZON vanishes there (the damper fades in, no jump).
SQUEEZE_HORIZON = 2.0
#: Margin (distance − r_min) within which an obstacle counts towards a squeeze [m].
SQUEEZE_REACH = 1.0
#: Lateral offset [m] below which the exit direction leans on the part's best escape
#: direction across the squeeze line rather than on the offset alone (it is undefined at 0).
SQUEEZE_LEAN = 0.02


def squeeze_pairs(
    sit: Situation,
    q: np.ndarray,
    robot: Robot,
    u_max: np.ndarray,
    xi: float,
    dt: float,
    lateral: LateralExits | None = None,
) -> list[DamperPair]:
    """Lateral exits for parts squeezed between two obstacles closing in from opposite sides.

    Two obstacles on opposite sides of a part (normals n̂_a·n̂_b < :data:`SQUEEZE_COS`) ask,
    once their dampers bind, for nearly opposite velocities; along the bisector of their
    normals, φ apart, the part opens both distances at only cos(φ/2) of its speed, a share
    that falls to 0 as they close in around it (φ → 180°): soon no command satisfies both,
    and the way out across the line through them is of second order in both distances,
    invisible to their rows until it is too late (each damper alone can still brake in time,
    so they bind late). Every such pair gets its exit, whether or not the bisector could
    still outrun it at this tick's geometry: gated on that, the exit appeared with τ ≈ 0.2 s
    and its need jumped (pinch-0005). For each part within :data:`SQUEEZE_REACH` of two such
    obstacles (the pair whose
    gap closes first), the gap g between them closes at −ġ and is
    down to r_min,a + r_min,b in τ = (g − r_min,a − r_min,b)/(−ġ); by then the part must be
    r_lat = max(r_min,a, r_min,b) from the line. The exit damper asks for it: its point P is
    the part's point nearer the line's nearer obstacle, its normal ê points away from the
    line, its distance is P's offset l from the line, and l̇ ≥ (r_lat − l)/τ
    (:attr:`DamperPair.exit_time`), faded in over :data:`SQUEEZE_HORIZON` H so that it
    appears without a jump: inside the band the need is (r_lat − l)·(1/τ − 1/H), 0 at the
    horizon; outside, the allowed approach (l − r_lat)·(1/τ + 1/(H − τ)), unbounded there. ê is the
    offset's direction, leaning within :data:`SQUEEZE_LEAN` of the line on the direction
    across it along which P escapes fastest (Σᵢ|êᵀJ_P,i|·u_max,i, signed as the offset).
    Obstacles moving apart, or not closing within the horizon, give none.

    Args:
        sit: The tick's situation (with :attr:`~Situation.proximity`).
        q: Configuration.
        robot: The robot (P's Jacobian in u).
        u_max: (nu,) velocity limits in [m/s, rad/s, …].
        xi: Damper speed ξ in [m/s] (τ is at least the plain damper's time constant).
        dt: Control period in [s].
        lateral: This tick's :func:`lateral_exits` (with the squeezes), if already computed.
    """
    if lateral is None:
        lateral = lateral_exits(sit, q, robot, u_max, xi, dt, paths=False)
    found = lateral.squeeze
    if not found.shape[0]:
        return []
    pairs: list[DamperPair] = []
    bodies, points, normals, rows = lateral.bodies, lateral.points, lateral.normals, lateral.rows
    for i, e in enumerate(found.tolist()):
        part, nearer, distance, r_lat, r, time = int(e[0]), int(e[3]), e[4], e[5], e[6], e[7]
        pairs.append(
            DamperPair(
                bodies[i], points[i], normals[i], distance, found[i, 14:], r_lat,
                max(r, r_lat + 1e-3), nearer, math.inf, part, time, rows[i],
            )
        )  # fmt: skip
    return pairs


#: Time before a moving obstacle reaches a part along its path beyond which the part gets no
#: path exit [s]; the exit rate fades in from 0 there, as a squeeze's does.
PATH_HORIZON = 2.0


def path_exits(
    sit: Situation,
    q: np.ndarray,
    robot: Robot,
    u_max: np.ndarray,
    u_dot_max: np.ndarray,
    share: float,
    xi: float,
    dt: float,
    lateral: LateralExits | None = None,
) -> list[DamperPair]:
    """Path exits: each arm part gets out of the path of a moving obstacle before it arrives.

    A nearest-point damper asks a part to move away along its normal, which for an obstacle
    coming along a line at the part is the line itself: the part races the obstacle along
    its path, and the arm's escape there shrinks as it goes (the forearm's best escape
    1.6 → 0.4 m/s before the entries of docs/stress.md, "The five entries seen from the
    pair") — the arm cannot outrun an obstacle for long; only leaving its path lasts. For an
    obstacle o moving at c ≥ :data:`CROSSING_SPEED` along ŵ and an arm part whose nearest
    point P is ahead of it (a = (P − P_o)·ŵ > 0) with an offset l from the path within r,
    the exit asks for l̇ ≥ (r_lat − l)/τ, r_lat the pair's r_min: P is r_lat from the path by
    the time τ = (a − r_lat)/c the obstacle is r_lat short of it (at least the plain
    damper's time constant (r − r_lat)/ξ and dt). It fades in over :data:`PATH_HORIZON` H as
    :func:`squeeze_pairs` does (inside the band the need (r_lat − l)·(1/τ − 1/H), 0 at the
    horizon; outside, the allowed approach (l − r_lat)·(1/τ + 1/(H − τ))), its normal the
    offset's direction leaning within :data:`SQUEEZE_LEAN` on the part's best escape across
    the path (Σᵢ|êᵀJ_P,i|·u_max,i, signed as the offset). As the base's crossing exits, the
    need is at most ``share`` of that best escape and at most P's rate along ê under the
    previous command plus half a tick's acceleration (Σᵢ|êᵀJ_P,i|·u̇_max,i·dt/2): an exit
    asks the arm to accelerate out of the path, never for a rate it cannot reach this tick
    (uncapped, an exit met late by a slow obstacle head-on asked up to 1.5 m/s, and its
    relaxation pulled the arm at its acceleration limits into its braking dampers). An exit
    is relaxed before any braking damper when the dampers cannot all hold
    (``exits_relaxed``). The base has its own (:func:`crossing_exits`, :func:`exit_pairs`).

    Args:
        sit: The tick's situation (with :attr:`~Situation.proximity`).
        q: Configuration.
        robot: The robot (P's Jacobian in u).
        u_max: (nu,) velocity limits in [m/s, rad/s, …].
        u_dot_max: (nu,) acceleration limits in [m/s², rad/s², …].
        share: The braking share (``Params.braking_share``) of the best escape an exit may ask.
        xi: Damper speed ξ in [m/s].
        dt: Control period in [s].
        lateral: This tick's :func:`lateral_exits` (with the paths), if already computed.
    """
    if lateral is None:
        lateral = lateral_exits(sit, q, robot, u_max, xi, dt, squeezes=False)
    if not lateral.paths.shape[0]:
        return []
    first = lateral.squeeze.shape[0]  # the paths' points follow the squeezes'
    exits: list[DamperPair] = []
    bodies, points, normals, rows = lateral.bodies, lateral.points, lateral.normals, lateral.rows
    jac = lateral.jac
    for i, candidate in enumerate(lateral.paths.tolist(), first):
        o, part = int(candidate[0]), int(candidate[1])
        distance, tau, r_lat, r = candidate[2:6]
        if distance > r_lat:
            time = 1.0 / (1.0 / tau + 1.0 / (PATH_HORIZON - tau))
        else:
            rate = normals[i].dot(jac[i])  # P's rate along the normal per unit of u
            row = np.abs(rate)
            need = min(
                (r_lat - distance) * (1.0 / tau - 1.0 / PATH_HORIZON),  # > 0: τ < H
                share * float(row.dot(u_max)),
                float(rate.dot(sit.u_prev)) + 0.5 * dt * float(row.dot(u_dot_max)),
            )
            time = (r_lat - distance) / need if need > MOVABLE else HOLD_TIME
        exits.append(
            DamperPair(
                bodies[i], points[i], normals[i], distance, _AT_REST, r_lat,
                max(r, r_lat + 1e-3), o, math.inf, part, time, rows[i],
            )
        )  # fmt: skip
    return exits


class LateralExits(NamedTuple):
    """One tick's lateral exits (:func:`squeeze_pairs`, :func:`path_exits`) before their
    pairs are built: the candidates, then the exits' points, Jacobians and normals, the
    squeezes' first (:func:`lateral_exits`)."""

    #: (k_s, 17) the squeezes (:func:`_squeeze_candidates`).
    squeeze: np.ndarray
    #: (k_p, 12) the paths (:func:`_path_candidates`).
    paths: np.ndarray
    #: The k = k_s + k_p exits' bodies.
    bodies: list[int]
    #: (k, 3) their points P [m].
    points: np.ndarray
    #: (k, 3) their normals (:func:`_exit_normals`).
    normals: np.ndarray
    #: (k, 3, nu) their points' Jacobians J_P·S in u.
    jac: np.ndarray
    #: (k, nv) their rows n̂ᵀJ_P in q̇ (the damper limit's own product).
    rows: np.ndarray


def lateral_exits(
    sit: Situation,
    q: np.ndarray,
    robot: Robot,
    u_max: np.ndarray,
    xi: float,
    dt: float,
    squeezes: bool = True,
    paths: bool = True,
) -> LateralExits:
    """The tick's squeeze exits (with ``squeezes``) and path exits (with ``paths``) before
    their pairs are built (:class:`LateralExits`): their points' Jacobians in one pass and
    their normals in one call for both kinds, stacked (each row's products are the same bits
    as on its own: numpy runs one product per stacked point).

    Args:
        sit: The tick's situation (with :attr:`~Situation.proximity`).
        q: Configuration.
        robot: The robot (the points' Jacobians in u).
        u_max: (nu,) velocity limits in [m/s, rad/s, …].
        xi: Damper speed ξ in [m/s].
        dt: Control period in [s].
        squeezes: Whether to find the squeeze exits.
        paths: Whether to find the path exits.
    """
    prox = sit.proximity
    if prox is None:
        return _NO_LATERAL
    n, m = prox.r_min.shape
    most = m + n * (m - 1)  # the squeezes (one per part) and the paths (one per arm pair)
    squeeze, path = np.empty((m, 17)), np.empty((n * (m - 1), 12))
    which, lines = np.empty((most, 3), np.int64), np.empty((most, 9))
    k_s, k_p = _lateral_candidates(
        sit.obstacles, sit.velocities, prox.distance, prox.r_min, prox.r, prox.normal,
        prox.point, prox.body, xi, dt, squeezes and n >= 2, paths, squeeze, path, which, lines,
    )  # fmt: skip
    if not k_s and not k_p:
        return _NO_LATERAL
    # A squeeze's point is its part's nearest to the nearer obstacle, a path's to its own.
    k = k_s + k_p
    bodies = which[:k, 2].tolist()
    points = lines[:k, 6:]  # (k, 3): this tick's own array, its rows the exits' points
    jac_q, jac = robot.jacobians_qu(q, bodies, list(points))
    w, offset = lines[:k, :3], lines[:k, 3:6]
    normals = _exit_normals(jac, w, u_max, offset)
    rows = np.matmul(normals[:, None], jac_q)[:, 0]  # (the damper limit's own product)
    squeeze, path = squeeze[:k_s], path[:k_p]
    return LateralExits(squeeze, path, bodies, points, normals, jac, rows)


def base_braking_pairs(
    sit: Situation,
    n_segments: int,
    share: float,
    motion: AccelerationLimit,
    dt: float,
) -> list[DamperPair]:
    """Base braking dampers: the base alone can stop what it adds to an arm part's approach.

    A part's braking damper plans its stop with every input, the arm's joints included, and
    the arm's share of an escape does not last: its joints reach their velocity limits and its
    Jacobian turns as it races an obstacle (docs/stress.md, "The five entries seen from the
    pair"), while the base, still driving towards its target, carries the part on into the
    obstacle; by then the base takes half a second to brake. So each (obstacle, arm part) pair
    also bounds each base input's own share of the part's approach: with row_v, row_ω the
    pair's rows n̂ᵀJ_P S for v and ω and gap = d − r_min (less :data:`DAMPER_BUFFER`),
    ``−row_v·v ≤ √(2·a_v·max(gap, 0))`` with ``a_v = share·abs(row_v)·v̇_max`` and likewise
    for ω: the speed from which that input, braking at its share of its own deceleration
    along n̂, stops before the part is at r_min (the obstacle's own motion is the arm's and
    the braking dampers' to meet). Each input on its own (:data:`BASE_BRAKING_SPLIT`; their
    sum with a_b the sum of the two, without): a turn that takes the part away now must not
    pay for driving on into the obstacle, since the lever of ω turns as the part goes round
    (``head_on-0018`` of the stress suite: ω at 1 rad/s first opened the gap, then closed
    it, while v drove on at 0.4 m/s). The bound is never below the least approach the
    acceleration box (this tick's bounds of u, :meth:`AccelerationLimit.bounds` of ``motion``
    at dt) reaches, and a row whose bound the box cannot reach is left out: the rows appear
    only where they are slack, so the command stays continuous. Each row has its input's
    columns of n̂ᵀJ_P alone (v: x and y; ω: θ) and is an exit pair (a finite
    :attr:`~mmqp.tasks.damper_limit.DamperPair.exit_time`): it anticipates, and gives way
    before any braking damper when the dampers cannot all hold.

    Args:
        sit: The tick's situation (with :attr:`~Situation.proximity`).
        n_segments: The number of arm parts (the proximity's first columns).
        share: The braking share (``Params.braking_share``).
        motion: The acceleration limit, its previous command and reverse allowance set for
            this tick (its ``u_dot_max`` (nu,) in [m/s², rad/s², …] the inputs' decelerations).
        dt: Control period in [s].
    """
    prox = sit.proximity
    if prox is None:
        return []
    found = np.empty((2 * prox.distance.shape[0] * n_segments, 5))
    k = _base_braking_candidates(
        prox.distance, prox.r_min, prox.rows, n_segments, share,
        *motion.box_arguments(dt), BASE_BRAKING_SPLIT, found,
    )  # fmt: skip  # found[:k]: obstacle, part, gap, bound, input
    if not k:
        return []
    pairs = []
    for candidate in found[:k]:
        o, part = int(candidate[0]), int(candidate[1])
        g, bound = float(candidate[2]), float(candidate[3])
        row = prox.rows_q[o, part].copy()
        row[3:] = 0.0  # the base's columns (x, y, θ): q̇ = S·u moves them by v and ω alone
        if candidate[4] == 0.0:
            row[2] = 0.0  # v alone moves x, y
        elif candidate[4] == 1.0:
            row[:2] = 0.0  # ω alone moves θ
        r_min = float(prox.r_min[o, part]) + DAMPER_BUFFER
        if g > 0.0:
            time, leeway = g / bound, 0.0  # allowed approach gap/time = bound
        else:
            time, leeway = HOLD_TIME, bound - g / HOLD_TIME
        pairs.append(
            DamperPair(
                int(prox.body[part]), prox.point[o, part], prox.normal[o, part], g + r_min,
                _AT_REST, r_min, max(float(prox.r[o, part]) + DAMPER_BUFFER, r_min + 1e-3), o,
                math.inf, part, time, row, leeway,
            )
        )  # fmt: skip
    return pairs


#: Whether the base braking bounds v's and ω's shares of an approach each by what that input
#: alone can brake (:func:`base_braking_pairs`), instead of their sum.
BASE_BRAKING_SPLIT = True


@kernel(
    numba.int64(
        array_in(2),
        array_in(2),
        array_in(3),
        numba.int64,
        numba.float64,
        array_in(1),
        array_in(1),
        array_in(1),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.boolean,
        numba.float64[:, ::1],
    )
)
def _base_braking_candidates(
    distance: np.ndarray,
    r_min: np.ndarray,
    rows: np.ndarray,
    n_segments: int,
    share: float,
    previous: np.ndarray,
    acceleration: np.ndarray,
    u_dot_max: np.ndarray,
    u_max: np.ndarray,
    reverse_max: float,
    jerk_time: float,
    dt: float,
    split: bool,
    out: np.ndarray,
) -> int:  # pragma: no cover (compiled)
    """The number k of pairs of :func:`base_braking_pairs` whose bound the acceleration box
    [lower, upper] can reach, written into ``out[:k]`` ((2·n·n_segments, 5)) in row order:
    obstacle, part, gap, bound, input (−1: v and ω together; with ``split``, 0: v alone, 1: ω
    alone). The box is :func:`~mmqp.tasks.acceleration_limit.acceleration_box` of ``previous``
    … ``dt`` (:meth:`AccelerationLimit.box_arguments`), computed here: in the same compiled
    call, not one of its own."""
    box = acceleration_box(previous, acceleration, u_dot_max, u_max, reverse_max, jerk_time, dt)
    lower, upper = box[0], box[1]
    n = distance.shape[0]
    k = 0
    for o in range(n):
        for j in range(n_segments):
            gap = distance[o, j] - r_min[o, j] - DAMPER_BUFFER
            for c in range(-1, 2):
                if (c < 0) == split:
                    continue
                rv = rows[o, j, 0] if c != 1 else 0.0
                rw = rows[o, j, 1] if c != 0 else 0.0
                a_b = share * (abs(rv) * u_dot_max[0] + abs(rw) * u_dot_max[1])
                if a_b <= MOVABLE:
                    continue
                allowed = math.sqrt(2.0 * a_b * max(gap, 0.0))
                most = -(min(rv * lower[0], rv * upper[0]) + min(rw * lower[1], rw * upper[1]))
                if most <= allowed:
                    continue  # the box cannot reach the bound
                least = -(max(rv * lower[0], rv * upper[0]) + max(rw * lower[1], rw * upper[1]))
                out[k, 0], out[k, 1], out[k, 2], out[k, 4] = o, j, gap, c
                out[k, 3] = max(allowed, least + MOVABLE)
                k += 1
    return k


@kernel(
    numba.int64(
        array_in(2),
        array_in(2),
        array_in(3),
        array_in(2),
        array_in(2),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64[:, ::1],
    )
)
def _path_candidates(
    obstacles: np.ndarray,
    velocities: np.ndarray,
    point: np.ndarray,
    r_min: np.ndarray,
    r: np.ndarray,
    xi: float,
    dt: float,
    min_speed: float,
    horizon: float,
    buffer: float,
    out: np.ndarray,
) -> int:  # pragma: no cover (compiled)
    """The number k of (obstacle, arm part) pairs that get a path exit (:func:`path_exits`),
    written into ``out[:k]`` ((n·(m − 1), 12)), a row each: o, part, the offset l of the
    part's nearest point from the obstacle's path [m], τ [s], r_lat = r_min + ``buffer`` and
    r + ``buffer`` [m], the offset (3,) [m] and the path's direction ŵ (3,). The obstacle
    moves at ≥ ``min_speed`` [m/s], the point is ahead of it, within r of its path, and it
    arrives within ``horizon`` [s]. The base (the last column) is left out."""
    n, m = r_min.shape
    k = 0
    for o in range(n):
        vx, vy, vz = velocities[o, 0], velocities[o, 1], velocities[o, 2]
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        if speed < min_speed:
            continue
        wx, wy, wz = vx / speed, vy / speed, vz / speed
        for j in range(m - 1):
            r_lat = r_min[o, j] + buffer
            reach = r[o, j] + buffer
            dx = point[o, j, 0] - obstacles[o, 0]
            dy = point[o, j, 1] - obstacles[o, 1]
            dz = point[o, j, 2] - obstacles[o, 2]
            ahead = dx * wx + dy * wy + dz * wz
            if ahead <= 0.0:
                continue
            ox, oy, oz = dx - ahead * wx, dy - ahead * wy, dz - ahead * wz
            lateral = math.sqrt(ox * ox + oy * oy + oz * oz)
            if lateral >= reach:
                continue
            tau = max((ahead - r_lat) / speed, (reach - r_lat) / xi, dt)
            if tau >= horizon:
                continue
            out[k, 0], out[k, 1], out[k, 2], out[k, 3] = o, j, lateral, tau
            out[k, 4], out[k, 5], out[k, 6], out[k, 7], out[k, 8] = r_lat, reach, ox, oy, oz
            out[k, 9], out[k, 10], out[k, 11] = wx, wy, wz
            k += 1
    return k


#: No lateral exits (no proximity, or no candidates).
_NO_LATERAL = LateralExits(np.empty((0, 17)), np.empty((0, 12)), [], *(np.empty(0),) * 4)


def _exit_normals(
    jac: np.ndarray, w: np.ndarray, u_max: np.ndarray, offset: np.ndarray
) -> np.ndarray:
    """(k, 3) the normals of k lateral exits (:func:`squeeze_pairs`, :func:`path_exits`): each
    exit's ``offset`` (k, 3) from its line (along the unit ``w`` (k, 3)) leaning within
    :data:`SQUEEZE_LEAN` on its point's best escape across the line (:func:`_best_across`,
    the point's Jacobian ``jac`` (k, 3, nu)), normalised."""
    return _best_across(jac, w, u_max, offset, True)


def _best_across(
    jac: np.ndarray, w: np.ndarray, u_max: np.ndarray, offset: np.ndarray, lean: bool = False
) -> np.ndarray:
    """(k, 3) for each of k points, the unit direction across its line (⊥ its ``w`` (k, 3))
    along which the point, of Jacobian ``jac`` (k, 3, nu), escapes fastest, Σᵢ|eᵀJᵢ|·u_maxᵢ,
    signed as its ``offset`` (k, 3) (eight directions over half a turn tried: ±e give the
    same speed); with ``lean``, the offset leaning on it instead (:func:`_fastest`). The
    directions and the choice are compiled (:func:`_across_directions`, :func:`_fastest`:
    IEEE products, sums, quotients and roots, the same bits as plain floats), the speeds
    numpy's products (BLAS's bits, one stacked product for all points: each the same as its
    own)."""
    directions = _across_directions(w, _CS8)
    speeds = np.abs(directions @ jac) @ u_max  # (k, 8) Σᵢ|eᵀJᵢ|·u_maxᵢ per direction
    return _fastest(speeds, directions, offset, lean)


_ANGLES8 = np.arange(8) * (np.pi / 8)
#: (8, 2) the eight directions' (cos, sin) over half a turn (numpy's cos and sin).
_CS8 = np.column_stack([np.cos(_ANGLES8), np.sin(_ANGLES8)])
_CS8.setflags(write=False)


@kernel(numba.float64[:, :, ::1](array_in(2), array_in(2)))
def _across_directions(w: np.ndarray, cs: np.ndarray) -> np.ndarray:  # pragma: no cover
    """(k, c, 3) for each of k lines along the unit ``w`` (k, 3), the unit directions
    c·e1 + s·e2 across it for each (c, s) of ``cs`` (c, 2): e1 = ŵ × helper (normalised; the
    helper ẑ, or x̂ for a line within acos(0.9) of the vertical) and e2 = ŵ × e1."""
    out = np.empty((w.shape[0], cs.shape[0], 3))
    for j in range(w.shape[0]):
        wx, wy, wz = w[j, 0], w[j, 1], w[j, 2]
        hx, hy, hz = (0.0, 0.0, 1.0) if abs(wz) < 0.9 else (1.0, 0.0, 0.0)
        ax, ay, az = wy * hz - wz * hy, wz * hx - wx * hz, wx * hy - wy * hx  # w × helper
        norm = math.sqrt(ax * ax + ay * ay + az * az)
        ax, ay, az = ax / norm, ay / norm, az / norm  # e1
        bx, by, bz = wy * az - wz * ay, wz * ax - wx * az, wx * ay - wy * ax  # e2 = w × e1
        for i in range(cs.shape[0]):
            c, s = cs[i, 0], cs[i, 1]
            out[j, i, 0], out[j, i, 1] = c * ax + s * bx, c * ay + s * by
            out[j, i, 2] = c * az + s * bz
    return out


@kernel(numba.float64[:, ::1](array_in(2), array_in(3), array_in(2), numba.boolean))
def _fastest(
    speeds: np.ndarray, directions: np.ndarray, offset: np.ndarray, lean: bool
) -> np.ndarray:  # pragma: no cover (compiled)
    """(k, 3) for each of k points, the first of its ``directions`` (k, c, 3) whose speed
    (``speeds`` (k, c)) beats every earlier one's by more than 1e-12, signed as its
    ``offset`` (k, 3); with ``lean``, the unit vector of the offset + :data:`SQUEEZE_LEAN`
    times that direction instead (numpy's order for ``d / ‖d‖``)."""
    out = np.empty((speeds.shape[0], 3))
    for j in range(speeds.shape[0]):
        best, speed = 0, -1.0
        for i in range(speeds.shape[1]):
            if speeds[j, i] > speed + 1e-12:
                best, speed = i, speeds[j, i]
        ex, ey, ez = directions[j, best, 0], directions[j, best, 1], directions[j, best, 2]
        if ex * offset[j, 0] + ey * offset[j, 1] + ez * offset[j, 2] < 0.0:
            ex, ey, ez = -ex, -ey, -ez
        if lean:
            ex = offset[j, 0] + SQUEEZE_LEAN * ex
            ey = offset[j, 1] + SQUEEZE_LEAN * ey
            ez = offset[j, 2] + SQUEEZE_LEAN * ez
            norm = math.sqrt(ex * ex + ey * ey + ez * ez)
            ex, ey, ez = ex / norm, ey / norm, ez / norm
        out[j, 0], out[j, 1], out[j, 2] = ex, ey, ez
    return out


def reverse_allowance(
    sit: Situation,
    bounds: DamperBounds | None,
    xi: float,
    u_max: np.ndarray,
    exits: list[DamperPair] | None = None,
    base_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> float:
    """How fast the base may reverse this tick [m/s]: a continuous function of the situation.

    The base drives forward only unless an obstacle or the tool's lag needs it to reverse, and
    the allowance is never switched on or off. Each (part, obstacle) pair's damper asks its
    point to move away at −bound (``bounds``, from :func:`damper_bounds`; None without
    obstacles); what the robot offers there without
    reversing is e = Σ_{i>0} abs(row_i)·u_max,i + max(row_v, 0)·v_max. The allowance is v_max
    times the largest, over the pairs, of how much a reverse helps (−row_v, up to 1) times a
    smooth step of the need, from 0 at −bound = e/2 to 1 at −bound = e (over at least
    :data:`REVERSE_WIDTH`; :attr:`DamperBounds.reverse`); and v_max times a smooth step over
    :data:`REVERSE_LAG` of the reverse the base's own two inputs need for the end effector's
    lag behind its reference (:data:`REVERSE_LAG_BEYOND_TURN`: −ĥ⊥·e/‖ĥ⊥‖², ĥ⊥ the column of
    v in the tool's planar Jacobian less its part along ω's; −ĥ·e, against the heading,
    with the flag off or the tool straight ahead). The exit pairs (:func:`exit_pairs`; ``base_pose`` is the base's
    (x, y, θ)) count the same way. It does not depend on the previous command (no feedback within a tick).
    """
    x, y, theta = base_pose
    c, s = math.cos(theta), math.sin(theta)
    allowance = _lag_reverse(sit.error, sit.jac_ee, c, s, REVERSE_LAG_BEYOND_TURN)
    if bounds is not None:
        allowance = max(allowance, bounds.reverse)
    for pair in exits or ():
        (nx, ny, _), (px, py, _) = pair.normal.tolist(), pair.point.tolist()
        row_v = nx * c + ny * s  # n̂·ĥ: ±1 for a deck exit (its normal is ∓ the heading)
        if row_v >= 0.0:
            continue
        row_w = -nx * (py - y) + ny * (px - x)  # n̂·(ẑ × (P − x_b))
        need = float(pair.normal.dot(pair.obstacle_velocity)) - pair.allowed_approach(xi)
        offer = abs(row_w) * float(u_max[1])
        width = max(0.5 * offer, REVERSE_WIDTH)
        allowance = max(allowance, smooth_step((need - 0.5 * offer) / width) * -row_v)
    return float(u_max[0]) * allowance


@kernel(numba.float64(array_in(1), array_in(2), numba.float64, numba.float64, numba.boolean))
def _lag_reverse(
    error: np.ndarray, jac_ee: np.ndarray, c: float, s: float, beyond_turn: bool
) -> float:  # pragma: no cover (compiled)
    """The share in [0, 1] of v_max the tool's lag asks the base to reverse at
    (:func:`reverse_allowance`): a smooth step over :data:`REVERSE_LAG` of the lag against
    ĥ = (c, s) = (cos θ, sin θ) of the heading θ (with ``beyond_turn``,
    :data:`REVERSE_LAG_BEYOND_TURN`: ĥ⊥/‖ĥ⊥‖², ĥ with ω's column of ``jac_ee`` (6, nu)
    projected out), of the pose error ``error`` (6,) [m] (plain IEEE operations: the same
    bits as Python's floats)."""
    hx, hy = c, s  # what v does at the tool in the plane: ĥ
    if beyond_turn:  # the base's own (v, ω) for the tool's error e: v = ĥ⊥·e/‖ĥ⊥‖²
        wx, wy = jac_ee[0, 1], jac_ee[1, 1]  # ω's: ẑ × (p_ee − x_b)
        ww = wx * wx + wy * wy
        if ww > 1e-12:
            k = (hx * wx + hy * wy) / ww
            hx, hy = hx - k * wx, hy - k * wy  # ĥ⊥: ĥ with ω's column projected out
            scale = 1.0 / max(hx * hx + hy * hy, REVERSE_LAG_SIN * REVERSE_LAG_SIN)
            hx, hy = scale * hx, scale * hy
    x = min(max(-(error[0] * hx + error[1] * hy) / REVERSE_LAG, 0.0), 1.0)  # smooth_step's
    return x * x * (3.0 - 2.0 * x)


def _close(a: list[float], b: list[float]) -> bool:
    """``np.allclose(a, b, atol=1e-9)`` for two 3-vectors of plain floats (no arrays in the tick)."""
    return all(abs(x - y) <= 1e-9 + 1e-5 * abs(y) for x, y in zip(a, b, strict=True))


@numba.njit(cache=True, nogil=True, inline="always")
def _braking_speed(
    gap: float,
    rows: np.ndarray,
    u_prev: np.ndarray,
    u_max: np.ndarray,
    u_dot_max: np.ndarray,
    share: np.ndarray,
    scratch: np.ndarray,
    order: np.ndarray,
) -> float:  # pragma: no cover (compiled)
    """The fastest approach [m/s] of a pair's point, relative to its obstacle, from which the
    robot can still come to a relative stop within ``gap`` [m], each command component k
    accelerating from its previous value at ``share[k]`` of its limit until it reaches its
    velocity limit.

    Component k adds |rows_k|·share_k·u̇_max,k a second to the point's speed away from the
    obstacle until it has added all its room Δ_k = |rows_k|·u_max,k − rows_k·u_prev,k: the
    relative approach w falls at a rate that drops as the components saturate, piecewise
    constant, and the distance it covers before w = 0 is a piecewise quadratic in the time
    taken. With every component unsaturated throughout this is √(2·a·gap), a =
    Σ share_k·|rows_k|·u̇_max,k; a component already at its limit (an arm joint escaping at
    full speed) adds nothing, and one far from it (a base still driving the other way) adds
    slowly.
    ``scratch`` (2, nu) and ``order`` (nu,) are work arrays (their contents are overwritten:
    no allocation per pair).
    """
    nu = rows.shape[0]
    rate, ends = scratch[0], scratch[1]
    total, first, moving = 0.0, math.inf, 0
    for k in range(nu):
        rate[k] = share[k] * abs(rows[k]) * u_dot_max[k]
        room = max(abs(rows[k]) * u_max[k] - rows[k] * u_prev[k], 0.0)
        ends[k] = room / rate[k] if rate[k] > 0.0 else 0.0
        if ends[k] > 0.0:  # (else at its limit already, or not moving the point)
            total += rate[k]
            first = min(first, ends[k])
            order[moving] = k
            moving += 1
    if total > 0.0 and 0.5 * total * first * first >= gap:  # stopped before any saturates
        return total * math.sqrt(2.0 * gap / total)
    for i in range(moving):  # those components by the time they saturate (a stable sort)
        k, p = order[i], i - 1
        while p >= 0 and ends[order[p]] > ends[k]:
            order[p + 1] = order[p]
            p -= 1
        order[p + 1] = k
    t, added, covered = 0.0, 0.0, 0.0
    for i in range(moving):
        k = order[i]
        span = max(ends[k] - t, 0.0)  # at ``total`` until component k saturates
        more = total * (t * span + 0.5 * span * span)
        if covered + more >= gap and total > 0.0:
            tau = -t + math.sqrt(t * t + 2.0 * (gap - covered) / total)
            return added + total * tau
        added += total * span
        covered += more
        t = max(t, ends[k])
        total -= rate[k]
    return added  # every component at its limit: the approach it can take away


@numba.njit(cache=True, nogil=True, inline="always")
def _with_floors(brake: float, gap: float, capacity: float) -> float:  # pragma: no cover
    """A braking speed [m/s] at a gap [m] raised to its floors: beyond :data:`BRAKING_REACH`
    the curve at the pair's ``capacity`` [m/s²] from there, √(2·capacity·(gap − reach)), and
    everywhere the curve at :data:`BRAKING_FLOOR`."""
    far = math.sqrt(2.0 * capacity * max(gap - BRAKING_REACH, 0.0))
    return max(max(brake, far), math.sqrt(2.0 * BRAKING_FLOOR * gap))


@numba.njit(cache=True, nogil=True, inline="always")
def _claims(
    distance: np.ndarray,
    pair_r_min: np.ndarray,
    pair_r: np.ndarray,
    closing: np.ndarray,
    rows: np.ndarray,
    deceleration: np.ndarray,
    u_prev: np.ndarray,
    u_max: np.ndarray,
    u_dot_max: np.ndarray,
    xi: float,
    alone: np.ndarray,
    scratch: np.ndarray,
    order: np.ndarray,
    brakes: np.ndarray,
) -> np.ndarray:  # pragma: no cover (compiled)
    """(n, m) each pair's claim on the command in [0, 1] (:func:`damper_bounds`): a smooth step
    of its closing speed (``closing``, the proximity's) from half its allowed approach
    (planned alone, every component at its share in ``alone`` (nu,)) to all of it; 1 inside
    r_min, 0 for a pair no command moves. ``brakes`` (n, m) gets each pair's braking speed
    alone, raised to its floors (:func:`_with_floors`), where it computes one (left as it is
    elsewhere), which its plan keeps when no other pair claims a joint from it."""
    n, m = rows.shape[0], rows.shape[1]
    claims = np.zeros((n, m))
    for o in range(n):
        for j in range(m):
            if deceleration[o, j] <= MOVABLE:
                continue
            gap = distance[o, j] - (pair_r_min[o, j] + DAMPER_BUFFER)  # as the plan's
            if gap <= 0.0:
                claims[o, j] = 1.0
                continue
            allowed = xi * gap / (pair_r[o, j] - pair_r_min[o, j])
            brake = _braking_speed(gap, rows[o, j], u_prev, u_max, u_dot_max, alone, scratch, order)
            brakes[o, j] = _with_floors(brake, gap, alone[0] * deceleration[o, j])
            allowed = min(allowed, brakes[o, j])
            x = min(max(2.0 * closing[o, j] / allowed - 1.0, 0.0), 1.0)
            claims[o, j] = x * x * (3.0 - 2.0 * x)
    return claims


@numba.njit(cache=True, nogil=True)
def _pulls(
    rows: np.ndarray,
    deceleration: np.ndarray,
    u_dot_max: np.ndarray,
    claims: np.ndarray,
    claiming: np.ndarray,
    pull: np.ndarray,
) -> bool:  # pragma: no cover (compiled)
    """For each arm joint k, the largest reliance on it (:func:`_shares`: a pair's claim
    times abs(rows_k)·u̇_max,k over its capacity) of the pairs with a claim (``claiming``
    (c, 2)) whose row pulls it positive, into ``pull[0, k]``, negative into ``pull[1, k]``
    (−1 where none does); whether those stand for :func:`_shares`' pass over the claims: no
    reliance is NaN and no arm entry of ``rows`` is nonzero below 1e-160 in magnitude (two
    such entries' product could round to 0 and not count as opposed)."""
    n, m, nu = rows.shape[0], rows.shape[1], rows.shape[2]
    for o in range(n):
        for j in range(m):
            for k in range(2, nu):
                if rows[o, j, k] != 0.0 and abs(rows[o, j, k]) < 1e-160:
                    return False
    for k in range(nu):
        pull[0, k], pull[1, k] = -1.0, -1.0
    for i in range(claiming.shape[0]):
        a, b = claiming[i, 0], claiming[i, 1]
        c, total = claims[a, b], deceleration[a, b]
        for k in range(2, nu):
            row = rows[a, b, k]
            x = c * abs(row) * u_dot_max[k] / total
            if math.isnan(x):
                return False
            if row > 0.0:
                pull[0, k] = max(pull[0, k], x)
            elif row < 0.0:
                pull[1, k] = max(pull[1, k], x)
    return True


@numba.njit(cache=True, nogil=True, inline="always")
def _shares(
    o: int,
    j: int,
    rows: np.ndarray,
    deceleration: np.ndarray,
    u_dot_max: np.ndarray,
    share: float,
    claims: np.ndarray,
    claiming: np.ndarray,
    pull: np.ndarray,
    exact: bool,
    out: np.ndarray,
) -> tuple[float, bool]:  # pragma: no cover (compiled)
    """Pair (o, j)'s share of each command component in ``out`` (nu,), the deceleration
    along its normal they give [m/s²] and whether it gave any joint up. For each arm joint:
    ``share`` times 1 less the largest reliance on that joint, in the opposite direction, of
    another pair with a claim (its claim times the part of its capacity Σ|rows|·u̇_max that
    joint gives; ``claiming`` (c, 2) lists the pairs with a claim). A joint two pairs pull
    the same way serves both; one they pull apart serves neither fully. The base's v and ω
    keep ``share``: every pair of every part leans on them, one way or the other, and shared
    they turned the bound of a pair far out (the base against a person 0.7 m away) into an
    escape the base could not make; its motion against obstacles is planned by the exits.
    With ``exact`` (:func:`_pulls`), the largest reliance is read from ``pull`` (2, nu): the
    same bits as the pass over the claims (1 − x falls as x grows: the least 1 − x is that
    of the largest x; a pair never opposes itself)."""
    nu = rows.shape[2]
    for k in range(nu):
        out[k] = 1.0
    if exact:
        for k in range(2, nu):  # the arm's joints
            row = rows[o, j, k]
            x = pull[1, k] if row > 0.0 else (pull[0, k] if row < 0.0 else -1.0)
            if x >= 0.0:  # (−1: no pair pulls the other way)
                out[k] = min(out[k], 1.0 - x)
    for i in range(0 if exact else claiming.shape[0]):
        a, b = claiming[i, 0], claiming[i, 1]
        if a == o and b == j:
            continue
        c, total = claims[a, b], deceleration[a, b]
        for k in range(2, nu):  # the arm's joints
            if rows[a, b, k] * rows[o, j, k] < 0.0:
                out[k] = min(out[k], 1.0 - c * abs(rows[a, b, k]) * u_dot_max[k] / total)
    capacity, given = 0.0, False
    for k in range(nu):
        given = given or out[k] < 1.0
        out[k] *= share
        capacity += out[k] * abs(rows[o, j, k]) * u_dot_max[k]
    if not given:  # every component at share: the pair's own capacity, as computed
        capacity = share * deceleration[o, j]
    return capacity, given


@kernel(
    numba.types.Tuple((numba.float64, numba.int64))(
        array_in(2),
        array_in(2),
        array_in(2),
        array_in(3),
        array_in(3),
        array_in(2),
        array_in(2),
        array_in(2),
        array_in(1),
        array_in(1),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.boolean,
        numba.float64[:, :, ::1],
        numba.boolean[:, ::1],
        numba.int64[::1],
    ),
)
def _damper_bounds(
    distance: np.ndarray,
    pair_r_min: np.ndarray,
    pair_r: np.ndarray,
    normal: np.ndarray,
    rows: np.ndarray,
    deceleration: np.ndarray,
    closing: np.ndarray,
    velocities: np.ndarray,
    u_prev: np.ndarray,
    u_max: np.ndarray,
    u_dot_max: np.ndarray,
    xi: float,
    share: float,
    dt: float,
    shared: bool,
    fields: np.ndarray,
    binds: np.ndarray,
    binding: np.ndarray,
) -> tuple[float, int]:  # pragma: no cover
    """The fields of :class:`DamperBounds`, written into ``fields`` (3, n, m) (r_min,
    deceleration and bound) and ``binds`` (n, m), the flat indices of the binding pairs into
    ``binding`` (n·m,), in order; returns reverse and the number of binding pairs."""
    n, m, nu = rows.shape[0], rows.shape[1], rows.shape[2]
    r_min, decel, bound = fields[0], fields[1], fields[2]
    count = 0
    scratch, order = np.empty((2, nu)), np.empty(nu, np.int64)
    shares, brakes = np.full(nu, share), np.full((n, m), -1.0)
    if shared:
        claims = _claims(distance, pair_r_min, pair_r, closing, rows, deceleration, u_prev,
                         u_max, u_dot_max, xi, shares, scratch, order, brakes)  # fmt: skip
        claiming = np.argwhere(claims > 0.0)
    else:
        claims, claiming = np.zeros((n, m)), np.zeros((0, 2), np.int64)
    pull = np.empty((2, nu))  # each joint's largest reliance either way: once, not per pair
    exact = claiming.shape[0] > 0 and _pulls(rows, deceleration, u_dot_max, claims, claiming, pull)
    reverse = 0.0
    for o in range(n):
        for j in range(m):
            r_min[o, j] = pair_r_min[o, j] + DAMPER_BUFFER
            gap = distance[o, j] - r_min[o, j]
            decel[o, j] = max(share * deceleration[o, j], BRAKING_FLOOR)
            allowed = xi * gap / (pair_r[o, j] - pair_r_min[o, j])  # the band r − r_min
            if gap > 0.0:
                if claiming.shape[0] == 0:  # no claims: every pair at ``share`` (shares as set)
                    capacity, given = share * deceleration[o, j], False
                else:
                    capacity, given = _shares(
                        o, j, rows, deceleration, u_dot_max, share, claims, claiming, pull,
                        exact, shares,
                    )  # fmt: skip
                if not given and brakes[o, j] >= 0.0:  # as planned alone (the same capacity)
                    brake = brakes[o, j]
                else:
                    brake = _braking_speed(
                        gap, rows[o, j], u_prev, u_max, u_dot_max, shares, scratch, order
                    )
                    brake = _with_floors(brake, gap, capacity)
                decel[o, j] = brake * brake / (2.0 * gap)  # the constant one braking so
                allowed = min(allowed, brake)
            feed = 0.0
            for i in range(3):
                feed += normal[o, j, i] * velocities[o, i]
            bound[o, j] = allowed - feed
            rate, offer = 0.0, max(rows[o, j, 0], 0.0) * u_max[0]
            for k in range(nu):
                rate += rows[o, j, k] * u_prev[k]
                if k > 0:
                    offer += abs(rows[o, j, k]) * u_max[k]
            reach = -rate + deceleration[o, j] * dt  # the most −(rows·u) can be
            binds[o, j] = deceleration[o, j] > MOVABLE and reach >= bound[o, j] - 1e-9
            if binds[o, j]:
                binding[count] = o * m + j
                count += 1
            half = max(0.5 * offer, REVERSE_WIDTH)
            x = min(max((-bound[o, j] - 0.5 * offer) / half, 0.0), 1.0)
            helps = min(max(-rows[o, j, 0], 0.0), 1.0)
            reverse = max(reverse, x * x * (3.0 - 2.0 * x) * helps)
    return reverse, count


@kernel(
    numba.int64(
        array_in(2),
        array_in(2),
        array_in(2),
        array_in(2),
        array_in(2),
        array_in(3),
        array_in(3),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64[:, ::1],
    )
)
def _squeeze_candidates(
    obstacles: np.ndarray,
    velocities: np.ndarray,
    distance: np.ndarray,
    r_min: np.ndarray,
    r: np.ndarray,
    normal: np.ndarray,
    point: np.ndarray,
    reach: float,
    cos_max: float,
    horizon: float,
    xi: float,
    dt: float,
    found: np.ndarray,
) -> int:  # pragma: no cover (compiled)
    """The number k of squeeze exits (:func:`squeeze_pairs`), their rows written into
    ``found[:k]`` ((m, 17)), in part order: the part, the two obstacles a < b that squeeze it
    whose gap closes to r_min,a + r_min,b first, the nearer of them (the lesser margin: the
    exit's point is its pair's), the point's offset l from the line [m], r_lat and r (the
    pairs' larger, with :data:`DAMPER_BUFFER`) [m], the exit time [s], the line's direction
    ŵ (3,), the offset (3,) [m] and the obstacles' mean velocity (3,) [m/s]. A pair squeezes a
    part when both are within ``reach`` of margin, their normals there are further apart
    than ``cos_max`` and their gap closes within ``horizon`` [s]; its τ is at least
    (r − r_lat)/ξ and dt, and a part whose τ is then ``horizon`` or more gets no exit."""
    n, m = distance.shape
    out = np.full((m, 3), -1.0)
    for a in range(n):
        for b in range(a + 1, n):
            lx = obstacles[b, 0] - obstacles[a, 0]
            ly = obstacles[b, 1] - obstacles[a, 1]
            lz = obstacles[b, 2] - obstacles[a, 2]
            g = np.sqrt(lx * lx + ly * ly + lz * lz)
            if g < 1e-9:
                continue
            closing = (
                -(
                    lx * (velocities[b, 0] - velocities[a, 0])
                    + ly * (velocities[b, 1] - velocities[a, 1])
                    + lz * (velocities[b, 2] - velocities[a, 2])
                )
                / g
            )
            if closing <= 0.0:
                continue
            for j in range(m):
                if distance[a, j] - r_min[a, j] >= reach or distance[b, j] - r_min[b, j] >= reach:
                    continue
                cos = 0.0
                for k in range(3):
                    cos += normal[a, j, k] * normal[b, j, k]
                if cos >= cos_max:
                    continue
                tau = (g - r_min[a, j] - r_min[b, j]) / closing
                if tau < horizon and (out[j, 0] < 0.0 or tau < out[j, 2]):
                    out[j, 0], out[j, 1], out[j, 2] = a, b, tau
    k = 0
    for j in range(m):
        if out[j, 0] < 0.0:
            continue
        a, b = int(out[j, 0]), int(out[j, 1])
        ax, ay, az = obstacles[a, 0], obstacles[a, 1], obstacles[a, 2]
        lx, ly, lz = obstacles[b, 0] - ax, obstacles[b, 1] - ay, obstacles[b, 2] - az
        length = math.sqrt(lx * lx + ly * ly + lz * lz)  # numpy's sum for line @ line
        wx, wy, wz = lx / length, ly / length, lz / length  # ŵ
        near = a if distance[a, j] - r_min[a, j] <= distance[b, j] - r_min[b, j] else b
        r_lat = max(r_min[a, j], r_min[b, j]) + DAMPER_BUFFER
        r_out = max(r[a, j], r[b, j]) + DAMPER_BUFFER
        tau = max(max(out[j, 2], (r_out - r_lat) / xi), dt)
        if tau >= horizon:
            continue
        dx, dy, dz = point[near, j, 0] - ax, point[near, j, 1] - ay, point[near, j, 2] - az
        # (P − P_a) @ ŵ as numpy sums it: from +0.0, in order (the same bits, −0.0 included)
        along = 0.0 + dx * wx + dy * wy + dz * wz
        ox, oy, oz = dx - along * wx, dy - along * wy, dz - along * wz  # off the line
        lateral = math.sqrt(ox * ox + oy * oy + oz * oz)
        # Faded in both ways: a part inside the band must leave at (r_lat − l)·(1/τ − 1/H), a
        # need 0 at the horizon; a part outside may approach at (l − r_lat)·(1/τ + 1/(H − τ)),
        # unbounded at the horizon. Both tend to the gap over τ as the squeeze closes, and to
        # 0 as l tends to r_lat.
        if lateral > r_lat:
            rate = 1.0 / tau + 1.0 / (horizon - tau)
        else:
            rate = 1.0 / tau - 1.0 / horizon  # > 0: τ < H
        found[k, 0], found[k, 1], found[k, 2], found[k, 3] = j, a, b, near
        found[k, 4], found[k, 5], found[k, 6], found[k, 7] = lateral, r_lat, r_out, 1.0 / rate
        found[k, 8], found[k, 9], found[k, 10] = wx, wy, wz
        found[k, 11], found[k, 12], found[k, 13] = ox, oy, oz
        for i in range(3):
            found[k, 14 + i] = 0.5 * (velocities[a, i] + velocities[b, i])
        k += 1
    return k


@kernel(
    numba.types.UniTuple(numba.int64, 2)(
        array_in(2),
        array_in(2),
        array_in(2),
        array_in(2),
        array_in(2),
        array_in(3),
        array_in(3),
        array_in(1, numba.int64),
        numba.float64,
        numba.float64,
        numba.boolean,
        numba.boolean,
        numba.float64[:, ::1],
        numba.float64[:, ::1],
        numba.int64[:, ::1],
        numba.float64[:, ::1],
    )
)
def _lateral_candidates(
    obstacles: np.ndarray,
    velocities: np.ndarray,
    distance: np.ndarray,
    r_min: np.ndarray,
    r: np.ndarray,
    normal: np.ndarray,
    point: np.ndarray,
    body: np.ndarray,
    xi: float,
    dt: float,
    squeezes: bool,
    paths: bool,
    squeeze: np.ndarray,
    path: np.ndarray,
    which: np.ndarray,
    lines: np.ndarray,
) -> tuple[int, int]:  # pragma: no cover (compiled)
    """:func:`lateral_exits`' candidates in one call: with ``squeezes``, the k_s squeezes of
    :func:`_squeeze_candidates` into ``squeeze`` ((m, 17)), with ``paths`` the k_p paths of
    :func:`_path_candidates` into ``path`` ((n·(m − 1), 12)), and for all k_s + k_p of them,
    squeezes first, the (obstacle, part) whose point each exit takes and that part's ``body``
    (m,) into ``which`` ((m + n·(m − 1), 3)), and its line's ŵ and offset and that point into
    ``lines`` ((m + n·(m − 1), 9)) (copies: the same bits); returns (k_s, k_p)."""
    k_s = k_p = 0
    if squeezes:
        k_s = _squeeze_candidates(obstacles, velocities, distance, r_min, r, normal, point,
                                  SQUEEZE_REACH, SQUEEZE_COS, SQUEEZE_HORIZON, xi, dt,
                                  squeeze)  # fmt: skip
    if paths:
        k_p = _path_candidates(obstacles, velocities, point, r_min, r, xi, dt, CROSSING_SPEED,
                               PATH_HORIZON, DAMPER_BUFFER, path)  # fmt: skip
    for i in range(k_s):  # part, a, b, nearer, lateral, r_lat, r, exit time, ŵ, offset, …
        which[i, 0], which[i, 1] = int(squeeze[i, 3]), int(squeeze[i, 0])
        for c in range(6):
            lines[i, c] = squeeze[i, 8 + c]
    for i in range(k_p):  # o, part, lateral, τ, r_lat, r, the offset, ŵ
        which[k_s + i, 0], which[k_s + i, 1] = int(path[i, 0]), int(path[i, 1])
        for c in range(3):
            lines[k_s + i, c], lines[k_s + i, 3 + c] = path[i, 9 + c], path[i, 6 + c]
    for i in range(k_s + k_p):  # the exit's part's body and its point (the pair's nearest)
        o, part = which[i, 0], which[i, 1]
        which[i, 2] = body[part]
        for c in range(3):
            lines[i, 6 + c] = point[o, part, c]
    return k_s, k_p
