"""Desired end-point paths of the WAM for catching (thesis 4.5, 4.7, 5.1).

* ``SecondOrderFilterPath``: the variable-bandwidth second-order filter of
  eqs. 4.4-4.5, used for "snatching" (4.1.1) without the velocity-matching term.
* ``CubicPath`` / ``plan_catch_path``: the third-order polynomial of eqs.
  4.6-4.11 from the arm's state (p(t1), v(t1)) to the catch point
  (p(t2), alpha v(t2)); alpha starts at 1 and is reduced until the sampled
  path stays in the safe workspace (4.5.2, "Concerns"). Eq. 4.8 as corrected in
  ERRATA.
* ``BangBangPath``: the same ends with, per axis, the least peak acceleration
  a path of that duration can have (not in the thesis); ``plan_catch_path``
  takes it where the cubic, under the acceleration limit, can match no velocity.
* ``clamp_acceleration``: the +/-15 m/s^2 safety limit on commanded Cartesian
  acceleration (5.1), per axis.
* ``PostCatchPath``: path matching and deceleration (4.7): the desired path
  coincides with the predicted ball path for 0.05 s after the catch time, then
  brakes to rest along the ball's direction of travel, with software force
  fields above the floor and about the base axis.

All vectors are in the WAM base frame (m, m/s, m/s^2); times are absolute (s).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from activecatch.checks import clip, finite_vector
from activecatch.config import DEFAULT
from activecatch.planning.catch_point import BallPath, WorkspaceLimits

#: Safety limit on the commanded Cartesian acceleration, per axis (5.1).
ACCEL_LIMIT = 15.0


def clamp_acceleration(a_wam, limit: float = ACCEL_LIMIT) -> np.ndarray:
    """Clip each axis of a commanded acceleration to +/-limit (5.1)."""
    if not limit > 0.0:
        raise ValueError("acceleration limit must be positive")
    return clip(np.asarray(a_wam, dtype=float), -limit, limit)


# --------------------------------------------------------------------------
# Third-order polynomial (4.5.2)
# --------------------------------------------------------------------------


def cubic_coefficients(t1: float, p1, v1, t2: float, p2, v2, alpha: float = 1.0):
    """Constants (j_p, a_p, v_p, p_p) of eq. 4.6, x(t) = j t^3/6 + a t^2/2 + v t + p,
    from eqs. 4.7-4.10 with the end velocity alpha * v2.

    Eq. 4.8 as corrected in ERRATA (a parenthesis was lost):
    a_p = 2/(t2 - t1) [ -(1/6) j_p (t2^2 + t1 t2 - 2 t1^2) + (p2 - p1)/(t2 - t1) - v1 ].
    """
    p1, v1, p2, v2 = (finite_vector(x, 3, n) for x, n in ((p1, "p1"), (v1, "v1"), (p2, "p2"), (v2, "v2")))
    T = float(t2) - float(t1)
    if not (np.isfinite(T) and T > 0.0):
        raise ValueError("cubic path needs finite times with t2 > t1")
    j = -6.0 / T**2 * (2.0 / T * (p2 - p1) - alpha * v2 - v1)  # eq. 4.7
    a = 2.0 / T * (-(1.0 / 6.0) * j * (t2**2 + t1 * t2 - 2.0 * t1**2) + (p2 - p1) / T - v1)  # 4.8
    v = v1 - a * t1 - 0.5 * j * t1**2  # eq. 4.9
    p = p1 - v * t1 - 0.5 * a * t1**2 - (1.0 / 6.0) * j * t1**3  # eq. 4.10
    return j, a, v, p


class _SegmentLimit:
    """The 5.1 limit test shared by the catch paths (each gives ``max_abs_acceleration``)."""

    def respects_acceleration_limit(self, limit: float = ACCEL_LIMIT) -> bool:
        """Whether every axis stays within +/-limit (5.1) over the segment."""
        return bool(np.all(self.max_abs_acceleration() <= limit))


@dataclass(frozen=True)
class CubicPath(_SegmentLimit):
    """A cubic segment on [t1, t2] (eq. 4.6). Its constants are kept in the
    local time tau = t - t1 (eqs. 4.7-4.10 applied with t1 = 0), which is
    algebraically the same polynomial and avoids cancellation at large
    absolute times."""

    t1: float
    t2: float
    alpha: float
    jerk: np.ndarray  # j_p (3,)
    acc: np.ndarray  # a_p (3,), at tau = 0
    vel: np.ndarray  # v_p (3,), at tau = 0
    pos: np.ndarray  # p_p (3,), at tau = 0
    within_workspace: bool = True  # sampled path inside the limits it was planned against
    shape: ClassVar[str] = "cubic"

    @classmethod
    def build(cls, t1: float, p1, v1, t2: float, p2, v2, alpha: float = 1.0) -> "CubicPath":
        """From p(t1), v(t1) to p(t2), alpha v(t2) (eqs. 4.7-4.10)."""
        if not (0.0 <= alpha <= 1.0):
            raise ValueError("alpha must lie in [0, 1]")
        j, a, v, p = cubic_coefficients(0.0, p1, v1, float(t2) - float(t1), p2, v2, alpha)
        return cls(float(t1), float(t2), float(alpha), j, a, v, p)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity, acceleration at time t (eq. 4.11).
        Meant for t in [t1, t2]; the polynomial is evaluated as is outside."""
        s = t - self.t1
        acc = self.acc + self.jerk * s
        vel = self.vel + s * (self.acc + 0.5 * self.jerk * s)
        pos = self.pos + s * (self.vel + s * (0.5 * self.acc + self.jerk * s / 6.0))
        return pos, vel, acc

    def sample_many(self, ts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised ``sample``: arrays (n, 3) for times ts (n,)."""
        s = (np.asarray(ts, dtype=float) - self.t1)[:, None]
        acc = self.acc + self.jerk * s
        vel = self.vel + s * (self.acc + 0.5 * self.jerk * s)
        pos = self.pos + s * (self.vel + s * (0.5 * self.acc + self.jerk * s / 6.0))
        return pos, vel, acc

    def max_abs_acceleration(self) -> np.ndarray:
        """Per-axis max |acceleration| on [t1, t2]: exact, the acceleration of a
        cubic is linear in t so the extremes are at the ends."""
        a1 = self.acc
        a2 = self.acc + self.jerk * (self.t2 - self.t1)
        return np.maximum(np.abs(a1), np.abs(a2))

    def sample_clamped(self, t: float, limit: float = ACCEL_LIMIT):
        """``sample`` with the commanded acceleration clipped to +/-limit (online use)."""
        p, v, a = self.sample(t)
        return p, v, clamp_acceleration(a, limit)


@dataclass(frozen=True)
class BangBangPath(_SegmentLimit):
    """A segment on [t1, t2] from p(t1), v(t1) to p(t2), alpha v(t2) with, on each axis, the least
    peak acceleration any path of that duration needs (not in the thesis; 4.5.2's cubic needs up
    to 1.5 times as much to move from rest to rest, 1.66 times to change velocity in place).
    Measured as the only shape, it catches less than the cubic (improved policy, seeds 600-799: 186
    against 192 of 200 with the eyes, 186 against 196 with the true flight): it matches more
    velocity (alpha ~0.9 where the cubic's is 0.5-0.65) but arrives accelerating at the limit, so
    in the last 0.1 s the ball's path relative to the hand bends by up to ~14 m/s^2 and meets the
    closing fingers. It serves where the cubic can match no velocity (``plan_catch_path``'s
    ``fallback_shape``).

    On each axis the acceleration is +u until the switch time tau and -u after it (a double
    integrator's minimum peak control over a fixed time is of this bang-bang form, with one switch;
    Pontryagin's principle). From the ends, with dv = v2 - v1 and dx = p2 - p1 - v1 T:
    u (2 tau - T) = dv and u (2 T tau - tau^2 - T^2/2) = dx, so T^2 u^2 + (2 T dv - 4 dx) u - dv^2 = 0.
    Its roots have opposite signs and the product -dv^2/T^2; the one with tau in [0, T] is the
    one of larger magnitude. Local time s = t - t1 as in ``CubicPath``."""

    t1: float
    t2: float
    alpha: float
    u: np.ndarray  # (3,) acceleration before the switch; -u after it
    tau: np.ndarray  # (3,) switch time after t1
    vel: np.ndarray  # (3,) at s = 0
    pos: np.ndarray  # (3,) at s = 0
    within_workspace: bool = True
    shape: ClassVar[str] = "bang_bang"

    @classmethod
    def build(cls, t1: float, p1, v1, t2: float, p2, v2, alpha: float = 1.0) -> "BangBangPath":
        if not (0.0 <= alpha <= 1.0):
            raise ValueError("alpha must lie in [0, 1]")
        p1, v1, p2, v2 = (finite_vector(x, 3, n) for x, n in ((p1, "p1"), (v1, "v1"), (p2, "p2"), (v2, "v2")))
        T = float(t2) - float(t1)
        if not (np.isfinite(T) and T > 0.0):
            raise ValueError("bang-bang path needs finite times with t2 > t1")
        dv = alpha * v2 - v1
        dx = p2 - p1 - v1 * T
        b = 2.0 * T * dv - 4.0 * dx
        root = np.sqrt(b * b + 4.0 * T * T * dv * dv)
        # the root of larger magnitude, -(b + sign(b) root) / (2 T^2); b = 0: one phase, u = dv / T
        u = np.where(b != 0.0, -(b + np.copysign(root, b)) / (2.0 * T * T), dv / T)
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.where(u != 0.0, 0.5 * (T + dv / u), 0.5 * T)
        tau = np.minimum(np.maximum(tau, 0.0), T)  # rounding only
        return cls(float(t1), float(t2), float(alpha), u, tau, v1, p1)

    def sample_many(self, ts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired positions, velocities, accelerations (n, 3) at times ts (n,)."""
        s = (np.asarray(ts, dtype=float) - self.t1)[:, None]
        u, tau = self.u, self.tau
        before = s < tau
        r = np.minimum(s, tau)  # time in the first phase
        q = s - r  # time in the second phase
        pos = self.pos + self.vel * s + u * (0.5 * r * r + r * q - 0.5 * q * q)
        vel = self.vel + u * (r - q)
        acc = np.where(before, u, -u)
        return pos, vel, acc

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity, acceleration at time t; outside [t1, t2] the second
        phase's acceleration goes on, like the cubic's polynomial."""
        p, v, a = self.sample_many(np.array([t], dtype=float))
        return p[0], v[0], a[0]

    def max_abs_acceleration(self) -> np.ndarray:
        """Per-axis max |acceleration| on [t1, t2]: |u|."""
        return np.abs(self.u)


#: the path shapes a catch can be planned with (``plan_catch_path``)
PATH_SHAPES = {cls.shape: cls for cls in (CubicPath, BangBangPath)}
CatchPath = CubicPath | BangBangPath


def plan_catch_path(
    t1: float,
    p1,
    v1,
    t2: float,
    p2,
    v2,
    limits: WorkspaceLimits | None = None,
    *,
    alpha_factor: float = 0.9,
    alpha_floor: float = 0.1,
    alpha_max: float = 1.0,
    sample_dt: float = 0.005,
    accel_limit: float | None = None,
    accept: Callable[[CatchPath], bool] | None = None,
    shape: str = "cubic",
    fallback_shape: str | None = None,
) -> CatchPath:
    """Path to the catch point with the largest velocity-matching alpha that
    keeps the sampled path in the workspace (4.5.2, "Concerns"); the thesis's
    cubic (``shape`` "cubic") or another of ``PATH_SHAPES``.

    With ``accel_limit`` (the 15 m/s^2 of 5.1) alpha is also reduced until the
    path's acceleration stays within the limit on every axis, so the arm is
    asked for a path it can follow rather than one clipped on the way; where
    no alpha does (a late re-plan over a short time, when a smaller alpha asks
    for harder braking, not less) the in-workspace alpha needing the least
    acceleration is taken.

    alpha = 1, 0.9, 0.81, ... (times ``alpha_factor``); once below
    ``alpha_floor`` the last try is alpha = 0 (arrive at rest, pure snatch).
    Tries above ``alpha_max`` are skipped (not in the thesis).
    The path is sampled every ``sample_dt`` (ends included) against the outer
    sphere, inner cylinder and floor margin of ``limits`` (not the catch
    ceiling). ``accept``, given, is one more test a path must pass to count as
    inside (the catcher's: the hand can stop after the catch above the foam,
    :func:`post_catch_lowest_z`). If even alpha = 0 leaves the workspace (e.g.
    the arm starts outside it) the alpha = 0 path is returned with
    ``within_workspace`` False.

    ``fallback_shape``, given, is searched the same way where ``shape`` ends at
    alpha = 0, and its path is taken if it stays inside with alpha > 0 (not in
    the thesis: the bang-bang path needs the least acceleration, so it can still
    match some velocity where the cubic, under the 15 m/s^2, can match none).
    """
    for name in (shape, fallback_shape):
        if name is not None and name not in PATH_SHAPES:
            raise ValueError(f"path shape must be one of {sorted(PATH_SHAPES)}, got {name!r}")
    limits = limits if limits is not None else WorkspaceLimits()
    if not (0.0 < alpha_factor < 1.0) or not (0.0 < alpha_floor < 1.0) or not sample_dt > 0.0:
        raise ValueError("need 0 < alpha_factor < 1, 0 < alpha_floor < 1, sample_dt > 0")
    if not 0.0 < alpha_max <= 1.0:
        raise ValueError("need 0 < alpha_max <= 1")
    T = float(t2) - float(t1)
    if not (np.isfinite(T) and T > 0.0):
        raise ValueError("a catch path needs finite times with t2 > t1")
    ts = np.linspace(t1, t2, max(2, int(math.ceil(T / sample_dt)) + 1))

    def accepted(path: CatchPath) -> bool:
        return accept is None or accept(path)

    def tries():
        """The alphas to try, in order: 1, then times ``alpha_factor`` until below ``alpha_floor``, then 0;
        those above ``alpha_max`` are skipped, so a cap changes no path below it."""
        alpha = 1.0
        while True:
            if alpha <= alpha_max:
                yield alpha
            if alpha == 0.0:
                return
            alpha *= alpha_factor
            if alpha < alpha_floor:
                alpha = 0.0

    def search(name: str) -> CatchPath:
        build = PATH_SHAPES[name].build
        # paths in the sampled workspace but over the limit, in the order tried: ``accept`` (the
        # catcher's stop test integrates the braking hand, ~2 ms) is asked of them only if no
        # alpha keeps to the limit, and then in order of their peak, so the answer is the one
        # that asks least among those it passes (9 in 10 of the catcher's accept calls were here)
        over_limit: list[tuple[float, CatchPath]] = []
        for alpha in tries():
            path = build(t1, p1, v1, t2, p2, v2, alpha)
            inside = bool(np.all(limits.contains(path.sample_many(ts)[0])))
            if inside and accel_limit is not None:
                peak = float(np.max(path.max_abs_acceleration()))
                if peak > accel_limit:
                    over_limit.append((peak, path))
                elif accepted(path):
                    return path
            elif inside and accepted(path):
                return path
        # no alpha keeps to the limit (a short, late re-plan): the one that asks least
        for _, least in sorted(over_limit, key=lambda c: c[0]):  # stable: the first of equal peaks
            if accepted(least):
                return least
        return replace(path, within_workspace=False)  # no alpha both inside and accepted (path: alpha = 0)

    path = search(shape)
    if fallback_shape is not None and path.alpha == 0.0:
        other = search(fallback_shape)
        if other.alpha > 0.0 and other.within_workspace:
            return other
    return path


def plan_end_correction(t1: float, d1, w1, t2: float, target, accel_limit: float = ACCEL_LIMIT) -> CubicPath:
    """A correction added to a held catch path (not in the thesis; 4.4.2 lets the
    catch point follow the fit after the catch time is frozen, and this is how a
    held path follows it): the cubic offset from its present value d1 and rate w1
    at t1 to ``target`` with zero rate at the catch time t2, so the hand's path
    moves its end point by ``target`` without changing its end velocity.

    The acceleration of a cubic is linear in time and affine in its end value,
    so the largest fraction k in [0, 1] of the step (target - d1) that keeps
    every axis within +/-``accel_limit`` has a closed form; the correction aims
    at d1 + k (target - d1). Where no k keeps to the limit (w1 alone breaks it)
    the step is not taken (k = 0)."""
    T = float(t2) - float(t1)
    if not (np.isfinite(T) and T > 0.0) or not accel_limit > 0.0:
        raise ValueError("need t2 > t1 and a positive accel_limit")
    d1 = finite_vector(d1, 3, "d1")
    w1 = finite_vector(w1, 3, "w1")
    step = finite_vector(target, 3, "target") - d1
    # a(t1) = 6 step / T^2 - 4 w1 / T and a(t2) = -6 step / T^2 + 2 w1 / T (eqs. 4.7-4.10, v2 = 0):
    # each axis at each end allows k in an interval; take the largest k in all of them and [0, 1]
    lo, hi = 0.0, 1.0
    for gain, base in ((6.0 / T**2, -4.0 / T), (-6.0 / T**2, 2.0 / T)):
        for g, b in zip(gain * step, base * w1):
            if abs(g) > 1e-12:  # a step too small to matter on this axis limits nothing
                k1, k2 = (-accel_limit - b) / g, (accel_limit - b) / g
                lo, hi = max(lo, min(k1, k2)), min(hi, max(k1, k2))
    k = hi if lo <= hi else 0.0
    return CubicPath.build(t1, d1, w1, t2, d1 + k * step, np.zeros(3))


# --------------------------------------------------------------------------
# Second-order filter (4.5.1)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class SecondOrderFilterParams:
    """Gains of eqs. 4.4-4.5 (the thesis gives no values: choose).

    lambda is driven toward ``lambda_high`` while the hand is within
    ``near_distance`` of the ball, else toward ``lambda_low``, by the first-order
    filter of eq. 4.5 whose per-step constant is f = 1 - exp(-dt / lambda_tau)
    (the same filter at any step size dt; f = 0.095 at 200 Hz).
    """

    lambda_low: float = 6.0  # 1/s: initial error 0.5 m -> 18 m/s^2 peak before the clamp
    lambda_high: float = 15.0  # 1/s
    lambda_tau: float = 0.05  # s
    near_distance: float = 0.3  # m
    match_velocity: bool = False  # False: "snatching" (4.1.1), no x_c_dot term
    accel_limit: float | None = ACCEL_LIMIT  # per-axis clamp (5.1); None: no clamp

    def __post_init__(self):
        if not (0.0 < self.lambda_low <= self.lambda_high):
            raise ValueError("need 0 < lambda_low <= lambda_high")
        if not (self.lambda_tau > 0.0 and self.near_distance >= 0.0):
            raise ValueError("lambda_tau must be positive, near_distance non-negative")


class SecondOrderFilterPath:
    """Desired path from the second-order filter, eq. 4.4 per axis:

        x_d'' = 2 lambda (x_c' - x_d') + lambda^2 (x_c - x_d),

    with x_c' taken as 0 when not ``match_velocity`` (snatching: the hand
    arrives at the catch point and waits), integrated by semi-implicit Euler
    over each interval between ``update`` calls; lambda follows eq. 4.5.
    """

    def __init__(self, params: SecondOrderFilterParams, t0: float, p0_wam, v0_wam=(0.0, 0.0, 0.0)):
        self.params = params
        self.t = float(t0)
        self.p = finite_vector(p0_wam, 3, "p0_wam").copy()
        self.v = finite_vector(v0_wam, 3, "v0_wam").copy()
        self.a = np.zeros(3)
        self.lam = params.lambda_low  # eq. 4.5: starts at lambda_low

    def update(self, t: float, p_c_wam, v_c_wam, hand_ball_distance: float):
        """Advance to time t toward catch point p_c (velocity v_c); returns the
        desired (p, v, a) at t."""
        dt = float(t) - self.t
        if not (np.isfinite(dt) and dt >= 0.0):
            raise ValueError("SecondOrderFilterPath.update needs non-decreasing finite times")
        if not np.isfinite(hand_ball_distance) or hand_ball_distance < 0.0:
            raise ValueError("hand_ball_distance must be finite and non-negative")
        pc = finite_vector(p_c_wam, 3, "p_c_wam")
        vc = finite_vector(v_c_wam, 3, "v_c_wam") if self.params.match_velocity else np.zeros(3)
        prm = self.params
        target = prm.lambda_high if hand_ball_distance < prm.near_distance else prm.lambda_low
        f = 1.0 - math.exp(-dt / prm.lambda_tau)
        self.lam += f * (target - self.lam)  # eq. 4.5
        lam = self.lam
        a = 2.0 * lam * (vc - self.v) + lam * lam * (pc - self.p)  # eq. 4.4
        if prm.accel_limit is not None:
            a = clamp_acceleration(a, prm.accel_limit)
        self.v = self.v + a * dt
        self.p = self.p + self.v * dt
        self.a = a
        self.t = float(t)
        return self.p.copy(), self.v.copy(), a


# --------------------------------------------------------------------------
# Path matching and post-catch deceleration (4.7)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class PostCatchParams:
    """Matching and deceleration (4.7). The thesis gives only the 0.05 s; the
    rest is chosen here.

    Braking: constant deceleration ``brake`` against the current velocity
    (12 m/s^2: a 3 m/s ball stops in 0.25 s over 0.375 m, under the 15 m/s^2
    per-axis limit). Force fields (spring + one-sided damper, active only
    inside the field):

    * floor: for z below ``floor_z + floor_field_height`` (0.30 m above the
      foam, z_wam = -0.30), a_z += k (depth) - c min(v_z, 0);
    * base: for horizontal radius below ``radial_field_radius`` (0.30 m, 5 cm
      outside the inner cylinder), a_radial += k (depth) - c min(v_r, 0).

    k = 150 1/s^2 and c = 25 1/s (damping ratio ~1) stop a 2 m/s approach
    within ~5 cm of the field boundary when not saturated. The fields are
    clipped per axis to ``accel_limit``, the brake is added and the total
    clipped again: where that is not enough (far, fast,
    low catches) the desired path enters the floor, as 4.7 reports of the
    real arm.
    """

    match_duration: float = 0.05  # s (4.7)
    brake: float = 12.0  # m/s^2
    accel_limit: float = ACCEL_LIMIT  # per axis (5.1)
    floor_z: float = -DEFAULT.room.wam_base_height  # foam floor in the WAM frame
    floor_field_height: float = 0.30  # m above the floor
    floor_stiffness: float = 150.0  # 1/s^2
    floor_damping: float = 25.0  # 1/s
    radial_field_radius: float = 0.30  # m from the base axis
    radial_stiffness: float = 150.0  # 1/s^2
    radial_damping: float = 25.0  # 1/s
    dt: float = 0.001  # s: internal integration step

    def __post_init__(self):
        if self.match_duration < 0.0 or not self.brake > 0.0 or not self.dt > 0.0:
            raise ValueError("need match_duration >= 0, brake > 0, dt > 0")
        if not self.accel_limit > 0.0:
            raise ValueError("accel_limit must be positive")


class PostCatchPath:
    """Desired path from the catch time on (4.7).

    For t <= t_catch + match_duration the desired path is the predicted ball
    path (position, velocity and its acceleration). After that it brakes at
    ``brake`` against its velocity, starting along the ball's direction of
    travel at the end of matching, until at rest, plus the force fields of
    ``PostCatchParams``. ``sample(t)`` is a deterministic function of t: the
    braking phase is integrated with the fixed step ``params.dt`` from the end
    of matching (results are cached, so calls with increasing t are cheap).
    """

    def __init__(self, ball_path: BallPath, t_catch: float, params: PostCatchParams | None = None,
                 hand_state=None):
        """``hand_state``: the desired (p, v) of the hand at ``t_catch``. Given, matching
        applies the ball's acceleration to it (the hand keeps its offset and velocity
        difference from the ball, so a path that met the ball with alpha < 1 does not jump
        to the ball's velocity); None: the hand is on the ball's path."""
        if not np.isfinite(t_catch):
            raise ValueError("t_catch must be finite")
        self.path = ball_path
        self.params = params if params is not None else PostCatchParams()
        self.t_catch = float(t_catch)
        self.t_match_end = self.t_catch + self.params.match_duration
        self._dp = np.zeros(3)
        self._dv = np.zeros(3)
        if hand_state is not None:
            pb, vb = ball_path.predict(self.t_catch)
            self._dp = finite_vector(hand_state[0], 3, "hand position") - finite_vector(pb, 3, "predicted position")
            self._dv = finite_vector(hand_state[1], 3, "hand velocity") - finite_vector(vb, 3, "predicted velocity")
        p, v = self._matched(self.t_match_end)
        self._p0 = finite_vector(p, 3, "predicted position")
        self._v0 = finite_vector(v, 3, "predicted velocity")
        self._k = 0  # integration steps done
        self._start = (tuple(self._p0.tolist()), tuple(self._v0.tolist()))
        self._p, self._v = self._start  # the state after _k steps, float triples

    def _matched(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        p, v = self.path.predict(t)
        s = t - self.t_catch
        return (finite_vector(p, 3, "predicted position") + self._dp + self._dv * s,
                finite_vector(v, 3, "predicted velocity") + self._dv)

    def _ball_acceleration(self, t: float) -> np.ndarray:
        acc = getattr(self.path, "acceleration", None)
        if callable(acc):
            return finite_vector(acc(t), 3, "ball acceleration")
        h = 1e-3  # central difference of the predicted velocity (exact for a parabola)
        return (np.asarray(self.path.predict(t + h)[1]) - np.asarray(self.path.predict(t - h)[1])) / (
            2.0 * h
        )

    def field_acceleration(self, p: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Software force fields of 4.7 at desired state (p, v)."""
        return np.array(self._fields(tuple(map(float, p)), tuple(map(float, v))))

    # The braking phase runs on float triples: a few hundred 3-vector steps per path, where
    # numpy's per-call overhead is most of the cost. Each operation is the one the array form
    # made, element by element (the dot products left to right), so the bits are the same.
    def _fields(self, p: tuple, v: tuple) -> tuple:
        prm = self.params
        px, py, pz = p
        vx, vy, vz = v
        ax = ay = az = 0.0
        z_field = prm.floor_z + prm.floor_field_height
        if pz < z_field:
            az += prm.floor_stiffness * (z_field - pz) - prm.floor_damping * min(vz, 0.0)
        r = math.hypot(px, py)
        if r < prm.radial_field_radius:
            if r > 1e-9:
                nx, ny, nz = px / r, py / r, 0.0 / r
            else:  # on the axis: push back the way it came, else along +x
                s = math.hypot(vx, vy)
                nx, ny, nz = (-vx / s, -vy / s, 0.0 / s) if s > 1e-9 else (1.0, 0.0, 0.0)
            v_r = vx * nx + vy * ny + vz * nz
            c = prm.radial_stiffness * (prm.radial_field_radius - r) - prm.radial_damping * min(v_r, 0.0)
            ax, ay, az = ax + nx * c, ay + ny * c, az + nz * c
        return ax, ay, az

    def _acceleration(self, p: tuple, v: tuple) -> tuple:
        prm = self.params
        lim = prm.accel_limit
        vx, vy, vz = v
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        # Clip the fields first so that the brake still acts on a hand that
        # the floor field pushes back up (no bounce through the field).
        ax, ay, az = (min(max(x, -lim), lim) for x in self._fields(p, v))
        if speed > 0.0:
            # Never brake past rest within one step (no reversal, no chatter).
            m = min(prm.brake, speed / prm.dt)
            ax, ay, az = ax - vx / speed * m, ay - vy / speed * m, az - vz / speed * m
        return min(max(ax, -lim), lim), min(max(ay, -lim), lim), min(max(az, -lim), lim)

    def _step(self, p: tuple, v: tuple, h: float) -> tuple:
        a = self._acceleration(p, v)
        v_new = (v[0] + a[0] * h, v[1] + a[1] * h, v[2] + a[2] * h)
        return (p[0] + v_new[0] * h, p[1] + v_new[1] * h, p[2] + v_new[2] * h), v_new, a

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity, acceleration at time t >= t_catch."""
        if not np.isfinite(t):
            raise ValueError("t must be finite")
        if t <= self.t_match_end:
            p, v = self._matched(t)
            return p, v, self._ball_acceleration(t)
        h = self.params.dt
        k_target = int(math.floor((t - self.t_match_end) / h + 1e-9))
        if k_target < self._k:  # going back in time: restart the integration
            self._k, (self._p, self._v) = 0, self._start
        p, v = self._p, self._v
        while self._k < k_target:
            p, v, _ = self._step(p, v, h)
            self._k += 1
        self._p, self._v = p, v
        rest = (t - self.t_match_end) - self._k * h
        if rest > 1e-12:
            p, v, a = self._step(p, v, rest)
            return np.array(p), np.array(v), np.array(a)
        return np.array(p), np.array(v), np.array(self._acceleration(p, v))


def post_catch_lowest_z(ball_path: BallPath, t_catch: float, p_hand, v_hand, params: PostCatchParams | None = None,
                        *, horizon: float = 0.6, step: float = 0.01) -> float:
    """The lowest height (z, WAM frame) the desired path of 4.7 takes the hand to after a catch at
    ``t_catch`` with the hand's desired state (p_hand, v_hand) there: :class:`PostCatchPath`
    followed, integrated at ``step``, until it stops descending or ``horizon`` s have passed.
    (Not in the thesis: 4.7 reports that the real arm's deceleration sometimes hit the floor.)"""
    prm = params if params is not None else PostCatchParams()
    post = PostCatchPath(ball_path, t_catch, replace(prm, dt=max(prm.dt, step)), hand_state=(p_hand, v_hand))
    z_low = float(finite_vector(p_hand, 3, "p_hand")[2])
    for k in range(1, int(math.ceil(horizon / step)) + 1):
        p, v, _ = post.sample(t_catch + k * step)
        z_low = min(z_low, float(p[2]))
        if v[2] >= 0.0 and k * step > prm.match_duration:
            break
    return z_low
