"""Orientation of a slender object from the two blobs' major axes (3.2.3, Fig. 3-8).

Image angle convention: a blob's major-axis angle ``phi`` is measured from the
image +column axis toward image up, i.e. counter-clockwise as seen on screen
(rows grow downward, so a direction (d_col, d_row) has phi = atan2(-d_row, d_col)).
An axis is a line, so phi is meaningful modulo pi; :func:`image_axis_angle`
returns it in (-pi/2, pi/2].

Each camera's image line (through the blob centre, at angle phi) and its focal
point span a plane that contains the object's axis. Two such planes meet in a
line parallel to the axis: its direction is n1 x n2. When the planes are near
parallel (the axis lies near the plane through both focal points and the
object, the thesis's "special cases") the direction is ill-conditioned: the
result is then invalid and ``ambiguous``, with the angle between the normals.
The normals depend only on the cameras' orientations, so mount offsets (A.4)
move the planes but leave the direction unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from activecatch.config import DEFAULT, CameraModel
from activecatch.geometry import gimbal

HALF_BASELINE = DEFAULT.room.half_baseline
_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


@dataclass(frozen=True)
class AxisEstimate:
    """Unit axis direction in the FEG frame (None when not valid).

    The sign is fixed so that z >= 0 (ties: y >= 0, then x >= 0). ``normal_angle``
    is the angle between the two planes' normals folded into [0, pi/2] (rad).
    """

    axis: np.ndarray | None
    valid: bool
    ambiguous: bool
    normal_angle: float
    reason: str = ""


def image_axis_angle(pixel_a, pixel_b) -> float:
    """Image angle, in (-pi/2, pi/2], of the line from pixel_a to pixel_b (both (col, row))."""
    a = np.asarray(pixel_a, dtype=float)
    b = np.asarray(pixel_b, dtype=float)
    if a.shape != (2,) or b.shape != (2,):
        raise ValueError("pixels must have shape (2,) as (col, row)")
    d = b - a
    if not np.all(np.isfinite(d)) or not np.any(d):
        raise ValueError("pixels must be finite and distinct")
    phi = math.atan2(-d[1], d[0])
    if phi <= -math.pi / 2:
        phi += math.pi
    elif phi > math.pi / 2:
        phi -= math.pi
    return phi


def image_line_plane(
    angle: float,
    centre_px,
    tilt: float,
    pan: float,
    camera: int,
    camera_model: CameraModel = DEFAULT.camera,
    half_baseline: float = HALF_BASELINE,
    mount_offset=_ZERO3,
) -> tuple[np.ndarray, np.ndarray]:
    """Plane through a camera's focal point and an image line (3.2.3): (point p_feg, unit normal n_feg).

    The line passes through ``centre_px`` (col, row) at image angle ``angle``. In
    normalised camera coordinates the centre is m0 = ((col-cx)/fx, (row-cy)/fy, 1)
    and the line's direction (cos phi / fx, -sin phi / fy, 0); the normal is their
    cross product (which keeps non-square pixels right).
    """
    phi = float(angle)
    c = np.asarray(centre_px, dtype=float)
    if not math.isfinite(phi) or c.shape != (2,) or not np.all(np.isfinite(c)):
        raise ValueError("angle must be finite and centre_px a finite (col, row)")
    m0 = np.array([(c[0] - camera_model.cx) / camera_model.fx, (c[1] - camera_model.cy) / camera_model.fy, 1.0])
    d = np.array([math.cos(phi) / camera_model.fx, -math.sin(phi) / camera_model.fy, 0.0])
    n_cam = np.cross(m0, d)
    p_feg, R_feg_cam = gimbal.camera_pose(tilt, pan, camera, half_baseline, mount_offset)
    n_feg = R_feg_cam @ n_cam
    return p_feg, n_feg / np.linalg.norm(n_feg)


def _canonical_sign(u: np.ndarray) -> np.ndarray:
    for k in (2, 1, 0):
        if abs(u[k]) > 1e-12:
            return u if u[k] > 0 else -u
    return u


def object_axis(
    angles,
    q_feg,
    centres=None,
    camera_model: CameraModel = DEFAULT.camera,
    half_baseline: float = HALF_BASELINE,
    mount_offsets=None,
    min_plane_angle: float = math.radians(2.0),
) -> AxisEstimate:
    """Direction of an object's axis from both cameras' major-axis angles (3.2.3, Fig. 3-8).

    ``angles`` = (phi1, phi2) in the convention of this module, ``q_feg`` the four
    joint angles, ``centres`` the blob centres ((col, row) per camera; default the
    image centre, as when the eyes servo on the object). Invalid and ``ambiguous``
    when the planes' normals are within ``min_plane_angle`` of parallel.
    """
    phis = np.asarray(angles, dtype=float)
    q = np.asarray(q_feg, dtype=float)
    if phis.shape != (2,) or q.shape != (4,):
        raise ValueError(f"angles must have shape (2,) and q_feg (4,), got {phis.shape} and {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("q_feg must be finite")
    if centres is None:
        centres = ((camera_model.cx, camera_model.cy),) * 2
    if mount_offsets is None:
        mount_offsets = (_ZERO3, _ZERO3)
    _, n1 = image_line_plane(phis[0], centres[0], q[0], q[1], 1, camera_model, half_baseline, mount_offsets[0])
    _, n2 = image_line_plane(phis[1], centres[1], q[2], q[3], 2, camera_model, half_baseline, mount_offsets[1])
    cr = np.cross(n1, n2)
    s = float(np.linalg.norm(cr))
    angle = math.atan2(s, abs(float(n1 @ n2)))
    if angle < min_plane_angle:
        return AxisEstimate(
            None,
            False,
            True,
            angle,
            f"ambiguous: the two planes are {math.degrees(angle):.3f} deg from parallel",
        )
    return AxisEstimate(_canonical_sign(cr / s), True, False, angle)


def square_pixel_shape(aspect: float, angle: float, camera_model: CameraModel = DEFAULT.camera) -> tuple[float, float]:
    """A blob's aspect and major axis on a grid of square pixels (2.3, 3.2.3).

    The board takes its moments in pixel units, and the pixels are not square
    (fy = 1.25 fx, ``vision.packet``): a sphere then images as aspect ~1.25. The
    blob's second-moment ellipse (principal moments in the ratio aspect^2 : 1,
    major axis at ``angle``) is rescaled so that a pixel's height counts fx/fy of
    its width, i.e. into equal angles on the image. Returns (aspect on square
    pixels, the image angle *on the board's pixel grid* of that major axis), the
    latter for :func:`image_line_plane`, which takes pixel-grid angles.
    """
    a = float(aspect)
    phi = float(angle)
    if not (math.isfinite(a) and a >= 1.0 and math.isfinite(phi)):
        raise ValueError(f"need a finite aspect >= 1 and a finite angle, got {aspect!r}, {angle!r}")
    # covariance of the blob in (col, up) pixel units, up to scale
    c, s = math.cos(phi), math.sin(phi)
    R = np.array([[c, -s], [s, c]])
    C = R @ np.diag([a * a, 1.0]) @ R.T
    k = camera_model.fx / camera_model.fy  # one row spans k column widths of angle
    S = np.diag([1.0, k])
    ev, vec = np.linalg.eigh(S @ C @ S)
    a_sq = math.sqrt(max(ev[1], 1e-300) / max(ev[0], 1e-300))
    u = vec[:, 1]  # major axis, square units (col, up)
    angle_px = math.atan2(u[1] / k, u[0])  # back to pixel-grid units
    if angle_px <= -math.pi / 2:
        angle_px += math.pi
    elif angle_px > math.pi / 2:
        angle_px -= math.pi
    return max(a_sq, 1.0), angle_px


def floor_axis(
    views,
    camera_model: CameraModel = DEFAULT.camera,
    half_baseline: float = HALF_BASELINE,
    up_feg=(0.0, 0.0, 1.0),
) -> AxisEstimate:
    """Major axis of an object lying on the floor from one or both cameras (3.2.3, Fig. 3-8).

    ``views``: per camera that sees the object, (camera 1 or 2, image angle phi,
    blob centre (col, row), tilt, pan). Each camera's image line and focal point
    span a plane holding the axis (:func:`image_line_plane`); an object lying on
    the floor also has its axis level (normal to ``up_feg``, the floor's normal in
    the FEG frame, whose z is up). The axis is the level unit vector u minimising
    sum_k (n_k . u)^2: with one camera, the level line of its plane (so an object
    seen by one eye only, "Obstructed" in 3.4.1, still gets an axis); with two,
    the least-squares compromise, which stays well posed where the two planes are
    near parallel (the "special cases" of 3.2.3, :func:`object_axis`) as long as
    neither plane is itself near level. ``normal_angle`` reports the smallest
    angle between a plane and the floor; below 5 deg (choose) it is invalid.
    """
    up = np.asarray(up_feg, float)
    up = up / np.linalg.norm(up)
    e1 = np.cross(up, [1.0, 0.0, 0.0])
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.cross(up, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(up, e1)
    M = np.zeros((2, 2))
    tilt_min = math.pi / 2
    for cam, phi, centre, tilt, pan in views:
        _, n = image_line_plane(phi, centre, tilt, pan, int(cam), camera_model, half_baseline)
        m = np.array([n @ e1, n @ e2])
        tilt_min = min(tilt_min, math.atan2(float(np.linalg.norm(m)), abs(float(n @ up))))
        M += np.outer(m, m)
    if not views:
        return AxisEstimate(None, False, False, 0.0, "no camera sees the object")
    if tilt_min < math.radians(5.0):
        return AxisEstimate(None, False, True, tilt_min, "a camera's plane is near level: the axis is undetermined")
    w, v = np.linalg.eigh(M)
    u = v[0, 0] * e1 + v[1, 0] * e2
    return AxisEstimate(_canonical_sign(u / np.linalg.norm(u)), True, False, tilt_min)
