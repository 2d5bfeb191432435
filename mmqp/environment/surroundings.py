"""Every obstacle kind reduced, each tick, to point obstacles: a cloud's and a scene's nearest points.

The controller's dampers and laws see points (with a radius for spheres); a scene's geoms and
a point cloud join them as the few points nearest to each robot part, found afresh each tick
(:class:`~mmqp.environment.scene_distances.SceneDistances`,
:func:`~mmqp.geometry.cloud.nearest_cloud_points`). Each point keeps an identity key from tick
to tick, so the r_min floor of its pairs follows the same part and geom or cloud slot.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np
import numpy.typing as npt

from .._jit import array_in, kernel
from ..errors import InvalidInputError, all_finite, as_points, check_positive
from ..geometry.cloud import nearest_cloud_points, voxel_downsample
from ..params import Params
from ..robot import Robot

if TYPE_CHECKING:
    from .scene import Scene
    from .scene_distances import SceneDistances

# A scene's distances (:mod:`~mmqp.environment.scene_distances`, five compiled kernels with
# the boxes') are imported by the first Surroundings with a scene: a run without one does not
# load them.

#: Distance [m] beyond which a scene geom or a cloud point is not seen by a part. A pair's
#: braking-aware damper binds only while the part can still approach faster than
#: √(2·a·(d − r_min)) allows; at 0.5 m that is above 1 m/s for the arm's points.
INFLUENCE_DISTANCE = 0.5
#: Keys of cloud slots and scene pairs start here (below: the caller's obstacles, by index).
CLOUD_KEYS = 1 << 40
SCENE_KEYS = 1 << 41


class Witnesses(NamedTuple):
    """Points standing for a tick's surroundings: each the nearest to one robot part.

    Attributes:
        xyz: (k, 3) the points in [m].
        keys: (k,) int64 identity of each (the same part and geom, or cloud slot, from tick to
            tick: the pair's r_min floor follows it).
    """

    xyz: np.ndarray
    keys: np.ndarray


NO_WITNESS = Witnesses(np.zeros((0, 3)), np.zeros(0, dtype=np.int64))


class TickObstacles(NamedTuple):
    """The tick's point obstacles: the caller's, then the witnesses of the surroundings.

    Attributes:
        xyz: (n + k, 3) positions in [m].
        velocity: (n + k, 3) velocities in [m/s].
        radius: (n + k,) radii in [m] (0 for the witnesses), or None: all points.
        keys: (n + k,) int64 identities (the caller's obstacles: their index).
        n_given: n, how many the caller gave.
    """

    xyz: np.ndarray
    velocity: np.ndarray
    radius: np.ndarray | None
    keys: np.ndarray
    n_given: int


class Surroundings:
    """What a tick adds to the caller's obstacles: a scene's geoms and a point cloud.

    Args:
        robot: The robot.
        params: The base outline's shape.
        scene: The static scene, if any.
        voxel: Edge of the cubes a cloud is downsampled to in [m] (each cube's centroid);
            none if omitted.
        cutoff: :data:`INFLUENCE_DISTANCE` by default, in [m].

    Raises:
        InvalidInputError: a voxel or cut-off that is not a positive number.
    """

    def __init__(
        self,
        robot: Robot,
        params: Params,
        scene: Scene | None = None,
        voxel: float | None = None,
        cutoff: float = INFLUENCE_DISTANCE,
    ) -> None:
        self.robot, self.params, self.scene = robot, params, scene
        self.voxel = None if voxel is None else check_positive(voxel, "voxel", " m")
        self.cutoff = check_positive(cutoff, "cutoff", " m")
        self._scene: SceneDistances | None = None
        if scene is not None:
            from .scene_distances import SceneDistances

            self._scene = SceneDistances(scene, robot, params)
        self._outline = robot.outline_edges(params.pointed, params.alpha_mp)
        self._keys = np.zeros(0, dtype=np.int64)

    def _given_keys(self, n: int) -> np.ndarray:
        """(n,) the caller's obstacles' keys 0 … n − 1 (read-only, made again when n changes)."""
        if self._keys.size != n:
            self._keys = np.arange(n, dtype=np.int64)
            self._keys.setflags(write=False)
        return self._keys

    def cloud(
        self, q: np.ndarray, points: np.ndarray, velocity: np.ndarray | None
    ) -> tuple[Witnesses, np.ndarray]:
        """Each part's nearest cloud point within the cut-off (once each; key: its slot), and
        its velocity [m/s] (``velocity`` (3,) or (p, 3); zero if None)."""
        robot = self.robot
        per_point = velocity is not None and velocity.ndim == 2
        if self.voxel is not None:
            rows = np.hstack([points, velocity]) if per_point else points  # type: ignore[list-item]
            rows = voxel_downsample(rows, self.voxel)
            points = np.ascontiguousarray(rows[:, :3])
            if per_point:
                velocity = rows[:, 3:]
        segments = robot.site_positions_view(q)[robot.segment_sites]
        p_ee = robot.data.site_xpos[robot.ee_site_id]
        x, y, theta = q[:3].tolist()
        near = nearest_cloud_points(
            points, segments, self._outline, (x, y, theta), robot.base.height, p_ee, self.cutoff
        )
        index = near.point.tolist()
        slots = [j for j, i in enumerate(index) if i >= 0 and i not in index[:j]]
        if not slots:
            return NO_WITNESS, np.zeros((0, 3))
        chosen = [index[j] for j in slots]
        found = Witnesses(points[chosen], CLOUD_KEYS + np.array(slots, dtype=np.int64))
        if velocity is None:
            return found, np.zeros((len(chosen), 3))
        return found, velocity[chosen] if per_point else np.tile(velocity, (len(chosen), 1))

    def reduce(
        self,
        q: np.ndarray,
        obstacles: np.ndarray,
        velocity: np.ndarray,
        radius: np.ndarray | None,
        points: np.ndarray | None,
        points_velocity: np.ndarray | None,
    ) -> TickObstacles:
        """The caller's (validated) obstacles and the surroundings' witnesses at q.

        Args:
            q: (nq,) configuration (the robot's kinematics computed at q).
            obstacles, velocity: (n, 3) the caller's obstacles [m] and velocities [m/s].
            radius: (n,) their radii [m], or None.
            points: (p, 3) the tick's point cloud [m] (validated), or None.
            points_velocity: (3,) the cloud's velocity or (p, 3) its points' in [m/s], or
                None: at rest.
        """
        n = len(obstacles)
        keys = self._given_keys(n)
        if self._scene is None and (points is None or not len(points)):
            return TickObstacles(obstacles, velocity, radius, keys, n)  # no other source
        found: list[tuple[Witnesses, np.ndarray]] = []  # each source's witnesses and velocities
        if self._scene is not None:
            found.append(self._scene.witnesses(q, self.cutoff, SCENE_KEYS))
        if points is not None and len(points):
            found.append(self.cloud(q, points, points_velocity))
        found = [(w, v) for w, v in found if len(w.keys)]
        if not found:  # the caller's obstacles alone, as they are
            return TickObstacles(obstacles, velocity, radius, keys, n)
        if not n and len(found) == 1:  # one source's witnesses alone, as they are
            witnesses, speeds = found[0]
            radius = None if radius is None else np.zeros(len(witnesses.keys))  # points: 0
            return TickObstacles(witnesses.xyz, speeds, radius, witnesses.keys, 0)
        parts = [Witnesses(obstacles, keys), *(w for w, _ in found)]
        xyz = np.concatenate([p.xyz for p in parts])
        if radius is not None:
            radius = np.concatenate([radius, np.zeros(len(xyz) - n)])
        return TickObstacles(
            xyz,
            np.concatenate([velocity, *(v for _, v in found)]),
            radius,
            np.concatenate([p.keys for p in parts]),
            n,
        )


def check_radius(radius: npt.ArrayLike, n: int) -> np.ndarray:
    """(n,) obstacle radii in [m], finite and ≥ 0, else an InvalidInputError naming them."""
    array = np.asarray(radius, dtype=float).reshape(-1) if np.ndim(radius) else None
    if array is None:
        array = np.full(n, float(radius))  # type: ignore[arg-type]
    if array.shape != (n,):
        raise InvalidInputError(
            f"obstacles_radius must have one radius per obstacle ({n}), got shape {array.shape}"
        )
    if not all_finite(array) or (array < 0.0).any():
        raise InvalidInputError(f"obstacles_radius must be finite and >= 0 m, got {array}")
    return array


def check_cloud(
    points: npt.ArrayLike, velocity: npt.ArrayLike | None
) -> tuple[np.ndarray, np.ndarray | None]:
    """The cloud (p, 3) [m] and its velocity, (3,) or (p, 3) [m/s] (or None), validated."""
    cloud = as_points(points, "points")
    if velocity is None:
        return cloud, None
    v = np.asarray(velocity, dtype=float)
    if v.shape not in ((3,), cloud.shape) or not all_finite(v):
        raise InvalidInputError(
            f"points_velocity must be finite, of shape (3,) (the whole cloud) or {cloud.shape} "
            f"(each point) in m/s, got shape {v.shape}"
        )
    return cloud, v


def rekey(
    floor: tuple[np.ndarray, np.ndarray] | None, old: np.ndarray | None, new: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """The previous tick's r_min floors (pairs (n_old, m), end effector (n_old,)) moved to the
    rows of this tick's keys; −inf (no floor) for a key new this tick."""
    if floor is None or old is None:
        return floor
    if old.shape == new.shape and old.tobytes() == new.tobytes():
        return floor
    pairs, ee = floor
    if len(old) != len(pairs):
        return None
    return _rekey(pairs, ee, old, new)


@kernel(
    numba.types.Tuple((numba.float64[:, :], numba.float64[:]))(
        array_in(2), array_in(1), array_in(1, numba.int64), array_in(1, numba.int64)
    )
)
def _rekey(
    pairs: np.ndarray, ee: np.ndarray, old: np.ndarray, new: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover (compiled)
    """:func:`rekey` of floors whose rows match ``old``: each new key's row found by a scan
    (the keys are distinct; a tick has tens of them)."""
    moved_pairs = np.full((new.size, pairs.shape[1]), -np.inf)
    moved_ee = np.full(new.size, -np.inf)
    for i in range(new.size):
        for k in range(old.size):
            if old[k] == new[i]:
                moved_pairs[i] = pairs[k]
                moved_ee[i] = ee[k]
                break
    return moved_pairs, moved_ee
