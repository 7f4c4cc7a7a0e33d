"""Recursive least-squares parabolic fit of the ball's flight (4.2.2, B.1).

The ball's path in the WAM frame is fitted by first-order polynomials in x and
y and a second-order polynomial in z (eq. 4.1)::

    state(t) = C_prb @ (t**2 / 2, t, 1)

with ``C_prb`` rows x, y, z and columns acceleration, velocity, position. The
fit is recursive in the sense of B.1: it keeps running sums of the time powers
and of the data, so each new point costs the same however many came before.
All points weigh the same; nothing is forgotten.

Per-point rules (4.2.2, B.1):

* 1 point: position only (velocity and acceleration reported as 0: one point
  says nothing about motion).
* 2 points: linear fits in x, y, z, with the z acceleration assumed to be
  gravity, -9.81 m/s^2.
* 3 or more: the z acceleration is computed (eqs. B.3-B.11). For the first 10
  points it is clamped to [-11.31, -8.31] m/s^2 and v_z, p_z are the
  least-squares answer for that fixed acceleration (eqs. B.4-B.5 are exactly
  that answer for a given a_z). From the 11th point on it is unconstrained.
* x and y accelerations are held at 0 (4.2.2: known linear paths).

Conditioning: the sums are kept in tau = t - t_first (the first sample's time
stamp), because powers of absolute time stamps (say t = 1000 s) would lose all
precision in the D terms. ``constants`` still reports C_prb for the time origin
of the time stamps given, as eq. 4.1 reads; ``constants_about(t_ref)`` gives it
for any other origin (the thesis's Table 5.1 is, in effect, about the start of
the fit: ``constants_about(fit.t_first)``).
"""

from __future__ import annotations

import math

import numpy as np

from activecatch.config import GRAVITY

__all__ = ["ParabolicFit", "check_sample"]


def check_sample(t: float, p: np.ndarray, t_last: float | None) -> tuple[float, np.ndarray]:
    """Validate one time-stamped point; return (t as float, p as a (3,) array)."""
    try:
        t = float(t)
    except (TypeError, ValueError):
        raise ValueError(f"time stamp must be a real number, got {t!r}") from None
    if not math.isfinite(t):
        raise ValueError(f"time stamp must be finite, got {t}")
    p = np.asarray(p, dtype=float)
    if p.shape != (3,):
        raise ValueError(f"point must have shape (3,), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"point must be finite, got {p}")
    if t_last is not None and not t > t_last:
        raise ValueError(f"time stamps must increase: {t} s after {t_last} s")
    return t, p


class ParabolicFit:
    """Recursive least-squares fit of eq. 4.1 with the rules of 4.2.2 / B.1.

    Parameters
    ----------
    gravity:
        Magnitude of g (m/s^2); the 2-point fit assumes a_z = -gravity.
    a_z_bounds:
        (lower, upper) clamp on a_z while ``n_points <= n_bounded`` (4.2.2).
    n_bounded:
        Number of first points during which a_z is clamped (4.2.2: 10).
    """

    def __init__(
        self,
        *,
        gravity: float = GRAVITY,
        a_z_bounds: tuple[float, float] = (-11.31, -8.31),
        n_bounded: int = 10,
    ) -> None:
        lo, hi = (float(b) for b in a_z_bounds)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"a_z_bounds must be finite with lower <= upper, got {a_z_bounds}")
        if not (math.isfinite(gravity) and gravity > 0.0):
            raise ValueError(f"gravity must be positive, got {gravity}")
        if int(n_bounded) < 0:
            raise ValueError(f"n_bounded must be >= 0, got {n_bounded}")
        self.gravity = float(gravity)
        self.a_z_bounds = (lo, hi)
        self.n_bounded = int(n_bounded)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget all points."""
        self._n = 0
        self._t0: float | None = None
        self._t_last: float | None = None
        # Running sums in tau = t - t0: S[k] = sum tau^k (k = 0..4),
        # X[k] = sum p * tau^k (k = 0..2), each X[k] a 3-vector.
        self._S = np.zeros(5)
        self._X = np.zeros((3, 3))
        # Constants about tau = 0: columns (a, v, p).
        self._C_tau = np.zeros((3, 3))
        self._clamped = False

    @property
    def n_points(self) -> int:
        return self._n

    @property
    def t_first(self) -> float | None:
        """Time stamp of the first point (the internal time origin), or None."""
        return self._t0

    @property
    def t_last(self) -> float | None:
        return self._t_last

    @property
    def a_z_clamped(self) -> bool:
        """True when the current a_z sits on a bound (or is the 2-point gravity assumption)."""
        return self._clamped

    # ----------------------------------------------------------------- update
    def update(self, t: float, p_wam: np.ndarray) -> None:
        """Add a triangulated ball position ``p_wam`` (m, WAM frame) seen at time ``t`` (s)."""
        t, p = check_sample(t, p_wam, self._t_last)
        if self._t0 is None:
            self._t0 = t
        tau = t - self._t0
        tau2 = tau * tau
        self._S += (1.0, tau, tau2, tau2 * tau, tau2 * tau2)
        self._X[0] += p
        self._X[1] += p * tau
        self._X[2] += p * tau2
        self._n += 1
        self._t_last = t
        self._solve()

    def _solve(self) -> None:
        """Recompute C_prb (about tau = 0) from the running sums, eqs. B.3-B.11."""
        n = self._n
        S0, S1, S2, S3, S4 = self._S
        X0, X1, X2 = self._X  # each (3,): x, y, z
        C = np.zeros((3, 3))
        self._clamped = False
        if n == 1:
            C[:, 2] = X0
            self._C_tau = C
            return
        D1 = S0 * X1 - X0 * S1  # B.6, per axis
        D5 = S0 * S2 - S1 * S1  # B.10
        if not D5 > 0.0:  # cannot happen with strictly increasing times; keep the last answer
            return
        # x, y: linear fits (a = 0), eq. B.4 and B.5 with a = 0.
        v_xy = D1[:2] / D5
        C[:2, 1] = v_xy
        C[:2, 2] = (X0[:2] - v_xy * S1) / S0
        # z acceleration.
        D3 = S0 * S3 - S2 * S1  # B.8
        if n == 2:
            a_z = -self.gravity
            self._clamped = True
        else:
            D2 = S3 * S1 - S2 * S2  # B.7
            D4 = X2[2] * S1 - X1[2] * S2  # B.9, z
            D6 = S4 * S1 - S3 * S2  # B.11
            den = D6 * D5 - D3 * D2
            a_z = 2.0 * (D4 * D5 - D1[2] * D2) / den if den != 0.0 else math.nan  # B.3
            if not math.isfinite(a_z):
                a_z = -self.gravity
                self._clamped = True
            if n <= self.n_bounded:
                lo, hi = self.a_z_bounds
                if a_z < lo or a_z > hi:
                    a_z = min(max(a_z, lo), hi)
                    self._clamped = True
        # B.4, B.5: the least-squares v_z, p_z for this (possibly fixed) a_z.
        v_z = (D1[2] - 0.5 * a_z * D3) / D5
        p_z = (X0[2] - v_z * S1 - 0.5 * a_z * S2) / S0
        C[2] = (a_z, v_z, p_z)
        self._C_tau = C

    # ---------------------------------------------------------------- queries
    def _require_points(self) -> None:
        if self._n == 0:
            raise ValueError("ParabolicFit has no points yet; call update() first")

    def constants_about(self, t_ref: float) -> np.ndarray:
        """C_prb (3x3; rows x, y, z; columns a, v, p) for the time origin ``t_ref`` (s):
        state(t) = C @ ((t - t_ref)^2 / 2, t - t_ref, 1)."""
        self._require_points()
        t_ref = float(t_ref)
        if not math.isfinite(t_ref):
            raise ValueError(f"t_ref must be finite, got {t_ref}")
        s = t_ref - self._t0
        a, v, p = self._C_tau.T
        C = np.empty((3, 3))
        C[:, 0] = a
        C[:, 1] = v + a * s
        C[:, 2] = p + v * s + 0.5 * a * s * s
        return C

    @property
    def constants(self) -> np.ndarray:
        """C_prb of eq. 4.1 for the time origin of the time stamps given (t = 0)."""
        return self.constants_about(0.0)

    @property
    def acceleration(self) -> np.ndarray:
        """Fitted acceleration (m/s^2, WAM frame): (0, 0, a_z)."""
        self._require_points()
        return self._C_tau[:, 0].copy()

    def predict(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted (position, velocity) at time(s) ``t`` (s), eq. 4.1.

        A scalar ``t`` gives two (3,) arrays; a 1-D array of n times gives two (n, 3).
        """
        self._require_points()
        t_arr = np.asarray(t, dtype=float)
        if t_arr.ndim > 1:
            raise ValueError(f"t must be a scalar or a 1-D array, got shape {t_arr.shape}")
        if not np.all(np.isfinite(t_arr)):
            raise ValueError("prediction times must be finite")
        tau = t_arr[..., None] - self._t0
        a, v, p = self._C_tau.T
        pos = p + v * tau + 0.5 * a * tau * tau
        vel = v + a * tau
        return pos, vel
