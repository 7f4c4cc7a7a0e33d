"""Catch time / catch point selection (thesis 4.4).

The planner works on any predicted ball path: an object with
``predict(t) -> (p_wam, v_wam)`` giving the ball's position (m) and velocity
(m/s) in the WAM base frame at absolute time t (s). ``ParabolicBallPath``
builds one from the parabolic-fit constants of eq. 4.1 / B.1,
C (3x3, rows x, y, z; columns acceleration, velocity, position), with
state(t) = C @ ((t - t_origin)^2 / 2, t - t_origin, 1).

Catch point determination (4.4.2) is a catch *time* search:

1. start at the time of the x-y path's closest approach to the base axis,
   eq. 4.2, from the path's x-y position and velocity at the fit origin;
2. step back along the path (``step``) while the candidate lies inside the
   inner cylinder or below the floor margin, or (deceleration constraint,
   4.4.1; project choice of form) leaves too little height to stop above the
   floor after the 0.05 s of path matching (``CatchPointParams.stop_height``);
3. the ball is uncatchable when a candidate lies beyond the outer sphere, above
   the maximum catch height, or less than ``min_lead`` (0.3 s) ahead of t_now.
   Order of the checks (project decision where 4.4.2 is loose): a candidate
   below the floor margin (or without room to stop) is stepped back before
   the outer sphere is checked, since the ball reaches the closest approach of
   a short toss under the floor;
   then outer sphere, inner cylinder, maximum height, as in 4.4.2;
4. far catch points (|p| > ``far_radius``) are moved ``far_advance`` earlier,
   higher in the arc, to leave room for deceleration ("Additional
   Adjustments"); the adjustment is kept only if the earlier point also meets
   every constraint.

It is rerun at every new fit. After the close command (4.6) the catch time is
frozen (``freeze``); the point still follows the fit and the ball becomes
uncatchable if that point leaves the workspace (4.4.2), by default the same
limits the search used. ``CatchPointParams.frozen_limits`` can name a wider
one: a policy that searches inside a margin of its own (a larger inner
cylinder than the arm's safety cylinder) need not abort a catch whose frozen
point drifts a few millimetres into that margin as the fit converges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from activecatch.config import DEFAULT


class BallPath(Protocol):
    """A predicted ball path in the WAM base frame."""

    def predict(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) m and velocity (3,) m/s at absolute time t (s)."""
        ...


class ParabolicBallPath:
    """The parabolic-fit path of eq. 4.1 (B.1): state(tau) = C @ (tau^2/2, tau, 1),
    tau = t - t_origin, C rows x, y, z and columns acceleration, velocity,
    position, WAM base frame."""

    def __init__(self, C, t_origin: float = 0.0):
        C = np.asarray(C, dtype=float)
        if C.shape != (3, 3):
            raise ValueError(f"parabolic constants C must be 3x3, got {C.shape}")
        if not np.all(np.isfinite(C)) or not np.isfinite(t_origin):
            raise ValueError("parabolic constants and t_origin must be finite")
        self.C = C.copy()
        self.t_origin = float(t_origin)

    def predict(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        tau = t - self.t_origin
        a, v, p = self.C[:, 0], self.C[:, 1], self.C[:, 2]
        return p + v * tau + 0.5 * a * tau * tau, v + a * tau

    def acceleration(self, t: float) -> np.ndarray:
        return self.C[:, 0].copy()


def ball_path_from_constants(C, t_origin: float = 0.0) -> ParabolicBallPath:
    """Helper: the ``BallPath`` of fit constants C (eq. 4.1) with time origin t_origin."""
    return ParabolicBallPath(C, t_origin)


class Reason:
    """Why a toss is uncatchable (``CatchPlan.reason``)."""

    OUTER = "outside outer sphere"
    HIGH = "above max height"
    SOON = "too soon"
    INNER = "inside inner cylinder"
    LOW = "below floor margin"
    FROZEN = "frozen catch point left workspace: "  # + one of the above
    BAD_PATH = "path prediction not finite"


@dataclass(frozen=True)
class WorkspaceLimits:
    """Safe catching workspace of the WAM (4.4.1, Figs. 4-3 and 4-4), WAM frame.

    The floor is at z_wam = -0.60 (config.RoomLayout.wam_base_height). Choices:
    z_min = -0.45 keeps the catch point 0.15 m above the foam; z_max = 0.75 m
    above the shoulder stops reaching for high lobs.
    """

    inner_radius: float = 0.25  # cylinder about the base axis, extended upward (4.4.1)
    outer_radius: float = 1.0  # sphere about the shoulder, ~ arm length (4.4.1)
    z_min: float = -(DEFAULT.room.wam_base_height - 0.15)  # choose: floor margin 0.15 m
    z_max: float = 0.75  # choose: max catch height

    def __post_init__(self):
        if not (0.0 <= self.inner_radius < self.outer_radius):
            raise ValueError("need 0 <= inner_radius < outer_radius")
        if not self.z_min < self.z_max:
            raise ValueError("need z_min < z_max")

    def violation(self, p_wam, *, check_ceiling: bool = True) -> str | None:
        """The first constraint p_wam violates (a ``Reason``), or None."""
        x, y, z = (float(c) for c in p_wam)
        if x * x + y * y + z * z > self.outer_radius**2:
            return Reason.OUTER
        if x * x + y * y < self.inner_radius**2:
            return Reason.INNER
        if check_ceiling and z > self.z_max:
            return Reason.HIGH
        if z < self.z_min:
            return Reason.LOW
        return None

    def contains(self, P_wam, *, check_ceiling: bool = False) -> np.ndarray:
        """Vectorised: which rows of P_wam (n, 3) are inside the outer sphere,
        outside the inner cylinder and above the floor margin (and below z_max
        when ``check_ceiling``)."""
        P = np.atleast_2d(np.asarray(P_wam, dtype=float))
        r2 = P[:, 0] ** 2 + P[:, 1] ** 2
        ok = (r2 + P[:, 2] ** 2 <= self.outer_radius**2) & (r2 >= self.inner_radius**2)
        ok &= P[:, 2] >= self.z_min
        if check_ceiling:
            ok &= P[:, 2] <= self.z_max
        return ok


@dataclass(frozen=True)
class CatchPointParams:
    """Parameters of the catch time search (4.4.2)."""

    limits: WorkspaceLimits = field(default_factory=WorkspaceLimits)
    min_lead: float = 0.3  # s: uncatchable when t_catch - t_now is below this (4.4.2)
    step: float = 0.005  # s: step back along the path (choose: one 200 Hz tick)
    far_radius: float = 0.8  # m: |p_catch| beyond which the catch is moved earlier (choose)
    far_advance: float = 0.03  # s: how much earlier (choose)
    max_lookahead: float = 2.0  # s: the search starts no later than t_now + this (choose)
    min_speed_xy: float = 0.05  # m/s: below this eq. 4.2 is ill-posed; start at the lookahead
    # Deceleration constraint (4.4.1: the floor margin is "to allow enough room
    # for the WAM to decelerate"), choose: after matching the ball for
    # ``match_duration`` (4.7) the hand must stop its downward speed at
    # ``stop_deceleration`` above ``floor_z + stop_clearance``; None disables it.
    # m/s^2: the post-catch path brakes at 12 m/s^2 and its floor field adds up to
    # the 15 m/s^2 per-axis limit (paths.PostCatchParams), so 15 is what it can do
    stop_deceleration: float | None = 15.0
    stop_clearance: float = 0.0  # m above the floor
    match_duration: float = 0.05  # s (4.7)
    floor_z: float = -DEFAULT.room.wam_base_height  # foam floor in the WAM frame
    # the workspace a frozen catch point must stay in (4.4.2); None: ``limits``
    frozen_limits: WorkspaceLimits | None = None

    def __post_init__(self):
        for name in ("min_lead", "step", "max_lookahead", "min_speed_xy"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"CatchPointParams.{name} must be positive")
        if self.far_advance < 0.0 or self.far_radius <= 0.0:
            raise ValueError("far_radius must be positive and far_advance non-negative")
        if self.max_lookahead <= self.min_lead:
            raise ValueError("max_lookahead must exceed min_lead")
        if self.stop_deceleration is not None and not self.stop_deceleration > 0.0:
            raise ValueError("stop_deceleration must be positive (or None)")

    def stop_height(self, path: "BallPath", t: float) -> float:
        """Lowest z the hand reaches catching at t: ball state after matching,
        then constant vertical deceleration ``stop_deceleration``."""
        p, v = path.predict(t + self.match_duration)
        vz = min(float(v[2]), 0.0)
        return float(p[2]) - vz * vz / (2.0 * self.stop_deceleration)

    def room_to_stop(self, path: "BallPath", t: float) -> bool:
        if self.stop_deceleration is None:
            return True
        return self.stop_height(path, t) >= self.floor_z + self.stop_clearance


@dataclass(frozen=True)
class CatchPlan:
    """Result of one catch point determination. When not ``catchable``,
    t_catch/p_catch/v_catch are None and ``reason`` says why."""

    catchable: bool
    t_catch: float | None
    p_catch: np.ndarray | None
    v_catch: np.ndarray | None
    reason: str = ""
    frozen: bool = False
    far_adjusted: bool = False


def closest_approach_time(p0_wam, v0_wam, t0: float) -> float | None:
    """Eq. 4.2: time at which the x-y path p0 + v0 (t - t0) comes closest to the
    base axis, t0 + |p_i| (-p_i^ . v_i^) / |v_i| = t0 - (p_i . v_i) / |v_i|^2
    (x-y parts only). None when the x-y velocity is zero."""
    p = np.asarray(p0_wam, dtype=float)[:2]
    v = np.asarray(v0_wam, dtype=float)[:2]
    vv = float(v @ v)
    if vv == 0.0:
        return None
    return t0 - float(p @ v) / vv


class CatchPointPlanner:
    """Catch time / point determination of 4.4.2, rerun at every new fit.

    ``plan(path, t_now, t_origin)``: the search of the module docstring.
    ``freeze(t_catch)``: after the close command the catch time is fixed (4.4.2,
    4.6); ``plan`` then only re-evaluates the point at that time against the
    workspace. ``unfreeze()`` for the next toss.
    """

    def __init__(self, params: CatchPointParams | None = None):
        self.params = params if params is not None else CatchPointParams()
        self._t_frozen: float | None = None

    @property
    def frozen_time(self) -> float | None:
        return self._t_frozen

    def freeze(self, t_catch: float) -> None:
        if not np.isfinite(t_catch):
            raise ValueError("freeze needs a finite catch time")
        self._t_frozen = float(t_catch)

    def unfreeze(self) -> None:
        self._t_frozen = None

    @staticmethod
    def _state(path: BallPath, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        p, v = path.predict(t)
        p = np.asarray(p, dtype=float)
        v = np.asarray(v, dtype=float)
        if p.shape != (3,) or v.shape != (3,):
            raise ValueError("path.predict must return two 3-vectors")
        if not all(map(math.isfinite, p.tolist() + v.tolist())):  # (np.isfinite's dispatch: 4x the cost)
            return None
        return p, v

    def plan(self, path: BallPath, t_now: float, t_origin: float) -> CatchPlan:
        """Catch time/point for the current fit (4.4.2). Times absolute, s."""
        if not (np.isfinite(t_now) and np.isfinite(t_origin)):
            raise ValueError("t_now and t_origin must be finite")
        lim = self.params.limits
        if self._t_frozen is not None:
            st = self._state(path, self._t_frozen)
            if st is None:
                return CatchPlan(False, None, None, None, Reason.BAD_PATH, frozen=True)
            bad = (self.params.frozen_limits or lim).violation(st[0])
            if bad is not None:
                return CatchPlan(False, None, None, None, Reason.FROZEN + bad, frozen=True)
            return CatchPlan(True, self._t_frozen, st[0], st[1], "", frozen=True)

        prm = self.params
        st0 = self._state(path, t_origin)
        if st0 is None:
            return CatchPlan(False, None, None, None, Reason.BAD_PATH)
        t_latest = t_now + prm.max_lookahead
        v_xy = float(np.hypot(st0[1][0], st0[1][1]))
        t_c = closest_approach_time(st0[0], st0[1], t_origin) if v_xy >= prm.min_speed_xy else None
        t = t_latest if t_c is None else min(t_c, t_latest)

        found = self._search_back(path, t, t_now)
        if isinstance(found, str):
            return CatchPlan(False, None, None, None, found)
        t, p, v = found

        # Additional adjustment (4.4.2): catch far points higher in the arc.
        if prm.far_advance > 0.0 and float(np.linalg.norm(p)) > prm.far_radius:
            t_adj = t - prm.far_advance
            st = self._state(path, t_adj)
            if (
                st is not None
                and t_adj - t_now >= prm.min_lead
                and lim.violation(st[0]) is None
                and prm.room_to_stop(path, t_adj)
            ):
                return CatchPlan(True, t_adj, st[0], st[1], "", far_adjusted=True)
        return CatchPlan(True, t, p, v, "")

    def _search_back(self, path: BallPath, t: float, t_now: float):
        """Step back from t until a candidate meets the constraints; returns
        (t, p, v) or the ``Reason`` the ball is uncatchable."""
        prm = self.params
        lim = prm.limits
        # The lead check bounds the loop: at most (t - t_now - min_lead)/step steps.
        k = 0
        t0 = t
        while True:
            t = t0 - k * prm.step
            if t - t_now < prm.min_lead - 1e-12:
                return Reason.SOON
            st = self._state(path, t)
            if st is None:
                return Reason.BAD_PATH
            # Below the floor margin comes first: such a point can never be the
            # catch point and stepping back raises it, so it must not be
            # rejected as "outside outer sphere" (short tosses reach the
            # closest approach under the floor, where |p| may exceed 1 m).
            if st[0][2] < lim.z_min or not prm.room_to_stop(path, t):
                k += 1
                continue
            bad = lim.violation(st[0])
            if bad is None:
                return t, st[0], st[1]
            if bad in (Reason.OUTER, Reason.HIGH):
                return bad
            k += 1  # inside the inner cylinder: move back along the path
