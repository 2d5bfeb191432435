"""Every (robot part, obstacle) pair of a tick: 3-D distances, each pair's own radii and its rate rows in u.

The robot's parts are its arm segments (the mount included) and the base as a 3-D body: the
safety outline extruded from the floor to the deck, so an obstacle beside, above or inside the
base is seen at every height and in every zone (an obstacle inside has a negative distance).
Each pair's r_min follows the paper's rule, a linear function of the relative obstacle/robot
velocity: here the speed at which the pair closes in along its normal, the obstacle's motion
and that of the robot point it threatens under the previous command (a part moving fast
towards an obstacle gets the larger radius; moving away or past it, the smaller).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from .._jit import array_in, kernel
from ..geometry.distances import (
    edge_distances_into,
    part_distances_into,
    prism_distances_into,
    segment_distances_into,
)
from ..geometry.gains import cosine_step, homogeneous_gain, radii_of, repulsion_gain
from ..params import Params
from ..robot import Robot

#: Time over which a pair's r_min may fall from r_sup to r_inf [s]. It rises at once with the
#: closing speed but falls no faster: the radii (and the gains that depend on them) would
#: otherwise feed the command back into itself within a tick and make it oscillate.
R_MIN_RELEASE = 1.0


class Proximity(NamedTuple):
    """The tick's pairs, (n obstacles, m parts): the arm segments, then the base body.

    Attributes:
        distance: (n, m) distance in [m] (signed for the base: negative inside it).
        point: (n, m, 3) the closest point P on each part in [m].
        normal: (n, m, 3) unit vector along which moving P increases the distance.
        body: (m,) MuJoCo body id each part moves with (the robot's own read-only array).
        rows: (n, m, nu) ``n̂ᵀ J_P S``: the rate of each distance per unit of u = [v, ω, q̇].
        r_min, r_m, r: (n, m) each pair's radii in [m].
        closing: (n, m) how fast P approaches the obstacle under the previous command in
            [m/s] (the obstacle's motion included; negative when they separate).
        deceleration: (n, m) the largest deceleration of P along the normal the acceleration
            limits allow, Σ_i abs(row_i)·u̇_max,i, in [m/s²].
        worst_distance: (n,) each obstacle's distance to the part where its margin
            (distance − r_min) is least, in [m].
        worst_r_min: (n,) that pair's r_min in [m].
        rows_q: (n, m, nv) ``n̂ᵀ J_P``: the rate of each distance per unit of q̇ (the rows
            the dampers enter the QP with, in Δq/dt).
    """

    distance: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    body: np.ndarray
    rows: np.ndarray
    r_min: np.ndarray
    r_m: np.ndarray
    r: np.ndarray
    closing: np.ndarray
    deceleration: np.ndarray
    worst_distance: np.ndarray
    worst_r_min: np.ndarray
    rows_q: np.ndarray

    @property
    def margin(self) -> np.ndarray:
        """(n, m) distance minus r_min of every pair in [m]."""
        return self.distance - self.r_min


def pairs_where(mask: np.ndarray) -> list[tuple[int, int]]:
    """The (obstacle, part) index pairs where the (n, m) ``mask`` is true, in row order (as
    ``zip(*np.nonzero(mask))``, as plain ints and several µs cheaper for a tick's pairs)."""
    m = mask.shape[1]
    return [divmod(k, m) for k in mask.ravel().nonzero()[0].tolist()]


def released(r_min: np.ndarray, elapsed: float, params: Params) -> np.ndarray:
    """The floor of next tick's r_min: ``r_min`` less the fall allowed in ``elapsed`` [s]."""
    return r_min - release_fall(elapsed, params)


def release_fall(elapsed: float, params: Params) -> float:
    """How far an r_min may fall in ``elapsed`` [s] (:func:`released`), in [m]: once for
    every floor of a tick."""
    return (params.r_sup - params.r_inf) * max(elapsed, 0.0) / R_MIN_RELEASE


def proximity(
    robot: Robot,
    q: np.ndarray,
    S: np.ndarray,
    u_prev: np.ndarray,
    obstacles: np.ndarray,
    velocities: np.ndarray,
    params: Params,
    r_min_floor: np.ndarray | None = None,
    radius: np.ndarray | None = None,
) -> Proximity:
    """All (part, obstacle) pairs at q (the robot's kinematics already computed at q).

    Args:
        robot: The robot.
        q: (nq,) configuration.
        S: (nv, nu) the map u → q̇ at q's heading.
        u_prev: (nu,) the previous command.
        obstacles: (n ≥ 1, 3) obstacle centres in [m].
        velocities: (n, 3) their velocities in [m/s].
        params: Radii (r_inf … v_sup), acceleration limits and the outline.
        r_min_floor: (n, m) least r_min of each pair in [m]: the previous tick's, less what
            :data:`R_MIN_RELEASE` lets it fall since (none if omitted).
        radius: (n,) each obstacle's radius in [m] (a sphere: distances to its surface);
            points if omitted.
    """
    return tick_pairs(robot, q, S, u_prev, obstacles, velocities, params, r_min_floor, radius)[0]


def tick_pairs(
    robot: Robot,
    q: np.ndarray,
    S: np.ndarray,
    u_prev: np.ndarray,
    obstacles: np.ndarray,
    velocities: np.ndarray,
    params: Params,
    r_min_floor: np.ndarray | None = None,
    radius: np.ndarray | None = None,
    ee: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = None,
    views: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
    critical_zone: int | None = None,
    constants: PairConstants | None = None,
    floor_fall: float = 0.0,
) -> tuple[
    Proximity,
    np.ndarray,
    np.ndarray,
    np.ndarray,
    tuple[CriticalScalars, np.ndarray] | None,
]:
    """:func:`proximity` and, given ``ee`` = ``(p_ee, jac_ee, r_min_floor)``, :func:`ee_pairs`
    (its distances to the spheres' surfaces with ``radius``) in one compiled call: the pairs
    and the end effector's (n,) distances, (n, 3) normals and (n, 3) radii (empty without
    ``ee``). ``views``: the robot's :meth:`~mmqp.robot.Robot.kinematics_views` at q, if the
    caller has them already (else they are asked for). Given ``ee`` and the tick's zone
    ``critical_zone``, the closed form's critical pair right after, from the arrays at hand,
    in the same compiled call (:func:`_proximity_critical`: the scalars and the (3, 3) P_r,
    d̂, d̂_ee), else None. ``constants``: :func:`pair_constants` of ``robot`` and ``params``,
    if the caller keeps them (else they are made). ``floor_fall``: how far [m] both floors
    fall before they bound r_min (:func:`release_fall`; subtracted in the compiled call)."""
    floor = _NO_FLOOR if r_min_floor is None else r_min_floor
    sites, _, cdof, com = robot.kinematics_views(q) if views is None else views
    ints, floats, m = pair_constants(robot, params) if constants is None else constants
    n, (nv, nu) = len(obstacles), S.shape
    fields, vectors, worst = np.empty((6, n, m)), np.empty((2, n, m, 3)), np.empty((3, n))
    rows, rows_q = np.empty((n, m, nu)), np.empty((n, m, nv))
    if ee is None:
        p_ee, jac_ee, ee_floor = _NO_EE
        ee_vectors = _NO_EE_VECTORS
    else:
        p_ee, jac_ee, ee_floor = ee
        ee_vectors = np.empty((2, n, 3))  # the end effector's normals and radii
    args = (
        obstacles, velocities, _NO_RADIUS if radius is None else radius, sites, cdof, com, q, S,
        u_prev, floor, floor_fall, ints, floats, fields, vectors, rows, rows_q, worst, p_ee,
        jac_ee, _NO_EE_FLOOR if ee_floor is None else ee_floor, ee_vectors,
    )  # fmt: skip
    critical = None
    if critical_zone is not None and ee is not None:  # with the end effector's pairs written
        found_vectors = np.empty((3, 3))  # P_r, d̂, d̂_ee
        found = _proximity_critical(*args, critical_zone == 1, found_vectors)
        critical = (found, found_vectors)
    else:
        _proximity(*args)
    # fields: distance, r_min, r_m, r, closing, deceleration; worst: worst_distance,
    # worst_r_min, the end effector's distances (indexed: cheaper than unpacking an array)
    pairs = Proximity(
        fields[0], vectors[0], vectors[1], robot.part_body_ids, rows, fields[1], fields[2],
        fields[3], fields[4], fields[5], worst[0], worst[1], rows_q,
    )  # fmt: skip
    if ee is None:
        return (pairs, *_NO_EE_PAIRS, None)
    return pairs, worst[2], ee_vectors[0], ee_vectors[1], critical


class PairConstants(NamedTuple):
    """What the pairs' kernel takes of a robot and its parameters, the same every tick, packed
    into two read-only arrays (:func:`pair_constants`, made once per controller: a compiled
    call costs ~0.1–0.2 µs an array argument). Read back by :func:`_unpacked`.

    Attributes:
        ints: int64: n_seg, the outline's edges n_edges, nv, nu; then the segments' site pairs
            (n_seg, 2), the parts' root bodies (m,), their bodies (m,) (the robot's
            ``part_roots`` and ``part_body_ids``) and ``part_dofs`` (m, nv) as 0/1.
        floats: float64: the deck's height, r_inf, r_sup [m], v_inf, v_sup [m/s], the
            acceleration limits (nu,), then the outline's edges (n_edges, 2, 2) [m].
        n_parts: m, the segments and the base.
    """

    ints: np.ndarray
    floats: np.ndarray
    n_parts: int


def pair_constants(robot: Robot, params: Params) -> PairConstants:
    """The :class:`PairConstants` of ``robot`` and ``params`` (read-only)."""
    outline = robot.outline_edges(params.pointed, params.alpha_mp)
    m, nv = robot.part_dofs.shape
    header = [len(robot.segment_sites), len(outline), nv, robot.nu]
    ints = np.concatenate(
        [header, robot.segment_sites.ravel(), robot.part_roots, robot.part_body_ids,
         robot.part_dofs.ravel()]
    ).astype(np.int64)  # fmt: skip
    scalars = [robot.base.height, params.r_inf, params.r_sup, params.v_inf, params.v_sup]
    floats = np.concatenate([scalars, params.u_dot_max(robot.n_arm), outline.ravel()])
    ints.setflags(write=False)
    floats.setflags(write=False)
    return PairConstants(ints, floats, m)


#: numba's types of :class:`PairConstants`' arrays.
_INTS = numba.types.Array(numba.int64, 1, "C", readonly=True)
_FLOATS = numba.types.Array(numba.float64, 1, "C", readonly=True)


@numba.njit(cache=True, nogil=True)
def _unpacked(
    ints: np.ndarray, floats: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:class:`PairConstants`' arrays: the segments' site pairs (n_seg, 2), the parts' roots
    (m,), bodies (m,) and dofs (m, nv) (boolean), the acceleration limits (nu,) and the outline
    (n_edges, 2, 2) (views, but for the dofs; the scalars are ``floats[0:5]``)."""
    n_seg, n_edges, nv, nu = ints[0], ints[1], ints[2], ints[3]
    m = n_seg + 1
    a = 4 + 2 * n_seg
    segment_sites = ints[4:a].reshape((n_seg, 2))
    roots, bodies = ints[a : a + m], ints[a + m : a + 2 * m]
    dofs = ints[a + 2 * m : a + 2 * m + m * nv].reshape((m, nv)) != 0
    u_dot_max = floats[5 : 5 + nu]
    outline = floats[5 + nu : 5 + nu + 4 * n_edges].reshape((n_edges, 2, 2))
    return segment_sites, roots, bodies, dofs, u_dot_max, outline


_NO_FLOOR = np.zeros((0, 0))
_NO_FLOOR.setflags(write=False)
_NO_EE_FLOOR = np.zeros(0)
_NO_EE_FLOOR.setflags(write=False)
_NO_RADIUS = _NO_EE_FLOOR  # points
#: No end effector for :func:`tick_pairs`: its point, Jacobian and floor, and its pairs.
_NO_EE = (np.zeros(0), np.zeros((6, 0)), None)
_NO_EE_PAIRS = (np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))  # empty: never written
_NO_EE_VECTORS = np.zeros((2, 0, 3))  # likewise


def ee_pairs(
    p_ee: np.ndarray,
    jac_ee: np.ndarray,
    u_prev: np.ndarray,
    obstacles: np.ndarray,
    velocities: np.ndarray,
    params: Params,
    r_min_floor: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every obstacle against the end effector: (n,) distances [m], (n, 3) unit normals from
    the obstacle to the end effector (+z where they coincide) and (n, 3) radii r_min, r_m, r
    [m], r_min from the speed at which the obstacle closes in on the end effector under
    ``u_prev`` (``jac_ee`` (6, nu) its Jacobian in u), no lower than ``r_min_floor`` (n,)."""
    floor = _NO_EE_FLOOR if r_min_floor is None else r_min_floor
    n = len(obstacles)
    distance, normal, radii = np.empty(n), np.empty((n, 3)), np.empty((n, 3))
    _ee_pairs(
        p_ee,
        jac_ee,
        u_prev,
        obstacles,
        velocities,
        params.r_inf,
        params.r_sup,
        params.v_inf,
        params.v_sup,
        floor,
        0.0,
        distance,
        normal,
        radii,
    )
    return distance, normal, radii


@kernel(
    numba.void(
        array_in(3),
        array_in(2),
        array_in(2),
        array_in(2),
        array_in(2),
        array_in(1, numba.int64),
        array_in(2, numba.boolean),
        array_in(2),
        array_in(1),
        array_in(2),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64[:, :, ::1],
        numba.float64[:, :, ::1],
        numba.float64[:, :, ::1],
        numba.float64[:, ::1],
        numba.float64[:, ::1],
        numba.float64[:, ::1],
    ),
)
def _pair_rows(
    point: np.ndarray,
    obstacles: np.ndarray,
    base_normal: np.ndarray,
    cdof: np.ndarray,
    com: np.ndarray,
    roots: np.ndarray,
    dofs: np.ndarray,
    S: np.ndarray,
    u_prev: np.ndarray,
    velocities: np.ndarray,
    u_dot_max: np.ndarray,
    r_inf: float,
    r_sup: float,
    v_inf: float,
    v_sup: float,
    rows: np.ndarray,
    rows_q: np.ndarray,
    normal: np.ndarray,
    r_min: np.ndarray,
    closing: np.ndarray,
    decel: np.ndarray,
) -> None:  # pragma: no cover
    """Per pair, written in place: the rows n̂ᵀJ_P S and n̂ᵀJ_P in q̇ into ``rows`` (n, m, nu)
    and ``rows_q`` (n, m, nv), the normal into ``normal`` (n, m, 3), r_min, the closing speed
    and the deceleration into ``r_min``, ``closing`` and ``decel`` (n, m).

    The last part is the base (its normal given); the others' normals point from the obstacle
    to P (+z where they coincide). J_P as MuJoCo's ``mj_jac`` builds it: column d of a dof
    that moves part j (``dofs[j, d]``) is ``cdof_lin,d + cdof_rot,d × (P − c_j)``, c_j the
    centre of mass of the part's kinematic tree (``com[roots[j]]``, MuJoCo's ``subtree_com`` of
    its root body), from MuJoCo's ``cdof``.
    """
    n, m = point.shape[0], point.shape[1]
    nv, nu = S.shape[0], S.shape[1]
    per_dof = np.empty(nv)
    # S's non-zero entries per column: a product with a zero entry adds an exact zero, which
    # leaves every sum as it is (the same rows to the bit, a ninth of the products).
    count = np.zeros(nu, np.int64)
    where = np.empty((nu, nv), np.int64)
    for k in range(nu):
        for d in range(nv):
            if S[d, k] != 0.0:
                where[k, count[k]] = d
                count[k] += 1
    for o in range(n):
        for j in range(m):
            if j == m - 1:
                nx, ny, nz = base_normal[o, 0], base_normal[o, 1], base_normal[o, 2]
            else:
                gx = point[o, j, 0] - obstacles[o, 0]
                gy = point[o, j, 1] - obstacles[o, 1]
                gz = point[o, j, 2] - obstacles[o, 2]
                g = np.sqrt(gx * gx + gy * gy + gz * gz)
                if g > 1e-12:
                    nx, ny, nz = gx / g, gy / g, gz / g
                else:
                    nx, ny, nz = 0.0, 0.0, 1.0
            root = roots[j]
            lx = point[o, j, 0] - com[root, 0]
            ly = point[o, j, 1] - com[root, 1]
            lz = point[o, j, 2] - com[root, 2]
            normal[o, j, 0], normal[o, j, 1], normal[o, j, 2] = nx, ny, nz
            cx = ly * nz - lz * ny  # (P − c_j) × n̂
            cy = lz * nx - lx * nz
            cz = lx * ny - ly * nx
            for d in range(nv):  # n̂ᵀJ_P, per dof
                if dofs[j, d]:
                    per_dof[d] = (
                        nx * cdof[d, 3] + ny * cdof[d, 4] + nz * cdof[d, 5]
                        + cx * cdof[d, 0] + cy * cdof[d, 1] + cz * cdof[d, 2]
                    )  # fmt: skip
                else:
                    per_dof[d] = 0.0
                rows_q[o, j, d] = per_dof[d]
            rate, dec = 0.0, 0.0
            for k in range(nu):
                row = 0.0
                for i in range(count[k]):
                    d = where[k, i]
                    row += per_dof[d] * S[d, k]
                rows[o, j, k] = row
                rate += row * u_prev[k]
                dec += abs(row) * u_dot_max[k]
            feed = nx * velocities[o, 0] + ny * velocities[o, 1] + nz * velocities[o, 2]
            speed = max(feed - rate, 0.0)  # closing speed: the part moving towards the obstacle
            ratio = min(max((speed - v_inf) / (v_sup - v_inf), 0.0), 1.0)
            r_min[o, j] = r_inf + ratio * (r_sup - r_inf)
            closing[o, j] = feed - rate
            decel[o, j] = dec


@kernel(
    numba.void(
        array_in(1),
        array_in(2),
        array_in(1),
        array_in(2),
        array_in(2),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        array_in(1),
        numba.float64,
        numba.float64[::1],
        numba.float64[:, ::1],
        numba.float64[:, ::1],
    ),
)
def _ee_pairs(
    p_ee: np.ndarray,
    jac_ee: np.ndarray,
    u_prev: np.ndarray,
    obstacles: np.ndarray,
    velocities: np.ndarray,
    r_inf: float,
    r_sup: float,
    v_inf: float,
    v_sup: float,
    floor: np.ndarray,
    fall: float,
    distance: np.ndarray,
    normal: np.ndarray,
    radii: np.ndarray,
) -> None:  # pragma: no cover (compiled)
    """:func:`ee_pairs`, r_min no lower than ``floor`` less ``fall`` [m], written into
    ``distance`` (n,), ``normal`` and ``radii`` (n, 3) (a kernel's returned array costs more
    than one made before the call)."""
    n, nu = obstacles.shape[0], u_prev.shape[0]
    velocity = np.zeros(3)  # the end effector's under u_prev
    for i in range(3):
        for k in range(nu):
            velocity[i] += jac_ee[i, k] * u_prev[k]
    for o in range(n):
        gx, gy, gz = p_ee[0] - obstacles[o, 0], p_ee[1] - obstacles[o, 1], p_ee[2] - obstacles[o, 2]
        d = np.sqrt(gx * gx + gy * gy + gz * gz)
        distance[o] = d
        if d > 1e-12:
            normal[o, 0], normal[o, 1], normal[o, 2] = gx / d, gy / d, gz / d
        else:
            normal[o, 0], normal[o, 1], normal[o, 2] = 0.0, 0.0, 1.0
        closing = 0.0
        for i in range(3):
            closing += normal[o, i] * (velocities[o, i] - velocity[i])
        ratio = min(max((max(closing, 0.0) - v_inf) / (v_sup - v_inf), 0.0), 1.0)
        r_min = r_inf + ratio * (r_sup - r_inf)
        if floor.shape[0] == n:
            r_min = max(r_min, floor[o] - fall)
        r = r_min * (4.0 / 3.0)
        radii[o, 0], radii[o, 1], radii[o, 2] = r_min, 0.5 * (r_min + r), r


@kernel(numba.boolean[::1](array_in(2), array_in(1), numba.float64, numba.boolean))
def _footprint_sees(
    obstacles: np.ndarray, radius: np.ndarray, height: float, zone1: bool
) -> np.ndarray:  # pragma: no cover (compiled)
    """:func:`~mmqp.control.situation.footprint_sees` of (n, 3) centres, their (n,) radii
    (empty: points), compiled (also called from :func:`_obstacle_distances`)."""
    n = obstacles.shape[0]
    sees = np.empty(n, np.bool_)
    for o in range(n):
        bottom = obstacles[o, 2] if radius.size == 0 else obstacles[o, 2] - radius[o]
        sees[o] = zone1 or bottom < height
    return sees


#: numba's types of :func:`_obstacle_distances`' inputs: obstacles, radius, sites, segment
#: sites, outline, q, height, zone1.
_TICK_INPUTS = (
    array_in(2),
    array_in(1),
    array_in(2),
    array_in(2, numba.int64),
    array_in(3),
    array_in(1),
    numba.float64,
    numba.boolean,
)


@kernel(
    numba.types.Tuple(
        (
            numba.float64[:, ::1],
            numba.float64[:, :, ::1],
            numba.boolean[::1],
            numba.int64,
            numba.float64,
        )
    )(*_TICK_INPUTS, numba.boolean),
)
def _obstacle_distances(
    obstacles: np.ndarray,
    radius: np.ndarray,
    sites: np.ndarray,
    segment_sites: np.ndarray,
    outline: np.ndarray,
    q: np.ndarray,
    height: float,
    zone1: bool,
    surfaces: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, float]:  # pragma: no cover (compiled)
    """:func:`~mmqp.control.situation.footprint_sees` (``radius`` (n,), or empty: points) and
    :func:`~mmqp.geometry.distances.distances_to_parts` at the base pose ``q[:3]``, to the
    surfaces if ``surfaces``: ``distance`` (n, m), ``closest`` (n, m, 3), ``inside`` (n,),
    ``nearest`` and ``nearest_distance`` (:func:`~mmqp.control.situation.obstacle_distances`'
    arrays; also called from :func:`_critical_distances`)."""
    sees = _footprint_sees(obstacles, radius, height, zone1)
    edges = outline if sees.any() else outline[:0]  # no footprint columns at all
    n, m = obstacles.shape[0], segment_sites.shape[0] + edges.shape[0]
    distance, closest, inside = np.empty((n, m)), np.empty((n, m, 3)), np.empty(n, np.bool_)
    nearest, best = part_distances_into(
        obstacles,
        sites,
        segment_sites,
        edges,
        q[0],
        q[1],
        q[2],
        sees,
        radius if surfaces else radius[:0],
        distance,
        closest,
        inside,
    )
    return distance, closest, inside, nearest, best


#: The critical pair's scalars (:func:`_critical_distances`): d, on_base, body, v_obstacle,
#: d_ee, r_min, r_m, r, a_v, a_e, a_h.
CriticalScalars = tuple[float, bool, int, float, float, float, float, float, float, float, float]
#: numba's type of them.
_CRITICAL = numba.types.Tuple((numba.float64, numba.boolean, numba.int64, *(numba.float64,) * 8))


@numba.njit(cache=True, nogil=True)
def _critical_scalars(
    obstacles: np.ndarray,
    velocities: np.ndarray,
    closest: np.ndarray,
    o: int,
    best: float,
    on_base: bool,
    body: int,
    ee_distance: np.ndarray,
    ee_normal: np.ndarray,
    vectors: np.ndarray,
    r_inf: float,
    r_sup: float,
    v_inf: float,
    v_sup: float,
) -> CriticalScalars:  # pragma: no cover (compiled)
    """:func:`_critical_distances` of its nearest pair found: P_r ``closest`` (3,) of
    obstacle ``o`` at ``best`` [m], on the footprint or not, on ``body``."""
    p_r, d_hat, d_hat_ee = vectors[0], vectors[1], vectors[2]
    p_r[0], p_r[1], p_r[2] = closest[0], closest[1], closest[2]
    gx, gy, gz = p_r[0] - obstacles[o, 0], p_r[1] - obstacles[o, 1], p_r[2] - obstacles[o, 2]
    norm = math.sqrt(gx * gx + gy * gy + gz * gz)
    if norm > 1e-12:
        d_hat[0], d_hat[1], d_hat[2] = gx / norm, gy / norm, gz / norm
    else:
        d_hat[0], d_hat[1], d_hat[2] = 0.0, 0.0, 1.0
    k = 0
    for i in range(1, ee_distance.shape[0]):
        if ee_distance[i] < ee_distance[k]:
            k = i
    d_hat_ee[0], d_hat_ee[1], d_hat_ee[2] = ee_normal[k, 0], ee_normal[k, 1], ee_normal[k, 2]
    vx, vy, vz = velocities[o, 0], velocities[o, 1], velocities[o, 2]
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    d_ee = ee_distance[k]
    r_min, r_m, r = radii_of(speed, r_inf, r_sup, v_inf, v_sup)
    a_v, a_e, a_h = (
        repulsion_gain(best, r_min, r), cosine_step(d_ee, r_m, r),
        homogeneous_gain(best, d_ee, r_m, r),
    )  # fmt: skip
    return best, on_base, body, speed, d_ee, r_min, r_m, r, a_v, a_e, a_h


@kernel(
    _CRITICAL(*_TICK_INPUTS, array_in(1, numba.int64), array_in(2), array_in(1), array_in(2),
      numba.float64[:, ::1], numba.float64, numba.float64, numba.float64, numba.float64),
)  # fmt: skip
def _critical_distances(
    obstacles: np.ndarray,
    radius: np.ndarray,
    sites: np.ndarray,
    segment_sites: np.ndarray,
    outline: np.ndarray,
    q: np.ndarray,
    height: float,
    zone1: bool,
    part_body_ids: np.ndarray,
    velocities: np.ndarray,
    ee_distance: np.ndarray,
    ee_normal: np.ndarray,
    vectors: np.ndarray,
    r_inf: float,
    r_sup: float,
    v_inf: float,
    v_sup: float,
) -> CriticalScalars:  # pragma: no cover (compiled)
    """The critical pair of :func:`_obstacle_distances` to the surfaces (its arrays are not
    returned: a returned array costs more than the pass): P_r (``closest`` of the nearest
    pair), :func:`unit` (P_r − P_o) and the ``ee_normal`` (n, 3) row of the least of
    ``ee_distance`` (n ≥ 1,) (the first on a tie, as ``np.argmin``) written into the rows of
    ``vectors`` (3, 3); returned, ``nearest_distance``, whether P_r is on the footprint, its
    body (``part_body_ids``: the segments', then the base's), the speed |v| of its obstacle
    (``velocities`` (n, 3)), that least ``ee_distance`` (at least one part), then the radii
    r_min, r_m, r of that speed (:func:`~mmqp.geometry.gains.safety_radii` of r_inf … v_sup)
    and the gains a_v, a_e, a_h of the two distances."""
    _, closest, _, nearest, best = _obstacle_distances(
        obstacles, radius, sites, segment_sites, outline, q, height, zone1, True
    )
    n_seg, m = segment_sites.shape[0], closest.shape[1]
    o, j = nearest // m, nearest % m
    on_base = j >= n_seg
    return _critical_scalars(
        obstacles, velocities, closest[o, j], o, best, on_base,
        part_body_ids[n_seg if on_base else j], ee_distance, ee_normal, vectors, r_inf,
        r_sup, v_inf, v_sup,
    )  # fmt: skip


#: numba's types of :func:`_proximity`'s inputs.
_PROXIMITY_INPUTS = (
    array_in(2),
    array_in(2),
    array_in(1),
    array_in(2),
    array_in(2),
    array_in(2),
    array_in(1),
    array_in(2),
    array_in(1),
    array_in(2),
    numba.float64,
    _INTS,
    _FLOATS,
    numba.float64[:, :, ::1],
    numba.float64[:, :, :, ::1],
    numba.float64[:, :, ::1],
    numba.float64[:, :, ::1],
    numba.float64[:, ::1],
    array_in(1),
    array_in(2),
    array_in(1),
    numba.float64[:, :, ::1],
)


@kernel(numba.void(*_PROXIMITY_INPUTS))
def _proximity(
    obstacles: np.ndarray,
    velocities: np.ndarray,
    radius: np.ndarray,
    sites: np.ndarray,
    cdof: np.ndarray,
    com: np.ndarray,
    q: np.ndarray,
    S: np.ndarray,
    u_prev: np.ndarray,
    floor: np.ndarray,
    fall: float,
    ints: np.ndarray,
    floats: np.ndarray,
    fields: np.ndarray,
    vectors: np.ndarray,
    rows: np.ndarray,
    rows_q: np.ndarray,
    worst: np.ndarray,
    p_ee: np.ndarray,
    jac_ee: np.ndarray,
    ee_floor: np.ndarray,
    ee_vectors: np.ndarray,
) -> None:  # pragma: no cover (compiled)
    """The fields of :class:`Proximity` in one call, the robot's and the parameters' share
    read from :class:`PairConstants`' ``ints`` and ``floats``: the segments' and the base's
    distances at the base pose ``q[:3]``, each pair's rows (:func:`_pair_rows`) and its radii,
    r_min no lower than ``floor`` less ``fall`` [m] where ``floor`` has the pairs' shape (the
    end effector's likewise). Written, packed, into five arrays made before the call (an
    array a compiled kernel returns costs more): (6, n, m) ``fields`` distance, r_min, r_m,
    r, closing, deceleration; (2, n, m, 3) ``vectors`` point, normal; ``rows``; ``rows_q``;
    (3, n) ``worst`` worst_distance, worst_r_min (and the end effector's distances). With ``radius`` (n,) (empty: points) the distances are to the
    spheres' surfaces (the part of least margin is the centre's). Given an end effector
    (``p_ee`` (3,), not empty), :func:`_ee_pairs` of ``p_ee``, ``jac_ee`` and ``ee_floor``
    written into ``worst[2]`` (its distances, to the surfaces likewise) and the (2, n, 3)
    ``ee_vectors`` (its normals and radii) too."""
    segment_sites, roots, _, dofs, u_dot_max, outline = _unpacked(ints, floats)
    height, r_inf, r_sup, v_inf, v_sup = floats[0], floats[1], floats[2], floats[3], floats[4]
    n = obstacles.shape[0]
    x, y, theta = q[0], q[1], q[2]
    n_seg = segment_sites.shape[0]
    m = n_seg + 1
    distance, point = fields[0], vectors[0]  # written in place: the segments', then the base's
    segment_distances_into(
        obstacles, sites, segment_sites, radius[:0], distance[:, :n_seg], point[:, :n_seg]
    )
    base_normal = np.empty((n, 3))
    prism_distances_into(
        obstacles, outline, x, y, theta, height, distance[:, n_seg], point[:, n_seg], base_normal
    )
    r_min = fields[1]  # raised to the floor below
    _pair_rows(
        point,
        obstacles,
        base_normal,
        cdof,
        com,
        roots,
        dofs,
        S,
        u_prev,
        velocities,
        u_dot_max,
        r_inf,
        r_sup,
        v_inf,
        v_sup,
        rows,
        rows_q,
        vectors[1],
        r_min,
        fields[4],
        fields[5],
    )
    if floor.shape[0] == n and floor.shape[1] == m:
        for o in range(n):
            for j in range(m):
                r_min[o, j] = max(r_min[o, j], floor[o, j] - fall)
    for o in range(n):
        k = 0
        for j in range(m):
            r = r_min[o, j] * (4.0 / 3.0)
            fields[2, o, j], fields[3, o, j] = 0.5 * (r_min[o, j] + r), r
            # the first of the least margins, as np.argmin
            if j > 0 and distance[o, j] - r_min[o, j] < distance[o, k] - r_min[o, k]:
                k = j
        worst[0, o], worst[1, o] = distance[o, k], r_min[o, k]
    if radius.size:  # a sphere: its row's distances less its radius
        for o in range(n):
            for j in range(m):
                distance[o, j] -= radius[o]
            worst[0, o] -= radius[o]
    if p_ee.shape[0] == 3:
        _ee_pairs(
            p_ee, jac_ee, u_prev, obstacles, velocities, r_inf, r_sup, v_inf, v_sup, ee_floor,
            fall, worst[2], ee_vectors[0], ee_vectors[1],
        )  # fmt: skip
        if radius.size:
            for o in range(n):
                worst[2, o] -= radius[o]


@kernel(_CRITICAL(*_PROXIMITY_INPUTS, numba.boolean, numba.float64[:, ::1]))
def _proximity_critical(
    obstacles: np.ndarray,
    velocities: np.ndarray,
    radius: np.ndarray,
    sites: np.ndarray,
    cdof: np.ndarray,
    com: np.ndarray,
    q: np.ndarray,
    S: np.ndarray,
    u_prev: np.ndarray,
    floor: np.ndarray,
    fall: float,
    ints: np.ndarray,
    floats: np.ndarray,
    fields: np.ndarray,
    vectors: np.ndarray,
    rows: np.ndarray,
    rows_q: np.ndarray,
    worst: np.ndarray,
    p_ee: np.ndarray,
    jac_ee: np.ndarray,
    ee_floor: np.ndarray,
    ee_vectors: np.ndarray,
    zone1: bool,
    found_vectors: np.ndarray,
) -> CriticalScalars:  # pragma: no cover (compiled)
    """:func:`_proximity` (an end effector given), then :func:`_critical_distances` of the end
    effector's pairs it wrote (``zone1``: the tick is in zone 1), in one call (for the modes
    that read the critical pair every tick): its scalars returned, its (3, 3) P_r, d̂, d̂_ee
    written into ``found_vectors``. Only the footprint's columns are computed again: the
    segments' distances and points are those :func:`_proximity` wrote (the same bits)."""
    _proximity(
        obstacles, velocities, radius, sites, cdof, com, q, S, u_prev, floor, fall, ints,
        floats, fields, vectors, rows, rows_q, worst, p_ee, jac_ee, ee_floor, ee_vectors,
    )  # fmt: skip
    segment_sites, _, bodies, _, _, outline = _unpacked(ints, floats)
    height, r_inf, r_sup, v_inf, v_sup = floats[0], floats[1], floats[2], floats[3], floats[4]
    # _obstacle_distances' to the surfaces, its segments' columns those _proximity wrote
    n, n_seg = obstacles.shape[0], segment_sites.shape[0]
    sees = _footprint_sees(obstacles, radius, height, zone1)
    edges = outline if sees.any() else outline[:0]  # no footprint columns at all
    n_edge = edges.shape[0]
    closest = np.empty((n, n_edge, 3))
    nearest, best = edge_distances_into(
        obstacles, edges, q[0], q[1], q[2], sees, radius, fields[0, :, :n_seg],
        np.empty((n, n_edge)), closest, np.empty(n, np.bool_),
    )  # fmt: skip
    o, j = nearest // (n_seg + n_edge), nearest % (n_seg + n_edge)
    on_base = j >= n_seg
    return _critical_scalars(
        obstacles, velocities, closest[o, j - n_seg] if on_base else vectors[0, o, j], o,
        best, on_base, bodies[n_seg if on_base else j], worst[2], ee_vectors[0],
        found_vectors, r_inf, r_sup, v_inf, v_sup,
    )  # fmt: skip
