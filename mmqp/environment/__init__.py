"""The robot's surroundings beyond point obstacles: scene MJCF geoms and point clouds."""

from .scene import SCENE_TYPES, Scene
from .scene_distances import SceneDistances, Witnesses
from .surroundings import INFLUENCE_DISTANCE, Surroundings, TickObstacles

__all__ = [
    "INFLUENCE_DISTANCE",
    "SCENE_TYPES",
    "Scene",
    "SceneDistances",
    "Surroundings",
    "TickObstacles",
    "Witnesses",
]
