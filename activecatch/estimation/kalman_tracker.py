"""A constant-acceleration Kalman tracker for the eyes with explicit latency handling.

The "theoretically sound" tracker that thesis 6.2.2 asks for (Bar-Shalom and
Fortmann 1988, Bar-Shalom and Li 1993; Kalata 1984 for the alpha-beta-gamma
view of the same model), behind the :class:`~activecatch.estimation.joint_tracker.JointTracker`
interface of 3.4.3.

Model, per joint (the joints are independent and share the time steps, so the
filter is vectorised over them): state x = (q, qd, qdd), white-noise jerk of
spectral density q_j (the discrete Wiener-process-acceleration model,
Bar-Shalom and Li 1993, 6.3.3):

    F(dt) = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]]
    Q(dt) = q_j [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]]
    H = [1, 0, 0],  R = sigma_z^2

Latency (6.2.2 asks for capture stamps so "the exact latency time would be
known"): a measurement is applied at its capture time. The tracker keeps the
posteriors of the last few packets; a packet captured before the newest applied
one (out of sequence) rolls the filter back to the posterior just before it and
re-runs the stored packets forward, so the result equals in-order processing.
``reference(t)`` predicts the newest posterior to ``t``.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from activecatch.estimation.joint_tracker import COAST_LIMIT_S, PIXEL_ARC_RAD, VISION_DELAY_S, Reference, TrackerBase


def transition(dt: float) -> np.ndarray:
    """F(dt) of the constant-acceleration model."""
    return np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])


def jerk_noise_unit(dt: float) -> np.ndarray:
    """Q(dt) / q for white jerk of unit spectral density (Bar-Shalom and Li 1993)."""
    a = abs(dt)  # backward steps are never taken with noise; keep Q PSD anyway
    return np.array(
        [
            [a**5 / 20.0, a**4 / 8.0, a**3 / 6.0],
            [a**4 / 8.0, a**3 / 3.0, a**2 / 2.0],
            [a**3 / 6.0, a**2 / 2.0, a],
        ]
    )


class ConstantAccelerationKF:
    """Kalman filter for n independent joints with the constant-acceleration model.

    filterpy's names: ``x`` (n, 3) state, ``P`` (n, 3, 3) covariance, ``F`` and
    ``Q`` of the last ``predict``, ``H`` (1, 3), ``R`` (n,) measurement variance,
    ``q`` (n,) jerk spectral density; ``x_prior``/``P_prior`` and
    ``x_post``/``P_post`` keep both halves of the last step. ``update(None)``
    is a missed measurement: the posterior is the prior.
    """

    H = np.array([[1.0, 0.0, 0.0]])

    def __init__(self, x: np.ndarray, P: np.ndarray, R: np.ndarray, q: np.ndarray):
        x = np.array(x, dtype=float)
        n = x.shape[0]
        if x.shape != (n, 3):
            raise ValueError(f"x must have shape (n, 3), got {x.shape}")
        P = np.array(P, dtype=float)
        if P.shape != (n, 3, 3):
            raise ValueError(f"P must have shape ({n}, 3, 3), got {P.shape}")
        R = np.broadcast_to(np.asarray(R, dtype=float), (n,)).copy()
        q = np.broadcast_to(np.asarray(q, dtype=float), (n,)).copy()
        if not (np.all(R > 0.0) and np.all(q >= 0.0)):
            raise ValueError("R must be > 0 and q >= 0")
        self._start(x, P, R, q)

    @classmethod
    def trusted(cls, x: np.ndarray, P: np.ndarray, R: np.ndarray, q: np.ndarray) -> ConstantAccelerationKF:
        """The same filter as ``ConstantAccelerationKF(x, P, R, q)`` without the checks,
        for callers whose ``R`` and ``q`` are already checked (n,) arrays (the tracker
        starts one per packet)."""
        kf = cls.__new__(cls)
        kf._start(np.array(x, dtype=float), np.array(P, dtype=float), R, q)
        return kf

    def _start(self, x: np.ndarray, P: np.ndarray, R: np.ndarray, q: np.ndarray) -> None:
        self.x, self.P, self.R, self.q = x, P, R, q
        self.F = np.eye(3)
        self.Q = np.zeros((x.shape[0], 3, 3))
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()

    def predict(self, dt: float) -> None:
        """x = F x, P = F P F^T + Q over ``dt`` seconds."""
        self.F = transition(dt)
        self.Q = self.q[:, None, None] * jerk_noise_unit(dt)
        self.x = self.x @ self.F.T
        self.P = self.F @ self.P @ self.F.T + self.Q
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()

    def update(self, z: np.ndarray | None) -> None:
        """Fold in one position measurement per joint (Joseph form for P)."""
        if z is None:
            self.x_post, self.P_post = self.x.copy(), self.P.copy()
            return
        y = np.asarray(z, dtype=float) - self.x[:, 0]  # innovation
        S = self.P[:, 0, 0] + self.R
        K = self.P[:, :, 0] / S[:, None]  # (n, 3)
        self.x = self.x + K * y[:, None]
        IKH = np.eye(3) - K[:, :, None] * self.H[0][None, None, :]
        self.P = IKH @ self.P @ np.swapaxes(IKH, 1, 2) + self.R[:, None, None] * (K[:, :, None] * K[:, None, :])
        self.x_post, self.P_post = self.x.copy(), self.P.copy()


@dataclass(frozen=True)
class KalmanTrackerParams:
    """Parameters of :class:`KalmanJointTracker`; the thesis gives none of them
    beyond the rates and delay, so each is a documented choice."""

    # choose: centroid noise of about 1.5 pixels, 1.5 * pixel_arc (eq. 3.32), rad.
    sigma_z: float = 1.5 * PIXEL_ARC_RAD
    # choose: jerk spectral density, rad^2/s^5. A ball at 1 m changes its joint
    # acceleration by ~1 rad/s^2 per 1/60 s frame: q ~ (1 rad/s^2)^2 * 60 Hz.
    jerk_psd: float = 100.0
    # choose: prior standard deviations of velocity and acceleration when a track
    # starts (an object entering the screen, 3.4.3): 5 rad/s, 50 rad/s^2.
    sigma_v0: float = 5.0
    sigma_a0: float = 50.0
    # Packets whose posteriors are kept for out-of-sequence replay. choose: 8 (~0.13 s at 60 Hz).
    buffer_len: int = 8
    # Same meaning as for the generalized tracker.
    nominal_delay_s: float = VISION_DELAY_S
    use_nominal_delay: bool = False
    coast_limit_s: float = COAST_LIMIT_S  # the thesis tracker's: t_d + 3 fields (joint_tracker)
    history_capacity: int = 1024
    max_extrapolation_s: float = 0.005

    def __post_init__(self) -> None:
        if not (self.sigma_z > 0.0 and self.jerk_psd >= 0.0):
            raise ValueError("sigma_z must be > 0 and jerk_psd >= 0")
        if not (self.sigma_v0 > 0.0 and self.sigma_a0 > 0.0):
            raise ValueError("sigma_v0 and sigma_a0 must be > 0")
        if self.buffer_len < 1:
            raise ValueError("buffer_len must be >= 1")
        if not (self.nominal_delay_s >= 0.0 and self.coast_limit_s > 0.0):
            raise ValueError("nominal_delay_s must be >= 0 and coast_limit_s > 0")


class KalmanJointTracker(TrackerBase):
    """Kalman tracker of the eyes' joint targets with capture-time latency handling (6.2.2).

    Each applied packet is stored as (t_capture, z, posterior x, posterior P).
    An in-order packet predicts the newest posterior to its capture time and
    updates. An older packet is inserted into the buffer: the filter restarts from
    the posterior of the packet before it and re-runs the later ones. A packet
    older than the whole buffer is rejected. The first packet of a track (or after
    a gap longer than ``coast_limit_s``) starts the filter at x = (z, 0, 0) with
    P = diag(sigma_z^2, sigma_v0^2, sigma_a0^2), the statistical form of the
    thesis's "velocity zero for the first point" (3.4.3).
    A missed frame (``offset=None``) changes nothing: the prediction coasts and
    its covariance grows until the next packet.
    """

    def __init__(self, n_joints: int, params: KalmanTrackerParams | None = None):
        p = params if params is not None else KalmanTrackerParams()
        super().__init__(n_joints, p.history_capacity, p.max_extrapolation_s,
                         p.nominal_delay_s, p.use_nominal_delay)
        self.params = p
        self._Rq: tuple[np.ndarray, np.ndarray] | None = None
        self.reset()

    def reset(self) -> None:
        """Forget the track (the eye history stays)."""
        self._t: list[float] = []
        self._z: list[np.ndarray] = []
        self._x: list[np.ndarray] = []
        self._P: list[np.ndarray] = []

    @property
    def has_track(self) -> bool:
        return bool(self._t)

    @property
    def t_k(self) -> float | None:
        """Capture time of the newest applied packet."""
        return self._t[-1] if self._t else None

    @property
    def x(self) -> np.ndarray:
        """Posterior state (n, 3) at ``t_k``."""
        if not self._t:
            raise ValueError("no track yet")
        return self._x[-1].copy()

    @property
    def P(self) -> np.ndarray:
        """Posterior covariance (n, 3, 3) at ``t_k``."""
        if not self._t:
            raise ValueError("no track yet")
        return self._P[-1].copy()

    def _start(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        n = self.n_joints
        x = np.zeros((n, 3))
        x[:, 0] = z
        P = np.zeros((n, 3, 3))
        P[:, 0, 0] = p.sigma_z**2
        P[:, 1, 1] = p.sigma_v0**2
        P[:, 2, 2] = p.sigma_a0**2
        return x, P

    def _filter(self, x: np.ndarray, P: np.ndarray) -> ConstantAccelerationKF:
        if self._Rq is None:  # checked once (the first filter), then reused read-only
            kf = ConstantAccelerationKF(x, P, self.params.sigma_z**2, self.params.jerk_psd)
            self._Rq = (kf.R, kf.q)
            return kf
        return ConstantAccelerationKF.trusted(x, P, *self._Rq)

    def measure(self, t_capture: float, t_arrival: float, offset: np.ndarray | None) -> bool:
        """Apply a packet at its capture time (replaying later ones if it is late)."""
        t_c, z = self._measurement(t_capture, t_arrival, offset)
        if z is None:
            return False
        if self._t and t_c - self._t[-1] > self.params.coast_limit_s:
            self.reset()
        if not self._t:
            x, P = self._start(z)
            self._append(t_c, z, x, P)
            return True
        i = bisect.bisect_right(self._t, t_c)
        if i > 0 and self._t[i - 1] == t_c:  # a second packet for the same image
            self.n_rejected += 1
            return False
        if i == 0:  # older than everything kept: cannot be placed
            self.n_rejected += 1
            return False
        # Insert, then run the filter from the posterior before it over the rest.
        self._t.insert(i, t_c)
        self._z.insert(i, z)
        self._x.insert(i, self._x[i - 1])
        self._P.insert(i, self._P[i - 1])
        kf = self._filter(self._x[i - 1], self._P[i - 1])
        for j in range(i, len(self._t)):
            kf.predict(self._t[j] - self._t[j - 1])
            kf.update(self._z[j])
            self._x[j], self._P[j] = kf.x_post, kf.P_post
        self._trim()
        return True

    def _append(self, t: float, z: np.ndarray, x: np.ndarray, P: np.ndarray) -> None:
        self._t.append(t)
        self._z.append(z)
        self._x.append(x)
        self._P.append(P)
        self._trim()

    def _trim(self) -> None:
        extra = len(self._t) - self.params.buffer_len
        if extra > 0:
            del self._t[:extra], self._z[:extra], self._x[:extra], self._P[:extra]

    def predicted(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Predicted state (n, 3) and covariance (n, 3, 3) at ``t`` from the newest posterior."""
        if not self._t:
            raise ValueError("no track yet")
        kf = self._filter(self._x[-1], self._P[-1])
        kf.predict(float(t) - self._t[-1])
        return kf.x, kf.P

    def _own_reference(self, t: float) -> Reference:
        if not self._t:
            return self._hold_reference()
        tau = t - self._t[-1]
        # per joint in plain floats (numpy's order): a quarter of the cost of column slices
        rows = self._x[-1].tolist()
        if tau > self.params.coast_limit_s:  # lost: hold where the coast ended
            tau = self.params.coast_limit_s
            q = np.array([p + v * tau + 0.5 * a * tau * tau for p, v, a in rows])
            zero = np.zeros(self.n_joints)
            return q, zero, zero.copy()
        q = np.array([p + v * tau + 0.5 * a * tau * tau for p, v, a in rows])
        return q, np.array([v + a * tau for _, v, a in rows]), np.array([a for _, _, a in rows])


__all__ = [
    "ConstantAccelerationKF",
    "KalmanJointTracker",
    "KalmanTrackerParams",
    "jerk_noise_unit",
    "transition",
]
