"""Stereo triangulation and aiming of the two FEGs (3.2.2, 3.4.2, A.3, A.4).

Joint vector ``q_feg = (theta1, theta2, theta3, theta4)``: camera 1 tilt and pan,
camera 2 tilt and pan (Fig. 3-7; conventions in :mod:`activecatch.geometry.gimbal`
and ERRATA.md: a positive pan turns toward -x, eyes converging on a point between
them have theta2 > 0 > theta4).

Degenerate geometry, one scheme throughout this module: every function that can
meet it returns a small frozen result (:class:`StereoPoint`, :class:`JointAngles`,
:class:`Jacobian`, :class:`CartesianMotion`, :class:`JointMotion`) with
``valid`` and a one-line ``reason``; when ``valid`` is False its arrays are
``None``, so no NaN or inf can travel on. Malformed input (wrong shape,
non-finite numbers, unknown camera) raises ``ValueError``.

Joint limits: by default results whose joint angles lie outside the gimbal's
range (``config.FegLimits``: tilt +/-90 deg, pan +/-45 deg) are invalid;
pass ``limits=None`` to get the unconstrained geometry.

Where eqs. 3.20-3.22 meet theta1 != theta3 (the rays then miss each other),
:func:`triangulate` uses the common tilt (theta1 + theta3)/2; the exact
closest-point answer for that case is :func:`triangulate_general`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from activecatch.checks import finite_vector
from activecatch.config import DEFAULT, CameraModel, FegLimits
from activecatch.geometry import gimbal

HALF_BASELINE = DEFAULT.room.half_baseline  # D = 0.41275 m (3.2.2)
_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class StereoPoint:
    """A triangulated point. ``p`` (3,) is None when not valid.

    ``miss_distance`` is the shortest distance between the two lines of sight
    (m; 0 for the closed form of eqs. 3.20-3.22, whose rays meet by construction).
    """

    p: np.ndarray | None
    valid: bool
    reason: str = ""
    miss_distance: float = 0.0


@dataclass(frozen=True)
class JointAngles:
    """FEG joint angles (theta1, theta2, theta3, theta4); ``q`` is None when not valid."""

    q: np.ndarray | None
    valid: bool
    reason: str = ""


@dataclass(frozen=True)
class Jacobian:
    """A Jacobian and, when a rate was given, its time derivative; None when not valid."""

    J: np.ndarray | None
    J_dot: np.ndarray | None
    valid: bool
    reason: str = ""


@dataclass(frozen=True)
class CartesianMotion:
    """Position, velocity and (when joint accelerations were given) acceleration in the FEG frame."""

    p: np.ndarray | None
    v: np.ndarray | None
    a: np.ndarray | None
    valid: bool
    reason: str = ""


@dataclass(frozen=True)
class JointMotion:
    """FEG joint angles, rates and (when Cartesian accelerations were given) accelerations."""

    q: np.ndarray | None
    qd: np.ndarray | None
    qdd: np.ndarray | None
    valid: bool
    reason: str = ""


# --------------------------------------------------------------------------- input checks


def _range_reason(q: np.ndarray, limits: FegLimits | None) -> str:
    if limits is None:
        return ""
    names = ("theta1 (tilt)", "theta2 (pan)", "theta3 (tilt)", "theta4 (pan)")
    bounds = (limits.tilt_range, limits.pan_range, limits.tilt_range, limits.pan_range)
    for name, value, bound in zip(names, q, bounds):
        if abs(value) > bound + 1e-12:
            return f"{name} = {value:.4f} rad is outside the gimbal's range +/-{bound:.4f} rad"
    return ""


# --------------------------------------------------------------------------- eqs. 3.20-3.22


def _forward_reason(u: float, v: float, min_sin: float) -> str:
    if math.cos(u) <= 0.0 or math.cos(v) <= 0.0:
        return "a pan angle beyond +/-90 deg: that line of sight points backward"
    s = math.sin(u - v)
    if abs(s) <= min_sin:
        return "parallel lines of sight (theta2 = theta4): no intersection"
    if s < 0.0:
        return "diverging lines of sight (theta2 < theta4): the point would be behind the eyes"
    return ""


def triangulate(
    q_feg,
    half_baseline: float = HALF_BASELINE,
    limits: FegLimits | None = DEFAULT.feg,
    min_sin: float = 1e-9,
) -> StereoPoint:
    """FEG-frame point from the four joint angles, eqs. 3.20-3.22.

    x = D (tan th2 + tan th4)/(tan th4 - tan th2) = -D sin(th2 + th4)/sin(th2 - th4),
    rho = 2D cos th2 cos th4 / sin(th2 - th4), y = rho cos th1, z = rho sin th1.
    Invalid for parallel (|sin(th2 - th4)| <= ``min_sin``) or diverging rays and,
    unless ``limits`` is None, for joint angles outside the gimbal's range.
    """
    q = finite_vector(q_feg, 4, "q_feg")
    reason = _range_reason(q, limits) or _forward_reason(q[1], q[3], min_sin)
    if reason:
        return StereoPoint(None, False, reason)
    t = 0.5 * (q[0] + q[2])
    u, v = q[1], q[3]
    s = math.sin(u - v)
    rho = 2.0 * half_baseline * math.cos(u) * math.cos(v) / s
    x = -half_baseline * math.sin(u + v) / s
    return StereoPoint(np.array([x, rho * math.cos(t), rho * math.sin(t)]), True)


def triangulation_jacobian(
    q_feg,
    qd_feg=None,
    half_baseline: float = HALF_BASELINE,
    min_sin: float = 1e-9,
) -> Jacobian:
    """J = dp/dq (3x4) of eqs. 3.20-3.22 and, given q_dot, J_dot (A.3, rederived; ERRATA A.22-A.24).

    With S = sin(th2 - th4), C = cos(th2 - th4), rho as in :func:`triangulate`:
    dx/dth2 = D sin 2th4 / S^2, dx/dth4 = -D sin 2th2 / S^2,
    drho/dth2 = -2D cos^2 th4 / S^2, drho/dth4 = 2D cos^2 th2 / S^2,
    y = rho cos t, z = rho sin t with t = (th1 + th3)/2 (each tilt carries half).
    J_dot = sum_k dJ/dq_k q_dot_k from the second derivatives of x and rho.
    No joint-limit check here: only the singular geometry is refused.
    """
    q = finite_vector(q_feg, 4, "q_feg")
    reason = _forward_reason(q[1], q[3], min_sin)
    if reason:
        return Jacobian(None, None, False, reason)
    D = half_baseline
    t = 0.5 * (q[0] + q[2])
    u, v = q[1], q[3]
    ct, st = math.cos(t), math.sin(t)
    cu, cv = math.cos(u), math.cos(v)
    S, C = math.sin(u - v), math.cos(u - v)
    S2 = S * S
    rho = 2.0 * D * cu * cv / S
    x_u, x_v = D * math.sin(2 * v) / S2, -D * math.sin(2 * u) / S2
    r_u, r_v = -2.0 * D * cv * cv / S2, 2.0 * D * cu * cu / S2
    J = np.array(
        [
            [0.0, x_u, 0.0, x_v],
            [-0.5 * rho * st, r_u * ct, -0.5 * rho * st, r_v * ct],
            [0.5 * rho * ct, r_u * st, 0.5 * rho * ct, r_v * st],
        ]
    )
    if qd_feg is None:
        return Jacobian(J, None, True)
    qd = finite_vector(qd_feg, 4, "qd_feg")
    td, ud, vd = 0.5 * (qd[0] + qd[2]), qd[1], qd[3]
    S3 = S2 * S
    # Second derivatives of x(u, v) and rho(u, v).
    x_uu = -2.0 * D * math.sin(2 * v) * C / S3
    x_vv = -2.0 * D * math.sin(2 * u) * C / S3
    x_uv = 2.0 * D * math.cos(2 * v) / S2 + 2.0 * D * math.sin(2 * v) * C / S3
    r_uu = 4.0 * D * cv * cv * C / S3
    r_vv = 4.0 * D * cu * cu * C / S3
    r_uv = 2.0 * D * math.sin(2 * v) / S2 - 4.0 * D * cv * cv * C / S3
    rd = r_u * ud + r_v * vd
    r_ud = r_uu * ud + r_uv * vd  # d/dt of drho/du
    r_vd = r_uv * ud + r_vv * vd
    tilt_col = 0.5 * np.array([0.0, -rd * st - rho * ct * td, rd * ct - rho * st * td])
    J_dot = np.array(
        [
            [tilt_col[0], x_uu * ud + x_uv * vd, tilt_col[0], x_uv * ud + x_vv * vd],
            [tilt_col[1], r_ud * ct - r_u * st * td, tilt_col[1], r_vd * ct - r_v * st * td],
            [tilt_col[2], r_ud * st + r_u * ct * td, tilt_col[2], r_vd * st + r_v * ct * td],
        ]
    )
    return Jacobian(J, J_dot, True)


def point_covariance(q_feg, sigma_angle: float, sigma_floor: float = 0.0,
                     half_baseline: float = HALF_BASELINE) -> np.ndarray | None:
    """Covariance (m^2, FEG frame) of the triangulated point for independent angle errors of
    ``sigma_angle`` (rad) on the four joints, to first order through J of eqs. 3.20-3.22
    (:func:`triangulation_jacobian`, A.3): sigma^2 J J^T, plus ``sigma_floor``^2 I (m) for the
    errors that do not grow with range. None where the geometry is singular.

    The depth error grows as the square of the range over the baseline, so near points are
    worth far more than far ones to a fit (the improved policy's ``fit_weights = "stereo"``)."""
    if not (sigma_angle >= 0.0 and sigma_floor >= 0.0 and math.isfinite(sigma_angle) and math.isfinite(sigma_floor)):
        raise ValueError("sigma_angle and sigma_floor must be finite and >= 0")
    jac = triangulation_jacobian(q_feg, half_baseline=half_baseline)
    if not jac.valid:
        return None
    return sigma_angle**2 * (jac.J @ jac.J.T) + sigma_floor**2 * np.eye(3)


def cartesian_motion(
    q_feg,
    qd_feg,
    qdd_feg=None,
    half_baseline: float = HALF_BASELINE,
    limits: FegLimits | None = DEFAULT.feg,
) -> CartesianMotion:
    """p, p_dot = J q_dot and p_ddot = J q_ddot + J_dot q_dot from joint states (A.3)."""
    pt = triangulate(q_feg, half_baseline, limits)
    if not pt.valid:
        return CartesianMotion(None, None, None, False, pt.reason)
    jac = triangulation_jacobian(q_feg, qd_feg, half_baseline)
    qd = np.asarray(qd_feg, dtype=float)
    v = jac.J @ qd
    a = None
    if qdd_feg is not None:
        a = jac.J @ finite_vector(qdd_feg, 4, "qdd_feg") + jac.J_dot @ qd
    return CartesianMotion(pt.p, v, a, True)


# --------------------------------------------------------------------------- eqs. 3.23-3.25


def _aim_reason(p: np.ndarray, min_rho: float) -> str:
    if math.hypot(p[1], p[2]) <= min_rho:
        return "point on the baseline axis (y = z = 0): tilt is undefined"
    if p[1] < 0.0:
        return "point behind the eyes (y < 0)"
    return ""


def aim(
    p_feg,
    half_baseline: float = HALF_BASELINE,
    limits: FegLimits | None = DEFAULT.feg,
    min_rho: float = 1e-9,
) -> JointAngles:
    """Joint angles that point both eyes at ``p_feg``, eqs. 3.23-3.25 (ERRATA: u is y).

    th1 = th3 = atan2(z, y), th2 = atan2(-(x - D), rho), th4 = atan2(-(x + D), rho),
    rho = sqrt(y^2 + z^2). Invalid for a point behind the eyes (y < 0), on the
    baseline axis, or (unless ``limits`` is None) out of the gimbal's range.
    """
    p = finite_vector(p_feg, 3, "p_feg")
    reason = _aim_reason(p, min_rho)
    if reason:
        return JointAngles(None, False, reason)
    x, y, z = p
    rho = math.hypot(y, z)
    t = math.atan2(z, y)
    q = np.array([t, math.atan2(-(x - half_baseline), rho), t, math.atan2(-(x + half_baseline), rho)])
    reason = _range_reason(q, limits)
    if reason:
        return JointAngles(None, False, reason)
    return JointAngles(q, True)


def aim_jacobian(
    p_feg,
    pd_feg=None,
    half_baseline: float = HALF_BASELINE,
    min_rho: float = 1e-9,
) -> Jacobian:
    """J_aim = dq/dp (4x3) of eqs. 3.23-3.25 and, given p_dot, J_aim_dot (A.3, rederived; A.25-A.29).

    Rows th1 and th3 are the tilt atan2(z, y); rows th2 and th4 are
    f(a, rho) = atan2(-a, rho) with a = x -/+ D. The Hessians use the chain rule
    H = W^T F W + f_rho H_rho with W = d(a, rho)/dp, F the Hessian of f in (a, rho)
    (f_aa = 2 a rho/n^2, f_a rho = (rho^2 - a^2)/n^2, f_rho rho = -2 a rho/n^2,
    n = a^2 + rho^2) and H_rho = [[0,0,0],[0,z^2,-yz],[0,-yz,y^2]]/rho^3;
    J_aim_dot row i = (H_i p_dot)^T.
    """
    p = finite_vector(p_feg, 3, "p_feg")
    reason = _aim_reason(p, min_rho)
    if reason:
        return Jacobian(None, None, False, reason)
    x, y, z = (float(c) for c in p)
    rho2 = y * y + z * z
    rho = math.sqrt(rho2)
    cy, cz = y / rho, z / rho  # W's second row: d rho / d(y, z)
    g_t = [0.0, -z / rho2, y / rho2]
    pans = []
    for a in (x - half_baseline, x + half_baseline):
        n = a * a + rho2
        f_a, f_r = -rho / n, a / n
        pans.append((a, n, f_r, [f_a, f_r * cy, f_r * cz]))
    J = np.array([g_t, pans[0][3], g_t, pans[1][3]])
    if pd_feg is None:
        return Jacobian(J, None, True)
    pdx, pdy, pdz = (float(c) for c in finite_vector(pd_feg, 3, "pd_feg"))
    rho4 = rho2 * rho2
    # H_t p_dot, with H_t the Hessian of atan2(z, y).
    ht = [0.0, (2 * y * z * pdy + (z * z - y * y) * pdz) / rho4, ((z * z - y * y) * pdy - 2 * y * z * pdz) / rho4]
    d_rho = cy * pdy + cz * pdz  # W p_dot = (a_dot, rho_dot)
    k = (z * pdy - y * pdz) / (rho2 * rho)  # H_rho p_dot = (0, z k, -y k)
    rows = []
    for a, n, f_r, _g in pans:
        n2 = n * n
        F00, F01, F11 = 2 * a * rho / n2, (rho2 - a * a) / n2, -2 * a * rho / n2
        A, B = F00 * pdx + F01 * d_rho, F01 * pdx + F11 * d_rho  # F W p_dot
        rows.append([A, B * cy + f_r * z * k, B * cz - f_r * y * k])
    return Jacobian(J, np.array([ht, rows[0], ht, rows[1]]), True)


def joint_motion(
    p_feg,
    pd_feg,
    pdd_feg=None,
    half_baseline: float = HALF_BASELINE,
    limits: FegLimits | None = DEFAULT.feg,
) -> JointMotion:
    """q, q_dot = J_aim p_dot and q_ddot = J_aim p_ddot + J_aim_dot p_dot (A.3; used by 4.2.2)."""
    ja = aim(p_feg, half_baseline, limits)
    if not ja.valid:
        return JointMotion(None, None, None, False, ja.reason)
    jac = aim_jacobian(p_feg, pd_feg, half_baseline)
    pd = np.asarray(pd_feg, dtype=float)
    qd = jac.J @ pd
    qdd = None
    if pdd_feg is not None:
        qdd = jac.J @ finite_vector(pdd_feg, 3, "pdd_feg") + jac.J_dot @ pd
    return JointMotion(ja.q, qd, qdd, True)


# --------------------------------------------------------------------------- general rays, A.4


def triangulate_rays(o1, u1, o2, u2, min_angle: float = 1e-6) -> StereoPoint:
    """Least-squares point of two rays: the midpoint of their closest approach.

    Rays are o_i + s_i u_i with s_i > 0. Invalid when the rays are parallel
    (angle below ``min_angle`` rad) or their closest approach lies behind
    either origin. ``miss_distance`` is the closest approach distance.
    """
    o1, o2 = finite_vector(o1, 3, "o1"), finite_vector(o2, 3, "o2")
    u1, u2 = finite_vector(u1, 3, "u1"), finite_vector(u2, 3, "u2")
    # plain floats in numpy's order (norms and dot products summed left to right,
    # np.cross's products): the array form's bits at a fifth of its cost
    (ax, ay, az), (bx, by, bz) = u1.tolist(), u2.tolist()
    n1, n2 = math.sqrt(ax * ax + ay * ay + az * az), math.sqrt(bx * bx + by * by + bz * bz)
    if n1 == 0.0 or n2 == 0.0:
        raise ValueError("ray directions must be non-zero")
    ax, ay, az = ax / n1, ay / n1, az / n1
    bx, by, bz = bx / n2, by / n2, bz / n2
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    if math.sqrt(cx * cx + cy * cy + cz * cz) < math.sin(min_angle):
        return StereoPoint(None, False, "parallel lines of sight: no intersection")
    (o1x, o1y, o1z), (o2x, o2y, o2z) = o1.tolist(), o2.tolist()
    wx, wy, wz = o1x - o2x, o1y - o2y, o1z - o2z
    b = ax * bx + ay * by + az * bz
    d = ax * wx + ay * wy + az * wz
    e = bx * wx + by * wy + bz * wz
    den = 1.0 - b * b
    s1 = (b * e - d) / den
    s2 = (e - b * d) / den
    if s1 <= 0.0 or s2 <= 0.0:
        return StereoPoint(None, False, "diverging lines of sight: closest approach behind a camera")
    p1x, p1y, p1z = o1x + s1 * ax, o1y + s1 * ay, o1z + s1 * az
    p2x, p2y, p2z = o2x + s2 * bx, o2y + s2 * by, o2z + s2 * bz
    mx, my, mz = p1x - p2x, p1y - p2y, p1z - p2z
    p = np.array([0.5 * (p1x + p2x), 0.5 * (p1y + p2y), 0.5 * (p1z + p2z)])
    return StereoPoint(p, True, "", math.sqrt(mx * mx + my * my + mz * mz))


def _offsets(mount_offsets) -> tuple[np.ndarray, np.ndarray]:
    if mount_offsets is None:
        return _ZERO3, _ZERO3
    d1, d2 = mount_offsets
    return finite_vector(d1, 3, "mount_offsets[0]"), finite_vector(d2, 3, "mount_offsets[1]")


def triangulate_general(
    q_feg,
    half_baseline: float = HALF_BASELINE,
    mount_offsets=None,
    limits: FegLimits | None = DEFAULT.feg,
    min_angle: float = 1e-6,
) -> StereoPoint:
    """Closest point of the two lines of sight for any theta1, theta3 and mount offsets (3.2.4, A.4).

    ``mount_offsets`` = (d1, d2), each camera's focal point offset in its cam frame
    (see :mod:`~activecatch.geometry.gimbal`); None means both zero.
    """
    q = finite_vector(q_feg, 4, "q_feg")
    d1, d2 = _offsets(mount_offsets)
    reason = _range_reason(q, limits)
    if reason:
        return StereoPoint(None, False, reason)
    o1, u1 = gimbal.line_of_sight(q[0], q[1], 1, half_baseline, d1)
    o2, u2 = gimbal.line_of_sight(q[2], q[3], 2, half_baseline, d2)
    return triangulate_rays(o1, u1, o2, u2, min_angle)


def compensate_focal_points(
    q_feg,
    half_baseline: float = HALF_BASELINE,
    mount_offsets=None,
    limits: FegLimits | None = DEFAULT.feg,
    min_sin: float = 1e-9,
) -> StereoPoint:
    """Focal-point compensation of Appendix A.4 (eqs. A.30-A.41).

    The focal points c1, c2 and lines of sight q1, q2 come from the gimbal model.
    A rotated frame has its x axis along c1 - c2 (A.37: a yaw alpha then a pitch
    beta, no roll) and its origin at (c1 + c2)/2 (A.38). Each line of sight is
    written in that frame (A.39-A.40 print the focal points there; the directions
    are what the angles need), its tilt atan2(z, y) and pan atan2(-x, sqrt(y^2+z^2))
    taken, and eqs. 3.20-3.22 applied with D' = |c1 - c2|/2 and the mean tilt;
    the result goes back by A.41. ``miss_distance`` is the lines' closest approach.
    """
    q = finite_vector(q_feg, 4, "q_feg")
    d1, d2 = _offsets(mount_offsets)
    reason = _range_reason(q, limits)
    if reason:
        return StereoPoint(None, False, reason)
    c1, u1 = gimbal.line_of_sight(q[0], q[1], 1, half_baseline, d1)
    c2, u2 = gimbal.line_of_sight(q[2], q[3], 2, half_baseline, d2)
    b = c1 - c2
    length = float(np.linalg.norm(b))
    alpha = math.atan2(b[1], b[0])
    beta = math.atan2(b[2], math.hypot(b[0], b[1]))
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    # R_feg_rot = Rz(alpha) @ Ry(-beta): its first column is the unit baseline.
    R_feg_rot = np.array([[ca * cb, -sa, -ca * sb], [sa * cb, ca, -sa * sb], [sb, 0.0, cb]])
    try:
        t1, p1 = gimbal.angles_of_direction(R_feg_rot.T @ u1)
        t2, p2 = gimbal.angles_of_direction(R_feg_rot.T @ u2)
    except ValueError:
        return StereoPoint(None, False, "a line of sight lies along the focal-point baseline")
    rot = triangulate(np.array([t1, p1, t2, p2]), 0.5 * length, None, min_sin)
    if not rot.valid:
        return rot
    n = np.cross(u1, u2)
    miss = float(abs(b @ n) / np.linalg.norm(n))
    return StereoPoint(R_feg_rot @ rot.p + 0.5 * (c1 + c2), True, "", miss)


def aim_general(
    p_feg,
    half_baseline: float = HALF_BASELINE,
    mount_offsets=None,
    limits: FegLimits | None = DEFAULT.feg,
    tol: float = 1e-13,
    max_iter: int = 50,
) -> JointAngles:
    """Joint angles whose lines of sight pass through ``p_feg`` with mount offsets (A.4 inverse).

    Each camera is solved alone by the fixed point (tilt, pan) <- angles of
    (p - focal point(tilt, pan)), started from eqs. 3.23-3.25; it contracts by
    about |offset|/distance per step. theta1 and theta3 then differ in general.
    Invalid if the iteration does not settle or the point is behind the eyes.
    """
    p = finite_vector(p_feg, 3, "p_feg")
    d = _offsets(mount_offsets)
    start = aim(p, half_baseline, None)
    if not start.valid:
        return start
    q = start.q.copy()
    for cam, (i, j) in ((1, (0, 1)), (2, (2, 3))):
        t, pn = q[i], q[j]
        for _ in range(max_iter):
            c, _R = gimbal.camera_pose(t, pn, cam, half_baseline, d[cam - 1])
            try:
                t_new, p_new = gimbal.angles_of_direction(p - c)
            except ValueError:
                return JointAngles(None, False, "point on a camera's tilt axis: tilt is undefined")
            step = max(abs(t_new - t), abs(p_new - pn))
            t, pn = t_new, p_new
            if step < tol:
                break
        else:
            return JointAngles(None, False, f"camera {cam} aim did not converge (offset too large for the distance)")
        q[i], q[j] = t, pn
    reason = _range_reason(q, limits)
    if reason:
        return JointAngles(None, False, reason)
    return JointAngles(q, True)


# --------------------------------------------------------------------------- eq. 3.32


def servo_small_angle(
    tilt: float,
    pan: float,
    col: float,
    row: float,
    camera_model: CameraModel = DEFAULT.camera,
    pan_corrected: bool = False,
) -> tuple[float, float]:
    """Desired (tilt, pan) that centre a blob at pixel (col, row), eq. 3.32 with pixel_arc = 1/f.

    Signs follow this project's image axes: columns grow to the camera's right,
    which a negative pan reaches; rows grow downward, which a negative tilt
    reaches. So pan_d = pan - (col - cx)/fx and tilt_d = tilt - (row - cy)/fy
    (fy for the non-square pixels). The pan axis is the image's up axis, but the
    tilt axis is the baseline: away from pan = 0 a tilt step turns the line of
    sight by only cos(pan) times itself, so eq. 3.32's tilt step is short by that
    factor; ``pan_corrected=True`` divides the tilt step by cos(pan).
    """
    d_pan = -(col - camera_model.cx) / camera_model.fx
    d_tilt = -(row - camera_model.cy) / camera_model.fy
    if pan_corrected:
        d_tilt /= math.cos(pan)
    return tilt + d_tilt, pan + d_pan


def servo_exact(
    tilt: float,
    pan: float,
    col: float,
    row: float,
    camera_model: CameraModel = DEFAULT.camera,
) -> tuple[float, float]:
    """Exact (tilt, pan) whose line of sight is the ray through pixel (col, row) (exact eq. 3.32).

    Exact for a focal point at the centre of rotation; with a mount offset the
    residual is the parallax of the offset over the object's distance.
    """
    d_body = gimbal.R_BODY_CAM @ gimbal.pixel_ray_cam(col, row, camera_model)
    return gimbal.angles_of_direction(gimbal.gimbal_rotation(tilt, pan) @ d_body)


#: The stack's two triangulations: eqs. 3.20-3.22 ("closed_form") or the two rays through the
#: known focal-point offsets ("rays", ``triangulate_general``).
TRIANGULATIONS = ("closed_form", "rays")


def triangulate_by(method: str, q_feg, half_baseline: float = HALF_BASELINE, mount_offsets=None) -> StereoPoint:
    """FEG-frame point from the four joint angles by the named triangulation (``TRIANGULATIONS``)."""
    if method == "closed_form":
        return triangulate(q_feg, half_baseline)
    if method == "rays":
        return triangulate_general(q_feg, half_baseline, mount_offsets)
    raise ValueError(f"triangulation must be one of {TRIANGULATIONS}, got {method!r}")
