"""Simulated Rethink Baxter for robot-assisted ergonomics (numpy only).

Layers call only downwards: this package imports nothing else from ergoglove; the
assistant drives it through ``RobotInterface``. See docs/robot.md.
"""

from .baxter_kinematics import (
    ELECTRIC_GRIPPER_OFFSET_Z,
    GRIPPER_OFFSET_Z,
    JOINT_LOWER,
    JOINT_SUFFIXES,
    JOINT_UPPER,
    JOINT_VELOCITY_LIMITS,
    NEUTRAL_POSE,
    ArmKinematics,
    IKResult,
    Side,
)
from .baxter_robot import DEFAULT_HOLD_POSE, BaxterConfig, BaxterRobot
from .interface import (
    DEFAULT_T_BASE_BODY,
    MoveResult,
    MoveState,
    RobotInterface,
    WorkpiecePose,
    body_to_base,
)
from .limb import (
    DEFAULT_COMMAND_TIMEOUT_S,
    DEFAULT_SPEED_RATIO,
    JOINT_ANGLE_TOLERANCE,
    Baxter,
    EndpointPose,
    JointMoveResult,
    Limb,
    Point,
    Quaternion,
)
from .planner import JointTrajectory, PlannedMove, plan_workpiece_move
from .safety import (
    COLLABORATIVE_SPEED_MPS,
    IssueCode,
    SafetyConfig,
    SafetyIssue,
    SafetyVerdict,
    check_command,
)
from .screen import (
    ACTION_LEVEL_COLOURS,
    SCREEN_HEIGHT,
    SCREEN_WIDTH,
    action_level_for_score,
    render_score_card,
    write_score_card_png,
)
from .workpiece import Target, Workpiece, study_box

__all__ = [
    "ACTION_LEVEL_COLOURS",
    "COLLABORATIVE_SPEED_MPS",
    "DEFAULT_COMMAND_TIMEOUT_S",
    "ELECTRIC_GRIPPER_OFFSET_Z",
    "GRIPPER_OFFSET_Z",
    "DEFAULT_HOLD_POSE",
    "DEFAULT_SPEED_RATIO",
    "DEFAULT_T_BASE_BODY",
    "JOINT_ANGLE_TOLERANCE",
    "JOINT_LOWER",
    "JOINT_SUFFIXES",
    "JOINT_UPPER",
    "JOINT_VELOCITY_LIMITS",
    "NEUTRAL_POSE",
    "SCREEN_HEIGHT",
    "SCREEN_WIDTH",
    "ArmKinematics",
    "Baxter",
    "BaxterConfig",
    "BaxterRobot",
    "EndpointPose",
    "IKResult",
    "IssueCode",
    "JointMoveResult",
    "JointTrajectory",
    "Limb",
    "MoveResult",
    "MoveState",
    "PlannedMove",
    "Point",
    "Quaternion",
    "RobotInterface",
    "SafetyConfig",
    "SafetyIssue",
    "SafetyVerdict",
    "Side",
    "Target",
    "Workpiece",
    "WorkpiecePose",
    "action_level_for_score",
    "body_to_base",
    "check_command",
    "plan_workpiece_move",
    "render_score_card",
    "study_box",
    "write_score_card_png",
]
