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
  feeds a frame or two of hand data into the fit.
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

__all__ = ["TossTrigger"]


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

    def reset(self) -> None:
        """Re-arm: forget the references and any trigger."""
        self.z_low: float | None = None
        self.r_far: float | None = None
        self.triggered = False
        self.t_trigger: float | None = None
        self.p_trigger: np.ndarray | None = None
        self._t_last: float | None = None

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
            return True
        return False
