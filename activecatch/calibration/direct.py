"""Direct mapping from FEG joint space to WAM Cartesian space (6.2.1).

Each camera is calibrated on its own from its two joint angles and the WAM
positions of the ball it was centred on: no FEG Cartesian frame and no
assumption that the gimbals are parallel or level (3.3.1's mounting
constraints). Unknowns per camera:

* ``p_wam_center``: the gimbal's centre of rotation in the WAM frame (3);
* ``R_wam_base``: the orientation of the gimbal base, the frame in which the
  gimbal's line of sight is ``Rx(tilt) Rz(pan) y`` (3, as a rotation vector);
* optionally ``pan_offset``, the pan encoder's zero error (true pan =
  measured pan + pan_offset).

The pan offset is identifiable but weakly so over a workspace seen within a
small range of tilt: it trades against a base rotation about the tilted pan
axis with little change in the predicted lines of sight. With noisy data the
individual parameters then wander (tenths of a degree) while the mapping stays
good, so it is off by default (``fit_pan_offset=False``: the base rotation
absorbs most of it).

A tilt zero error is not a separate unknown: Rx(tilt + d) = Rx(d) Rx(tilt), so it
is exactly a rotation of the base about its tilt axis and is absorbed in
``R_wam_base``.

Residuals are angular: the WAM point written in the camera frame gives
(atan2(x, z), atan2(y, z)), the horizontal and vertical angles by which the
line of sight misses it (rad). The start comes from a linear solve (each
observation gives p_i x (M u_i) - N u_i = 0, linear in M ~ R and N ~ [c]x R;
M is projected onto SO(3) and c solved given R), then
``scipy.optimize.least_squares`` refines it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from activecatch.config import DEFAULT, RoomLayout
from activecatch.geometry import gimbal
from activecatch.geometry.stereo import StereoPoint, triangulate_rays

_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


@dataclass(frozen=True)
class CameraCalibration:
    """One camera's pose in the WAM frame (6.2.1 direct mapping) and the fit's quality.

    ``rms_angle`` and ``max_angle`` are the angular residuals (rad) over the
    ``n_points`` observations; they are 0 for a pose built by hand.
    """

    camera: int
    R_wam_base: np.ndarray
    p_wam_center: np.ndarray
    pan_offset: float = 0.0
    mount_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rms_angle: float = 0.0
    max_angle: float = 0.0
    n_points: int = 0
    success: bool = True
    message: str = ""

    def camera_pose(self, tilt: float, pan: float) -> tuple[np.ndarray, np.ndarray]:
        """(p_wam of the focal point, R_wam_cam) at measured joint angles."""
        R_wam_cam = self.R_wam_base @ gimbal.gimbal_rotation(tilt, pan + self.pan_offset) @ gimbal.R_BODY_CAM
        return self.p_wam_center + R_wam_cam @ self.mount_offset, R_wam_cam

    def line_of_sight(self, tilt: float, pan: float) -> tuple[np.ndarray, np.ndarray]:
        """The optical axis (origin, unit direction) in the WAM frame at measured joint angles."""
        p, R = self.camera_pose(tilt, pan)
        return p, R[:, 2].copy()

    def angular_error(self, tilt: float, pan: float, p_wam) -> float:
        """Angle (rad) between the line of sight at (tilt, pan) and the direction to ``p_wam``."""
        o, u = self.line_of_sight(tilt, pan)
        v = np.asarray(p_wam, dtype=float) - o
        return math.atan2(float(np.linalg.norm(np.cross(u, v))), float(u @ v))

    def aim(self, p_wam, tol: float = 1e-13, max_iter: int = 50) -> tuple[float, float]:
        """Measured (tilt, pan) that centre ``p_wam`` (the inverse map; fixed point if offset).

        Raises ValueError when the point lies on the tilt axis or behind the camera.
        """
        p = np.asarray(p_wam, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError("p_wam must be a finite (3,) vector")
        tilt, pan_true = gimbal.angles_of_direction(self.R_wam_base.T @ (p - self.p_wam_center))
        for _ in range(max_iter):
            c, _ = self.camera_pose(tilt, pan_true - self.pan_offset)
            t_new, p_new = gimbal.angles_of_direction(self.R_wam_base.T @ (p - c))
            step = max(abs(t_new - tilt), abs(p_new - pan_true))
            tilt, pan_true = t_new, p_new
            if step < tol:
                break
        else:
            raise ValueError("aim did not converge: mount offset too large for the distance")
        return tilt, pan_true - self.pan_offset


def nominal_calibration(camera: int, layout: RoomLayout = DEFAULT.room) -> CameraCalibration:
    """The pose the room layout implies: gimbal bases parallel to the FEG frame (3.2.1, config.RoomLayout).

    R_wam_feg = R_world_wam^T R_world_feg and p_wam_feg is the FEG origin in
    the WAM frame.
    """
    R = layout.R_world_wam.T @ layout.R_world_feg
    p_wam_feg = layout.world_to_wam(layout.p_world_feg)
    c = p_wam_feg + R @ gimbal.rotation_center(camera, layout.half_baseline)
    return CameraCalibration(camera, R.copy(), c)


def _observations(joint_angles, wam_points) -> tuple[np.ndarray, np.ndarray]:
    q = np.asarray(joint_angles, dtype=float)
    p = np.asarray(wam_points, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2 or p.ndim != 2 or p.shape[1] != 3 or q.shape[0] != p.shape[0]:
        raise ValueError(f"joint_angles must be N x 2 (tilt, pan) and wam_points N x 3, got {q.shape} and {p.shape}")
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(p))):
        raise ValueError("joint angles and points must be finite")
    return q, p


def _sight_dirs(tilt: np.ndarray, pan: np.ndarray) -> np.ndarray:
    """Rows: line-of-sight directions in the base frame, Rx(tilt) Rz(pan) y."""
    cp = np.cos(pan)
    return np.column_stack([-np.sin(pan), cp * np.cos(tilt), cp * np.sin(tilt)])


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _linear_start(u: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear pose from lines: p_i x (M u_i) - N u_i = 0, then R = proj_SO3(M), c | R."""
    rows = []
    for ui, pi in zip(u, p):
        K = np.kron(ui[None, :], np.eye(3))  # vec(M u) = (u^T kron I) vec(M), column-major vec
        rows.append(np.hstack([_skew(pi) @ K, -K]))
    A = np.vstack(rows)
    _, _, Vt = np.linalg.svd(A)
    M = Vt[-1, :9].reshape(3, 3, order="F")
    if np.linalg.det(M) < 0:
        M = -M
    U, _, Wt = np.linalg.svd(M)
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Wt)]) @ Wt
    v = u @ R.T
    A_c = np.vstack([_skew(vi) for vi in v])
    b_c = np.concatenate([_skew(vi) @ pi for vi, pi in zip(v, p)])
    c = np.linalg.lstsq(A_c, b_c, rcond=None)[0]
    return R, c


def _angular_residuals(R_wam_base, c, pan_offset, mount_offset, q, p) -> np.ndarray:
    tilt, pan = q[:, 0], q[:, 1] + pan_offset
    ct, st, cp, sp = np.cos(tilt), np.sin(tilt), np.cos(pan), np.sin(pan)
    # Camera axes in the base frame, per point: x = Rx Rz x, y_cam = -(Rx Rz z), z_cam = Rx Rz y.
    x_b = np.column_stack([cp, ct * sp, st * sp])
    z_b = np.column_stack([-sp, ct * cp, st * cp])
    up_b = np.column_stack([np.zeros_like(tilt), -st, ct])
    d = (p - c) @ R_wam_base  # rows: R^T (p - c), the points in the base frame
    if np.any(mount_offset):
        d = d - (mount_offset[0] * x_b - mount_offset[1] * up_b + mount_offset[2] * z_b)
    ex = np.einsum("ij,ij->i", d, x_b)
    ey = -np.einsum("ij,ij->i", d, up_b)
    ez = np.einsum("ij,ij->i", d, z_b)
    return np.concatenate([np.arctan2(ex, ez), np.arctan2(ey, ez)])


def calibrate_camera(
    camera: int,
    joint_angles,
    wam_points,
    fit_pan_offset: bool = False,
    mount_offset=_ZERO3,
    initial: CameraCalibration | None = None,
) -> CameraCalibration:
    """Calibrate one camera's pose in the WAM frame from centred observations (6.2.1).

    ``joint_angles`` N x 2 (measured tilt, pan) of the camera centred on the ball,
    ``wam_points`` N x 3 the ball's WAM positions (forward kinematics). Without
    ``initial`` the start is the linear solve, which needs N >= 9 points in
    general position; with it N >= 4. ``mount_offset`` is known, not fitted.
    """
    if camera not in (1, 2):
        raise ValueError(f"camera must be 1 or 2, got {camera!r}")
    q, p = _observations(joint_angles, wam_points)
    d_cam = np.asarray(mount_offset, dtype=float)
    if d_cam.shape != (3,) or not np.all(np.isfinite(d_cam)):
        raise ValueError("mount_offset must be a finite (3,) vector")
    n = q.shape[0]
    if initial is None:
        if n < 9:
            raise ValueError(f"the linear start needs at least 9 observations, got {n}; pass initial=")
        R0, c0 = _linear_start(_sight_dirs(q[:, 0], q[:, 1]), p)
        off0 = 0.0
    else:
        if n < 4:
            raise ValueError(f"need at least 4 observations, got {n}")
        R0, c0, off0 = np.asarray(initial.R_wam_base, float), np.asarray(initial.p_wam_center, float), initial.pan_offset

    def unpack(x):
        R = R0 @ Rotation.from_rotvec(x[:3]).as_matrix()
        return R, x[3:6], (x[6] if fit_pan_offset else off0)

    def fun(x):
        R, c, off = unpack(x)
        return _angular_residuals(R, c, off, d_cam, q, p)

    x0 = np.concatenate([np.zeros(3), c0, [off0] if fit_pan_offset else []])
    sol = least_squares(fun, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    R, c, off = unpack(sol.x)
    r = sol.fun
    ang = np.hypot(r[:n], r[n:])
    in_front = bool(np.all(np.einsum("ij,ij->i", p - c, _sight_dirs(q[:, 0], q[:, 1] + off) @ R.T) > 0))
    ok = bool(sol.success) and in_front
    msg = sol.message if in_front else "solution puts observed points behind the camera"
    return CameraCalibration(
        camera,
        R,
        c,
        float(off),
        d_cam.copy(),
        float(np.sqrt(np.mean(ang**2))),
        float(ang.max()),
        n,
        ok,
        msg,
    )


def calibrate_direct(q_feg, wam_points, fit_pan_offset: bool = False, mount_offsets=None, initial=None):
    """Calibrate both cameras independently from N x 4 FEG joint angles: (cal1, cal2) (6.2.1)."""
    q = np.asarray(q_feg, dtype=float)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"q_feg must be N x 4, got {q.shape}")
    offs = mount_offsets if mount_offsets is not None else (_ZERO3, _ZERO3)
    inits = initial if initial is not None else (None, None)
    return tuple(
        calibrate_camera(cam, q[:, 2 * k : 2 * k + 2], wam_points, fit_pan_offset, offs[k], inits[k])
        for k, cam in enumerate((1, 2))
    )


def triangulate_wam(cal1: CameraCalibration, cal2: CameraCalibration, q_feg, min_angle: float = 1e-6) -> StereoPoint:
    """WAM-frame point from two independently calibrated cameras: closest point of their lines of sight."""
    q = np.asarray(q_feg, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ValueError(f"q_feg must be a finite (4,) vector, got shape {q.shape}")
    o1, u1 = cal1.line_of_sight(q[0], q[1])
    o2, u2 = cal2.line_of_sight(q[2], q[3])
    return triangulate_rays(o1, u1, o2, u2, min_angle)


def rotation_angle(R_a, R_b) -> float:
    """Angle (rad) of the rotation R_a^T R_b: how far apart two orientations are."""
    c = (np.trace(np.asarray(R_a).T @ np.asarray(R_b)) - 1.0) / 2.0
    return math.acos(min(1.0, max(-1.0, c)))
