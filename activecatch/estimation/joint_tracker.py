"""The eyes' tracker in FEG joint space: the interface and the thesis's generalized tracker.

Thesis 3.4.3 (Table 3.1, Fig. 3-11, eqs. 3.33-3.42) with the ERRATA readings of
eqs. 3.37-3.39, and the second input port of 4.2.2 (the fitted ball path blended
into the eyes' reference).

Ports of every tracker (the :class:`JointTracker` protocol):

* ``record_eye(t, q_eye)``: the eyes' own joint positions, 400 Hz or faster,
  kept in a bounded history so the position at an image's capture time can be
  interpolated (eq. 3.33).
* ``measure(t_capture, t_arrival, offset)``: one vision packet, ~60 Hz, arriving
  t_d ~ 0.035 s after its image was captured (3.4.3). ``offset`` is the angular
  offset (rad) of the blob from the image centre per joint; ``None`` is a missed
  frame. Returns whether the packet changed the estimate.
* ``set_path_prediction(fn, weight)``: the fitted ball path mapped to the same
  joint space, ``fn(t) -> (q, qd, qdd)``; the output becomes
  ``(1 - weight) * tracker + weight * fit`` (4.2.2).
* ``reference(t) -> (q_d, qd_d, qdd_d)``: the eye controller's joint targets at
  400 Hz (2.2), the state integrated to ``t`` with constant acceleration
  (eqs. 3.40-3.42 and the trajectory generator of 3.4.3).

Joint vectors have one entry per tracked joint: 2 for one gimbal (tilt, pan),
4 for both (theta1..theta4). All times are explicit arguments in seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Protocol, runtime_checkable

import numpy as np

from activecatch.config import DEFAULT

#: Average vision latency measured by a phase shift (3.4.3, NUMBERS.md).
VISION_DELAY_S = 0.035
#: Angle subtended by one horizontal pixel, pixel_arc ~ 1/f (eq. 3.32).
PIXEL_ARC_RAD = 1.0 / DEFAULT.camera.fx

#: Longest coast on the constant-acceleration extrapolation without data (both trackers); after
#: it the reference holds (zero velocity and acceleration, as for a still object,
#: 3.4.2) and the next packet re-initialises. The trajectory generator integrates
#: "between vision samples" (3.4.3): the estimate is t_d old and the longest normal
#: gap between samples is one overrun, two fields (30 Hz, 2.3, 5.3.2), so normal
#: extrapolation ends by t_d + 2 fields (0.068 s); one more field covers the
#: latency's variation with image content (6.1). Longer means the object is not
#: in view (hidden or lost): extrapolating on would carry the eyes away from where
#: it was last seen (0.25 s, the first choice, sent a camera 0.1-0.15 rad off
#: while the thrower's body hid the ball in the back-swing).
COAST_LIMIT_S = VISION_DELAY_S + 3.0 / DEFAULT.rates.camera_hz

PathFn = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]
Reference = tuple[np.ndarray, np.ndarray, np.ndarray]


@runtime_checkable
class JointTracker(Protocol):
    """What the eye controller and the vision link see of a tracker (3.4.3, 4.2.2)."""

    n_joints: int

    def record_eye(self, t: float, q_eye: np.ndarray) -> None: ...

    def measure(self, t_capture: float, t_arrival: float, offset: np.ndarray | None) -> bool: ...

    def reference(self, t: float) -> Reference: ...

    def set_path_prediction(self, fn: PathFn | None, weight: float | np.ndarray = 0.0) -> None: ...


def _finite(name: str, t: float) -> float:
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"{name} must be finite, got {t}")
    return t


class EyeHistory:
    """Bounded history of the eyes' joint positions, interpolated in time (eq. 3.33).

    A ring buffer written twice (at ``i`` and ``i + capacity``) so the newest
    ``capacity`` samples are always one contiguous, time-ordered slice: O(1)
    appends and a binary search per lookup.
    """

    def __init__(self, n_joints: int, capacity: int = 1024, max_extrapolation_s: float = 0.005):
        if n_joints < 1:
            raise ValueError(f"n_joints must be >= 1, got {n_joints}")
        if capacity < 2:
            raise ValueError(f"capacity must be >= 2, got {capacity}")
        if not max_extrapolation_s >= 0.0:
            raise ValueError(f"max_extrapolation_s must be >= 0, got {max_extrapolation_s}")
        self.n_joints = int(n_joints)
        self.capacity = int(capacity)
        self.max_extrapolation_s = float(max_extrapolation_s)
        self._t = np.empty(2 * capacity)
        self._q = np.empty((2 * capacity, n_joints))
        self._written = 0  # samples written since creation

    def __len__(self) -> int:
        return min(self._written, self.capacity)

    def _window(self) -> tuple[np.ndarray, np.ndarray]:
        if self._written <= self.capacity:
            s = slice(0, self._written)
        else:
            head = self._written % self.capacity
            s = slice(head, head + self.capacity)
        return self._t[s], self._q[s]

    def _slot(self, k: int) -> int:
        return k % self.capacity

    @property
    def t_newest(self) -> float | None:
        return float(self._t[self._slot(self._written - 1)]) if self._written else None

    @property
    def t_oldest(self) -> float | None:
        return float(self._window()[0][0]) if self._written else None

    def latest(self) -> np.ndarray | None:
        return self._q[self._slot(self._written - 1)].copy() if self._written else None

    def record(self, t: float, q_eye: np.ndarray) -> None:
        """Append the eyes' position at time ``t``; times must not go backwards
        (a repeated time stamp replaces the newest sample)."""
        t = _finite("t", t)
        q = np.asarray(q_eye, dtype=float)
        if q.shape != (self.n_joints,):
            raise ValueError(f"q_eye must have shape ({self.n_joints},), got {q.shape}")
        if not all(map(math.isfinite, q.tolist())):  # cheaper than np.isfinite for a few joints
            raise ValueError("q_eye must be finite")
        if self._written:
            t_last = self._t_last  # a float: cheaper than reading the buffer back
            if t < t_last:
                raise ValueError(f"eye samples must be in time order: t={t} < last t={t_last}")
            if t == t_last:
                i = self._slot(self._written - 1)
                self._q[i] = q
                self._q[i + self.capacity] = q
                return
        i = self._slot(self._written)
        # Both copies, so the newest `capacity` samples are one contiguous slice.
        self._t[i] = t
        self._t[i + self.capacity] = t
        self._q[i] = q
        self._q[i + self.capacity] = q
        self._t_last = t
        self._written += 1

    def at(self, t: float) -> np.ndarray | None:
        """Eye position at ``t`` by linear interpolation; ``None`` when ``t`` is older
        than the history or newer than its last sample by more than
        ``max_extrapolation_s`` (then extrapolated from the last two samples)."""
        t = _finite("t", t)
        if self._written == 0:
            return None
        ts, qs = self._window()
        if t < ts[0]:
            return None
        if t >= ts[-1]:
            dt = t - ts[-1]
            if dt > self.max_extrapolation_s:
                return None
            if len(ts) == 1 or dt == 0.0 or ts[-1] == ts[-2]:
                return qs[-1].copy()
            rate = (qs[-1] - qs[-2]) / (ts[-1] - ts[-2])
            return qs[-1] + rate * dt
        j = int(np.searchsorted(ts, t, side="right"))  # ts[j-1] <= t < ts[j]
        t0, t1 = ts[j - 1], ts[j]
        s = (t - t0) / (t1 - t0)
        return qs[j - 1] + s * (qs[j] - qs[j - 1])


class TrackerBase:
    """Ports shared by the trackers: eye history, packet checks and the 4.2.2 blend."""

    def __init__(self, n_joints: int, history_capacity: int, max_extrapolation_s: float,
                 nominal_delay_s: float, use_nominal_delay: bool):
        if n_joints < 1:
            raise ValueError(f"n_joints must be >= 1, got {n_joints}")
        self.n_joints = int(n_joints)
        self.history = EyeHistory(n_joints, history_capacity, max_extrapolation_s)
        self.nominal_delay_s = float(nominal_delay_s)
        self.use_nominal_delay = bool(use_nominal_delay)
        self._path_fn: PathFn | None = None
        self._path_weight = np.zeros(self.n_joints)
        self._blends = False  # a path with a non-zero weight: decided in set_path_prediction, not at 400 Hz
        self.n_missed = 0
        self.n_rejected = 0

    # -- ports -------------------------------------------------------------
    def record_eye(self, t: float, q_eye: np.ndarray) -> None:
        """Store the eyes' joint positions (eq. 3.33 needs p(t - t_d))."""
        self.history.record(t, q_eye)

    def set_path_prediction(self, fn: PathFn | None, weight: float | np.ndarray = 0.0) -> None:
        """Blend a fitted path (joint space) into the output with ``weight`` in [0, 1]
        per joint or for all (4.2.2); ``fn=None`` removes it."""
        w = np.broadcast_to(np.asarray(weight, dtype=float), (self.n_joints,)).copy()
        if not np.all((w >= 0.0) & (w <= 1.0)):
            raise ValueError(f"path weight must lie in [0, 1], got {weight}")
        if fn is not None and not callable(fn):
            raise ValueError("path prediction must be callable fn(t) -> (q, qd, qdd) or None")
        self._path_fn = fn
        self._path_weight = w if fn is not None else np.zeros(self.n_joints)
        self._blends = fn is not None and bool(np.any(w))
        # the blend's weights per joint as floats (w1 = 1 - w, elementwise as numpy does)
        self._w_pairs = list(zip((1.0 - self._path_weight).tolist(), self._path_weight.tolist()))

    def reference(self, t: float) -> Reference:
        """Joint targets (q_d, qd_d, qdd_d) at time ``t`` for the eye controller."""
        t = _finite("t", t)
        own = self._own_reference(t)
        if not self._blends:
            return own
        path = self._path_fn(t)
        if len(path) != 3:
            raise ValueError("path prediction must return (q, qd, qdd)")
        # (1 - w) own + w path per joint in plain floats, the products and the sum
        # rounded as numpy's elementwise ops round them: numpy's per-call
        # overhead dominates for two joints (400 Hz, both eyes)
        wp = self._w_pairs
        out = []
        for a, b in zip(own, path):
            b = np.asarray(b, dtype=float)
            bl = b.tolist()
            if b.shape != (self.n_joints,) or not all(map(math.isfinite, bl)):
                raise ValueError(f"path prediction must return finite arrays of shape ({self.n_joints},)")
            out.append(np.array([w1 * x + w * y for (w1, w), x, y in zip(wp, np.asarray(a, dtype=float).tolist(), bl)]))
        return out[0], out[1], out[2]

    # -- helpers for subclasses --------------------------------------------
    def estimate(self, t: float) -> Reference:
        """The tracker's own estimate of the object's joint-space state at ``t``
        (without the fitted path's share), e.g. to bring the other camera's
        measurement to the same instant (4.2.2)."""
        return self._own_reference(float(t))

    def _own_reference(self, t: float) -> Reference:
        raise NotImplementedError

    def _hold_reference(self) -> Reference:
        """Before any track: keep the eyes where they are."""
        q = self.history.latest()
        if q is None:
            raise ValueError("no eye position recorded and no measurement yet: call record_eye first")
        z = np.zeros(self.n_joints)
        return q, z, z.copy()

    def _measurement(self, t_capture: float, t_arrival: float,
                     offset: np.ndarray | None) -> tuple[float, np.ndarray | None]:
        """Check a packet and build z_k = p(t_capture) + offset (eq. 3.33).

        Returns (t_capture used, z) with z None for a missed frame or a capture
        time the eye history does not cover (counted in ``n_rejected``)."""
        t_capture = _finite("t_capture", t_capture)
        t_arrival = _finite("t_arrival", t_arrival)
        if t_arrival < t_capture:
            raise ValueError(f"t_arrival {t_arrival} precedes t_capture {t_capture}")
        if self.use_nominal_delay:  # the thesis's tracker: one average delay (3.4.3)
            t_capture = t_arrival - self.nominal_delay_s
        if offset is None:
            self.n_missed += 1
            return t_capture, None
        off = np.asarray(offset, dtype=float)
        if off.shape != (self.n_joints,):
            raise ValueError(f"offset must have shape ({self.n_joints},), got {off.shape}")
        if not np.all(np.isfinite(off)):
            raise ValueError("offset must be finite (use None for a missed frame)")
        p = self.history.at(t_capture)
        if p is None:
            self.n_rejected += 1
            return t_capture, None
        return t_capture, p + off


@dataclass(frozen=True)
class GeneralizedTrackerParams:
    """Parameters of the Table 3.1 tracker. The thesis gives t_d and t_v only;
    the rest are "choose" values, picked so the tests' behaviours hold."""

    # Largest prediction error still damped (eq. 3.37, ERRATA): "set to reflect the
    # noise content". choose: 5 pixels of centroid jitter, 5 * pixel_arc (eq. 3.32).
    e_x: float = 5.0 * PIXEL_ARC_RAD
    # Same for the velocity block (3.4.3 "different maximum value E_v"). choose:
    # a quarter of E_x differentiated over one frame, E_x / 4 / (1/60 s) ~ 0.05 rad/s.
    # Larger values leave the velocity block nearly open loop (w_v ~ 1), and a
    # velocity error then rings slowly for a second or more.
    e_v: float = 0.25 * 5.0 * PIXEL_ARC_RAD * DEFAULT.rates.camera_hz
    # Bounds of the filter constant lambda of eq. 3.39 (ERRATA: in [0, 1)). choose.
    lambda_min: float = 0.2
    lambda_max: float = 0.7
    # Integrated offset (rad s) at which lambda reaches its far bound. choose:
    # an offset of 2 E_x held for 0.2 s.
    integrated_offset_full: float = 2.0 * 5.0 * PIXEL_ARC_RAD * 0.2
    # Leak of the offset integrator so old lag is forgotten. choose.
    integrator_time_constant_s: float = 0.25
    # Direction of the lambda schedule (3.4.3). False: a large integrated offset (the
    # eyes lagging) lowers eq. 3.39's lambda, i.e. raises the filter's bandwidth, which
    # is what the prose schedules ("the bandwidth of the filter is varied ... if the
    # integrated offset is large, lambda is increased"; "we cannot simply use the upper
    # bound because of the increased oscillations"). True: eq. 3.39's lambda itself
    # rises with the offset (more smoothing when lagging). See GeneralizedTracker.
    lambda_increases_with_offset: bool = False
    # Processing delay t_d (3.4.3); used only with use_nominal_delay.
    nominal_delay_s: float = VISION_DELAY_S
    # True: ignore the packet's t_capture and use t_arrival - t_d, as the thesis did.
    use_nominal_delay: bool = False
    # Longest coast without data, then hold (COAST_LIMIT_S).
    coast_limit_s: float = COAST_LIMIT_S
    # choose: eye history, 1024 samples (2.5 s at 400 Hz).
    history_capacity: int = 1024
    # choose: how far past the newest eye sample a capture time may fall (2 eye ticks).
    max_extrapolation_s: float = 0.005

    def __post_init__(self) -> None:
        if not (self.e_x > 0.0 and self.e_v > 0.0):
            raise ValueError("e_x and e_v must be > 0")
        if not (0.0 <= self.lambda_min <= self.lambda_max < 1.0):
            raise ValueError("need 0 <= lambda_min <= lambda_max < 1 (ERRATA on eq. 3.39)")
        if not (self.integrated_offset_full > 0.0 and self.integrator_time_constant_s > 0.0):
            raise ValueError("integrated_offset_full and integrator_time_constant_s must be > 0")
        if not (self.nominal_delay_s >= 0.0 and self.coast_limit_s > 0.0):
            raise ValueError("nominal_delay_s must be >= 0 and coast_limit_s > 0")


def prediction_weight(err: np.ndarray, e_max: float) -> np.ndarray:
    """Weight on the prediction in eq. 3.36 (ERRATA on eq. 3.37): w = max(0, 1 - |e|/E).

    Zero error keeps the prediction (small centroid jitter is damped); errors at or
    beyond E take the measurement whole (large deviations are followed)."""
    return np.maximum(0.0, 1.0 - np.abs(err) / e_max)


class GeneralizedTracker(TrackerBase):
    """The generalized tracker of 3.4.3 (Table 3.1, Fig. 3-11), per joint, vectorised.

    Position block, with t_v = t_k - t_{k-1} from the capture stamps:
    z_k = p(t_k) + offset (3.33); x(-) = x_{k-1}(+) + d_f,{k-1} t_v (3.34);
    e = z - x(-) (3.35); x(+) = w x(-) + (1 - w) z (3.36), w = max(0, 1 - |e|/E_x)
    (ERRATA 3.37); d = (x_k(+) - x_{k-1}(+)) / t_v (ERRATA 3.38);
    d_f = lam d_f + (1 - lam) d (3.39).
    Velocity block, the same one level up with E_v: v(-) = v_{k-1}(+) + a_f t_v;
    v(+) = w_v v(-) + (1 - w_v) d_f; a_raw = (v_k(+) - v_{k-1}(+)) / t_v;
    a_f = lam a_f + (1 - lam) a_raw; a(+) = a_f.
    The estimate is for t_k; ``reference(t)`` integrates it to ``t`` with constant
    acceleration, which is eqs. 3.40-3.42 at t = t_k + t_d and the trajectory
    generator between samples.

    Initialisation (3.4.3): the first packet sets x = z with velocity and
    acceleration zero; the second gives the first velocity (the filter d_f and v
    start at that raw value) with acceleration still zero; from the third on the
    full table runs (a_f starts at its first raw value).

    The filter constant lam moves between ``lambda_min`` and ``lambda_max`` with a
    leaky integral of the offset of the blob from the screen centre. The prose of
    3.4.3 schedules the filter's *bandwidth*: "The bandwidth of the filter is
    varied depending upon the integrated offset", a constant offset "indicates
    that the tracking is lagging", "if the integrated offset is large, lambda is
    increased", and "we cannot simply use the upper bound because of the
    increased oscillations for slower moving objects". With lam as printed in
    eq. 3.39 (weight on the old value) a larger lam is a *lower* bandwidth, more
    smoothing and more lag, and its upper bound gives the fewest oscillations,
    so both sentences hold only if the prose's lambda is the bandwidth, 1 - lam
    here. The default therefore lowers eq. 3.39's lam as the integrated offset
    grows (``lambda_increases_with_offset=False``); ``True`` is the literal
    reading. In the twin's tracking-limit pass (``experiments.tracking_limit``)
    the literal reading holds lam at its upper bound through the speed-up: at
    3 m/s its velocity estimate lags by a third (1.0 against 1.6 rad/s), the
    eyes fall up to 137 px behind (the window's half-height is 120 px), and it
    loses the ball at 3.5 m/s; this reading stays within 32 px at 3 m/s and
    keeps the ball to 5.5 m/s (thesis: 4 m/s, fails above 4-5 m/s).

    The weighting damps small alternating centroid jitter well, but the velocity
    block and the integration over t_d amplify white noise: with Gaussian noise of
    0.2 E_x the reference scatters about twice as much as the measurement.

    Missed frames (``offset=None``) leave the state alone: the reference keeps
    coasting and the next t_v, taken from the stamps, spans the gap. After
    ``coast_limit_s`` without a measurement the reference holds where the coast
    ended, and the next blob starts a new track. Packets not newer than the last
    applied one are rejected (this tracker has no buffer).
    """

    def __init__(self, n_joints: int, params: GeneralizedTrackerParams | None = None):
        p = params if params is not None else GeneralizedTrackerParams()
        super().__init__(n_joints, p.history_capacity, p.max_extrapolation_s,
                         p.nominal_delay_s, p.use_nominal_delay)
        self.params = p
        self.reset()

    def reset(self) -> None:
        """Forget the track (the eye history stays)."""
        n = self.n_joints
        self.k = 0  # packets applied since the last (re-)initialisation
        self.t_k: float | None = None
        self.x = np.zeros(n)  # x_k(+)
        self.v = np.zeros(n)  # v_k(+)
        self.a = np.zeros(n)  # a_k(+) = a_f
        self.d_f = np.zeros(n)
        self.integrated_offset = np.zeros(n)
        self.lam = np.full(n, self.params.lambda_min)

    @property
    def has_track(self) -> bool:
        return self.t_k is not None

    def _schedule_lambda(self, offset: np.ndarray, t_v: float) -> None:
        """Leaky integral of the offset and the lambda it selects (3.4.3)."""
        p = self.params
        decay = math.exp(-t_v / p.integrator_time_constant_s)
        self.integrated_offset = decay * self.integrated_offset + offset * t_v
        s = np.minimum(1.0, np.abs(self.integrated_offset) / p.integrated_offset_full)
        if not p.lambda_increases_with_offset:
            s = 1.0 - s
        self.lam = p.lambda_min + (p.lambda_max - p.lambda_min) * s

    def measure(self, t_capture: float, t_arrival: float, offset: np.ndarray | None) -> bool:
        """Apply one vision packet (Table 3.1). Returns True if the state changed."""
        t_c, z = self._measurement(t_capture, t_arrival, offset)
        if z is None:
            return False
        if self.t_k is not None and t_c - self.t_k > self.params.coast_limit_s:
            self.reset()  # track lost: start again as for an object entering the screen
        off = np.asarray(offset, dtype=float)
        if self.t_k is None:
            self.k, self.t_k = 1, t_c
            self.x = z.copy()
            self.v[:] = 0.0
            self.a[:] = 0.0
            self.d_f[:] = 0.0
            self.integrated_offset[:] = 0.0
            return True
        t_v = t_c - self.t_k
        if t_v <= 0.0:
            self.n_rejected += 1
            return False
        self._schedule_lambda(off, t_v)
        lam = self.lam
        p = self.params
        # Position block (eqs. 3.33-3.39).
        x_prior = self.x + self.d_f * t_v
        w_x = prediction_weight(z - x_prior, p.e_x)
        x_post = w_x * x_prior + (1.0 - w_x) * z
        d = (x_post - self.x) / t_v
        if self.k == 1:  # second packet: first velocity, acceleration still zero
            self.d_f = d
            v_post = d.copy()
            a_post = np.zeros(self.n_joints)
        else:
            self.d_f = lam * self.d_f + (1.0 - lam) * d
            # Velocity block, the same structure with E_v.
            v_prior = self.v + self.a * t_v
            w_v = prediction_weight(self.d_f - v_prior, p.e_v)
            v_post = w_v * v_prior + (1.0 - w_v) * self.d_f
            a_raw = (v_post - self.v) / t_v
            a_post = a_raw if self.k == 2 else lam * self.a + (1.0 - lam) * a_raw
        self.x, self.v, self.a = x_post, v_post, a_post
        self.t_k = t_c
        self.k += 1
        return True

    def _own_reference(self, t: float) -> Reference:
        if self.t_k is None:
            return self._hold_reference()
        tau = t - self.t_k
        if tau > self.params.coast_limit_s:  # stop extrapolating a lost track
            tau = self.params.coast_limit_s
            q = self.x + self.v * tau + 0.5 * self.a * tau * tau
            z = np.zeros(self.n_joints)
            return q, z, z.copy()
        # eqs. 3.40-3.42 with the delay t - t_k.
        q = self.x + self.v * tau + 0.5 * self.a * tau * tau
        qd = self.v + self.a * tau
        return q, qd, self.a.copy()
