"""QP tasks (``mink.Task``) and limits (``mink.Limit``) of mmqp, one class per module."""

from .damper_limit import DamperPair, ObstacleDamperLimit
from .end_effector_task import EndEffectorTask
from .joint_room_limit import JointRoomLimit
from .nonholonomic_task import NonholonomicTask
from .point_velocity_task import PointVelocityTask
from .velocity_limit import UnicycleVelocityLimit
from .velocity_target_task import VelocityTargetTask

__all__ = [
    "DamperPair",
    "EndEffectorTask",
    "JointRoomLimit",
    "NonholonomicTask",
    "ObstacleDamperLimit",
    "PointVelocityTask",
    "UnicycleVelocityLimit",
    "VelocityTargetTask",
]
