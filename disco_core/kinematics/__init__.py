"""Panda kinematics for the executor: Pinocchio model, DLS IK, coal collision checks, time
parametrisation and the safety filter. See docs/cell.md."""
from disco_core.kinematics.collision import CollisionChecker, grasp_region_mask
from disco_core.kinematics.panda import PANDA_ACC_LIMITS, IKResult, PandaKinematics
from disco_core.kinematics.planner import GraspPlan, GraspPlanner, PlannerConfig
from disco_core.kinematics.safety import (SafetyLimits, SafetyViolation, assert_safe, check_tcp_path,
                                          check_trajectory, tighten_limits)
from disco_core.kinematics.timing import Trajectory, parametrize, parametrize_segment

__all__ = [
    "CollisionChecker", "grasp_region_mask", "PANDA_ACC_LIMITS", "IKResult", "PandaKinematics",
    "GraspPlan", "GraspPlanner", "PlannerConfig", "SafetyLimits", "SafetyViolation", "assert_safe",
    "check_trajectory", "check_tcp_path", "tighten_limits", "Trajectory", "parametrize", "parametrize_segment",
]
