"""What one control tick sees: references, zone, distances, radii and activation gains (Sections 2–3)."""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np
import numpy.typing as npt

from .._jit import array_in, kernel
from ..errors import as_vector
from ..geometry.distances import PartDistances
from ..geometry.gains import (
    Radii,
    cpython_hypot,
    gain_end_effector,
    gain_homogeneous,
    gain_repulsion,
    safety_radii,
)
from ..geometry.rotations import orientation_error_of
from ..geometry.trajectories import (
    BaseReference,
    EEReference,
    base_reference,
    base_reference_into,
    ee_reference,
    ee_reference_into,
    quintic,
)
from ..params import Params
from ..robot import Robot
from .proximity import (
    CriticalScalars,
    PairConstants,
    Proximity,
    _critical_distances,
    _footprint_sees,
    _obstacle_distances,
    tick_pairs,
)

_FAR = 1e9  # distance reported when there is no obstacle [m]
_UP = np.array([0.0, 0.0, 1.0])  # fallback direction (copied, never handed out)
#: The base reference outside zone 1 (only zone 1 uses it).
_NO_BASE_REFERENCE = BaseReference(np.zeros(3), 0.0, 0.0)


@dataclass(frozen=True)
class Reference:
    """The references of a run: the end-effector line and the zone-1 base path.

    Attributes:
        ee_start: (6,) start pose [x, y, z, α, β, γ] in [m, rad].
        ee_target: (6,) target pose in [m, rad].
        base_start: (3,) base start pose [x, y, θ] in [m, rad].
        base_goal: (3,) base pose that puts the end effector, in its start posture, on the
            target (heading kept).
        duration: T in [s].
    """

    ee_start: np.ndarray
    ee_target: np.ndarray
    base_start: np.ndarray
    base_goal: np.ndarray
    duration: float

    def __post_init__(self) -> None:
        """The poses as finite float64 arrays of their shapes (the tick's compiled kernels
        read them as such): lists and integer arrays are converted, anything else refused.

        Raises:
            InvalidInputError: a pose of another size, not numeric or not finite.
        """
        for name, size in (("ee_start", 6), ("ee_target", 6), ("base_start", 3), ("base_goal", 3)):
            object.__setattr__(self, name, as_vector(getattr(self, name), size, name))

    def ee(self, t: float) -> EEReference:
        """End-effector reference at t [s]."""
        return ee_reference(self.ee_start, self.ee_target, t, self.duration)

    def base(self, t: float, k_path: float) -> BaseReference:
        """Base reference at t [s] on the path of Eqs. (4)–(5)."""
        return base_reference(self.base_start, self.base_goal, k_path, t, self.duration)


#: The critical pair's fields, documented once (:class:`CriticalPair`, :class:`Situation`).
CRITICAL_DOC = {
    "distance": "d, nearest obstacle distance to the links or the footprint [m].",
    "p_r": "(3,) critical point P_r on the robot.",
    "d_hat": "(3,) unit vector of d_o = P_r − P_o.",
    "on_base": "Whether P_r lies on the footprint (Eq. 6) rather than an arm segment.",
    "body_id": "MuJoCo id of the body P_r moves with.",
    "distance_ee": "d_ee, nearest obstacle distance to the end effector [m].",
    "d_hat_ee": "(3,) unit vector from that obstacle to the end effector.",
    "radii": "r_min, r_m, r of the obstacle nearest the critical point [m].",
    "a_v": "Activation gain a_v of the repulsion (Eq. 12).",
    "a_e": "Activation gain a_e of the end-effector repulsion (Eq. 19).",
    "a_h": "Activation gain a_h of the homogeneous part (Eq. 20).",
    "v_obstacle": "Speed of the obstacle nearest the critical point [m/s].",
}


class CriticalPair(NamedTuple):
    """The closed form's view of one tick (Eqs. 12–20): the critical pair over the links and
    the footprint, the end effector's nearest obstacle, the radii and the activation gains.

    Attributes: see :data:`CRITICAL_DOC` (the same names on :class:`Situation`).
    """

    distance: float
    p_r: np.ndarray
    d_hat: np.ndarray
    on_base: bool
    body_id: int
    distance_ee: float
    d_hat_ee: np.ndarray
    radii: Radii
    a_v: float
    a_e: float
    a_h: float
    v_obstacle: float


@dataclass(slots=True)
class Situation:
    """Everything a solver needs at one tick; all vectors in the world frame, SI units.

    A snapshot that no solver modifies (not frozen: a frozen dataclass of 21 fields costs
    5 µs to build, 5 % of the tick budget; use :meth:`replace` for variants).

    Attributes:
        zone: 1 (base only), 2 (base priority) or 3 (equal weights).
        weights: (nu,) diagonal of W (Eq. 21).
        T_ee: 4×4 end-effector pose.
        xdot_d: (6,) reference twist ẋ_d.
        error: (6,) pose error e of Eq. (18).
        jac_ee: (6, nu) end-effector Jacobian J.
        base_ref: Base reference of Eqs. (4)–(5) in zone 1 (the only zone that uses it); zeros
            in zones 2 and 3.
        obstacles: (n, 3) the tick's obstacle centres in [m].
        velocities: (n, 3) their velocities in [m/s].
        v_rep: The repulsive speed v_rep in [m/s].
        obstacle_distance: (n,) each obstacle's distance in [m] to the robot part where its
            margin is least (the arm segments and the base as a 3-D body; negative inside the
            base): the truth every solver's run is judged by.
        obstacle_r_min: (n,) that pair's own stop distance r_min in [m].
        proximity: Every (part, obstacle) pair (:func:`~mmqp.control.proximity.proximity`),
            None without obstacles.
        blend_base: Zone 1's share in [0, 1] (1 well inside zone 1, 0 well outside), a smooth
            step over ±``zone_blend`` around ``zone1_distance`` (the qp mode's blend).
        blend_priority: Zone 2's share against zone 3, likewise around ``zone2_distance``.
        u_prev: (nu,) the previous command.
        a_prev: (nu,) the acceleration that led to it, in [m/s², rad/s² …].
        ee_distance: (n,) each obstacle's distance to the end effector in [m].
        ee_normal: (n, 3) unit vectors from each obstacle to the end effector.
        ee_radii: (n, 3) each obstacle's r_min, r_m, r for the end effector in [m] (from the
            speed at which it closes in on the end effector under the previous command).
        obstacle_radius: (n,) each obstacle's radius in [m] (every distance above is to its
            surface), or None: points.
        critical_inputs: ``(robot, params, q, p_ee)`` the closed form's critical pair is
            computed from.

    The closed form's critical pair (:class:`CriticalPair`: ``distance``, ``p_r``, ``d_hat``,
    ``on_base``, ``body_id``, ``distance_ee``, ``d_hat_ee``, ``radii``, ``a_v``, ``a_e``,
    ``a_h``, ``v_obstacle``) and ``jac_pr`` are properties computed on first access, and
    ``distances`` on each: the ``qp`` mode does not use them (a tick's kinematics are computed
    again if the robot has moved since).
    """

    zone: int
    weights: np.ndarray
    T_ee: np.ndarray
    xdot_d: np.ndarray
    error: np.ndarray
    jac_ee: np.ndarray
    base_ref: BaseReference
    obstacles: np.ndarray
    velocities: np.ndarray
    v_rep: float
    obstacle_distance: np.ndarray
    obstacle_r_min: np.ndarray
    proximity: Proximity | None
    blend_base: float
    blend_priority: float
    u_prev: np.ndarray
    a_prev: np.ndarray
    ee_distance: np.ndarray
    ee_normal: np.ndarray
    ee_radii: np.ndarray
    obstacle_radius: np.ndarray | None = None
    #: What the critical pair is computed from: (robot, params, q, p_ee), q and p_ee copies.
    critical_inputs: tuple[Robot, Params, np.ndarray, np.ndarray] | None = field(
        default=None, repr=False
    )
    _critical: CriticalPair | None = field(default=None, init=False, repr=False)
    _jac_pr: np.ndarray | None = field(default=None, init=False, repr=False)

    def replace(self, **changes: object) -> Situation:
        """A variant of this situation with ``changes``: any field, any of the critical pair's
        names (:class:`CriticalPair`, set inside it) and ``jac_pr``.

        Raises:
            TypeError: a name that is neither a field nor the critical pair's.
        """
        critical = {k: changes.pop(k) for k in list(changes) if k in CriticalPair._fields}
        jac_pr = changes.pop("jac_pr", None)
        new = dataclasses.replace(self, **changes)  # type: ignore[arg-type]
        if critical:
            new._critical = new.critical._replace(**critical)  # type: ignore[arg-type]
        if jac_pr is not None:
            new._jac_pr = np.asarray(jac_pr, dtype=float)
        return new

    @property
    def critical(self) -> CriticalPair:
        """The closed form's critical pair and gains (:func:`critical_pair`), computed on first
        access: the ``qp`` mode does not use it."""
        if self._critical is None:
            robot, params, q, p_ee = self._inputs()
            self._critical = critical_pair(robot, params, q, p_ee, self)
        return self._critical

    def _inputs(self) -> tuple[Robot, Params, np.ndarray, np.ndarray]:
        """``critical_inputs``, refused when this Situation was built without them."""
        if self.critical_inputs is None:
            raise ValueError("this Situation was built without its critical-pair inputs")
        return self.critical_inputs

    distance = property(lambda self: self.critical.distance, doc=CRITICAL_DOC["distance"])
    p_r = property(lambda self: self.critical.p_r, doc=CRITICAL_DOC["p_r"])
    d_hat = property(lambda self: self.critical.d_hat, doc=CRITICAL_DOC["d_hat"])
    on_base = property(lambda self: self.critical.on_base, doc=CRITICAL_DOC["on_base"])
    body_id = property(lambda self: self.critical.body_id, doc=CRITICAL_DOC["body_id"])
    distance_ee = property(lambda self: self.critical.distance_ee, doc=CRITICAL_DOC["distance_ee"])
    d_hat_ee = property(lambda self: self.critical.d_hat_ee, doc=CRITICAL_DOC["d_hat_ee"])
    radii = property(lambda self: self.critical.radii, doc=CRITICAL_DOC["radii"])
    a_v = property(lambda self: self.critical.a_v, doc=CRITICAL_DOC["a_v"])
    a_e = property(lambda self: self.critical.a_e, doc=CRITICAL_DOC["a_e"])
    a_h = property(lambda self: self.critical.a_h, doc=CRITICAL_DOC["a_h"])
    v_obstacle = property(lambda self: self.critical.v_obstacle, doc=CRITICAL_DOC["v_obstacle"])

    @property
    def distances(self) -> PartDistances | None:
        """Every obstacle's distances to the segments and footprint, to the surfaces as the
        critical pair's (None without obstacles), computed on each access: nothing in a tick
        reads them."""
        if not len(self.obstacles):
            return None
        robot, params, q, _ = self._inputs()
        return _distances(robot, q, self.obstacles, self.zone, params, self.obstacle_radius, True)

    @property
    def jac_pr(self) -> np.ndarray:
        """(3, nu) Jacobian J_0p of P_r (computed on first access, at the tick's q)."""
        if self._jac_pr is None:
            critical = self.critical
            robot, _, q, _ = self.critical_inputs  # type: ignore[misc]
            self._jac_pr = (
                robot.jacobian_u(q, critical.body_id, critical.p_r)
                if len(self.obstacles)
                else np.zeros((3, robot.nu))
            )
        return self._jac_pr

    @property
    def obstacle_margin(self) -> np.ndarray:
        """(n,) each obstacle's distance minus its own r_min in [m] (negative: inside r_min)."""
        return self.obstacle_distance - self.obstacle_r_min

    @property
    def ee_repulsion(self) -> np.ndarray:
        """(3,) the end-effector repulsion a_e·v_rep·d̂_ee of Eq. (19) in [m/s]."""
        critical = self.critical
        return (critical.a_e * self.v_rep) * critical.d_hat_ee

    @property
    def repulsion(self) -> np.ndarray:
        """(3,) the critical point's repulsive velocity ẋ₀ = a_v·v_rep·d̂₀ (Eq. 13) in [m/s]."""
        critical = self.critical
        return (critical.a_v * self.v_rep) * critical.d_hat


def zone_of(planar_distance: float, params: Params) -> int:
    """Section 3.3: zone 1 if d_t > zone1_distance, 2 if > zone2_distance, else 3."""
    return _zone_at(planar_distance, params.zones, params.zone1_distance, params.zone2_distance)


@kernel(numba.int64(numba.float64, numba.boolean, numba.float64, numba.float64))
def _zone_at(
    planar_distance: float, zones: bool, zone1_distance: float, zone2_distance: float
) -> int:  # pragma: no cover (compiled)
    """:func:`zone_of` of the parameters' ``zones``, ``zone1_distance`` and ``zone2_distance``
    [m] (compiled: also called from the tick's kernel)."""
    if not zones:
        return 3
    if planar_distance > zone1_distance:
        return 1
    if planar_distance > zone2_distance:
        return 2
    return 3


def smooth_step(x: float) -> float:
    """3x² − 2x³ on [0, 1], 0 below, 1 above: continuous with its slope."""
    if x <= 0.0:  # (comparisons, not min/max: the same values, two calls fewer)
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


#: :func:`smooth_step` compiled from its source (for the tick's kernel; the same bits).
_smooth_step = kernel(numba.float64(numba.float64))(smooth_step)


def zone_blend(planar_distance: float, params: Params) -> tuple[float, float]:
    """The qp mode's zone shares (zone 1's, zone 2's against zone 3's) at d_t [m]: smooth steps
    over ±``zone_blend`` around each boundary; (0, 0) without zones."""
    return _blend_at(
        planar_distance, params.zones, params.zone1_distance, params.zone2_distance,
        params.zone_blend,
    )  # fmt: skip


@kernel(
    numba.types.UniTuple(numba.float64, 2)(
        numba.float64, numba.boolean, numba.float64, numba.float64, numba.float64
    )
)
def _blend_at(
    planar_distance: float, zones: bool, zone1_distance: float, zone2_distance: float, b: float
) -> tuple[float, float]:  # pragma: no cover (compiled)
    """:func:`zone_blend` of the parameters' ``zones``, ``zone1_distance``,
    ``zone2_distance`` and ``zone_blend`` b [m] (compiled: also called from the tick's
    kernel)."""
    if not zones:
        return 0.0, 0.0
    base = _smooth_step((planar_distance - zone1_distance + b) / (2.0 * b))
    priority = _smooth_step((planar_distance - zone2_distance + b) / (2.0 * b))
    return base, priority


def zone_weights(zone: int, n_arm: int, params: Params) -> np.ndarray:
    """Eq. (21): diag(w_mp·I₂, w_a·I_n) for the zone (zone 2 gives the base priority).

    The array is cached and read-only (it is built once per weight pair, not every tick).
    """
    w_mp, w_a = (params.zone2_w_mp, params.zone2_w_a) if zone == 2 else (params.w_mp, params.w_a)
    return _weights(float(w_mp), float(w_a), n_arm)


@functools.lru_cache(maxsize=64)
def _weights(w_mp: float, w_a: float, n_arm: int) -> np.ndarray:
    weights = np.array([w_mp, w_mp] + [w_a] * n_arm)
    weights.setflags(write=False)
    return weights


def footprint_sees(
    obstacles: np.ndarray, height: float, zone: int, radius: npt.ArrayLike | None = None
) -> np.ndarray:
    """(n,) whether the footprint sees each obstacle: its lowest point (a sphere's centre less
    its ``radius`` [m], one or one per obstacle) lower than h, or all of them in zone 1."""
    obstacles = np.asarray(obstacles, dtype=float)
    radii = (
        _NO_RADIUS
        if radius is None
        else np.broadcast_to(np.asarray(radius, dtype=float), (len(obstacles),))
    )
    return _footprint_sees(obstacles, radii, float(height), zone == 1)


_NO_RADIUS = np.zeros(0)  # points
_NO_RADIUS.setflags(write=False)


def obstacle_distances(
    robot: Robot,
    q: np.ndarray,
    obstacles: np.ndarray,
    zone: int,
    params: Params,
    radius: np.ndarray | None = None,
) -> PartDistances:
    """The distances of one tick, computed once for the critical pair and the dampers (to the
    obstacles' centres; :func:`~mmqp.geometry.spheres.with_radius` takes the radii off): the
    footprint's columns for the obstacles it sees (:func:`footprint_sees`), none if it sees
    none (one compiled call)."""
    return _distances(robot, q, obstacles, zone, params, radius, False)


def _distances(
    robot: Robot,
    q: np.ndarray,
    obstacles: np.ndarray,
    zone: int,
    params: Params,
    radius: np.ndarray | None,
    surfaces: bool,
) -> PartDistances:
    """:func:`obstacle_distances`, to the spheres' surfaces if ``surfaces``
    (:func:`~mmqp.geometry.spheres.with_radius` of them: the critical pair's)."""
    distance, closest, inside, nearest, nearest_distance = _obstacle_distances(
        obstacles, _NO_RADIUS if radius is None else radius, *_robot_inputs(robot, q, params),
        zone == 1, surfaces,
    )  # fmt: skip
    n_seg = len(robot.segment_sites)
    return PartDistances(distance, closest, inside, n_seg, nearest, nearest_distance)


def _robot_inputs(
    robot: Robot, q: np.ndarray, params: Params
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """The robot's inputs of the distance kernels at ``q``: the sites' positions, the segments'
    site pairs, the safety polygon's edges, q and the deck's height [m]."""
    return (
        robot.site_positions_view(q),
        robot.segment_sites,
        robot.outline_edges(params.pointed, params.alpha_mp),
        q,
        robot.base.height,
    )


def nearest_obstacle(
    robot: Robot,
    q: np.ndarray,
    obstacles: np.ndarray,
    zone: int,
    params: Params,
    distances: PartDistances | None = None,
) -> tuple[float, np.ndarray, np.ndarray, bool, int, int]:
    """Eqs. (14)–(16) and the footprint distance: the critical pair over links and footprint.

    Args:
        distances: The tick's :func:`obstacle_distances`, computed here if omitted.

    Returns:
        ``(d, P_r, P_o, on_base, obstacle_index, segment_body_id)``; on the footprint P_r is
        taken at the obstacle's height and ``segment_body_id`` is the base body.
    """
    dists = distances or obstacle_distances(robot, q, obstacles, zone, params)
    index, part = divmod(dists.nearest, dists.distance.shape[1])
    on_base = part >= dists.n_segments
    body_id = robot.base_body_id if on_base else int(robot.segment_body_ids[part])
    p_r = dists.closest[index, part]
    return dists.nearest_distance, p_r, obstacles[index], on_base, index, body_id


def unit(vector: np.ndarray) -> np.ndarray:
    """``vector`` normalised, or +z for a (near) zero vector."""
    norm = math.sqrt(float(vector @ vector))
    return vector / norm if norm > 1e-12 else _UP.copy()


def observe(
    robot: Robot,
    params: Params,
    reference: Reference,
    q: np.ndarray,
    t: float,
    obstacles: np.ndarray,
    velocities: np.ndarray,
    u_prev: np.ndarray | None = None,
    r_min_floor: tuple[np.ndarray, np.ndarray] | None = None,
    a_prev: np.ndarray | None = None,
    radius: np.ndarray | None = None,
    critical: bool = False,
    constants: PairConstants | None = None,
    r_min_fall: float = 0.0,
) -> Situation:
    """Build the tick's :class:`Situation` from the state, the time and the obstacles.

    Args:
        robot: The robot.
        params: Controller parameters.
        reference: The run's references.
        q: (nq,) configuration.
        t: Time in [s].
        obstacles: (n, 3) obstacle centres in [m].
        velocities: (n, 3) obstacle velocities in [m/s].
        u_prev: (nu,) the previous command (zero if omitted).
        r_min_floor: The least r_min of every pair (n, m) and of every obstacle against the
            end effector (n,) in [m] (:func:`~mmqp.control.proximity.released` of the last
            tick's); none if omitted.
        a_prev: (nu,) the acceleration that led to u_prev (zero if omitted).
        radius: (n,) the obstacles' radii in [m] (spheres: distances to their surfaces);
            points if omitted.
        critical: Compute the closed form's critical pair now, in the pairs' compiled call
            (the same pair as on first access, for the modes that read it every tick).
        constants: :func:`~mmqp.control.proximity.pair_constants` of ``robot`` and
            ``params``, if the caller keeps them (made here if omitted).
        r_min_fall: How far [m] both ``r_min_floor`` fall before they bound r_min (the last
            tick's r_min given as they are, with
            :func:`~mmqp.control.proximity.release_fall` of the time since: subtracted in the
            pairs' compiled call, as :func:`~mmqp.control.proximity.released` would).
    """
    u_prev = np.zeros(robot.nu) if u_prev is None else u_prev
    views = robot.kinematics_views(q)
    sites, frames, _, _ = views
    T_ee, error, xdot_d, base_pose = np.empty((4, 4)), np.empty(6), np.empty(6), np.empty(3)
    zone, blend_base, blend_priority, on_path, v_r, omega_r = _tick_references(
        sites,
        frames,
        robot.ee_site_id,
        reference.ee_start,
        reference.ee_target,
        t,
        reference.duration,
        reference.base_start,
        reference.base_goal,
        params.k_path,
        params.zones,
        params.zone1_distance,
        params.zone2_distance,
        params.zone_blend,
        T_ee,
        error,
        xdot_d,
        base_pose,
    )
    p_ee = T_ee[:3, 3]
    S = robot.map_at(float(q[2]))
    jac_ee = robot.ee_jacobian_at(S)  # at q: its kinematics_views above
    if len(obstacles):
        floor, ee_floor = (None, None) if r_min_floor is None else r_min_floor
        # proximity and ee_pairs (to the surfaces with radius) in one compiled call
        pairs, ee_distance, ee_normal, ee_radii, found = tick_pairs(
            robot,
            q,
            S,
            u_prev,
            obstacles,
            velocities,
            params,
            floor,
            radius,
            (p_ee, jac_ee, ee_floor),
            views,
            zone if critical else None,
            constants,
            r_min_fall,
        )
        per_obstacle, r_mins = pairs.worst_distance, pairs.worst_r_min
    else:
        per_obstacle, r_mins, pairs, found = np.zeros(0), np.zeros(0), None, None
        ee_distance, ee_normal, ee_radii = np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
    base_ref = BaseReference(base_pose, v_r, omega_r) if on_path else _NO_BASE_REFERENCE
    # In the fields' order, not by keyword: 1 µs a tick cheaper.
    sit = Situation(
        zone,  # zone
        zone_weights(zone, robot.n_arm, params),  # weights
        T_ee,  # T_ee
        xdot_d,  # xdot_d
        error,  # error
        jac_ee,  # jac_ee
        base_ref,  # base_ref
        obstacles,  # obstacles
        velocities,  # velocities
        params.v_rep,  # v_rep
        per_obstacle,  # obstacle_distance
        r_mins,  # obstacle_r_min
        pairs,  # proximity
        blend_base,  # blend_base
        blend_priority,  # blend_priority
        u_prev,  # u_prev
        np.zeros(robot.nu) if a_prev is None else a_prev,  # a_prev
        ee_distance,  # ee_distance
        ee_normal,  # ee_normal
        ee_radii,  # ee_radii
        radius,  # obstacle_radius
        (robot, params, q.copy(), p_ee.copy()),  # critical_inputs
    )
    if found is not None:
        sit._critical = _critical_of(*found)
    return sit


@kernel(
    numba.types.Tuple(
        (numba.int64, numba.float64, numba.float64, numba.boolean, numba.float64, numba.float64)
    )(
        array_in(2),
        array_in(2),
        numba.int64,
        array_in(1),
        array_in(1),
        numba.float64,
        numba.float64,
        array_in(1),
        array_in(1),
        numba.float64,
        numba.boolean,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64[:, ::1],
        numba.float64[::1],
        numba.float64[::1],
        numba.float64[::1],
    )
)
def _tick_references(
    sites: np.ndarray,
    frames: np.ndarray,
    ee: int,
    x_start: np.ndarray,
    x_goal: np.ndarray,
    t: float,
    duration: float,
    base_start: np.ndarray,
    base_goal: np.ndarray,
    k_path: float,
    zones: bool,
    zone1_distance: float,
    zone2_distance: float,
    zone_blend: float,
    T_ee: np.ndarray,
    error: np.ndarray,
    xdot_d: np.ndarray,
    base_pose: np.ndarray,
) -> tuple[int, float, float, bool, float, float]:  # pragma: no cover (compiled)
    """The references' share of a tick at t [s] of a :class:`Reference` (its poses and
    ``duration`` [s]), with the parameters' zones (``zones``, the distances [m] and
    ``k_path`` [m]), in one call. Written in place: the end effector's pose ``T_ee`` (4, 4)
    (row ``ee`` of MuJoCo's ``site_xpos`` and ``site_xmat``), the reference twist ``xdot_d``
    (6,) (:func:`~mmqp.geometry.trajectories.ee_reference`), the pose error ``error`` (6,) of
    Eq. (18) in [m, rad] and, in zone 1 or its blend, the base reference's pose ``base_pose``
    (3,). Returned: the zone (:func:`zone_of`) and the blend's shares (:func:`zone_blend`) of
    the planar distance from the end effector to the target, whether the base reference was
    written, and its v_r [m/s] and ω_r [rad/s]
    (:func:`~mmqp.geometry.trajectories.base_reference_at`; 0 if not written)."""
    s, s_dot = quintic(t, duration)
    position, rotation = np.empty(3), np.empty((3, 3))
    ee_reference_into(x_start, x_goal, s, s_dot, position, rotation, xdot_d)
    for i in range(3):
        for j in range(3):
            T_ee[i, j] = frames[ee, 3 * i + j]
        T_ee[i, 3] = sites[ee, i]
        T_ee[3, i] = 0.0
        error[i] = position[i] - sites[ee, i]
    T_ee[3, 3] = 1.0
    error[3], error[4], error[5] = orientation_error_of(T_ee[:3, :3], rotation)
    planar = cpython_hypot(x_goal[0] - sites[ee, 0], x_goal[1] - sites[ee, 1])  # d_t [m]
    zone = _zone_at(planar, zones, zone1_distance, zone2_distance)
    blend_base, blend_priority = _blend_at(
        planar, zones, zone1_distance, zone2_distance, zone_blend
    )
    if zone == 1 or blend_base > 0.0:  # only zone 1 uses the base reference
        v_r, omega_r = base_reference_into(base_start, base_goal, k_path, s, s_dot, base_pose)
        return zone, blend_base, blend_priority, True, v_r, omega_r
    return zone, blend_base, blend_priority, False, 0.0, 0.0


def critical_pair(
    robot: Robot, params: Params, q: np.ndarray, p_ee: np.ndarray, sit: Situation
) -> CriticalPair:
    """The closed form's :class:`CriticalPair` of a tick at ``q`` (end effector at ``p_ee``)
    with ``sit``'s zone, obstacles, their velocities and radii, and the end effector's pairs
    (``ee_distance``, ``ee_normal``: its nearest obstacle)."""
    obstacles, radius = sit.obstacles, sit.obstacle_radius
    if not len(obstacles):
        radii = safety_radii(0.0, params.r_inf, params.r_sup, params.v_inf, params.v_sup)
        return CriticalPair(
            _FAR, p_ee.copy(), _UP.copy(), False, 0, _FAR, _UP.copy(), radii,
            gain_repulsion(_FAR, radii), gain_end_effector(_FAR, radii),
            gain_homogeneous(_FAR, _FAR, radii), 0.0,
        )  # fmt: skip
    # obstacle_distances to the surfaces (with_radius of them), nearest_obstacle's pair, its
    # d̂ and speed and the end effector's nearest obstacle (from the tick's pairs: the first
    # on a tie, to the centres or, for spheres, to the surfaces), in one compiled call.
    vectors = np.empty((3, 3))  # P_r, d̂, d̂_ee
    found = _critical_distances(
        obstacles, _NO_RADIUS if radius is None else radius, *_robot_inputs(robot, q, params),
        sit.zone == 1, robot.part_body_ids, sit.velocities, sit.ee_distance, sit.ee_normal,
        vectors, params.r_inf, params.r_sup, params.v_inf, params.v_sup,
    )  # fmt: skip
    return _critical_of(found, vectors)


def _critical_of(found: CriticalScalars, vectors: np.ndarray) -> CriticalPair:
    """The :class:`CriticalPair` of :func:`~mmqp.control.proximity._critical_distances`'
    scalars ``found`` (its radii and gains included) and its (3, 3) ``vectors`` P_r, d̂,
    d̂_ee."""
    d, on_base, body_id, v_obs, d_ee, r_min, r_m, r, a_v, a_e, a_h = found
    p_r, d_hat, d_hat_ee = vectors[0], vectors[1], vectors[2]  # (indexed: cheaper than unpacking)
    return CriticalPair(
        d, p_r, d_hat, on_base, body_id, d_ee, d_hat_ee, Radii(r_min, r_m, r), a_v, a_e, a_h,
        v_obs,
    )  # fmt: skip
