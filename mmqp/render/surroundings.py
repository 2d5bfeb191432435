"""The surroundings drawn into a frame: a scene file's geoms, spheres at their radius, the clouds."""

from __future__ import annotations

import functools
from pathlib import Path

import mujoco

from ..environment.scene import Scene
from ..scenario import Scenario
from .overlays import OBSTACLE_RGBA, add_geom

#: Colour of a cloud's points, and how many of them a frame shows at most (each is a geom).
CLOUD_RGBA = (0.85, 0.35, 0.10, 0.9)
CLOUD_SHOWN = 400
#: Radius of a drawn cloud point [m].
CLOUD_DOT = 0.012
_MESH = int(mujoco.mjtGeom.mjGEOM_MESH)
_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)


@functools.lru_cache(maxsize=8)
def _scene(path: Path) -> Scene:
    return Scene(path)


def add_scene_geoms(scene: mujoco.MjvScene, geometry: Scene) -> int:
    """Every obstacle geom of ``geometry`` in its own colour (a mesh as its bounding box, a
    plane as a thin slab of its drawn size); returns the number added."""
    model, added = geometry.model, 0
    for k, g in enumerate(geometry.geom_ids.tolist()):
        kind = int(model.geom_type[g])
        rgba = model.geom_rgba[g]
        size, pos, mat = model.geom_size[g], geometry.xpos[k], geometry.xmat[k]
        if kind == _MESH:
            kind, size = int(mujoco.mjtGeom.mjGEOM_BOX), geometry.box_half[k]
            pos = geometry.box_centre[k]
        elif kind == _PLANE:
            kind = int(mujoco.mjtGeom.mjGEOM_BOX)
            size = [size[0] or 5.0, size[1] or 5.0, 0.002]
        added += add_geom(scene, mujoco.mjtGeom(kind), size, pos, rgba, mat)
    return added


def add_surroundings(scene: mujoco.MjvScene, scenario: Scenario, t: float) -> int:
    """The scenario's scene geoms, its spheres' surfaces and (a sample of) its clouds at t [s]."""
    added = 0
    if scenario.environment is not None:
        geometry = _scene(scenario.environment)
        for body in scenario.scene_bodies:
            geometry.move(body.name, body.position(t))
        added += add_scene_geoms(scene, geometry)
    for obstacle in scenario.obstacles:
        if obstacle.radius > 0.0:
            centre = obstacle.position(t)
            added += add_geom(
                scene, mujoco.mjtGeom.mjGEOM_SPHERE, [obstacle.radius] * 3, centre, OBSTACLE_RGBA
            )
    points, _ = scenario.cloud_state(t)
    if points is not None:
        stride = max(1, len(points) // CLOUD_SHOWN)
        for point in points[::stride]:
            added += add_geom(
                scene, mujoco.mjtGeom.mjGEOM_SPHERE, [CLOUD_DOT] * 3, point, CLOUD_RGBA
            )
    return added
