"""Visual servo of the eyes on a still blob (3.4.2, eq. 3.32).

Block: :class:`EyeServo`, one or both cameras.

* ``servo_update(t)`` at the low-level servo rate (2 kHz, 2.2): reads each
  gimbal's encoders, keeps a short history of the reported joint angles and
  runs a joint hold (PID, ``JointHold``) on the current desired angles, with an
  optional gravity feed-forward (the G of eq. 3.5) so the hold does not sag.
* ``vision_update(packets, t)`` whenever packets may have arrived (the eye
  control rate, 400 Hz, is used by :meth:`EyeServo.attach`): for each packet of
  a servoed camera with a blob, the desired angles become those that put the
  blob's centre on the optical axis, starting from the joint angles *at the
  packet's capture time* t_capture (looked up in the history; the packet
  arrives ~35 ms later, 3.4.3). Eq. 3.32 with pixel_arc = 1/f
  (``method="small_angle"``) or the exact ray through the pixel
  (``method="exact"``, ``geometry.stereo.servo_exact``).
* ``status(t)``: "centred" once every servoed camera has had ``n_centred``
  consecutive packets within ``tol_px`` of the image centre, "timeout" after
  ``timeout`` s, else "running".
* ``measured_q(camera)``: the camera's (tilt, pan) pointing at the blob,
  averaged over the centred packets: each is the desired angle computed from
  that packet (the reported joint angles at capture plus the blob's offset
  turned into angle), so a residual of a fraction of a pixel does not bias the
  result.

Time is explicit: every method takes the time stamp; nothing reads a clock.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from activecatch.config import DEFAULT, CameraModel, Rates
from activecatch.control.hold import FEG_HOLD_GAINS, JointHold
from activecatch.geometry.stereo import servo_exact, servo_small_angle
from activecatch.hw.interfaces import JointDevice, JointState
from activecatch.vision.packet import BlobPacket

#: Servo holding gains (choose): FEG_HOLD_GAINS with a faster integral so joint
#: friction (frictionloss 0.004 N m, models/feg.xml) does not hold the eye a few
#: pixels off for long; used with the gravity feed-forward.
#: The integral is clipped to 0.005 rad s (0.2 N m at most): enough for
#: friction and model error, no wind-up on a slew.
SERVO_HOLD_GAINS = dict(kp=FEG_HOLD_GAINS["kp"], kd=FEG_HOLD_GAINS["kd"], ki=[40.0, 40.0], integral_limit=0.005)

STATUS_RUNNING, STATUS_CENTRED, STATUS_TIMEOUT = "running", "centred", "timeout"


class _GravityFeedForward:
    """A gimbal whose commands get G(q) of eq. 3.5 added (q as the encoders report it)."""

    def __init__(self, device: JointDevice, gravity):
        self._device = device
        self._gravity = gravity
        self.joint_names = device.joint_names
        self.torque_limit = device.torque_limit
        self._q = None

    def read(self) -> JointState:
        s = self._device.read()
        self._q = s.q
        return s

    def command(self, tau) -> None:
        q = self._q if self._q is not None else self._device.read().q
        self._device.command(np.asarray(tau, float) + self._gravity(q))


@dataclass
class _CameraState:
    device: JointDevice
    hold: JointHold
    history: deque  # (t, q_reported)
    centred_count: int = 0
    recent: deque | None = None  # (tilt, pan) pointing estimates of the last packets
    last_pixel_error: float = math.inf
    packets: int = 0


class EyeServo:
    """Centre one or both eyes on a still blob (3.4.2, eq. 3.32).

    ``gimbals`` maps camera number (1, 2) to its gimbal device (what the
    stack reads: encoder angles, possibly with errors). ``q_start`` maps
    camera to the (tilt, pan) to hold until the first packet. ``gravity``
    maps camera to a function G(q) -> (2,) torque feed-forward, or None.
    """

    def __init__(
        self,
        gimbals: Mapping[int, JointDevice],
        q_start: Mapping[int, Sequence[float]],
        t_start: float,
        camera_model: CameraModel = DEFAULT.camera,
        tol_px: float = 1.0,
        n_centred: int = 4,
        timeout: float = 3.0,
        method: str = "exact",
        gains: Mapping | None = None,
        gravity: Mapping | None = None,
        history_s: float = 0.25,
    ):
        if not gimbals or any(c not in (1, 2) for c in gimbals):
            raise ValueError(f"gimbals must map camera 1 and/or 2 to devices, got {list(gimbals)}")
        if set(q_start) != set(gimbals):
            raise ValueError("q_start must give a (tilt, pan) for every servoed camera")
        if method not in ("exact", "small_angle"):
            raise ValueError(f"method must be 'exact' or 'small_angle', got {method!r}")
        if tol_px <= 0 or n_centred < 1 or timeout <= 0 or history_s <= 0:
            raise ValueError("tol_px, timeout and history_s must be > 0 and n_centred >= 1")
        if not math.isfinite(t_start):
            raise ValueError("t_start must be finite")
        gains = dict(SERVO_HOLD_GAINS if gains is None else gains)
        gravity = dict(gravity or {})
        self.camera_model = camera_model
        self.tol_px = float(tol_px)
        self.n_centred = int(n_centred)
        self.timeout = float(timeout)
        self.method = method
        self.t_start = float(t_start)
        self._history_s = float(history_s)
        self._cams: dict[int, _CameraState] = {}
        for cam, dev in sorted(gimbals.items()):
            q0 = np.asarray(q_start[cam], float)
            if q0.shape != (2,) or not np.all(np.isfinite(q0)):
                raise ValueError(f"q_start[{cam}] must be a finite (tilt, pan)")
            driven = _GravityFeedForward(dev, gravity[cam]) if gravity.get(cam) is not None else dev
            self._cams[cam] = _CameraState(dev, JointHold(driven, q0, **gains), deque(),
                                           recent=deque(maxlen=self.n_centred))

    @property
    def cameras(self) -> tuple[int, ...]:
        return tuple(self._cams)

    # ------------------------------------------------------------------ blocks

    def servo_update(self, t: float) -> None:
        """Low-level rate: record the encoders, hold the desired angles (2.2)."""
        for st in self._cams.values():
            s = st.device.read()
            st.history.append((float(t), s.q.copy()))
            while st.history and st.history[0][0] < t - self._history_s:
                st.history.popleft()
            st.hold.update(t)

    def _q_at(self, st: _CameraState, t: float) -> np.ndarray:
        """Reported angles at time t: the nearest recorded sample (2 kHz, so within 0.25 ms)."""
        if not st.history:
            return st.device.read().q
        ts = np.fromiter((h[0] for h in st.history), float, len(st.history))
        i = int(np.argmin(np.abs(ts - t)))
        return st.history[i][1]

    def vision_update(self, packets: Sequence[BlobPacket], t: float) -> None:
        """New packets: set each camera's desired angles by eq. 3.32 from its latest blob."""
        cm = self.camera_model
        for pk in packets:
            st = self._cams.get(pk.camera)
            if st is None:
                continue
            st.packets += 1
            blob = pk.largest
            if blob is None:
                st.centred_count = 0
                st.recent.clear()
                continue
            tilt, pan = self._q_at(st, pk.t_capture)
            if self.method == "exact":
                tilt_d, pan_d = servo_exact(tilt, pan, blob.col, blob.row, cm)
            else:
                tilt_d, pan_d = servo_small_angle(tilt, pan, blob.col, blob.row, cm)
            st.hold.q_d = np.array([tilt_d, pan_d])
            err = max(abs(blob.col - cm.cx), abs(blob.row - cm.cy))
            st.last_pixel_error = float(err)
            if err <= self.tol_px:
                st.centred_count += 1
                st.recent.append((tilt_d, pan_d))
            else:
                st.centred_count = 0
                st.recent.clear()

    def attach(self, loop, link, rates: Rates = DEFAULT.rates) -> None:
        """Add the servo (2 kHz) and packet (400 Hz) blocks to a ``MultiRateLoop``."""
        loop.add_block("eye_servo", rates.servo_hz, self.servo_update)
        loop.add_block("eye_vision", rates.eye_control_hz, lambda t: self.vision_update(link.receive(t), t))

    # ------------------------------------------------------------------ results

    def centred(self) -> bool:
        return all(st.centred_count >= self.n_centred for st in self._cams.values())

    def status(self, t: float) -> str:
        if self.centred():
            return STATUS_CENTRED
        if t - self.t_start >= self.timeout:
            return STATUS_TIMEOUT
        return STATUS_RUNNING

    def desired_q(self, camera: int) -> np.ndarray:
        return self._cams[camera].hold.q_d.copy()

    def last_pixel_error(self, camera: int) -> float:
        return self._cams[camera].last_pixel_error

    def measured_q(self, camera: int) -> np.ndarray | None:
        """Mean (tilt, pan) pointing at the blob over the centred packets; None if not centred."""
        st = self._cams[camera]
        if st.centred_count < self.n_centred or not st.recent:
            return None
        return np.mean(np.array(st.recent), axis=0)


def gravity_models(twin) -> dict[int, callable]:
    """G(q) of eq. 3.5 for both twin gimbals, from the twin's own model parameters (3.1.1).

    The thesis's controllers carry this term (adaptive or feed-forward, 3.1.3);
    here it is evaluated at the encoders' (reported) angles.
    """
    from activecatch.control.feg_dynamics import FegParams, gravity_vector, parameter_vector
    from activecatch.sim.scene import load_model

    out = {}
    for cam, prefix in ((1, "feg1_"), (2, "feg2_")):
        try:
            params = FegParams.from_mjcf(twin.model, prefix)
        except ValueError:
            # a misaligned mount (sim.feg_errors) tilts the base off gravity: the
            # controller's model is the nominal, level one
            params = FegParams.from_mjcf(load_model(), prefix)
        out[cam] = (lambda a_: (lambda q: gravity_vector(q, a_)))(parameter_vector(params))
    return out


@dataclass(frozen=True)
class ServoResult:
    """Outcome of one :meth:`ServoSession.centre`: status, times (s), measured angles per camera."""

    status: str
    t_start: float
    t_end: float
    q: dict  # camera -> (tilt, pan) from :meth:`EyeServo.measured_q`, or None
    pixel_error: dict  # camera -> last |blob - centre| (px, max norm)

    @property
    def centred(self) -> bool:
        return self.status == STATUS_CENTRED

    def q_feg(self) -> np.ndarray | None:
        """(theta1, theta2, theta3, theta4) when both cameras were servoed and centred."""
        if not self.centred or self.q.get(1) is None or self.q.get(2) is None:
            return None
        return np.concatenate([self.q[1], self.q[2]])


class ServoSession:
    """Servo the eyes on one still target after another in a running ``MultiRateLoop``.

    Adds its two blocks to the loop once (2 kHz hold, 400 Hz packets); each
    :meth:`centre` call starts a fresh :class:`EyeServo` and ignores packets
    captured before it started (they show the previous scene). Between calls
    the last servo keeps holding its desired angles.
    """

    def __init__(self, loop, link, gimbals: Mapping[int, JointDevice], rates: Rates = DEFAULT.rates,
                 gravity: Mapping | None = None, **servo_options):
        self._loop = loop
        self._link = link
        self._gimbals = dict(gimbals)
        self._gravity = gravity
        self._options = servo_options
        self.servo: EyeServo | None = None
        loop.add_block("eye_servo", rates.servo_hz, self._servo_tick)
        loop.add_block("eye_vision", rates.eye_control_hz, self._vision_tick)

    def _servo_tick(self, t: float) -> None:
        if self.servo is not None:
            self.servo.servo_update(t)

    def _vision_tick(self, t: float) -> None:
        packets = self._link.receive(t)
        if self.servo is not None:
            fresh = [p for p in packets if p.t_capture >= self.servo.t_start - 1e-12]
            self.servo.vision_update(fresh, t)

    def centre(self, q_start: Mapping[int, Sequence[float]], timeout: float | None = None) -> ServoResult:
        """Start at ``q_start`` (desired angles, per camera), run until centred or timed out."""
        t0 = self._loop.time
        opts = dict(self._options)
        if timeout is not None:
            opts["timeout"] = timeout
        gims = {c: self._gimbals[c] for c in q_start}
        self.servo = servo = EyeServo(gims, q_start, t0, gravity=self._gravity, **opts)
        self._loop.run_until(t0 + servo.timeout + self._loop.dt,
                             stop=lambda: servo.status(self._loop.time) != STATUS_RUNNING)
        t1 = self._loop.time
        return ServoResult(servo.status(t1), t0, t1,
                           {c: servo.measured_q(c) for c in servo.cameras},
                           {c: servo.last_pixel_error(c) for c in servo.cameras})
