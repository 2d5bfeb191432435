r"""Self-collision dampers: ḋ ≥ −min(ξ·(d − r_min)/(r − r_min), √(2a(d − r_min))) between non-adjacent robot parts.

The parts are collision geoms of the robot's own model (the arm's capsules, the chassis box);
their distance d, surface to surface, and witness points come from MuJoCo's
``mj_geomDistance``, the same routine that measures the robot against a scene.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import mink
import mujoco
import numba
import numpy as np

from .._jit import array_in, kernel
from ..errors import unknown_name
from ..params import Params

#: The paper robot's pairs (geom names of ``models/mir100_ur10.xml``): the forearm and the
#: wrist against the chassis and the mount column, the wrist against the upper arm.
UR10_SELF_PAIRS = tuple(
    (part, other)
    for part in ("col_forearm", "col_wrist_1", "col_wrist_2", "col_wrist_3")
    for other in ("chassis_collision", "col_base_to_joint1")
) + tuple((wrist, "col_upper_arm") for wrist in ("col_wrist_1", "col_wrist_2", "col_wrist_3"))


#: Distance [m] up to which a pair's distance is measured. The damper's bound grows beyond r
#: as it does within (the band ξ·(d − r_min)/(r − r_min) and the braking curve, no cut at r:
#: a pair closing in fast meets a bound that tightens continuously, never one that appears at
#: r below its speed); beyond this distance no command within the acceleration limits can
#: reach the braking curve (with the paper robot's limits an arm part closing in at c brakes at
#: ≥ 3.2·c m/s², so the curve allows c beyond a gap of c/6.4: 0.45 m covers c ≤ 2.9 m/s).
CUTOFF = 0.5
#: Distance [m] up to which a pair beyond :data:`CUTOFF` is measured, so that it can be left
#: unmeasured while its geoms cannot have moved within CUTOFF of each other.
FAR = 1.5
#: Least deceleration [m/s²] the braking term plans with, whatever the pair's reach.
LEAST_DECELERATION = 0.1
#: Closing speed [m/s] by which a command must stay short of a pair's bound for the pair to
#: get no row (a bound met to within it counts as reachable).
REACH_TOLERANCE = 1e-9
#: Added to each bound of a row's entry in u [m/s per unit of u]: a dof that moves both geoms
#: of a pair has a lever of 0, its entry of the row 0 only up to rounding.
ROW_ROUNDING = 1e-9
#: Error [m] of a distance MuJoCo measures (its convex solver's tolerance, with room): a
#: bound from a measured distance is lowered by it.
DISTANCE_TOLERANCE = 1e-5
#: The inactive constraint (an immutable pair of Nones, one for every call).
_INACTIVE = mink.Constraint()


class SelfCollisionLimit(mink.Limit):
    r"""Velocity dampers keeping pairs of the robot's own geoms ``r_min`` apart (surfaces).

    With :math:`\hat n` the unit vector from the witness point :math:`P_2` on the second geom
    to :math:`P_1` on the first and :math:`\dot d = \hat n^T (J_{P_1} - J_{P_2})\,\Delta q/dt`:

    .. math::

        -\hat n^T (J_{P_1} - J_{P_2})\,\Delta q \le dt\,\min\Big(\xi\,\frac{d - r_{min}}{r - r_{min}},
            \sqrt{2 a (d - r_{min})}\Big)

    (only the linear term inside r_min, where it asks the parts apart), one row per pair
    whose bound a command within one tick's acceleration of the previous one
    (:meth:`set_previous`) can reach, measured up to :data:`CUTOFF` (the bound is continuous
    in the distance: no row appears at r with a bound below the pair's closing speed). The braking term plans with ``share`` of the largest deceleration of the
    pair's distance that the acceleration limits allow, :math:`a = share\,\sum_i
    |(\hat n^T (J_{P_1} - J_{P_2}) S)_i|\,\dot u_{max,i}` (at least
    :data:`LEAST_DECELERATION`), with S the map u → q̇ of the mobile base (q = [x, y, θ, arm]).
    The right-hand side is a velocity bound times dt (the dt scaling mink's own
    ``CollisionAvoidanceLimit`` lacks). A pair is measured again only where its last distance
    and the :attr:`levers` leave it possible that it is within CUTOFF or
    (``reachable_only``) that a command gets to its bound (:func:`_near_pairs`).

    Args:
        model: The robot's MuJoCo model.
        u_dot_max: (nu,) acceleration limits ``[v̇, ω̇, q̈ …]`` in [m/s², rad/s² …].
        pairs: Geom name pairs, non-adjacent parts.
        r_min: Least surface distance kept in [m].
        r: Distance within which a pair is damped in [m] (> r_min).
        xi: Damper speed ξ in [m/s].
        share: Share of the deceleration the braking term plans with, in (0, 1].
        reachable_only: Rows only for the pairs whose bound a command within one tick's
            acceleration of the previous one can reach (the qp mode's); False: a row for
            every pair within :data:`CUTOFF` (to inspect them).

    Raises:
        UnknownNameError: a geom name the model does not have.
        mink.exceptions.LimitDefinitionError: radii or speeds out of range.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        u_dot_max: np.ndarray,
        pairs: Sequence[tuple[str, str]] = UR10_SELF_PAIRS,
        r_min: float = 0.05,
        r: float = 0.25,
        xi: float = 0.5,
        share: float = 0.5,
        reachable_only: bool = True,
    ) -> None:
        if not 0.0 < r_min < r or not xi > 0.0 or not 0.0 < share <= 1.0:
            raise mink.exceptions.LimitDefinitionError(
                f"need 0 < r_min < r, xi > 0 and share in (0, 1]; got r_min = {r_min} m, "
                f"r = {r} m, xi = {xi} m/s, share = {share}"
            )
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(model.ngeom)]
        ids = []
        for a, b in pairs:
            for name in (a, b):
                if name not in names:
                    raise unknown_name("geom", name, [n for n in names if n])
            ids.append((names.index(a), names.index(b)))
        self.pairs = tuple(pairs)
        self._ids = ids
        self._bodies = [(int(model.geom_bodyid[a]), int(model.geom_bodyid[b])) for a, b in ids]
        first = np.array([a for a, _ in ids], dtype=np.int64)
        second = np.array([b for _, b in ids], dtype=np.int64)
        #: Each pair's bounding spheres' radii summed [m]: the pair is farther than r where
        #: the centres are farther than r plus that (no distance query then).
        bound = np.where(model.geom_rbound > 0.0, model.geom_rbound, np.inf)  # 0: unbounded
        reach = bound[first] + bound[second]
        self.r_min, self.r, self.xi, self.share = r_min, r, xi, share
        self.reachable_only = reachable_only
        # Per pair: the dofs that move each geom's body, and its tree's root (for MuJoCo's cdof).
        self._dofs = np.zeros((len(ids), 2, model.nv), dtype=bool)
        for k, bodies in enumerate(self._bodies):
            for side, body in enumerate(bodies):
                while body > 0:
                    start = int(model.body_dofadr[body])
                    self._dofs[k, side, start : start + int(model.body_dofnum[body])] = True
                    body = int(model.body_parentid[body])
        # Per pair: its two geoms, then their trees' roots (one kernel argument).
        roots = [(int(model.body_rootid[a]), int(model.body_rootid[b])) for a, b in self._bodies]
        self._geoms = np.array(
            [(a, b, *root) for (a, b), root in zip(ids, roots, strict=True)], dtype=np.int64
        ).reshape(len(ids), 4)
        # A pair's distance changes only with the dofs that move one of its geoms and not the
        # other, at most LEVER·|Δq| per radian (or metre) of them: a pair measured farther than
        # CUTOFF need not be measured again until those dofs have moved enough.
        self._moving = self._dofs[:, 0] ^ self._dofs[:, 1]
        chain = float(np.sum(np.linalg.norm(model.body_pos, axis=1)))
        self._lever = 2.0 * (chain + float(np.max(model.geom_rbound)) + 1.0)  # [m/rad]
        self._skip = model.nq == model.nv  # hinges and slides: q and Δq share their indices
        #: (nv, n_pairs) per-dof bound of each pair's distance change [m/rad, m/m] (:meth:`_levers`).
        self.levers = self._levers(model, ids)
        # Each pair's last distance measured [m] (-inf: none yet) and q there.
        self._seen_d = np.full(len(ids), -np.inf)
        self._seen_q = np.zeros((len(ids), model.nv))
        self.u_dot_max = np.asarray(u_dot_max, dtype=float)
        self._map = np.zeros((model.nv, self.u_dot_max.size))
        self._map[2, 1] = 1.0
        self._map[3:, 2:] = np.eye(model.nv - 3)
        # (n_pairs, nu) bounds of |row·S| per unit of u at any heading (|cos θ|, |sin θ| ≤ 1).
        bound_map = np.abs(self._map)
        bound_map[:2, 0] = 1.0
        levers_u = self.levers.T @ bound_map + ROW_ROUNDING
        # What _near_pairs bounds a pair's distance with, one row per pair (one kernel
        # argument): the reach, whether each dof moves one geom alone (1.0, else 0.0), the
        # levers (nv: each pair's in a row), the bounds of |row·S| (nu).
        self._pair_bounds = np.hstack(
            [reach[:, None], self._moving.astype(float), self.levers.T, levers_u]
        )
        self._points = np.zeros((len(ids), 6))  # each measured pair's witness points [m]
        self._distance = np.zeros(len(ids))  # and its distance [m]
        self._near = np.zeros(len(ids), dtype=np.int64)  # the pairs to measure, then unused
        self._G = np.zeros((len(ids), model.nv))  # the rows, written by the kernel, then copied
        self._h = np.zeros(len(ids))
        self.previous = np.zeros(self.u_dot_max.size)
        self._data: mujoco.MjData | None = None  # the MjData of the views below
        self._views: tuple[np.ndarray, ...] = ()
        self._point_rows: list[np.ndarray] = []  # views of the rows of _points

    def __getstate__(self) -> dict[str, Any]:
        # A copy of a view would be an array of its own: the copy makes its views again.
        state = self.__dict__.copy()
        state.update(_data=None, _views=(), _point_rows=[])
        return state

    def set_previous(self, u_prev: np.ndarray) -> None:
        """The previous command u (nu,) in [m/s, rad/s …]: which pairs' bounds can bind."""
        self.previous = np.asarray(u_prev, dtype=float).reshape(self.u_dot_max.size)

    def _assign_previous(self, u_prev: np.ndarray) -> None:
        """:meth:`set_previous` for the controller's own values, taken without its conversion:
        a (nu,) float64 array the caller does not change afterwards (kept, not copied)."""
        self.previous = u_prev

    def _levers(self, model: mujoco.MjModel, ids: list[tuple[int, int]]) -> np.ndarray:
        """(nv, n_pairs) how far in [m] each pair's surface distance moves, at most, per radian
        (per metre for a slide) of each dof: 0 for a dof that moves both geoms or neither
        (:attr:`_moving`), else the largest distance of the geom it moves from its axis,
        bounded by the joint's anchor, the bodies' offsets down to the geom's body, the geom's
        offset and its bounding radius (1 for a slide). Integrated along any path in q, the
        bound holds between any two configurations."""
        levers = np.zeros((model.nv, len(ids)))
        for k, dof in zip(*np.nonzero(self._moving), strict=True):
            joint = int(model.dof_jntid[dof])
            if model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_SLIDE:
                levers[dof, k] = 1.0
                continue
            side = 0 if self._dofs[k, 0, dof] else 1
            geom, body, top = ids[k][side], self._bodies[k][side], int(model.jnt_bodyid[joint])
            reach = np.linalg.norm(model.jnt_pos[joint]) + np.linalg.norm(model.geom_pos[geom])
            reach += model.geom_rbound[geom]
            while body != top:
                reach += np.linalg.norm(model.body_pos[body])
                body = int(model.body_parentid[body])
            levers[dof, k] = reach
        return levers

    def distances(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """(n_pairs,) each pair's surface distance in [m] at the data's kinematics (r where
        farther than r)."""
        return np.array(
            [mujoco.mj_geomDistance(model, data, a, b, self.r, None) for a, b in self._ids]
        )

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        """G·Δq ≤ h, one row per pair within :data:`CUTOFF` whose bound can be reached
        (``reachable_only``; every such pair otherwise): the pairs to measure and the rows are
        one compiled call each (the rows written into buffers, handed out as copies), the
        distances MuJoCo's; inactive when there is none."""
        model, data = configuration.model, configuration.data
        if data is not self._data:  # MuJoCo builds a new view on every attribute access
            self._data = data
            self._views = (data.geom_xpos, data.qpos, data.subtree_com, data.cdof)
            self._point_rows = list(self._points)
        geom_xpos, qpos, subtree_com, cdof = self._views
        n_near = _near_pairs(
            geom_xpos,
            self._geoms,
            self._pair_bounds,
            qpos,
            self._seen_q,
            self._seen_d,
            self._lever,
            self.previous,
            self.u_dot_max,
            self.r_min,
            self.r,
            self.xi,
            float(dt),
            self._skip,
            self.reachable_only,
            self._near,
        )
        if n_near == 0:
            return _INACTIVE
        near = self._near
        rows, distance, ids = self._point_rows, self._distance, self._ids
        for k in near.tolist()[:n_near]:
            a, b = ids[k]
            distance[k] = mujoco.mj_geomDistance(model, data, a, b, FAR, rows[k])
        theta = qpos.item(2)
        n = _self_rows(
            near,
            n_near,
            self._points,
            distance,
            self._seen_d,
            self._seen_q,
            qpos,
            self._dofs,
            self._geoms,
            subtree_com,
            cdof,
            self._map,
            math.cos(theta),
            math.sin(theta),
            self.u_dot_max,
            self.previous,
            self.r_min,
            self.r,
            self.xi,
            self.share,
            float(dt),
            self.reachable_only,
            self._G,
            self._h,
        )
        if n == 0:
            return _INACTIVE
        # The rows in arrays of their own (a caller may keep them past the next call).
        return mink.Constraint(self._G[:n].copy(), self._h[:n].copy())


def self_collision_limits(
    model: mujoco.MjModel, params: Params, n_arm: int, xi: float
) -> tuple[SelfCollisionLimit, ...]:
    """The qp mode's self-collision limit (``params.self_collision``, on by default) for a
    model that has the paper robot's geoms (:data:`UR10_SELF_PAIRS`); none otherwise."""
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(model.ngeom)}
    if not params.self_collision or not all(a in names and b in names for a, b in UR10_SELF_PAIRS):
        return ()
    return (
        SelfCollisionLimit(
            model,
            params.u_dot_max(n_arm),
            UR10_SELF_PAIRS,
            params.self_r_min,
            params.self_r,
            xi,
            params.braking_share,
        ),
    )


@kernel(
    numba.int64(
        array_in(2),
        array_in(2, numba.int64),
        array_in(2),
        array_in(1),
        array_in(2),
        array_in(1),
        numba.float64,
        array_in(1),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.boolean,
        numba.boolean,
        numba.int64[::1],
    )
)
def _near_pairs(
    geom_xpos: np.ndarray,
    geoms: np.ndarray,
    bounds: np.ndarray,
    qpos: np.ndarray,
    seen_q: np.ndarray,
    seen_d: np.ndarray,
    lever: float,
    previous: np.ndarray,
    u_dot_max: np.ndarray,
    r_min: float,
    r: float,
    xi: float,
    dt: float,
    skip: bool,
    reachable_only: bool,
    out: np.ndarray,
) -> int:  # pragma: no cover (compiled)
    """How many pairs to measure, written first into ``out`` (pairs,): those whose geoms
    (``geoms`` (pairs, 4), the first two columns) have bounding spheres within
    :data:`CUTOFF` of each other, but for, with ``skip``, a pair whose last measured
    distance ``seen_d`` (at ``seen_q``; −inf: none) leaves no doubt that

    - it is still beyond CUTOFF (measured beyond it: ``lever`` [m/rad] times the motion of
      the dofs moving one of its geoms, ``moving`` (pairs, nv), cannot have brought it
      within), or
    - with ``reachable_only``, it gets no row: its distance is at least d_lo = ``seen_d`` −
      ``levers`` (pairs, nv)·|q − ``seen_q``| − :data:`DISTANCE_TOLERANCE` > r_min, and
      its closing speed within one tick's acceleration of ``previous``, at most
      Σ_i L_i·(|``previous``_i| + ``u_dot_max``_i·dt) with L (pairs, nu) the bounds of
      |row·S|, stays :data:`REACH_TOLERANCE` below the
      least bound d_lo allows, min(ξ·gap/(r − r_min), √(2·:data:`LEAST_DECELERATION`·gap))
      with gap = d_lo − r_min (the bound grows with the distance and the deceleration).

    ``bounds`` (pairs, 1 + 2·nv + nu) holds per pair its ``reach`` [m] (its bounding
    spheres' radii summed: the bounds on the distance hold only where they are finite),
    ``moving`` (1.0 or 0.0), the ``levers`` and L."""
    k_pairs, nv, nu = geoms.shape[0], qpos.size, previous.size
    n = 0
    for k in range(k_pairs):
        a, b = geoms[k, 0], geoms[k, 1]
        dx = geom_xpos[a, 0] - geom_xpos[b, 0]
        dy = geom_xpos[a, 1] - geom_xpos[b, 1]
        dz = geom_xpos[a, 2] - geom_xpos[b, 2]
        reach = bounds[k, 0]
        limit = reach + CUTOFF
        if not dx * dx + dy * dy + dz * dz < limit * limit:
            continue
        if skip and seen_d[k] >= CUTOFF:
            moved = 0.0
            for d in range(nv):
                if bounds[k, 1 + d] != 0.0:  # a dof moving one geom of the pair alone
                    moved += abs(qpos[d] - seen_q[k, d])
            if not seen_d[k] - lever * moved < CUTOFF:
                continue
        if skip and reachable_only and seen_d[k] > -math.inf and reach < math.inf:
            low = seen_d[k] - DISTANCE_TOLERANCE
            for d in range(nv):
                low -= bounds[k, 1 + nv + d] * abs(qpos[d] - seen_q[k, d])
            gap = low - r_min
            if gap > 0.0:
                fastest = 0.0
                for i in range(nu):
                    fastest += bounds[k, 1 + 2 * nv + i] * (abs(previous[i]) + u_dot_max[i] * dt)
                least = min(xi * gap / (r - r_min), math.sqrt(2.0 * LEAST_DECELERATION * gap))
                if fastest < least - REACH_TOLERANCE:
                    continue
        out[n] = k
        n += 1
    return n


@kernel(
    numba.int64(
        array_in(1, numba.int64),
        numba.int64,
        array_in(2),
        array_in(1),
        numba.float64[:],
        numba.float64[:, :],
        array_in(1),
        array_in(3, numba.boolean),
        array_in(2, numba.int64),
        array_in(2),
        array_in(2),
        numba.float64[:, :],
        numba.float64,
        numba.float64,
        array_in(1),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        numba.boolean,
        numba.float64[:, ::1],
        numba.float64[::1],
    )
)
def _self_rows(
    near: np.ndarray,
    n_near: int,
    fromto: np.ndarray,
    distance: np.ndarray,
    seen_d: np.ndarray,
    seen_q: np.ndarray,
    qpos: np.ndarray,
    dofs: np.ndarray,
    geoms: np.ndarray,
    subtree_com: np.ndarray,
    cdof: np.ndarray,
    S: np.ndarray,
    cos_theta: float,
    sin_theta: float,
    u_dot_max: np.ndarray,
    previous: np.ndarray,
    r_min: float,
    r: float,
    xi: float,
    share: float,
    dt: float,
    reachable_only: bool,
    G: np.ndarray,
    h: np.ndarray,
) -> int:  # pragma: no cover (compiled)
    """G rows −n̂ᵀ(J_P1 − J_P2) and h = dt·bound of the first ``n_near`` pairs of ``near``
    measured within :data:`CUTOFF` that get a row, written into the first rows of ``G``
    (pairs, nv) and ``h`` (pairs,) (their number returned), with witness points ``fromto``
    (pairs, 6) at surface distances ``distance`` (pairs,), each recorded in ``seen_d`` and
    ``seen_q`` (at ``qpos``) for :func:`_near_pairs`. J at a
    point from MuJoCo's ``cdof`` as ``mj_jac`` builds it (``dofs`` (pairs, 2, nv) the dofs
    moving each geom, ``geoms`` (pairs, 4) the geoms and then their trees' root bodies, whose
    ``subtree_com`` the rows are taken about); S the base's map u → q̇, its heading entries
    written here."""
    k_pairs, nv, nu = n_near, cdof.shape[0], S.shape[1]
    S[0, 0], S[1, 0] = cos_theta, sin_theta
    nrm = np.empty(3)
    row = np.empty(nv)
    n = 0
    for k in range(k_pairs):
        pair = near[k]
        seen_d[pair] = distance[pair]
        seen_q[pair] = qpos
        if not distance[pair] < CUTOFF:
            continue
        gx, gy, gz = (
            fromto[pair, 0] - fromto[pair, 3],
            fromto[pair, 1] - fromto[pair, 4],
            fromto[pair, 2] - fromto[pair, 5],
        )
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        if norm < 1e-9:
            continue  # touching at a point: no direction to push along
        sign = 1.0 if distance[pair] >= 0.0 else -1.0  # P1 − P2 is reversed when they overlap
        nrm[0], nrm[1], nrm[2] = sign * gx / norm, sign * gy / norm, sign * gz / norm
        row[:] = 0.0
        for side in range(2):
            weight = 1.0 if side == 0 else -1.0
            root = geoms[pair, 2 + side]
            lx = fromto[pair, 3 * side] - subtree_com[root, 0]
            ly = fromto[pair, 3 * side + 1] - subtree_com[root, 1]
            lz = fromto[pair, 3 * side + 2] - subtree_com[root, 2]
            cx, cy, cz = (
                ly * nrm[2] - lz * nrm[1],
                lz * nrm[0] - lx * nrm[2],
                lx * nrm[1] - ly * nrm[0],
            )
            for d in range(nv):
                if dofs[pair, side, d]:
                    row[d] += weight * (
                        nrm[0] * cdof[d, 3] + nrm[1] * cdof[d, 4] + nrm[2] * cdof[d, 5]
                        + cx * cdof[d, 0] + cy * cdof[d, 1] + cz * cdof[d, 2]
                    )  # fmt: skip
        rate, reach = 0.0, 0.0
        for i in range(nu):
            row_u = 0.0
            for d in range(nv):
                row_u += row[d] * S[d, i]
            rate += row_u * previous[i]
            reach += abs(row_u) * u_dot_max[i]  # the most ḋ can change a second
        gap = distance[pair] - r_min
        bound = xi * gap / (r - r_min)
        if gap > 0.0:
            bound = min(bound, math.sqrt(2.0 * max(share * reach, LEAST_DECELERATION) * gap))
        if reachable_only and -rate + reach * dt < bound - REACH_TOLERANCE:
            continue
        for d in range(nv):
            G[n, d] = -row[d]
        h[n] = dt * bound
        n += 1
    return n
