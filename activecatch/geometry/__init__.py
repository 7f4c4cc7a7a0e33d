"""The eyes' geometry: one FEG camera (gimbal), stereo triangulation and aiming
(stereo, 3.2.2, A.3, A.4) and object orientation from two blobs (orientation, 3.2.3)."""

from activecatch.geometry.gimbal import Projection, camera_pose, line_of_sight, pixel_ray, project
from activecatch.geometry.orientation import AxisEstimate, object_axis
from activecatch.geometry.stereo import (
    CartesianMotion,
    Jacobian,
    JointAngles,
    JointMotion,
    StereoPoint,
    aim,
    aim_general,
    aim_jacobian,
    cartesian_motion,
    compensate_focal_points,
    joint_motion,
    servo_exact,
    servo_small_angle,
    triangulate,
    triangulate_general,
    triangulate_rays,
    triangulation_jacobian,
)

__all__ = [
    "AxisEstimate",
    "CartesianMotion",
    "Jacobian",
    "JointAngles",
    "JointMotion",
    "Projection",
    "StereoPoint",
    "aim",
    "aim_general",
    "aim_jacobian",
    "camera_pose",
    "cartesian_motion",
    "compensate_focal_points",
    "joint_motion",
    "line_of_sight",
    "object_axis",
    "pixel_ray",
    "project",
    "servo_exact",
    "servo_small_angle",
    "triangulate",
    "triangulate_general",
    "triangulate_rays",
    "triangulation_jacobian",
]
