"""Pure geometry and math of the paper: no MuJoCo, no mink, trivially testable."""

from .distances import (
    PartDistances,
    SegmentDistances,
    nearest_to_point,
    part_distances,
    point_in_polygon,
    point_polygon_distances,
    point_segment_distances,
    polygon_edges,
)
from .footprint import BaseGeometry
from .gains import Radii, gain_end_effector, gain_homogeneous, gain_repulsion, safety_radii
from .pinv import dls_damping_sq, dls_pinv, weighted_dls_null_projector, weighted_dls_pinv
from .rotations import (
    matrix_to_zyz,
    orientation_error,
    pose_to_vector,
    vector_to_pose,
    zyz_rate_matrix,
    zyz_to_matrix,
)
from .trajectories import BaseReference, EEReference, base_reference, ee_reference, quintic
from .unicycle import base_map, integrate_base, kanayama, wheel_matrix, wheel_speed_matrix

__all__ = [
    "BaseGeometry",
    "BaseReference",
    "EEReference",
    "PartDistances",
    "Radii",
    "SegmentDistances",
    "base_map",
    "base_reference",
    "dls_damping_sq",
    "dls_pinv",
    "ee_reference",
    "gain_end_effector",
    "gain_homogeneous",
    "gain_repulsion",
    "integrate_base",
    "kanayama",
    "matrix_to_zyz",
    "nearest_to_point",
    "orientation_error",
    "part_distances",
    "point_in_polygon",
    "point_polygon_distances",
    "point_segment_distances",
    "polygon_edges",
    "pose_to_vector",
    "quintic",
    "safety_radii",
    "vector_to_pose",
    "weighted_dls_null_projector",
    "weighted_dls_pinv",
    "wheel_matrix",
    "wheel_speed_matrix",
    "zyz_rate_matrix",
    "zyz_to_matrix",
]
