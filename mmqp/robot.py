"""The mobile manipulator: a MuJoCo model of an arm on a differential-drive base, in u = [v, ω, q̇]."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mink
import mujoco
import numba
import numpy as np
import numpy.typing as npt

from ._buffers import ReadOnlyViews, read_only
from ._jit import array_in, kernel
from .errors import FLOAT64, InvalidInputError, MmqpError, all_finite, as_vector, unknown_name
from .geometry.distances import polygon_edges
from .geometry.footprint import BaseGeometry
from .geometry.rotations import orientation_error, vector_to_pose
from .geometry.unicycle import base_map, base_step, wheel_matrix, wheel_speed_matrix

_DEG = np.pi / 180.0


@dataclass(frozen=True)
class Segment:
    """An arm segment between two sites, moving rigidly with ``body``."""

    start_site: str
    end_site: str
    body: str

    @property
    def name(self) -> str:
        """``start→end``."""
        return f"{self.start_site}->{self.end_site}"


_UR10_SITES = (
    "cp_mount",
    "cp_joint1",
    "cp_shoulder",
    "cp_elbow",
    "cp_elbow_offset",
    "cp_wrist1",
    "cp_wrist2",
    "cp_wrist3",
    "cp_tool",
)
_UR10_ARM_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
#: The paper's start posture (Section 3): end effector at [0.5, 0, 1.1] m, ZYZ (π, π, 0),
#: elbow up; found by :meth:`Robot.inverse_kinematics` from this seed (see tests).
UR10_HOME_SEED = (0.2, 0.3, 1.8, -0.4, 1.57, -1.8)


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) or "" for i in range(count)]


class Robot(ReadOnlyViews):
    """A kinematic mobile manipulator: differential-drive base + n-joint arm.

    The configuration is ``q = [x, y, θ, q_1 … q_n]`` (world-frame base pose, then the arm
    joints) and the paper's velocity is ``u = [v, ω, q̇_1 … q̇_n]`` with q̇ = S(q)·u (Eq. 2).
    """

    #: Read-only views and the buffers they show (:class:`~mmqp._buffers.ReadOnlyViews`).
    VIEWS = (
        ("_map", "_map_buffer"),
        ("_sites_view", "data.site_xpos"),
        ("_frames_view", "data.site_xmat"),
        ("_cdof_view", "data.cdof"),
        ("_com_view", "data.subtree_com"),
    )

    def __init__(
        self,
        model: mujoco.MjModel,
        base_joints: Sequence[str],
        arm_joints: Sequence[str],
        ee_site: str,
        segments: Sequence[Segment],
        base: BaseGeometry,
        home: npt.ArrayLike | None = None,
    ) -> None:
        self.model = model
        #: The mink configuration of the robot's kinematics: tasks and limits read the same
        #: MjData as every query here, so a tick computes the kinematics once.
        self.configuration = mink.Configuration(model)
        self.data = self.configuration.data
        self.base = base
        joints = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        expected = [*base_joints, *arm_joints]
        if len(base_joints) != 3:
            raise InvalidInputError(
                f"base_joints must name 3 joints (x, y, yaw), got {base_joints}"
            )
        for name in expected:
            if name not in joints:
                raise unknown_name("joint", name, joints)
        if joints != expected or model.nq != model.nv:
            raise InvalidInputError(
                f"the model's joints must be exactly base_joints + arm_joints in tree order "
                f"(slide x, slide y, hinge yaw, then 1-DoF arm joints); model has {joints}, "
                f"expected {expected}"
            )
        self.base_joints = tuple(base_joints)
        self.arm_joints = tuple(arm_joints)
        self.n_arm = len(arm_joints)
        self.nq = model.nq
        self.nu = self.n_arm + 2
        sites = _names(model, mujoco.mjtObj.mjOBJ_SITE, model.nsite)
        bodies = _names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
        if ee_site not in sites:
            raise unknown_name("site", ee_site, sites)
        self.ee_site = ee_site
        self._ee_id = sites.index(ee_site)
        #: Site id of the end effector in the model.
        self.ee_site_id = self._ee_id
        for seg in segments:
            for site in (seg.start_site, seg.end_site):
                if site not in sites:
                    raise unknown_name("site", site, sites)
            if seg.body not in bodies:
                raise unknown_name("body", seg.body, bodies)
        self.segment_specs = tuple(segments)
        #: (n_seg, 2) site ids of each segment's two ends (read-only).
        self.segment_sites = np.array(
            [[sites.index(s.start_site), sites.index(s.end_site)] for s in segments],
            dtype=np.int64,
        ).reshape(-1, 2)
        self.segment_sites.setflags(write=False)
        self.segment_bodies = tuple(s.body for s in segments)
        self._body_names = bodies
        self._body_ids = {name: i for i, name in enumerate(bodies)}
        self.base_body_id = int(model.jnt_bodyid[0])
        self.segment_body_ids = np.array(
            [self._body_ids[b] for b in self.segment_bodies], dtype=int
        )
        #: Body of each part the proximity pass measures: the segments', then the base's.
        self.part_body_ids = np.append(self.segment_body_ids, self.base_body_id)
        self.part_body_ids.setflags(write=False)
        #: (n_parts, nv) whether each dof moves each part's body (its chain to the world),
        #: and each part's root body: :meth:`kinematic_tree` (read-only).
        self.part_dofs = np.zeros((len(self.part_body_ids), model.nv), dtype=bool)
        for k, body in enumerate(self.part_body_ids.tolist()):
            while body > 0:
                start = int(model.body_dofadr[body])
                self.part_dofs[k, start : start + int(model.body_dofnum[body])] = True
                body = int(model.body_parentid[body])
        self.part_dofs.setflags(write=False)
        self.part_roots = np.array(model.body_rootid[self.part_body_ids], dtype=np.int64)
        self.part_roots.setflags(write=False)
        self.joint_range = np.array(model.jnt_range[3:], dtype=float)
        limited = np.array(model.jnt_limited[3:], dtype=bool)
        self.joint_range[~limited] = (-np.inf, np.inf)
        self.home = np.zeros(self.nq) if home is None else as_vector(home, self.nq, "home")
        self._q_cached = b""  # bytes of the q the MjData holds (cheaper than array_equal)
        self._outlines: dict[tuple[bool, float], np.ndarray] = {}
        self._jacp = np.zeros((3, model.nv))
        self._jac6 = np.zeros((6, model.nv))
        self._jac_lin, self._jac_ang = self._jac6[:3], self._jac6[3:]  # MuJoCo fills these
        self._map_buffer = base_map(0.0, self.n_arm)  # written in place
        self._map = read_only(self._map_buffer)
        # MuJoCo's own buffers (``data.<field>`` makes a new view at each access)
        self._sites_view = read_only(self.data.site_xpos)
        self._frames_view = read_only(self.data.site_xmat)
        self._cdof_view = read_only(self.data.cdof)
        self._com_view = read_only(self.data.subtree_com)
        self._map_theta = 0.0
        self._T_template = np.eye(4)
        #: The inverse of Eq. (3) as plain floats (the guard's wheel check, every tick).
        self._wheel_inv = wheel_speed_matrix(base.wheel_radius, base.wheel_separation).tolist()

    # ----------------------------------------------------------------- construction
    @classmethod
    def from_mjcf(
        cls,
        path: str | Path,
        base_joints: Sequence[str],
        arm_joints: Sequence[str],
        ee_site: str,
        segments: Sequence[Segment | tuple[str, str] | tuple[str, str, str]],
        footprint: BaseGeometry | None = None,
        home: npt.ArrayLike | None = None,
    ) -> Robot:
        """Load any arm on a differential-drive base from an MJCF file.

        Args:
            path: MJCF file.
            base_joints: The base's slide-x, slide-y and yaw-hinge joint names.
            arm_joints: The n arm joint names, base to tip (any n).
            ee_site: Site of the end-effector frame (z axis = approach direction).
            segments: Arm segments as ``Segment``, ``(start_site, end_site)`` (moving with
                the start site's body: the end site must lie on the next joint's axis) or
                ``(start_site, end_site, body)``.
            footprint: Base dimensions; the paper's MiR100 if omitted.
            home: Default configuration q (nq,), zeros if omitted.
        """
        path = Path(path)
        if not path.is_file():
            raise InvalidInputError(f"MJCF file '{path}' does not exist")
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:
            raise InvalidInputError(f"MuJoCo could not load '{path}': {exc}") from exc
        sites = _names(model, mujoco.mjtObj.mjOBJ_SITE, model.nsite)
        specs = []
        for seg in segments:
            if isinstance(seg, Segment):
                specs.append(seg)
                continue
            if len(seg) == 3:
                specs.append(Segment(*seg))
                continue
            start, end = seg
            if start not in sites:
                raise unknown_name("site", start, sites)
            # The end site lies on the next joint's axis, so the segment is rigid in the
            # start site's body (the next joint does not move it).
            body_id = int(model.site_bodyid[sites.index(start)])
            specs.append(
                Segment(start, end, mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body_id))
            )
        return cls(
            model, base_joints, arm_joints, ee_site, specs, footprint or BaseGeometry(), home
        )

    @classmethod
    def mir100_ur10(cls) -> Robot:
        """The paper's robot: a UR10 on a MiR100 (Table 1), from the shipped MJCF."""
        path = resources.files("mmqp") / "models" / "mir100_ur10.xml"
        pairs = list(itertools.pairwise(_UR10_SITES))
        robot = cls.from_mjcf(
            Path(str(path)), ("base_x", "base_y", "base_yaw"), _UR10_ARM_JOINTS, "ee", pairs
        )
        seed = np.concatenate([np.zeros(3), UR10_HOME_SEED])
        robot.home = robot.inverse_kinematics(vector_to_pose([0.5, 0, 1.1, np.pi, np.pi, 0]), seed)
        return robot

    def __repr__(self) -> str:
        return (
            f"Robot(nq={self.nq}, nu={self.nu}, arm_joints={list(self.arm_joints)}, "
            f"ee_site='{self.ee_site}', segments={len(self.segment_specs)})"
        )

    # ----------------------------------------------------------------- helpers
    def body_id(self, body: str) -> int:
        """MuJoCo id of ``body``; raises listing the model's bodies if unknown."""
        if body not in self._body_ids:
            raise unknown_name("body", body, self._body_names)
        return self._body_ids[body]

    def check_q(self, q: npt.ArrayLike) -> np.ndarray:
        """``q`` as a finite (nq,) array, or a clear error."""
        return as_vector(q, self.nq, "q")

    def check_u(self, u: npt.ArrayLike) -> np.ndarray:
        """``u`` as a finite (nu,) array, or a clear error."""
        return as_vector(u, self.nu, "u")

    def update(self, q: npt.ArrayLike) -> np.ndarray:
        """Validate ``q`` and compute the kinematics there; returns q as a float array.

        Every query (pose, Jacobians, segments) does this itself; a q the model is already at
        is neither validated nor computed again, so a control tick pays for it once.
        """
        if isinstance(q, np.ndarray) and q.ndim == 1 and q.dtype is FLOAT64:
            key = q.tobytes()  # (once: the same bytes are the new key)
            if key == self._q_cached:
                return q
            if q.shape[0] != self.nq or not all_finite(q):  # (check_q's test, without its calls)
                self.check_q(q)  # raises, naming what is wrong
            self._compute(q, key)  # (q itself: a float64 vector is not copied)
            return q
        q = self.check_q(q)
        self._update(q)
        return q

    def _update(self, q: np.ndarray) -> None:
        key = q.tobytes()
        if key != self._q_cached:
            self._compute(q, key)

    def _compute(self, q: np.ndarray, key: bytes) -> None:
        """The kinematics at ``q`` (valid, of bytes ``key``) into the MjData."""
        self.data.qpos[...] = q  # (``...``: numpy's cheaper path than ``[:]``)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        self._q_cached = key

    # ----------------------------------------------------------------- kinematics
    def base_map(self, q: npt.ArrayLike) -> np.ndarray:
        """Eq. (2): S(q), (nq, nu), with q̇ = S(q)·u."""
        return base_map(float(self.check_q(q)[2]), self.n_arm)

    def wheel_speeds(self, v: float, omega: float) -> np.ndarray:
        """Inverse of Eq. (3): ``[ω_l, ω_r]`` in [rad/s] for v [m/s] and ω [rad/s]."""
        if not (math.isfinite(v) and math.isfinite(omega)):
            raise InvalidInputError(f"[v, omega] must be finite, got {[v, omega]}")
        (a, b), (c, d) = self._wheel_inv
        return np.array([a * v + b * omega, c * v + d * omega])

    def base_twist(self, omega_left: float, omega_right: float) -> np.ndarray:
        """Eq. (3): ``[v, ω]`` in [m/s, rad/s] of the wheel speeds ω_l, ω_r in [rad/s]."""
        M = wheel_matrix(self.base.wheel_radius, self.base.wheel_separation)
        return M @ as_vector([omega_left, omega_right], 2, "[omega_left, omega_right]")

    def ee_pose(self, q: npt.ArrayLike) -> np.ndarray:
        """4×4 transform ``T_world_ee`` of the end-effector frame."""
        self.update(q)
        T = self._T_template.copy()
        T[:3, :3] = self.data.site_xmat[self._ee_id].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self._ee_id]
        return T

    def ee_jacobian(self, q: npt.ArrayLike) -> np.ndarray:
        """(6, nu) end-effector Jacobian in u: world linear velocity, then angular velocity."""
        q = self.update(q)
        return self.ee_jacobian_at(self.map_at(float(q[2])))

    def ee_jacobian_at(self, S: np.ndarray) -> np.ndarray:
        """:meth:`ee_jacobian` at the q of the last query, given its S(θ) (:meth:`map_at`): no
        validation, for the hot loop (after :meth:`kinematics_views` at the tick's q)."""
        mujoco.mj_jacSite(self.model, self.data, self._jac_lin, self._jac_ang, self._ee_id)
        return self._jac6.dot(S)  # (np.dot's own code, without its dispatch: ~0.3 µs)

    def point_jacobian(self, q: npt.ArrayLike, body: str, p_world: npt.ArrayLike) -> np.ndarray:
        """(3, nu) Jacobian J₀ (Eqs. 6, 13) of a world point rigidly attached to ``body``."""
        q = self.check_q(q)
        return self.jacobian_u(q, self.body_id(body), as_vector(p_world, 3, "p_world"))

    def jacobian_u(self, q: np.ndarray, body_id: int, p_world: np.ndarray) -> np.ndarray:
        """(3, nu) :meth:`point_jacobian` by body id; no validation, for the hot loop."""
        self._update(q)
        mujoco.mj_jac(self.model, self.data, self._jacp, None, p_world, body_id)
        return self._jacp.dot(self.map_at(float(q[2])))  # (np.dot without its dispatch)

    def jacobians_qu(
        self, q: np.ndarray, body_ids: Sequence[int], points: Sequence[np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(k, 3, nv) J_P in q̇ and (k, 3, nu) J_P·S(θ) in u (:meth:`jacobian_u`) of k world
        points, each (3,) on its body, both new arrays; no validation, for the hot loop."""
        self._update(q)
        jac_q = np.empty((len(body_ids), 3, self.model.nv))  # (mj_jac zeroes each first)
        for jac, body_id, point in zip(jac_q, body_ids, points, strict=True):
            mujoco.mj_jac(self.model, self.data, jac, None, point, body_id)
        return jac_q, np.matmul(jac_q, self.map_at(float(q[2])))  # each J_P·S as np.dot's

    def map_at(self, theta: float) -> np.ndarray:
        """S(θ) of Eq. (2) (:meth:`base_map`), one buffer updated when θ changes (read-only)."""
        if theta != self._map_theta:
            self._map_buffer[0, 0], self._map_buffer[1, 0] = math.cos(theta), math.sin(theta)
            self._map_theta = theta
        return self._map

    def site_positions(self, q: npt.ArrayLike) -> np.ndarray:
        """(n_sites, 3) world positions of all sites of the model."""
        self.update(q)
        return self.data.site_xpos.copy()

    def site_positions_view(self, q: npt.ArrayLike) -> np.ndarray:
        """:meth:`site_positions` without the copy: MuJoCo's own (read-only) array, valid
        until the next query at another q (for the hot loop)."""
        self.update(q)
        return self._sites_view

    def kinematics_views(
        self, q: npt.ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """MuJoCo's own (read-only) arrays at q, valid until the next query at another q (for
        the hot loop): the sites' positions (n_sites, 3) [m] and orientations (n_sites, 9)
        (row-major), ``cdof`` (nv, 6) and ``subtree_com`` (n_bodies, 3) [m]."""
        self.update(q)
        return self._sites_view, self._frames_view, self._cdof_view, self._com_view

    def segments(self, q: npt.ArrayLike) -> np.ndarray:
        """(n_seg, 2, 3) world endpoints of the arm segments; ``segment_bodies`` tags them."""
        self.update(q)
        return self.data.site_xpos[self.segment_sites]

    def footprint(
        self, q: npt.ArrayLike, pointed: bool = True, alpha_mp: float = 40.0 * _DEG
    ) -> np.ndarray:
        """(4 or 5, 2, 2) safety-polygon edges of the base in the world plane (Fig. 2).

        Args:
            q: Configuration.
            pointed: The five-segment pointed outline (Fig. 2b) or the rectangle (Fig. 2a).
            alpha_mp: Angle α_mp of the pointed front in [rad]; must exceed atan(D/L).
        """
        q = self.check_q(q)
        c, s = math.cos(q[2]), math.sin(q[2])
        return self.outline_edges(pointed, alpha_mp) @ np.array([[c, s], [-s, c]]) + q[:2]

    def outline_edges(self, pointed: bool = True, alpha_mp: float = 40.0 * _DEG) -> np.ndarray:
        """(4 or 5, 2, 2) the safety polygon's edges in the base frame (read-only, cached)."""
        # Equal keys find each other: (1, np.float64(0.7)) finds the (True, 0.7) stored.
        edges = self._outlines.get((pointed, alpha_mp))
        if edges is None:  # validated once per shape, then reused every tick
            edges = polygon_edges(self.base.outline(pointed, alpha_mp))
            edges.setflags(write=False)
            self._outlines[(bool(pointed), float(alpha_mp))] = edges
        return edges

    def integrate(
        self, q: npt.ArrayLike, u: npt.ArrayLike, dt: float, check: bool = True
    ) -> np.ndarray:
        """Exact step: the base on an arc (straight line as ω → 0), the arm joints linearly.

        Args:
            q: (nq,) configuration.
            u: (nu,) velocity ``[v, ω, q̇_1 … q̇_n]`` in [m/s, rad/s, rad/s …].
            dt: Step in [s] (negative integrates backwards).
            check: Validate q and u (False: they are finite float arrays of the right sizes
                already, as in the simulator's loop, which integrates its own state with the
                controller's guarded command).
        """
        q, u = (self.check_q(q), self.check_u(u)) if check else (np.asarray(q), np.asarray(u))
        out = np.empty(len(q))
        _integrate_into(q, u, float(dt), out)
        return out

    def inverse_kinematics(
        self,
        pose_target: npt.ArrayLike,
        q_seed: npt.ArrayLike | None = None,
        tol: float = 1e-10,
        max_iter: int = 200,
    ) -> np.ndarray:
        """Arm posture putting the end effector at ``pose_target`` with the base fixed.

        Damped Newton iterations on the MuJoCo Jacobian of the arm joints.

        Args:
            pose_target: 4×4 target transform ``T_world_ee``.
            q_seed: (nq,) start configuration; the base part is kept. ``home`` if omitted.
            tol: Stop when the pose error (Eq. 18, m and rad) is below this norm.
            max_iter: Iteration budget.

        Raises:
            MmqpError: if the target is not reached within ``max_iter`` iterations.
        """
        T_target = np.asarray(pose_target, dtype=float)
        if T_target.shape != (4, 4) or not np.all(np.isfinite(T_target)):
            raise InvalidInputError(
                f"pose_target must be a finite 4x4 matrix, got {T_target.shape}"
            )
        q = self.home.copy() if q_seed is None else self.check_q(q_seed).copy()
        for _ in range(max_iter):
            T = self.ee_pose(q)
            error = np.concatenate(
                [T_target[:3, 3] - T[:3, 3], orientation_error(T[:3, :3], T_target[:3, :3])]
            )
            if np.linalg.norm(error) < tol:
                return q
            J = self.ee_jacobian(q)[:, 2:]
            q[3:] += J.T @ np.linalg.solve(J @ J.T + 1e-8 * np.eye(6), error)
        # The message says whether the target is out of the arm's reach: farther from the
        # first arm joint than the chain of joint anchors and the tool site can stretch.
        self.update(q)
        chain = np.vstack([self.data.xanchor[3:], self.data.site_xpos[self._ee_id]])
        reach = float(np.sum(np.linalg.norm(np.diff(chain, axis=0), axis=1)))
        far = float(np.linalg.norm(T_target[:3, 3] - chain[0]))
        where = (
            f"the target is out of reach: {far:.3f} m from the shoulder, the arm reaches at "
            f"most {reach:.3f} m; move the base start or the target"
            if far > reach
            else f"the target is within reach ({far:.3f} m of at most {reach:.3f} m) but was "
            "not reached from this seed, or its orientation is not attainable; try another "
            "q_seed or orientation"
        )
        raise MmqpError(
            f"inverse kinematics did not converge to the target within {max_iter} iterations (pose "
            f"error {np.linalg.norm(error):.2e}): {where}"
        )


@kernel(numba.void(array_in(1), array_in(1), numba.float64, numba.float64[::1]))
def _integrate_into(
    q: np.ndarray, u: np.ndarray, dt: float, out: np.ndarray
) -> None:  # pragma: no cover (compiled)
    """:meth:`Robot.integrate` of float arrays q (3 + n,) and u (2 + n,), written into
    ``out`` (3 + n,): :func:`~mmqp.geometry.unicycle.base_step`, then q_i + q̇_i·dt for each
    arm joint (a product and a sum, as Python's floats: one compiled call a tick)."""
    if u.size != q.size - 1 or out.size != q.size:
        raise ValueError("integrate: q (3 + n,), u (2 + n,) and out (3 + n,) do not match")
    out[0], out[1], out[2] = base_step(q[0], q[1], q[2], u[0], u[1], dt)
    for i in range(3, q.size):
        out[i] = q[i] + u[i - 1] * dt
