"""Each robot part's nearest point on each scene geom within a cut-off, from MuJoCo's ``mj_geomDistance``."""

from __future__ import annotations

import math

import mujoco
import numba
import numpy as np

from .._jit import array_in, kernel
from ..geometry.boxes import box_gaps, segment_frames
from ..params import Params
from ..robot import Robot
from .scene import Scene, load_spec
from .surroundings import NO_WITNESS, Witnesses

#: Radius of the capsules standing for the arm segments [m]: mmqp measures to the segments'
#: axes (its radii r_min include the arm's own thickness), so the capsules are as thin as
#: MuJoCo's distance routine takes them.
AXIS_RADIUS = 1e-4


NO_VELOCITY = np.zeros((0, 3))


class SceneDistances:
    """The robot's parts as thin geoms beside a scene's: per tick, each part's nearest point on
    every scene geom closer than a cut-off.

    The parts are those of :func:`~mmqp.control.proximity.proximity` and the end effector:
    each arm segment a capsule of :data:`AXIS_RADIUS` about its axis, the base its safety
    outline extruded from the floor to the deck (a convex mesh), the end effector a point. The
    point on a convex geom nearest to a part is a true surface point, so a damper on it is
    exact for that part; the other parts' distances to it are larger than to the geom (each
    has its own point when it is near).

    Args:
        scene: The scene.
        robot: The robot (its segments, base outline and end effector).
        params: The outline's shape (``pointed``, ``alpha_mp``).
    """

    def __init__(self, scene: Scene, robot: Robot, params: Params) -> None:
        self.scene, self.robot = scene, robot
        spec = load_spec(scene.path)
        n_seg = len(robot.segment_sites)
        outline = robot.base.outline(params.pointed, params.alpha_mp)  # (k, 2) CCW, base frame
        height = robot.base.height
        self._outline, self._height = outline, height
        base_vertices = np.concatenate(
            [np.c_[outline, np.zeros(len(outline))], np.c_[outline, np.full(len(outline), height)]]
        )
        spec.add_mesh(name="mmqp_base_prism", uservert=base_vertices.ravel().tolist())
        quiet = {"contype": 0, "conaffinity": 0}
        for j in range(n_seg):
            body = spec.worldbody.add_body(name=f"mmqp_segment_{j}", mocap=True)
            body.add_geom(
                name=f"mmqp_segment_{j}",
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                size=[AXIS_RADIUS, 0.1, 0.0],
                **quiet,
            )
        base = spec.worldbody.add_body(name="mmqp_base", mocap=True)
        base.add_geom(
            name="mmqp_base", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="mmqp_base_prism", **quiet
        )
        tool = spec.worldbody.add_body(name="mmqp_ee", mocap=True)
        tool.add_geom(
            name="mmqp_ee", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[AXIS_RADIUS, 0, 0], **quiet
        )
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        mujoco.mj_kinematics(self.model, self.data)
        names = [f"mmqp_segment_{j}" for j in range(n_seg)] + ["mmqp_base", "mmqp_ee"]
        self._probes = [self.model.geom(name).id for name in names]
        self._seg_probes = self._probes[:n_seg]
        base_id = self._base_probe = self._probes[n_seg]
        #: The prism mesh's pose in the base frame (MuJoCo moves a mesh to its inertial frame).
        self._mesh_pos = self.data.geom_xpos[base_id].copy()
        self._mesh_mat = self.data.geom_xmat[base_id].reshape(3, 3).copy()
        self._geom_ids = [int(g) for g in scene.geom_ids]  # the same ids in this model
        self._moving = scene.moving_geoms
        self._moving_ids = scene.geom_ids[self._moving]
        self._fromto = np.zeros((0, 6))  # each measured pair's witness segment, grown as needed
        self._fromto_rows: list[np.ndarray] = []  # its rows, the views made once
        self._xpos, self._xmat = self.data.geom_xpos, self.data.geom_xmat  # views, written per tick
        self._size = self.model.geom_size
        if self._probes != list(range(self._probes[0], self._probes[0] + len(self._probes))):
            raise AssertionError("the probes' geoms are not consecutive")  # pragma: no cover
        self._n_geom = len(scene)
        n_parts = n_seg + 2
        self._vertices = np.zeros((n_parts, max(2, len(base_vertices)), 3))
        self._counts = np.array([2] * n_seg + [len(base_vertices), 1], dtype=np.int64)
        self._base_vertices = base_vertices
        #: Each (part, geom) pair by its key part·G + geom: the part's probe, the geom's id.
        self._pairs = list(
            zip(
                np.repeat(self._probes, self._n_geom).tolist(),
                (self._geom_ids * n_parts) if self._n_geom else [],
                strict=True,
            )
        )

    @property
    def n_parts(self) -> int:
        """The parts: the segments, the base, the end effector."""
        return len(self._probes)

    def _place(self, q: np.ndarray) -> None:
        """Put the probes where the robot's parts are at q (the robot's kinematics at q)."""
        robot = self.robot
        sites = robot.site_positions_view(q)
        x, y, theta = q[:3].tolist()
        c, s = math.cos(theta), math.sin(theta)
        _place_probes(
            sites,
            robot.segment_sites,
            sites[robot.ee_site_id],
            x,
            y,
            c,
            s,
            self._mesh_pos,
            self._mesh_mat,
            self._base_vertices,
            self._probes[0],
            self._xpos,
            self._xmat,
            self._size,
            self._vertices,
        )

    def witnesses(
        self, q: np.ndarray, cutoff: float, key_base: int = 0
    ) -> tuple[Witnesses, np.ndarray]:
        """Each (part, geom) pair's nearest point on the geom, for the pairs nearer than
        ``cutoff`` [m], with key ``key_base + part·G + geom``, and (k, 3) each point's velocity
        in [m/s] (its geom's, :attr:`Scene.velocity`). A compiled box test skips the pairs
        whose bounding boxes are already farther apart; a point two parts share is given
        once."""
        if not self._n_geom:
            return NO_WITNESS, NO_VELOCITY
        self._place(q)
        scene = self.scene
        if self._moving.size:  # the mocap bodies' geoms where the scene has them now
            self._xpos[self._moving_ids] = scene.xpos[self._moving]
        keys = _near_pairs(
            self._vertices,
            self._counts,
            scene.box_centre,
            scene.xmat,
            scene.box_half,
            scene.is_plane,
            cutoff,
        )  # part·G + geom, part-major
        if not keys.size:
            return NO_WITNESS, NO_VELOCITY
        near = keys.tolist()
        if len(near) > len(self._fromto):
            self._fromto = np.zeros((len(near), 6))
            self._fromto_rows = list(self._fromto)
        model, data, pairs, measure = self.model, self.data, self._pairs, mujoco.mj_geomDistance
        found = [
            measure(model, data, *pairs[k], cutoff, row)
            for k, row in zip(near, self._fromto_rows, strict=False)
        ]
        xyz, kept, velocity = _first_witnesses(
            np.array(found), self._fromto, keys, cutoff, scene.velocity, key_base
        )
        return (Witnesses(xyz, kept), velocity) if kept.size else (NO_WITNESS, NO_VELOCITY)


@kernel(
    numba.int64[:](
        array_in(3),
        array_in(1, numba.int64),
        array_in(2),
        array_in(3),
        array_in(2),
        array_in(1, numba.boolean),
        numba.float64,
    )
)
def _near_pairs(
    vertices: np.ndarray,
    counts: np.ndarray,
    centres: np.ndarray,
    rotations: np.ndarray,
    half: np.ndarray,
    planes: np.ndarray,
    cutoff: float,
) -> np.ndarray:  # pragma: no cover (compiled)
    """The keys part·G + geom, part-major, of the (part, geom) pairs whose lower bound
    (:func:`~mmqp.geometry.boxes.box_gaps`) is below ``cutoff`` [m]."""
    gaps = box_gaps(vertices, counts, centres, rotations, half, planes).ravel()
    out = np.empty(gaps.size, np.int64)
    n = 0
    for k in range(gaps.size):
        if gaps[k] < cutoff:
            out[n] = k
            n += 1
    return out[:n]


@kernel(
    numba.types.Tuple((numba.float64[:, ::1], numba.int64[::1], numba.float64[:, ::1]))(
        array_in(1), array_in(2), array_in(1, numba.int64), numba.float64, array_in(2), numba.int64
    )
)
def _first_witnesses(
    distance: np.ndarray,
    fromto: np.ndarray,
    keys: np.ndarray,
    cutoff: float,
    velocity: np.ndarray,
    key_base: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover (compiled)
    """(k, 3) the witness points (the second half of each ``fromto`` row) of the measured
    pairs (keys part·G + geom) nearer than ``cutoff`` [m], (k,) their keys plus ``key_base``
    and (k, 3) their geoms' velocities (``velocity`` (G, 3)), each point once: the first row
    where it appears (a corner two parts share), in order."""
    rows = np.empty(distance.size, np.int64)
    n = 0
    for i in range(distance.size):
        if distance[i] >= cutoff:
            continue
        seen = False
        for k in range(n):
            j = rows[k]
            if (
                fromto[j, 3] == fromto[i, 3]
                and fromto[j, 4] == fromto[i, 4]
                and fromto[j, 5] == fromto[i, 5]
            ):
                seen = True
                break
        if not seen:
            rows[n] = i
            n += 1
    xyz = np.empty((n, 3))
    kept = np.empty(n, np.int64)
    moving = np.empty((n, 3))
    n_geom = max(velocity.shape[0], 1)
    for k in range(n):
        xyz[k] = fromto[rows[k], 3:]
        kept[k] = key_base + keys[rows[k]]
        moving[k] = velocity[keys[rows[k]] % n_geom]
    return xyz, kept, moving


@kernel(
    numba.void(
        array_in(2),
        array_in(2, numba.int64),
        array_in(1),
        numba.float64,
        numba.float64,
        numba.float64,
        numba.float64,
        array_in(1),
        array_in(2),
        array_in(2),
        numba.int64,
        numba.float64[:, ::1],
        numba.float64[:, ::1],
        numba.float64[:, ::1],
        numba.float64[:, :, ::1],
    )
)
def _place_probes(
    sites: np.ndarray,
    segment_sites: np.ndarray,
    p_ee: np.ndarray,
    x: float,
    y: float,
    c: float,
    s: float,
    mesh_pos: np.ndarray,
    mesh_mat: np.ndarray,
    base_vertices: np.ndarray,
    first: int,
    xpos: np.ndarray,
    xmat: np.ndarray,
    size: np.ndarray,
    vertices: np.ndarray,
) -> None:  # pragma: no cover (compiled)
    """The probes' poses (``xpos``, ``xmat``; the capsules' half lengths in ``size``) and the
    parts' vertices, written in place: the segments' capsules (probes ``first`` onwards), the
    base prism's mesh (``mesh_pos``, ``mesh_mat`` its pose in the base frame) at the base
    pose (x, y) and (cos θ, sin θ) = (c, s), the end effector last."""
    n_seg = segment_sites.shape[0]
    segments = np.empty((n_seg, 2, 3))
    for j in range(n_seg):
        for k in range(2):
            for i in range(3):
                segments[j, k, i] = sites[segment_sites[j, k], i]
                vertices[j, k, i] = segments[j, k, i]
    centre, mat, half = segment_frames(segments)
    for j in range(n_seg):
        xpos[first + j] = centre[j]
        xmat[first + j] = mat[j]
        size[first + j, 1] = half[j]
    base = first + n_seg
    for i in range(3):  # Rz(θ)·mesh_pos + (x, y, 0) and Rz(θ)·mesh_mat, row i
        rx, ry, rz = (c, -s, 0.0) if i == 0 else (s, c, 0.0) if i == 1 else (0.0, 0.0, 1.0)
        xpos[base, i] = rx * mesh_pos[0] + ry * mesh_pos[1] + rz * mesh_pos[2]
        xpos[base, i] += x if i == 0 else y if i == 1 else 0.0
        for k in range(3):
            xmat[base, 3 * i + k] = rx * mesh_mat[0, k] + ry * mesh_mat[1, k] + rz * mesh_mat[2, k]
    for v in range(base_vertices.shape[0]):
        bx, by, bz = base_vertices[v, 0], base_vertices[v, 1], base_vertices[v, 2]
        vertices[n_seg, v, 0] = c * bx - s * by + x
        vertices[n_seg, v, 1] = s * bx + c * by + y
        vertices[n_seg, v, 2] = bz
    for i in range(3):
        xpos[base + 1, i] = p_ee[i]
        vertices[n_seg + 1, 0, i] = p_ee[i]
