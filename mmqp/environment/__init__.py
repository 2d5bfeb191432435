"""The robot's surroundings beyond point obstacles: scene MJCF geoms and point clouds.

The names are imported on first use (PEP 562): a scenario file's cloud sources
(:mod:`mmqp.environment.clouds`) load without MuJoCo or the compiled kernels.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .scene import SCENE_TYPES, Scene
    from .scene_distances import SceneDistances
    from .surroundings import INFLUENCE_DISTANCE, Surroundings, TickObstacles, Witnesses

_LOCATIONS = {
    "SCENE_TYPES": "scene",
    "Scene": "scene",
    "SceneDistances": "scene_distances",
    "Witnesses": "surroundings",
    "INFLUENCE_DISTANCE": "surroundings",
    "Surroundings": "surroundings",
    "TickObstacles": "surroundings",
}

__all__ = [
    "INFLUENCE_DISTANCE",
    "SCENE_TYPES",
    "Scene",
    "SceneDistances",
    "Surroundings",
    "TickObstacles",
    "Witnesses",
]


def __getattr__(name: str) -> Any:
    """The public name ``name``, its module imported on first use."""
    module = _LOCATIONS.get(name)
    if module is None:
        raise AttributeError(f"module 'mmqp.environment' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LOCATIONS])
