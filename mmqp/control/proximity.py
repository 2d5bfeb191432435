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

from typing import NamedTuple

import numba
import numpy as np

from .._jit import array_in, kernel
from ..geometry.distances import distances_to_parts, prism_distances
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
        body: (m,) MuJoCo body id each part moves with.
        rows: (n, m, nu) ``n̂ᵀ J_P S``: the rate of each distance per unit of u = [v, ω, q̇].
        r_min, r_m, r: (n, m) each pair's radii in [m].
        closing: (n, m) how fast P approaches the obstacle under the previous command in
            [m/s] (the obstacle's motion included; negative when they separate).
        deceleration: (n, m) the largest deceleration of P along the normal the acceleration
            limits allow, Σ_i abs(row_i)·u̇_max,i, in [m/s²].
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

    @property
    def margin(self) -> np.ndarray:
        """(n, m) distance minus r_min of every pair in [m]."""
        return self.distance - self.r_min


def released(r_min: np.ndarray, elapsed: float, params: Params) -> np.ndarray:
    """The floor of next tick's r_min: ``r_min`` less the fall allowed in ``elapsed`` [s]."""
    return r_min - (params.r_sup - params.r_inf) * max(elapsed, 0.0) / R_MIN_RELEASE


def pair_radii(speed: np.ndarray, params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r_min, r_m, r in [m] for relative speeds in [m/s] (:func:`~mmqp.geometry.gains.safety_radii`, vectorised)."""
    ratio = np.clip((speed - params.v_inf) / (params.v_sup - params.v_inf), 0.0, 1.0)
    return radii_of(params.r_inf + ratio * (params.r_sup - params.r_inf))


def radii_of(r_min: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r_min, r_m = (r_min + r)/2 and r = 4/3·r_min in [m], as :func:`~mmqp.geometry.gains.safety_radii`."""
    r = r_min * (4.0 / 3.0)
    return r_min, 0.5 * (r_min + r), r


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
    data = robot.data
    x, y, theta = q[:3].tolist()
    sites = robot.site_positions_view(q)
    empty = robot.outline_edges(params.pointed, params.alpha_mp)[:0]
    seg = distances_to_parts(
        obstacles, sites, robot.segment_sites, empty, x, y, theta, np.zeros(len(obstacles), bool)
    )
    outline = robot.outline_edges(params.pointed, params.alpha_mp)
    base = prism_distances(obstacles, outline, x, y, theta, robot.base.height)
    distance = np.concatenate([seg.distance, base.distance[:, None]], axis=1)
    if radius is not None:
        distance -= radius[:, None]
    point = np.concatenate([seg.closest, base.closest[:, None]], axis=1)
    body = robot.part_body_ids
    jac = robot.body_jacobians()  # (m, 2, 3, nv) at each part's body origin
    rows, normal, r_min, closing, deceleration = _pair_rows(
        point,
        obstacles,
        base.normal,
        data.xpos[body],
        jac,
        S,
        u_prev,
        velocities,
        params.u_dot_max(robot.n_arm),
        params.r_inf,
        params.r_sup,
        params.v_inf,
        params.v_sup,
    )
    if r_min_floor is not None and r_min_floor.shape == r_min.shape:
        np.maximum(r_min, r_min_floor, out=r_min)
    _, r_m, r = radii_of(r_min)
    return Proximity(distance, point, normal, body, rows, r_min, r_m, r, closing, deceleration)


@kernel(
    numba.types.Tuple(
        (
            numba.float64[:, :, :],
            numba.float64[:, :, :],
            numba.float64[:, :],
            numba.float64[:, :],
            numba.float64[:, :],
        )
    )(
        array_in(3),
        array_in(2),
        array_in(2),
        array_in(2),
        array_in(4),
        array_in(2),
        array_in(1),
        array_in(2),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
    ),
)
def _pair_rows(
    point: np.ndarray,
    obstacles: np.ndarray,
    base_normal: np.ndarray,
    origin: np.ndarray,
    jac: np.ndarray,
    S: np.ndarray,
    u_prev: np.ndarray,
    velocities: np.ndarray,
    u_dot_max: np.ndarray,
    r_inf: float,
    r_sup: float,
    v_inf: float,
    v_sup: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
    """Per pair: the rows n̂ᵀJ_P S, the normal, r_min, the closing speed and the deceleration.

    The last part is the base (its normal given); the others' normals point from the obstacle
    to P (+z where they coincide). J_P = J_b − [P − x_b]× J_r from each part's body Jacobian
    ``jac[j] = (J_b, J_r)`` at its origin x_b.
    """
    n, m = point.shape[0], point.shape[1]
    nv, nu = S.shape[0], S.shape[1]
    JS = np.zeros((m, 2, 3, nu))
    for j in range(m):
        for a in range(2):
            for i in range(3):
                for k in range(nu):
                    acc = 0.0
                    for d in range(nv):
                        acc += jac[j, a, i, d] * S[d, k]
                    JS[j, a, i, k] = acc
    rows = np.empty((n, m, nu))
    normal = np.empty((n, m, 3))
    r_min = np.empty((n, m))
    closing = np.empty((n, m))
    decel = np.empty((n, m))
    lever = np.empty(3)
    nrm = np.empty(3)
    cr = np.empty(3)
    for o in range(n):
        for j in range(m):
            if j == m - 1:
                for i in range(3):
                    nrm[i] = base_normal[o, i]
            else:
                gx = point[o, j, 0] - obstacles[o, 0]
                gy = point[o, j, 1] - obstacles[o, 1]
                gz = point[o, j, 2] - obstacles[o, 2]
                g = np.sqrt(gx * gx + gy * gy + gz * gz)
                if g > 1e-12:
                    nrm[0], nrm[1], nrm[2] = gx / g, gy / g, gz / g
                else:
                    nrm[0], nrm[1], nrm[2] = 0.0, 0.0, 1.0
            for i in range(3):
                normal[o, j, i] = nrm[i]
                lever[i] = point[o, j, i] - origin[j, i]
            cr[0] = lever[1] * nrm[2] - lever[2] * nrm[1]  # (P − x_b) × n̂
            cr[1] = lever[2] * nrm[0] - lever[0] * nrm[2]
            cr[2] = lever[0] * nrm[1] - lever[1] * nrm[0]
            rate, dec = 0.0, 0.0
            for k in range(nu):
                row = 0.0
                for i in range(3):
                    row += nrm[i] * JS[j, 0, i, k] + cr[i] * JS[j, 1, i, k]
                rows[o, j, k] = row
                rate += row * u_prev[k]
                dec += abs(row) * u_dot_max[k]
            feed = nrm[0] * velocities[o, 0] + nrm[1] * velocities[o, 1] + nrm[2] * velocities[o, 2]
            speed = max(feed - rate, 0.0)  # closing speed: the part moving towards the obstacle
            ratio = min(max((speed - v_inf) / (v_sup - v_inf), 0.0), 1.0)
            r_min[o, j] = r_inf + ratio * (r_sup - r_inf)
            closing[o, j] = feed - rate
            decel[o, j] = dec
    return rows, normal, r_min, closing, decel
