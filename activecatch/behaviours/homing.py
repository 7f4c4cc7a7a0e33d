"""Homing of the eyes: joint limits, then the calibration squares (3.2.1).

The FEG encoders are relative: at power-up each joint reads from an unknown
zero. Thesis 3.2.1: the gimbals find their home by moving to each joint limit
of each axis; knowing where the limits are, the home (both cameras level and
looking straight ahead) follows, repeatable to 0.003 rad. From home each camera
sees a fluorescent-orange calibration square; servoing on it fine-tunes the
home to about 0.001 rad.

Block: :class:`LimitHoming` runs at the low-level servo rate (2 kHz, 2.2) on
both gimbals at once, one axis at a time (tilt first: the pan can only be
homed with the tilt level, where gravity does not load the pan axis):

1. drive the axis toward its lower stop with a gentle velocity loop,
   ``tau = clip(kv (v_cmd - qd), +/-push_torque)``; when the joint has stood
   still for ``still_s`` the encoder reading (mean over the last
   ``average_s``) is that stop's reading; then the same toward the upper stop;
2. the home reading is ``(r_lo + r_hi)/2`` minus the known mid-point of the
   stops (``FegLimits``: +/-90 deg tilt, +/-45 deg pan, so zero). The push is
   saturated at the same torque at both stops and gravity vanishes there
   (tilt at +/-90 deg puts the camera's centre of mass on the axis, eq. 3.5;
   the pan is homed level), so the soft stops' penetration cancels in the
   mid-point;
3. servo the axis to its home reading (PD, gravity feed-forward once the tilt
   is known) and go on to the next axis.

Stop repeatability (project model, ``STOP_REPEATABILITY``): MuJoCo's joint
stops repeat exactly, the lab's limit switches did not. Each stop reading gets
a seeded error drawn uniformly in +/-0.003 rad, so the mean of two, the home
error, stays within 0.003 rad (3.2.1); its sd is 0.003/sqrt(6) = 1.2 mrad.

Fine tuning (:func:`fine_tune_on_squares`): with the joints at home each camera
servos on its square (``behaviours.servo.EyeServo``, exact eq. 3.32); the
angles then read, minus the angles that look at the square's known position,
are the residual zero error.

:func:`home_eyes` runs both in a ``MultiRateLoop`` and returns the zero offsets
the stack should use (:class:`HomingResult`): ``q_stack = q_encoder - offset``;
:func:`homed_gimbals` wraps the gimbals so they report ``q_stack``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from activecatch.config import DEFAULT, RoomLayout
from activecatch.geometry import gimbal as gimbal_geometry
from activecatch.hw.interfaces import JointDevice

#: Repeatability of one stop (limit switch) reading, rad: uniform in +/- this (3.2.1).
STOP_REPEATABILITY = 0.003

#: World positions of the calibration squares' centres (scene.xml calib_square1/2): straight
#: ahead of each eye at home, at the eyes' height, on the far wall. Their faces toward
#: the eyes are 5 mm nearer (the boxes are 1 cm deep).
CALIB_SQUARES_WORLD = ((3.94, -0.41275, 2.13), (3.94, 0.41275, 2.13))
CALIB_SQUARE_HALF_DEPTH = 0.005


def calibration_squares_feg(room: RoomLayout = DEFAULT.room) -> tuple[np.ndarray, np.ndarray]:
    """FEG-frame centres of the two squares' visible faces (camera 1's first), m."""
    out = []
    for p in CALIB_SQUARES_WORLD:
        p_face = np.array(p, float) - np.array([CALIB_SQUARE_HALF_DEPTH, 0.0, 0.0])
        out.append(room.world_to_feg(p_face))
    return out[0], out[1]


@dataclass(frozen=True)
class HomingParams:
    """Choices of the limit homing (the thesis gives only the method and 0.003 rad)."""

    speed: float = 1.0  # rad/s toward a stop (gentle: ~3 s across the tilt range)
    kv: float = 0.3  # N m s/rad, the velocity loop
    push_torque: float = 0.12  # N m, cap of the velocity loop: > the 0.088 N m gravity load
    still_speed: float = 0.03  # rad/s: below this the joint counts as stopped
    still_s: float = 0.15  # s standing still at a stop
    average_s: float = 0.05  # s of readings averaged at a stop
    settle_s: float = 0.3  # s holding the home reading after an axis
    phase_timeout_s: float = 8.0  # s per phase (one stop, or one settle)
    hold_kp: float = 2.0  # N m/rad, PD hold of the other axis and of home
    hold_kd: float = 0.06  # N m s/rad
    stop_repeatability: float = STOP_REPEATABILITY
    tilt_limits: tuple[float, float] = (-DEFAULT.feg.tilt_range, DEFAULT.feg.tilt_range)
    pan_limits: tuple[float, float] = (-DEFAULT.feg.pan_range, DEFAULT.feg.pan_range)

    def __post_init__(self) -> None:
        for name in ("speed", "kv", "push_torque", "still_speed", "still_s", "average_s", "settle_s",
                     "phase_timeout_s", "hold_kp", "hold_kd"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"HomingParams.{name} must be finite and > 0, got {v!r}")
        if not (self.stop_repeatability >= 0):
            raise ValueError("HomingParams.stop_repeatability must be >= 0")
        for lim in (self.tilt_limits, self.pan_limits):
            if not lim[0] < lim[1]:
                raise ValueError(f"joint limits must be (low, high) with low < high, got {lim}")


def _limits_mid(params: HomingParams) -> np.ndarray:
    return np.array([0.5 * sum(params.tilt_limits), 0.5 * sum(params.pan_limits)])


# the phases of one gimbal, in order
_PHASES = ("tilt_low", "tilt_high", "tilt_home", "pan_low", "pan_high", "pan_home", "done")


@dataclass
class _GimbalHoming:
    device: JointDevice
    phase: int = 0
    t_phase: float | None = None
    t_still: float | None = None
    recent: deque = field(default_factory=deque)  # (t, q) readings
    readings: dict = field(default_factory=dict)  # phase name -> stop reading (with the switch error)
    home: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))  # home readings (tilt, pan)
    hold: np.ndarray | None = None  # reading held on the axis not being driven
    failed: str = ""


class LimitHoming:
    """Joint-limit homing of both gimbals, a 2 kHz block (see the module docstring).

    ``gimbals``: the two gimbal devices as the stack sees them (relative
    encoders); ``rng``: the limit switches' repeatability draws;
    ``gravity``: optional camera -> G(q) of eq. 3.5 (used once the tilt is homed,
    at the homed angles). ``update(t)`` drives; ``done``/``failed``; ``offsets``.
    """

    def __init__(self, gimbals: Sequence[JointDevice], rng: np.random.Generator,
                 params: HomingParams = HomingParams(), gravity: Mapping[int, Callable] | None = None):
        if len(gimbals) != 2:
            raise ValueError(f"expected the two gimbals, got {len(gimbals)}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError("rng must be a numpy.random.Generator")
        self.params = params
        self.rng = rng
        self.gravity = dict(gravity or {})
        self._g = [_GimbalHoming(g) for g in gimbals]

    @property
    def done(self) -> bool:
        return all(_PHASES[g.phase] == "done" or g.failed for g in self._g)

    @property
    def failed(self) -> str:
        return "; ".join(f"camera {k + 1}: {g.failed}" for k, g in enumerate(self._g) if g.failed)

    def offsets(self) -> np.ndarray:
        """(4,) encoder readings at home, theta1..theta4 (NaN for an axis not homed)."""
        return np.concatenate([g.home for g in self._g])

    def stop_readings(self) -> dict:
        return {k + 1: dict(g.readings) for k, g in enumerate(self._g)}

    def _gravity(self, k: int, q_rep: np.ndarray, st: _GimbalHoming) -> np.ndarray:
        fn = self.gravity.get(k + 1)
        if fn is None or not np.isfinite(st.home[0]):
            return np.zeros(2)
        q = q_rep - np.where(np.isfinite(st.home), st.home, 0.0)
        return np.asarray(fn(q), float)

    def update(self, t: float) -> None:
        p = self.params
        for k, st in enumerate(self._g):
            name = _PHASES[st.phase]
            if name == "done" or st.failed:
                continue
            s = st.device.read()
            if st.t_phase is None:
                st.t_phase = t
                st.t_still = None
                st.recent.clear()
                if st.hold is None:
                    st.hold = s.q.copy()
            axis = 0 if name.startswith("tilt") else 1
            other = 1 - axis
            st.recent.append((t, s.q.copy()))
            while st.recent and st.recent[0][0] < t - p.average_s:
                st.recent.popleft()
            tau = np.zeros(2)
            # the axis not being driven is held where it is (or at its home, once known)
            q_hold_other = st.home[other] if np.isfinite(st.home[other]) else st.hold[other]
            tau[other] = -p.hold_kp * (s.q[other] - q_hold_other) - p.hold_kd * s.qd[other]
            if t - st.t_phase > p.phase_timeout_s:
                st.failed = f"time-out in phase {name}"
                st.device.command(np.zeros(2))
                continue
            if name.endswith("_home"):
                tau[axis] = -p.hold_kp * (s.q[axis] - st.home[axis]) - p.hold_kd * s.qd[axis]
                tau += self._gravity(k, s.q, st)
                st.device.command(tau)
                if t - st.t_phase >= p.settle_s:
                    self._next(st, s.q)
                continue
            v_cmd = -p.speed if name.endswith("_low") else p.speed
            tau[axis] = float(np.clip(p.kv * (v_cmd - s.qd[axis]), -p.push_torque, p.push_torque))
            tau += self._gravity(k, s.q, st)
            st.device.command(tau)
            # at the stop: standing still while pushed into it
            if abs(s.qd[axis]) < p.still_speed and t - st.t_phase > 0.1:
                st.t_still = t if st.t_still is None else st.t_still
                if t - st.t_still >= p.still_s:
                    r = float(np.mean([q[axis] for _, q in st.recent]))
                    r += float(self.rng.uniform(-p.stop_repeatability, p.stop_repeatability))
                    st.readings[name] = r
                    if name.endswith("_high"):
                        lo = st.readings[name.replace("high", "low")]
                        st.home[axis] = 0.5 * (lo + r) - _limits_mid(p)[axis]
                    self._next(st, s.q)
            else:
                st.t_still = None

    @staticmethod
    def _next(st: _GimbalHoming, q: np.ndarray) -> None:
        st.phase += 1
        st.t_phase = None
        st.hold = q.copy()


@dataclass(frozen=True)
class HomingResult:
    """Zero offsets (encoder reading at home, theta1..theta4, rad) and how they were found.

    ``offsets`` is what the stack should use (``fine`` when the squares were
    seen, else ``coarse``): q_stack = q_encoder - offset.
    """

    status: str  # "homed", "coarse only" (squares not centred) or "failed"
    coarse: np.ndarray
    fine: np.ndarray | None
    stop_readings: dict
    t_start: float
    t_coarse: float
    t_end: float
    reason: str = ""

    @property
    def offsets(self) -> np.ndarray:
        return (self.fine if self.fine is not None else self.coarse).copy()

    def to_dict(self) -> dict:
        return {"status": self.status, "coarse_rad": self.coarse.tolist(),
                "fine_rad": None if self.fine is None else self.fine.tolist(),
                "stop_readings_rad": self.stop_readings, "t_start_s": self.t_start,
                "t_coarse_s": self.t_coarse, "t_end_s": self.t_end, "reason": self.reason}


class _Offset:
    """A gimbal read and commanded in homed angles: q_stack = q_encoder - offset."""

    def __init__(self, device, offset):
        self._d = device
        self.offset = np.asarray(offset, float).copy()
        self.joint_names = device.joint_names
        self.torque_limit = device.torque_limit

    def read(self):
        from activecatch.hw.interfaces import JointState

        s = self._d.read()
        return JointState(s.t, s.q - self.offset, s.qd)

    def command(self, tau) -> None:
        self._d.command(tau)

    def command_servo(self, q_d, qd_d, kp, kd, tau_ff=None) -> None:
        self._d.command_servo(np.asarray(q_d, float) + self.offset, qd_d, kp, kd, tau_ff)

    def __getattr__(self, name):  # ground-truth helpers of the twin's devices (true_q, set_q)
        return getattr(self._d, name)


def homed_gimbals(gimbals: Sequence[JointDevice], offsets) -> tuple:
    """The gimbals seen through the homing result: they read and take set points in homed angles."""
    off = np.asarray(offsets, float)
    if off.shape != (4,) or not np.all(np.isfinite(off)):
        raise ValueError("offsets must be 4 finite angles (theta1..theta4)")
    return tuple(_Offset(g, off[2 * k : 2 * k + 2]) for k, g in enumerate(gimbals))


def fine_tune_on_squares(loop, link, gimbals: Sequence[JointDevice], coarse, gravity=None,
                         squares_feg=None, half_baseline: float = DEFAULT.room.half_baseline,
                         timeout: float = 3.0, rates=DEFAULT.rates) -> tuple[np.ndarray | None, dict]:
    """Servo each camera on its calibration square from home; returns the fine offsets (3.2.1).

    The angles that look from each camera's centre of rotation at its square
    (``squares_feg``, default :func:`calibration_squares_feg`) are known; the
    homed angles read when centred minus those is the residual zero error,
    added to ``coarse``. (None, info) when a camera does not centre in ``timeout``.
    """
    from activecatch.behaviours.servo import STATUS_RUNNING, EyeServo

    coarse = np.asarray(coarse, float)
    squares = squares_feg if squares_feg is not None else calibration_squares_feg()
    q_expect = []
    for k in range(2):
        c = np.array([half_baseline if k == 0 else -half_baseline, 0.0, 0.0])
        q_expect.append(np.array(gimbal_geometry.angles_of_direction(np.asarray(squares[k], float) - c)))
    homed = homed_gimbals(gimbals, coarse)
    t0 = loop.time
    servo = EyeServo({1: homed[0], 2: homed[1]}, {1: q_expect[0], 2: q_expect[1]}, t0,
                     timeout=timeout, method="exact", gravity=gravity)

    def vision(t):
        packets = [p for p in link.receive(t) if p.t_capture >= t0 - 1e-12]
        servo.vision_update(packets, t)

    loop.add_block("homing_servo", rates.servo_hz, servo.servo_update)
    loop.add_block("homing_vision", rates.eye_control_hz, vision)
    try:
        loop.run_until(t0 + timeout + loop.dt, stop=lambda: servo.status(loop.time) != STATUS_RUNNING)
    finally:
        loop.remove("homing_servo")
        loop.remove("homing_vision")
    info = {"status": servo.status(loop.time), "q_expected": np.concatenate(q_expect).tolist(),
            "pixel_error": {c: servo.last_pixel_error(c) for c in (1, 2)}}
    q1, q2 = servo.measured_q(1), servo.measured_q(2)
    if q1 is None or q2 is None:
        return None, info
    resid = np.concatenate([q1 - q_expect[0], q2 - q_expect[1]])
    info["residual_rad"] = resid.tolist()
    return coarse + resid, info


def home_eyes(loop, gimbals: Sequence[JointDevice], rng: np.random.Generator, link=None,
              params: HomingParams = HomingParams(), gravity: Mapping[int, Callable] | None = None,
              squares: bool = True, square_timeout: float = 3.0, rates=DEFAULT.rates) -> HomingResult:
    """Home both eyes in a running ``MultiRateLoop`` (3.2.1): limits, then (with ``link`` and
    ``squares``) the calibration squares. Leaves the eyes held at home by the last servo
    only while the loop's blocks run; the caller takes over the gimbals afterwards.
    """
    t0 = loop.time
    homing = LimitHoming(gimbals, rng, params, gravity)
    loop.add_block("homing_limits", rates.servo_hz, homing.update)
    t_max = t0 + 6 * params.phase_timeout_s + 1.0
    try:
        loop.run_until(t_max, stop=lambda: homing.done)
    finally:
        loop.remove("homing_limits")
    t1 = loop.time
    coarse = homing.offsets()
    if homing.failed or not np.all(np.isfinite(coarse)):
        return HomingResult("failed", coarse, None, homing.stop_readings(), t0, t1, t1,
                            homing.failed or "not done")
    if link is None or not squares:
        return HomingResult("coarse only", coarse, None, homing.stop_readings(), t0, t1, t1, "squares not used")
    fine, info = fine_tune_on_squares(loop, link, gimbals, coarse, gravity, timeout=square_timeout, rates=rates)
    t2 = loop.time
    if fine is None:
        return HomingResult("coarse only", coarse, None, homing.stop_readings(), t0, t1, t2,
                            f"calibration squares not centred ({info['status']})")
    return HomingResult("homed", coarse, fine, homing.stop_readings(), t0, t1, t2)


def true_offsets(errors) -> np.ndarray:
    """The encoder reading at true zero for the twin's error model (sim.feg_errors):
    q_reported = (q_true - z)/(1 + g), so -z/(1 + g). Ground truth, for tests."""
    return -np.asarray(errors.zero_error, float) / (1.0 + np.asarray(errors.gear_error, float))


__all__ = [
    "CALIB_SQUARES_WORLD",
    "STOP_REPEATABILITY",
    "HomingParams",
    "HomingResult",
    "LimitHoming",
    "calibration_squares_feg",
    "fine_tune_on_squares",
    "home_eyes",
    "homed_gimbals",
    "true_offsets",
]
