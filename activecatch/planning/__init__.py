"""Catching planners (thesis 4.3-4.7): catch point selection, arm paths,
Talon orientation and closing time."""

from activecatch.planning.catch_point import (
    BallPath,
    CatchPlan,
    CatchPointParams,
    CatchPointPlanner,
    ParabolicBallPath,
    Reason,
    WorkspaceLimits,
    ball_path_from_constants,
    closest_approach_time,
)
from activecatch.planning.paths import (
    ACCEL_LIMIT,
    CubicPath,
    PostCatchParams,
    PostCatchPath,
    SecondOrderFilterParams,
    SecondOrderFilterPath,
    clamp_acceleration,
    cubic_coefficients,
    plan_cubic_path,
)
from activecatch.planning.talon import (
    close_command_time,
    closing_direction_wam,
    forearm_angle,
    should_close,
    velocity_in_hand_frame,
)

__all__ = [
    "ACCEL_LIMIT",
    "BallPath",
    "CatchPlan",
    "CatchPointParams",
    "CatchPointPlanner",
    "CubicPath",
    "ParabolicBallPath",
    "PostCatchParams",
    "PostCatchPath",
    "Reason",
    "SecondOrderFilterParams",
    "SecondOrderFilterPath",
    "WorkspaceLimits",
    "ball_path_from_constants",
    "clamp_acceleration",
    "close_command_time",
    "closest_approach_time",
    "closing_direction_wam",
    "cubic_coefficients",
    "forearm_angle",
    "plan_cubic_path",
    "should_close",
    "velocity_in_hand_frame",
]
