"""QP tasks (``mink.Task``) and limits (``mink.Limit``) of mmqp, one class per module."""

from .acceleration_limit import AccelerationLimit
from .braking_joint_limit import BrakingJointLimit
from .damper_limit import DamperPair, ObstacleDamperLimit
from .end_effector_task import EndEffectorTask, clik_target
from .joint_room_limit import JointRoomLimit
from .metric_task import MetricTask, metric_cost
from .nonholonomic_task import NonholonomicTask
from .point_velocity_task import PointVelocityTask
from .self_collision_limit import SelfCollisionLimit
from .velocity_limit import UnicycleVelocityLimit
from .velocity_target_task import VelocityTargetTask
from .velocity_task import VelocityTask, build_ik, set_dt

__all__ = [
    "AccelerationLimit",
    "BrakingJointLimit",
    "DamperPair",
    "EndEffectorTask",
    "JointRoomLimit",
    "MetricTask",
    "NonholonomicTask",
    "ObstacleDamperLimit",
    "PointVelocityTask",
    "SelfCollisionLimit",
    "UnicycleVelocityLimit",
    "VelocityTargetTask",
    "VelocityTask",
    "build_ik",
    "clik_target",
    "metric_cost",
    "set_dt",
]
