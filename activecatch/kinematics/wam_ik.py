"""Inverse kinematics of the 4-joint WAM for Cartesian end-point paths.

The catching paths of 4.5 are end-point positions only: 3 constraints on 4
joints, so one degree of freedom is redundant (the "elbow swivel" about the
shoulder-to-end-point line, which the upper-arm roll J3 mostly drives). The
thesis does not say how the real system resolved it. Here (project decision):

* ``position_ik`` is a damped-least-squares Newton iteration (resolved rate on
  the position error) with a null-space term that descends the joint-limit
  criterion H(q) = 1/2 sum w_i ((q_i - q_pref_i) / range_i)^2, q_pref the middle
  of each joint's range (config.WamLimits). Joints that reach a limit and are
  pushed further are frozen for that step (their Jacobian column removed), so
  the solution always lies within the limits. It stops as soon as the position
  error is below tolerance, so a warm start from the previous control tick
  gives a continuous joint path with only a slow null-space drift.
* ``joint_velocity`` / ``joint_acceleration`` map commanded Cartesian velocity
  and acceleration with the (undamped, minimum-norm) pseudo-inverse:
  qd = J+ v, qdd = J+ (a - Jdot qd) (``jacobian_dot_qd`` gives Jdot qd);
  damping is switched on only near a singularity (smallest singular value
  below ``singular_threshold``). Their null-space component is zero, so they
  differ from the time derivative of warm-started ``position_ik`` solutions
  only by its slow null-space drift.

Reachability with config.WamLimits: positive q2 tilts the arm toward -x and
the elbow range [-0.9, 3.1] bends it mostly the same way, while q1 stops at
+-2.6 rad; points on the +x side (toward the thrower) are reached with q2 near
its -2.0 limit and the upper arm rolled (e.g. (0.6, 0, 0) m gives
q = (-0.64, -1.98, -1.08, 1.77)). From the seed q = 0 the solver reaches all
of the catching workspace of 4.4.1 that the tests sample, around the base.

All positions are in the WAM base frame (DH frame 0 of Table B.1), metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from activecatch.checks import finite_vector
from activecatch.config import WamLimits
from activecatch.kinematics.wam import H17, WAM_DH, endpoint, frames

_LIMITS = WamLimits()

#: Largest end-point distance from the shoulder (Table B.1): shoulder-to-elbow
#: and elbow-to-end-point vectors are both normal to the elbow axis z3, so the
#: reach is the sum of their lengths (elbow "straight" for them), plus slack.
MAX_REACH = float(np.hypot(WAM_DH[2].d, WAM_DH[2].a) + np.hypot(WAM_DH[3].a, H17)) + 1e-9


@dataclass(frozen=True)
class IkResult:
    """Outcome of ``position_ik``: ``q`` is always within the joint limits; it
    is a solution only when ``success`` (``error`` is |p_target - FK(q)|, m)."""

    q: np.ndarray
    success: bool
    error: float
    iterations: int
    reason: str  # "" on success, else why it failed


def _limits_arrays(limits: WamLimits) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(limits.lower, dtype=float)
    hi = np.asarray(limits.upper, dtype=float)
    if lo.shape != (4,) or hi.shape != (4,) or np.any(hi <= lo):
        raise ValueError("WamLimits must give 4 lower < upper joint limits")
    return lo, hi


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays (np.cross is slow for tiny arrays)."""
    return np.stack(
        (
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ),
        axis=1,
    )


def _fk_and_jacobian(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """End point p (3,) and its 3x4 Jacobian from one pass over the frames
    (same formula as wam.endpoint_jacobian: column i is z_i x (p - o_i))."""
    Ts = frames(q)
    p = Ts[4][:3, 3] + H17 * Ts[4][:3, 2]
    Z = np.array([T[:3, 2] for T in Ts[:4]])
    O = np.array([T[:3, 3] for T in Ts[:4]])
    return p, _cross(Z, p - O).T


def position_ik(
    p_wam,
    q_seed,
    *,
    limits: WamLimits = _LIMITS,
    tol: float = 1e-6,
    max_iter: int = 100,
    damping: float = 1e-2,
    null_gain: float = 0.2,
    max_step: float = 0.3,
    weights=(1.0, 1.0, 1.0, 1.0),
) -> IkResult:
    """Joint angles q (4,) with FK(q) = p_wam, started from ``q_seed``.

    Each iteration: dq = J#(e) + (I - J# J) * null_gain * (-grad H), with
    J# = J^T (J J^T + mu^2 I)^-1 (damped least squares, mu = ``damping``
    scaled down as the error shrinks so the final convergence is Newton's),
    the step capped at ``max_step`` rad, and joints at a limit that the step
    pushes outward frozen. The null-space term acts while the error exceeds
    0.1 mm (then plain damped Newton finishes). ``weights`` weigh the joints in
    H. Fails (``success`` False, with a reason) when the target is beyond the
    arm's reach or the iteration does not converge within the joint limits.
    """
    p_target = finite_vector(p_wam, 3, "p_wam")
    q = finite_vector(q_seed, 4, "q_seed")
    lo, hi = _limits_arrays(limits)
    w = finite_vector(weights, 4, "weights")
    if not (damping > 0.0 and tol > 0.0 and max_step > 0.0 and max_iter >= 0):
        raise ValueError("position_ik needs damping, tol, max_step > 0 and max_iter >= 0")
    q_pref = 0.5 * (lo + hi)
    scale = w / (hi - lo) ** 2
    q = np.clip(q, lo, hi)

    if np.linalg.norm(p_target) > MAX_REACH:
        err = float(np.linalg.norm(p_target - endpoint(q)))
        return IkResult(q, False, err, 0, "beyond reach")

    err = np.inf
    eye3 = np.eye(3)
    for it in range(max_iter + 1):
        p, J = _fk_and_jacobian(q)
        e = p_target - p
        err = float(np.sqrt(e @ e))
        if err < tol:
            return IkResult(q, True, err, it, "")
        if it == max_iter:
            break
        # Damping fades with the error so the last steps are plain Newton.
        mu2 = (damping * min(1.0, err / 0.05)) ** 2
        # Null-space motion is curved in Cartesian space; stopping it close to
        # the target lets the Newton steps finish without its second-order leak.
        g = -null_gain * scale * (q - q_pref) if err > 1e-4 else np.zeros(4)
        free = np.ones(4, dtype=bool)
        for _ in range(4):
            Jf = J * free
            Jsharp = Jf.T @ np.linalg.inv(Jf @ Jf.T + mu2 * eye3)
            gf = g * free
            dq = Jsharp @ (e - Jf @ gf) + gf  # = J# e + (I - J# J) g
            dq *= free
            push_out = ((q <= lo) & (dq < 0)) | ((q >= hi) & (dq > 0))
            if not np.any(push_out & free):
                break
            free &= ~push_out
        step = float(np.max(np.abs(dq)))
        if step > max_step:
            dq *= max_step / step
        q = np.clip(q + dq, lo, hi)
    return IkResult(q, False, err, max_iter, "did not converge within joint limits")


def _pinv(J: np.ndarray, singular_threshold: float) -> np.ndarray:
    """Pseudo-inverse of the 3x4 Jacobian; damped below the threshold so the
    joint rates stay bounded near a singularity."""
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    s_min = s[-1]
    if s_min >= singular_threshold:
        return Vt.T @ np.diag(1.0 / s) @ U.T
    mu2 = singular_threshold**2 - s_min**2
    return Vt.T @ np.diag(s / (s**2 + mu2)) @ U.T


def jacobian_dot_qd(q, qd) -> np.ndarray:
    """Jdot(q, qd) @ qd (3,): the velocity-product part of the end-point
    acceleration, p_ddot = J qdd + Jdot qd.

    Column i of J is z_i x (p - o_i) (frame i axis z_i, origin o_i); its rate
    is (w_i x z_i) x (p - o_i) + z_i x (p_dot - o_i_dot), with w_i the angular
    velocity of frame i, sum_{k<i} z_k qd_k.
    """
    q = finite_vector(q, 4, "q")
    qd = finite_vector(qd, 4, "qd")
    Ts = frames(q)
    Z = np.array([T[:3, 2] for T in Ts[:4]])
    O = np.array([T[:3, 3] for T in Ts[:4]])
    p = Ts[4][:3, 3] + H17 * Ts[4][:3, 2]
    p_dot = _cross(Z, p - O).T @ qd
    zq = Z * qd[:, None]
    # Frame i is moved by joints k < i: w_i = sum z_k qd_k and
    # o_i_dot = sum qd_k z_k x (o_i - o_k) = w_i x o_i - sum qd_k (z_k x o_k).
    W = np.vstack((np.zeros(3), np.cumsum(zq[:3], axis=0)))
    S = np.vstack((np.zeros(3), np.cumsum(_cross(zq[:3], O[:3]), axis=0)))
    O_dot = _cross(W, O) - S
    terms = _cross(_cross(W, Z), p - O) + _cross(Z, p_dot - O_dot)
    return qd @ terms


def joint_velocity(q, v_wam, *, singular_threshold: float = 1e-2) -> np.ndarray:
    """Minimum-norm joint velocity qd = J+ v_wam for a commanded end-point
    velocity (m/s, WAM frame); damped near a singularity."""
    q = finite_vector(q, 4, "q")
    v = finite_vector(v_wam, 3, "v_wam")
    return _pinv(_fk_and_jacobian(q)[1], singular_threshold) @ v


def joint_acceleration(q, qd, a_wam, *, singular_threshold: float = 1e-2) -> np.ndarray:
    """Joint acceleration qdd = J+ (a_wam - Jdot qd) for a commanded end-point
    acceleration (m/s^2, WAM frame) at joint state (q, qd)."""
    q = finite_vector(q, 4, "q")
    qd = finite_vector(qd, 4, "qd")
    a = finite_vector(a_wam, 3, "a_wam")
    return _pinv(_fk_and_jacobian(q)[1], singular_threshold) @ (a - jacobian_dot_qd(q, qd))
