"""A scene MJCF file: its static geoms (boxes, cylinders, capsules, spheres, planes, meshes) as obstacles."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ..errors import InvalidInputError, as_vector, unknown_name

_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
#: Geom types a scene may hold (height fields and SDFs are refused).
SCENE_TYPES = {
    int(mujoco.mjtGeom.mjGEOM_PLANE): "plane",
    int(mujoco.mjtGeom.mjGEOM_SPHERE): "sphere",
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): "capsule",
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): "ellipsoid",
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): "cylinder",
    int(mujoco.mjtGeom.mjGEOM_BOX): "box",
    int(mujoco.mjtGeom.mjGEOM_MESH): "mesh",
}


def load_spec(path: Path) -> mujoco.MjSpec:
    """The MjSpec of a scene file, or an InvalidInputError naming the file."""
    if not path.is_file():
        raise InvalidInputError(f"scene MJCF file '{path}' does not exist")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:
        raise InvalidInputError(f"MuJoCo could not load the scene '{path}': {exc}") from exc


class Scene:
    """The static obstacles of a scene MJCF file, posed at its default configuration.

    Every geom of the file is an obstacle except the floor (a plane facing up at z ≤ 0, which
    the base stands on) and visual-only geoms (``contype = conaffinity = 0``). A mocap body
    (with its subtree) may be moved, translated from its pose in the file (:meth:`move`).

    Args:
        path: The MJCF file (its meshes and textures relative to it, as MuJoCo resolves them).

    Raises:
        InvalidInputError: a missing or unloadable file, a body with a joint (a scene's bodies
            are static or mocap), or a geom type other than :data:`SCENE_TYPES`.

    Attributes:
        path: The file.
        model: Its compiled model (for rendering it; read-only by convention).
        geom_ids: (G,) int ids in ``model`` of the obstacle geoms.
        names: Their names (``geom <id>`` for unnamed ones).
        movers: The mocap bodies' names, in the order of ``position`` and ``velocity``.
        position: (k, 3) each mocap body's position in [m] (the file's until moved).
        velocity: (G, 3) each obstacle geom's velocity in [m/s] (its mocap body's; zero for
            the static ones).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        spec = load_spec(self.path)
        try:
            model = spec.compile()
        except ValueError as exc:
            raise InvalidInputError(
                f"MuJoCo could not compile the scene '{self.path}': {exc}"
            ) from exc
        self.model = model
        for body in range(1, model.nbody):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body {body}"
            if model.body_jntnum[body]:
                raise InvalidInputError(
                    f"scene '{self.path}': body '{name}' has a joint; scene bodies must be "
                    "static or mocap (moved along a timing law: [[environment.bodies]])"
                )
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        keep = []
        for g in range(model.ngeom):
            kind = int(model.geom_type[g])
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}"
            if kind not in SCENE_TYPES:
                raise InvalidInputError(
                    f"scene '{self.path}': geom '{name}' has type {kind}; expected one of "
                    f"{sorted(SCENE_TYPES.values())}"
                )
            if model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0:
                continue  # visual only
            normal = data.geom_xmat[g].reshape(3, 3)[:, 2]
            if kind == _PLANE and normal[2] > 1.0 - 1e-9 and data.geom_xpos[g, 2] <= 1e-9:
                continue  # the floor
            keep.append(g)
        self.geom_ids = np.array(keep, dtype=np.int64)
        self.names = [
            mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom {g}" for g in keep
        ]
        self.xpos = data.geom_xpos[self.geom_ids].copy()  # (G, 3) [m]
        self.xmat = data.geom_xmat[self.geom_ids].reshape(-1, 3, 3).copy()  # (G, 3, 3)
        aabb = model.geom_aabb[self.geom_ids]  # (G, 6): centre offset, half sizes (geom frame)
        #: (G, 3) each geom's bounding-box centre in the world [m] and (G, 3) half extents.
        self.box_centre = self.xpos + np.einsum("gij,gj->gi", self.xmat, aabb[:, :3])
        self.box_half = aabb[:, 3:].copy()
        self.is_plane = model.geom_type[self.geom_ids] == _PLANE
        self.box_centre[self.is_plane] = self.xpos[self.is_plane]
        roots = model.body_rootid[model.geom_bodyid[self.geom_ids]]  # (G,) child of the world
        mocap = [int(b) for b in range(model.nbody) if model.body_mocapid[b] >= 0]
        self.movers = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in mocap]
        self._mover_of = np.array([mocap.index(r) if r in mocap else -1 for r in roots.tolist()])
        self._home = model.body_pos[mocap].copy()  # (k, 3): a mocap body is the world's child
        self.position = self._home.copy()
        self._xpos_home, self._centre_home = self.xpos.copy(), self.box_centre.copy()
        self.velocity = np.zeros((len(keep), 3))

    def move(self, body: str, position: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Put mocap body ``body`` at ``position`` (3,) [m] (translated from its pose in the
        file, its orientation kept), moving at ``velocity`` (3,) [m/s] (zero if omitted).

        Raises:
            UnknownNameError: ``body`` is not a mocap body of the scene.
            InvalidInputError: a position or velocity that is not a finite 3-vector.
        """
        if body not in self.movers:
            raise unknown_name("mocap body", body, self.movers)
        k = self.movers.index(body)
        self.position[k] = as_vector(position, 3, "position")
        shift = self.position[k] - self._home[k]
        mine = self._mover_of == k
        self.xpos[mine] = self._xpos_home[mine] + shift
        self.box_centre[mine] = self._centre_home[mine] + shift
        self.velocity[mine] = 0.0 if velocity is None else as_vector(velocity, 3, "velocity")

    @property
    def moving_geoms(self) -> np.ndarray:
        """(k,) indices (into ``geom_ids``) of the geoms that move with a mocap body."""
        return np.flatnonzero(self._mover_of >= 0)

    def outlines_xy(self) -> list[np.ndarray]:
        """Each non-plane geom's bounding box seen from above: a (k, 2) convex polygon in [m]
        (for a top view)."""
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)
        out = []
        for centre, rot, half, plane in zip(
            self.box_centre, self.xmat, self.box_half, self.is_plane, strict=True
        ):
            if not plane:
                corners = centre + (signs * half) @ rot.T  # (8, 3)
                out.append(convex_hull(corners[:, :2]))
        return out

    def __len__(self) -> int:
        """Number of obstacle geoms."""
        return len(self.geom_ids)

    def __repr__(self) -> str:
        return f"Scene('{self.path}', {len(self)} geoms)"


def convex_hull(points: np.ndarray) -> np.ndarray:
    """(k, 2) the counter-clockwise convex hull of (n, 2) points (Andrew's monotone chain)."""
    ordered = sorted({(round(float(x), 12), round(float(y), 12)) for x, y in points})
    if len(ordered) < 3:
        return np.array(ordered)

    def half(chain: list[tuple[float, float]]) -> list[tuple[float, float]]:
        hull: list[tuple[float, float]] = []
        for p in chain:
            while len(hull) >= 2:
                (ax, ay), (bx, by) = hull[-2], hull[-1]
                if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) > 0.0:
                    break
                hull.pop()
            hull.append(p)
        return hull

    lower, upper = half(ordered), half(ordered[::-1])
    return np.array(lower[:-1] + upper[:-1])
