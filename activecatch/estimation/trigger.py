"""Toss trigger: has the ball left the thrower's hand? (4.2.1, Fig. 4-2)

Two measures of the ball in the WAM frame: its height z and its radial
distance r = sqrt(x^2 + y^2) from the WAM base axis (the z axis of the WAM
frame). While the ball is held, the trigger keeps the lowest z and the
largest r seen so far (the low point of the back-swing and its farthest
reach). The toss triggers when both offsets are exceeded at once:

    z > z_low + dz   and   r < r_far - dr

i.e. the ball has risen clearly above the low point of the swing while
coming clearly toward the WAM. (NUMBERS.md's one-line summary says "lower
and farther"; the thesis's prose and Fig. 4-2 put the references at the
lowest, farthest point, so the ball must be higher and nearer to pass them.)

Defaults (the thesis gives no figures; "choose"):

* ``dz = 0.30 m``. The z offset must exceed the height the hand rises from
  the bottom of the swing to the release point, otherwise the trigger fires
  while the ball is still in the hand. For an arm of ~0.65 m swinging about
  a shoulder ~1.4 m high and releasing ~1.0 m above the floor, the release is
  ~0.25 m above the swing's low point; 0.30 m fires a frame or two after
  release (the ball leaves rising at ~2.5 m/s). A thrower releasing lower
  loses a few more frames; one releasing more than dz above the low point
  feeds a frame or two of hand data into the fit. The offsets belong to the
  thrower: the twin's (``sim.thrower``) lets go only 0.09-0.13 m above the low
  point, 30-36 deg past it, so the catching policies use dz = 0.13 m
  (``CatchPolicy.trigger_dz``). On 300 of its tosses the default 0.30 m never
  fires on 123 and fires a median 7.7 frames late on the rest; 0.13 m fires
  on all 300 after the release, a median 1.3 frames and at most 3.2 later
  (``tests/test_trigger.py::test_the_catchers_offsets_on_the_twins_thrower``).
* ``dr = 0.10 m``. The radial test is what keeps the back-swing (ball going
  away from the WAM, possibly rising behind the thrower) from triggering:
  r_far follows the ball outward, so r < r_far - dr cannot hold while the
  ball moves away. 0.10 m is well above triangulation noise (~10 mm, 5.3.1)
  and a standing thrower's sway.

The triggering sample is itself taken to be in free flight: feed it, and the
samples after it, to the parabolic fit (4.2.2).
"""

from __future__ import annotations

import math

import numpy as np

from activecatch.estimation.parabolic import check_sample

__all__ = ["FlightTrigger", "TossTrigger"]


class TossTrigger:
    """Offset trigger of 4.2.1.

    Parameters
    ----------
    dz:
        Height (m) above the lowest point reached that the ball must exceed.
    dr:
        Radial distance (m) inside the farthest point reached that the ball must pass.
    """

    def __init__(self, dz: float = 0.30, dr: float = 0.10) -> None:
        dz, dr = float(dz), float(dr)
        if not (math.isfinite(dz) and dz > 0.0):
            raise ValueError(f"dz must be a positive distance in m, got {dz}")
        if not (math.isfinite(dr) and dr > 0.0):
            raise ValueError(f"dr must be a positive distance in m, got {dr}")
        self.dz = dz
        self.dr = dr
        self.reset()

    #: how many samples, the triggering one last, the decision rests on (and ``t_flight_start`` can reach back over)
    window = 1

    def reset(self) -> None:
        """Re-arm: forget the references and any trigger."""
        self.z_low: float | None = None
        self.r_far: float | None = None
        self.triggered = False
        self.t_trigger: float | None = None
        self.p_trigger: np.ndarray | None = None
        self.fired_by: str | None = None  # the test that fired: "offsets" (FlightTrigger: or "free fall")
        self._t_last: float | None = None

    @property
    def t_flight_start(self) -> float | None:
        """The first sample time taken to be in free flight: the triggering sample's."""
        return self.t_trigger

    def update(self, t: float, p_wam: np.ndarray) -> bool:
        """Feed one ball position (m, WAM frame) at time ``t`` (s).

        Returns True only at the sample that triggers; False before and after.
        """
        t, p = check_sample(t, p_wam, self._t_last)
        self._t_last = t
        if self.triggered:
            return False
        z = float(p[2])
        r = math.hypot(p[0], p[1])
        if self.z_low is None:
            # First sample: references start at the ball (offsets from its current place).
            self.z_low, self.r_far = z, r
            return False
        self.z_low = min(self.z_low, z)
        self.r_far = max(self.r_far, r)
        if z > self.z_low + self.dz and r < self.r_far - self.dr:
            self.triggered = True
            self.t_trigger = t
            self.p_trigger = p.copy()
            self.fired_by = "offsets"
            return True
        return False


class FlightTrigger(TossTrigger):
    """The offsets of 4.2.1, or free fall seen directly (not in the thesis).

    The offset test needs the ball to rise ``dz`` above the low point of the swing, which
    a thrower releasing at the arm's 30-36 deg ahead of it does (``sim.thrower``). A
    flatter toss leaves lower and faster, and may never rise that far
    (``experiments.toss_speed``). This trigger also fires when the last ``window``
    samples, all taken since the lowest point the ball reached while coming toward the
    WAM, fit a parabola whose acceleration is within ``accel_tol`` of gravity, with the
    ball coming toward the WAM's base axis at ``min_approach_speed`` or more.

    Why a held ball fails the test: past the low point of the swing its acceleration is
    the arc's centripetal one, up toward the shoulder (~20-35 m/s^2 at release speeds),
    30-45 m/s^2 from gravity's; before the low point the window would reach back past it;
    held still, or carried up and slowed in the follow-through, it does not come toward
    the WAM at 1 m/s (a toss from 1.5 m or more that reaches the arm within a second
    does). The test needs ``window`` samples of flight, so where both tests can fire the
    offsets fire first (a sample or two after the release, against ~0.1 s at 60 Hz).

    One sample of the arc just before the release bends a parabola fitted through it by
    only a few millimetres, which the test cannot tell from the flight, so the flight is
    taken to start at the window's second sample (``t_flight_start``), from which a fit
    can take the samples.

    ``gravity`` is the acceleration of free fall in the frame of the points (WAM: z up).
    Air drag on a tennis ball at 5 m/s is ~0.5 m/s^2, well inside ``accel_tol``; the
    eyes' frame-to-frame noise (~1 mm: their errors are mostly smooth biases of the
    calibration, ``experiments.toss_speed``) spreads the fitted acceleration by ~1-2 m/s^2.
    """

    def __init__(self, dz: float = 0.30, dr: float = 0.10, window: int = 6, accel_tol: float = 6.0,
                 min_approach_speed: float = 1.0, gravity=(0.0, 0.0, -9.81)) -> None:
        window = int(window)
        if window < 4:
            raise ValueError(f"window must be at least 4 samples (a parabola and a residual), got {window}")
        for name, v in (("accel_tol", accel_tol), ("min_approach_speed", min_approach_speed)):
            if not (math.isfinite(float(v)) and float(v) > 0.0):
                raise ValueError(f"{name} must be positive, got {v}")
        self.window = window
        self.accel_tol = float(accel_tol)
        self.min_approach_speed = float(min_approach_speed)
        self.gravity = np.asarray(gravity, dtype=float)
        if self.gravity.shape != (3,) or not np.all(np.isfinite(self.gravity)):
            raise ValueError(f"gravity must be a finite 3-vector, got {gravity!r}")
        super().__init__(dz, dr)

    def reset(self) -> None:
        super().reset()
        self._recent: list[tuple[float, np.ndarray]] = []
        self._t_low_approach: float | None = None  # when the ball was lowest while coming toward the WAM
        self._z_low_approach = math.inf
        self._t_flight_start: float | None = None

    @property
    def t_flight_start(self) -> float | None:
        return self._t_flight_start

    def update(self, t: float, p_wam: np.ndarray) -> bool:
        if self.triggered:
            return False
        if super().update(t, p_wam):
            self._t_flight_start = self.t_trigger
            return True
        p = np.asarray(p_wam, dtype=float)  # checked by the offset test
        t = float(t)
        self._recent.append((t, p))
        if len(self._recent) > self.window:
            del self._recent[0]
        r = math.hypot(p[0], p[1])
        if r >= self.r_far - self.dr:
            return False  # not (or no longer) coming toward the WAM: no low point of the approach yet
        if p[2] <= self._z_low_approach:
            self._z_low_approach, self._t_low_approach = float(p[2]), t
            return False
        if len(self._recent) < self.window or self._recent[0][0] <= self._t_low_approach:
            return False
        if not self._free_fall():
            return False
        self.triggered = True
        self.fired_by = "free fall"
        self.t_trigger, self.p_trigger = t, p.copy()
        self._t_flight_start = self._recent[1][0]
        return True

    def _free_fall(self) -> bool:
        """Whether the window fits a parabola with gravity's acceleration, coming toward the WAM."""
        ts = np.array([s[0] for s in self._recent])
        P = np.array([s[1] for s in self._recent])
        tau = ts - ts[-1]
        A = np.column_stack([np.ones_like(tau), tau, 0.5 * tau * tau])
        coef, *_ = np.linalg.lstsq(A, P, rcond=None)  # rows: position, velocity, acceleration at the newest sample
        p, v, a = coef
        if np.linalg.norm(a - self.gravity) > self.accel_tol:
            return False
        r = math.hypot(p[0], p[1])
        return r > 0.0 and -(v[0] * p[0] + v[1] * p[1]) / r >= self.min_approach_speed
