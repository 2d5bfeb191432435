r"""Self-collision dampers: ḋ ≥ −min(ξ·(d − r_min)/(r − r_min), √(2a(d − r_min))) between non-adjacent robot parts.

The parts are collision geoms of the robot's own model (the arm's capsules, the chassis box);
their distance d, surface to surface, and witness points come from MuJoCo's
``mj_geomDistance``, the same routine that measures the robot against a scene.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mink
import mujoco
import numpy as np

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
#: reach the braking curve (it allows ≥ 1.3 m/s there for a part that can close in at all).
CUTOFF = 1.0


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
    |(\hat n^T (J_{P_1} - J_{P_2}) S)_i|\,\dot u_{max,i}` (at least 0.1 m/s²), with S the map
    u → q̇ of the mobile base (q = [x, y, θ, arm]). The right-hand side is a velocity bound
    times dt (the dt scaling mink's own ``CollisionAvoidanceLimit`` lacks).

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
        self._first = np.array([a for a, _ in ids], dtype=int)
        self._second = np.array([b for _, b in ids], dtype=int)
        #: Each pair's bounding spheres' radii summed [m]: the pair is farther than r where
        #: the centres are farther than r plus that (no distance query then).
        bound = np.where(model.geom_rbound > 0.0, model.geom_rbound, np.inf)  # 0: unbounded
        self._reach = bound[self._first] + bound[self._second]
        self.r_min, self.r, self.xi, self.share = r_min, r, xi, share
        self.reachable_only = reachable_only
        self.u_dot_max = np.asarray(u_dot_max, dtype=float)
        self._map = np.zeros((model.nv, self.u_dot_max.size))
        self._map[2, 1] = 1.0
        self._map[3:, 2:] = np.eye(model.nv - 3)
        self._fromto = np.zeros(6)
        self.previous = np.zeros(self.u_dot_max.size)
        self._jac1 = np.zeros((3, model.nv))
        self._jac2 = np.zeros((3, model.nv))

    def set_previous(self, u_prev: np.ndarray) -> None:
        """The previous command u (nu,) in [m/s, rad/s …]: which pairs' bounds can bind."""
        self.previous = np.asarray(u_prev, dtype=float).reshape(self.u_dot_max.size)

    def distances(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """(n_pairs,) each pair's surface distance in [m] at the data's kinematics (r where
        farther than r)."""
        return np.array(
            [mujoco.mj_geomDistance(model, data, a, b, self.r, None) for a, b in self._ids]
        )

    def allowed_approach(self, gap: float, deceleration: float) -> float:
        """How fast the pair may close in [m/s] at ``gap`` = d − r_min [m], planning with
        ``deceleration`` [m/s²]."""
        linear = self.xi * gap / (self.r - self.r_min)
        if gap <= 0.0:
            return linear
        return min(linear, math.sqrt(2.0 * deceleration * gap))

    def compute_qp_inequalities(
        self, configuration: mink.Configuration, dt: float
    ) -> mink.Constraint:
        """G·Δq ≤ h, one row per pair closer than r; inactive when there is none."""
        model, data, fromto = configuration.model, configuration.data, self._fromto
        rows, bounds = [], []
        theta = float(configuration.q[2])
        self._map[0, 0], self._map[1, 0] = math.cos(theta), math.sin(theta)
        offsets = data.geom_xpos[self._first] - data.geom_xpos[self._second]
        near = np.einsum("ij,ij->i", offsets, offsets) < (self._reach + CUTOFF) ** 2
        for k in np.flatnonzero(near).tolist():
            (a, b), (body_a, body_b) = self._ids[k], self._bodies[k]
            d = mujoco.mj_geomDistance(model, data, a, b, CUTOFF, fromto)
            if d >= CUTOFF:
                continue
            gap_vector = fromto[:3] - fromto[3:]  # P1 − P2 (reversed when they overlap)
            norm = math.sqrt(float(gap_vector @ gap_vector))
            if norm < 1e-9:
                continue  # touching at a point: no direction to push along
            normal = gap_vector / norm if d >= 0.0 else -gap_vector / norm
            mujoco.mj_jac(model, data, self._jac1, None, fromto[:3], body_a)
            mujoco.mj_jac(model, data, self._jac2, None, fromto[3:], body_b)
            row = normal @ (self._jac1 - self._jac2)
            row_u = row @ self._map
            reach = float(np.abs(row_u) @ self.u_dot_max)  # the most ḋ can change a second
            bound = self.allowed_approach(d - self.r_min, max(self.share * reach, 0.1))
            if self.reachable_only and -float(row_u @ self.previous) + reach * dt < bound - 1e-9:
                continue  # no command within one tick's acceleration reaches the bound
            rows.append(-row)
            bounds.append(dt * bound)
        if not rows:
            return mink.Constraint()
        return mink.Constraint(G=np.array(rows), h=np.array(bounds))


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
