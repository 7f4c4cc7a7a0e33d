"""Camera model of one Fast Eye Gimbal (FEG) in the FEG frame (3.2.2, Fig. 3-7, A.4).

Frames
------
* ``feg``: origin mid-baseline, x along the baseline toward camera 1, y forward
  (the line of sight at home), z up (``activecatch.config``).
* ``body``: the camera's gimbal link. At home it is parallel to ``feg``. It is
  ``R_feg_body = Rx(tilt) @ Rz(pan)``: tilt about the baseline (+x, positive
  looks up), then pan about the tilted +z (positive turns the line of sight
  toward -x). The line of sight is body +y.
* ``cam``: the pin-hole frame used for projection: x right (image columns), y
  down (image rows), z forward (the line of sight). ``R_body_cam`` is constant.

Camera 1 (joints theta1 tilt, theta2 pan) rotates about (+D, 0, 0), camera 2
(theta3, theta4) about (-D, 0, 0). A mount offset is the focal point's offset
from the centre of rotation, in the ``cam`` frame (A.4 and its footnote: along
the axis, off the pan axis, off the tilt axis; here ordered x right, y down,
z forward).

Degenerate projections (a point at or behind the focal plane) come back as an
explicit invalid :class:`Projection`; bad arguments raise ``ValueError``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from activecatch.checks import finite_vector
from activecatch.config import DEFAULT, CameraModel

HALF_BASELINE = DEFAULT.room.half_baseline  # D, 3.2.2

#: Columns are the cam axes (x right, y down, z forward) written in the body frame.
R_BODY_CAM = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])

_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


def _check_camera(camera: int) -> None:
    if camera not in (1, 2):
        raise ValueError(f"camera must be 1 or 2, got {camera!r}")


def _angle(v, name: str) -> float:
    x = float(v)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {x}")
    return x


def rotation_center(camera: int, half_baseline: float = HALF_BASELINE) -> np.ndarray:
    """Centre of rotation of a camera's gimbal in the FEG frame: (+D,0,0) or (-D,0,0) (Fig. 3-7)."""
    _check_camera(camera)
    return np.array([half_baseline if camera == 1 else -half_baseline, 0.0, 0.0])


def gimbal_rotation(tilt: float, pan: float) -> np.ndarray:
    """R_feg_body = Rx(tilt) @ Rz(pan): tilt about the baseline, then pan about the tilted z."""
    ct, st = math.cos(tilt), math.sin(tilt)
    cp, sp = math.cos(pan), math.sin(pan)
    # Rx(t) @ Rz(p) written out.
    return np.array(
        [
            [cp, -sp, 0.0],
            [ct * sp, ct * cp, -st],
            [st * sp, st * cp, ct],
        ]
    )


def sight_direction(tilt: float, pan: float) -> np.ndarray:
    """Unit line-of-sight direction in the FEG frame: (-sin pan, cos pan cos tilt, cos pan sin tilt).

    This is the direction whose angles eqs. 3.23-3.25 invert.
    """
    cp = math.cos(pan)
    return np.array([-math.sin(pan), cp * math.cos(tilt), cp * math.sin(tilt)])


def angles_of_direction(u_feg) -> tuple[float, float]:
    """(tilt, pan) whose line of sight is parallel to ``u_feg`` (the inverse of :func:`sight_direction`).

    tilt = atan2(u_z, u_y) and pan = atan2(-u_x, sqrt(u_y^2 + u_z^2)) (eqs. 3.23-3.25 for a
    direction). A direction along +/-x has no defined tilt: ValueError.
    """
    u = finite_vector(u_feg, 3, "u_feg")
    rho = math.hypot(u[1], u[2])
    if rho <= 1e-15 * max(1.0, abs(u[0])):
        raise ValueError("direction is along the baseline (x); tilt is undefined")
    return math.atan2(u[2], u[1]), math.atan2(-u[0], rho)


def camera_pose(
    tilt: float,
    pan: float,
    camera: int,
    half_baseline: float = HALF_BASELINE,
    mount_offset=_ZERO3,
) -> tuple[np.ndarray, np.ndarray]:
    """Pose of a camera in the FEG frame: (p_feg of the focal point, R_feg_cam).

    ``mount_offset`` is the focal point's offset from the centre of rotation in
    the cam frame (A.4, eqs. A.30-A.34).
    """
    tilt = _angle(tilt, "tilt")
    pan = _angle(pan, "pan")
    d_cam = finite_vector(mount_offset, 3, "mount_offset")
    R_feg_cam = _feg_cam_rotation(tilt, pan)
    p_feg = rotation_center(camera, half_baseline) + R_feg_cam @ d_cam
    return p_feg, R_feg_cam


def _feg_cam_rotation(tilt: float, pan: float) -> np.ndarray:
    """gimbal_rotation(tilt, pan) @ R_BODY_CAM written out, bit for bit: its columns are
    the body's x, -z and y axes. The product's zeros are +0.0 (its sums start from +0.0),
    hence the ``+ 0.0`` on every entry that can be zero (it leaves the others unchanged)."""
    ct, st = math.cos(tilt), math.sin(tilt)
    cp, sp = math.cos(pan), math.sin(pan)
    return np.array(
        [
            [cp + 0.0, 0.0, -sp + 0.0],
            [ct * sp + 0.0, st + 0.0, ct * cp + 0.0],
            [st * sp + 0.0, -ct + 0.0, st * cp + 0.0],
        ]
    )


def line_of_sight(
    tilt: float,
    pan: float,
    camera: int,
    half_baseline: float = HALF_BASELINE,
    mount_offset=_ZERO3,
) -> tuple[np.ndarray, np.ndarray]:
    """The camera's optical axis as a ray (origin = focal point, unit direction), FEG frame."""
    p_feg, R_feg_cam = camera_pose(tilt, pan, camera, half_baseline, mount_offset)
    return p_feg, R_feg_cam[:, 2].copy()


@dataclass(frozen=True)
class Projection:
    """A point seen by one camera.

    ``pixel`` is (col, row) in pixels (None when not ``valid``), ``depth`` the
    distance along the optical axis (m), ``in_view`` whether the pixel lies on
    the sensor. A point at or behind the focal plane is not valid.
    """

    pixel: np.ndarray | None
    depth: float
    valid: bool
    in_view: bool
    reason: str = ""


def project(
    p_feg,
    tilt: float,
    pan: float,
    camera: int,
    camera_model: CameraModel = DEFAULT.camera,
    half_baseline: float = HALF_BASELINE,
    mount_offset=_ZERO3,
    min_depth: float = 1e-6,
) -> Projection:
    """Pin-hole projection of a FEG-frame point into one camera's image (non-square pixels: fx != fy)."""
    p = finite_vector(p_feg, 3, "p_feg")
    c_feg, R_feg_cam = camera_pose(tilt, pan, camera, half_baseline, mount_offset)
    p_cam = R_feg_cam.T @ (p - c_feg)
    depth = float(p_cam[2])
    if depth <= min_depth:
        return Projection(None, depth, False, False, "point is at or behind the camera's focal plane")
    col = camera_model.cx + camera_model.fx * p_cam[0] / depth
    row = camera_model.cy + camera_model.fy * p_cam[1] / depth
    in_view = (-0.5 <= col <= camera_model.width - 0.5) and (-0.5 <= row <= camera_model.height - 0.5)
    return Projection(np.array([col, row]), depth, True, bool(in_view))


def pixel_ray_cam(col: float, row: float, camera_model: CameraModel = DEFAULT.camera) -> np.ndarray:
    """Unit direction, in the cam frame, of the ray through pixel (col, row)."""
    m = np.array(
        [
            (_angle(col, "col") - camera_model.cx) / camera_model.fx,
            (_angle(row, "row") - camera_model.cy) / camera_model.fy,
            1.0,
        ]
    )
    return m / np.linalg.norm(m)


def pixel_ray(
    col: float,
    row: float,
    tilt: float,
    pan: float,
    camera: int,
    camera_model: CameraModel = DEFAULT.camera,
    half_baseline: float = HALF_BASELINE,
    mount_offset=_ZERO3,
) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`project`: the ray (focal point, unit direction) in the FEG frame through a pixel."""
    c_feg, R_feg_cam = camera_pose(tilt, pan, camera, half_baseline, mount_offset)
    return c_feg, R_feg_cam @ pixel_ray_cam(col, row, camera_model)
