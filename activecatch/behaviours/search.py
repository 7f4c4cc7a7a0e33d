"""Searching with the eyes: the floor search and the general search (3.4.1, Fig. 3-10).

The cameras see only +/-5 deg, so objects are found by scanning. Both modes
run as one 400 Hz block (:class:`EyeSearch`, the eye-control rate of 2.2) that
reads the gimbals, takes the vision packets and commands both gimbals' 2 kHz
servos (``command_servo``: PD on the set point with the set-point rate and a
gravity feed-forward G(q) of eq. 3.5).

Floor search (Fig. 3-10), states:

``scan``
    both cameras raster the user's region in joint space (:class:`SearchRegion`):
    horizontal scan lines, the pan sweeping the camera's pan range at
    ``pan_speed`` while the tilt stays, the tilt stepping one ``line_spacing``
    at each end of a line (during the pan's turnaround, so the lines stay
    horizontal; the thesis's "slowly adjusting their tilt axes"), the lines
    alternating direction. The region done with nothing seen: ``"No Object"``.
``acquire``
    the camera that saw the colour first ("A") servos on it (exact eq. 3.32
    from the angles at the packet's capture time) until centred; the other
    ("B") holds. Lost (no blob for ``lost_s``) or timed out: back to ``scan``
    (the interrupted line is scanned again).
``second_move``, ``second_scan``
    B moves to A's tilt (plus the current perturbation) and sweeps its pan
    across its range and back. A keeps servoing on its object throughout.
``second_acquire``
    B centres on what it saw; the two cameras' angles are triangulated
    (eqs. 3.20-3.22). Floor mode: |z - floor height| <= ``z_tolerance`` is
    ``"Found"``; otherwise the cameras are on different objects: B's direction
    is put on an ignore list (blobs within ``ignore_radius`` of it are not
    looked at again) and B's sweep goes on. A back-and-forth with no
    consistent object: the tilt is perturbed (``perturbations``, three by
    default) and the sweep repeated.
``obstructed``
    after the last perturbation: B's view must be blocked. A's line of sight
    meets the floor plane at a known height; B servos to the angles that look
    at that point, and the search ends ``"Obstructed"`` with that point.

General search: the same, without the floor's consistency check (only a
valid, converging triangulation is asked for) and without ``obstructed``: B
cycles through the perturbations until it finds the object or the search
times out; the results are ``"Found"`` or ``"No Object"``.

Scan speed (:func:`max_scan_speed`): the boards take a field every 1/60 s and
may miss one when overrun (30 Hz, 5.3.2), so a ball must lie wholly inside the
usable window (2.3, ~230 px wide) in at least ``fields_in_view`` = 2
successive fields: the window sweeps past it at the pan rate, so
pan_speed <= (window width - ball's angular diameter at the nearest range) *
60 Hz / 2. For the 230 px window (0.157 rad) and a ball 3.25 cm in radius at
2 m that is 3.7 rad/s; the default, 1.5 rad/s, leaves room for the servo's
tracking lag (the fast path images the instant of capture; no motion blur).
The tilt step (0.08 rad) is below the window's height (230 px / fy = 0.126 rad)
less the ball's diameter, so successive lines overlap.

Every state has a time-out (``SearchParams``); the whole search has
``overall_timeout_s``. Time is explicit: ``update(t)`` takes the loop's time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from activecatch.config import DEFAULT, CameraModel
from activecatch.estimation.joint_tracker import EyeHistory
from activecatch.geometry import gimbal as gg
from activecatch.geometry.stereo import servo_exact, triangulate
from activecatch.hw.interfaces import JointDevice
from activecatch.vision.board import BoardParams

FOUND, NO_OBJECT, OBSTRUCTED = "Found", "No Object", "Obstructed"
FLOOR, GENERAL = "floor", "general"


def max_scan_speed(min_range: float, camera: CameraModel = DEFAULT.camera, board: BoardParams = BoardParams(),
                   ball_radius: float = DEFAULT.ball.radius, fields_in_view: int = 2,
                   camera_hz: float = DEFAULT.rates.camera_hz) -> float:
    """Fastest pan sweep (rad/s) that keeps a ball wholly in the usable window for
    ``fields_in_view`` successive fields (see the module docstring)."""
    if not (min_range > ball_radius and math.isfinite(min_range)):
        raise ValueError(f"min_range must exceed the ball radius, got {min_range!r}")
    if fields_in_view < 1:
        raise ValueError("fields_in_view must be >= 1")
    cols = board.image_width - 2 * board.border_cols
    width = cols / camera.fx
    diameter = 2.0 * math.asin(ball_radius / min_range)
    return max(0.0, (width - diameter) * camera_hz / fields_in_view)


@dataclass(frozen=True)
class SearchRegion:
    """A square region in joint space (rad): the common tilt range and each camera's pan range."""

    tilt: tuple[float, float]
    pan1: tuple[float, float]
    pan2: tuple[float, float]

    def __post_init__(self) -> None:
        for name in ("tilt", "pan1", "pan2"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"SearchRegion.{name} must be finite (low, high) with low <= high")
        if max(abs(self.tilt[0]), abs(self.tilt[1])) > DEFAULT.feg.tilt_range or \
                max(map(abs, self.pan1 + self.pan2)) > DEFAULT.feg.pan_range:
            raise ValueError("SearchRegion lies outside the gimbals' range (+/-90 deg tilt, +/-45 deg pan)")

    def pan(self, camera: int) -> tuple[float, float]:
        return self.pan1 if camera == 1 else self.pan2


@dataclass(frozen=True)
class SearchParams:
    """Choices of the search (the thesis gives the flow chart, Fig. 3-10, not the numbers)."""

    pan_speed: float = 1.5  # rad/s, scan lines (see max_scan_speed)
    move_speed: float = 2.0  # rad/s, moves between states (tilt steps, to a tilt, to the obstructed aim)
    accel: float = 40.0  # rad/s^2 at every start and stop (the FEGs do > 200, 2.1.2)
    line_spacing: float = 0.08  # rad between scan lines (< window height - ball)
    min_range: float = 2.0  # m, nearest object the scan speed must allow for
    min_pixels: int = 3  # a blob smaller than this is not an object
    centre_tol_px: float = 2.0  # centred: blob within this of the image centre...
    n_centred: int = 3  # ...in this many successive packets
    z_tolerance: float = 0.06  # m, floor consistency (the floor map is good to ~1 cm, 3.2.4)
    perturbations: tuple[float, ...] = (0.03, -0.03, 0.06)  # rad added to A's tilt, in turn
    ignore_radius: float = 0.03  # rad, around a rejected object's direction
    lost_s: float = 0.3  # s without the blob: the servoing camera has lost it
    reach_tol: float = 0.003  # rad, a move has arrived (encoder within this of the set point)
    centre_timeout_s: float = 2.0
    move_timeout_s: float = 1.0  # beyond the move's own duration
    overall_timeout_s: float = 60.0
    kp: tuple[float, float] = (4.0, 4.0)  # the 2 kHz servo (N m/rad), as behaviours.eyes
    kd: tuple[float, float] = (0.08, 0.08)
    # choose (off by default, as for one ball): a servoing camera follows the blob nearest its
    # set point instead of the largest, so that with several objects in view (the floor
    # objects of 3.5) it stays on the one it acquired
    follow_nearest: bool = False
    # rad, around the direction of an ignored floor point (``ignore_points_feg``)
    ignore_point_radius: float = 0.02
    # choose (None: off, as for one ball): both cameras on one object share the tilt plane
    # through the baseline (3.2.2, theta1 = theta3); centred tilts further apart than this are
    # two objects, which the mean tilt of eqs. 3.20-3.22 could still put at the floor's height
    tilt_tolerance: float | None = None

    def __post_init__(self) -> None:
        for name in ("pan_speed", "move_speed", "accel", "line_spacing", "min_range", "centre_tol_px",
                     "z_tolerance", "ignore_radius", "ignore_point_radius", "lost_s", "reach_tol", "centre_timeout_s", "move_timeout_s",
                     "overall_timeout_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"SearchParams.{name} must be finite and > 0, got {v!r}")
        if self.min_pixels < 1 or self.n_centred < 1:
            raise ValueError("SearchParams.min_pixels and n_centred must be >= 1")
        if self.pan_speed > max_scan_speed(self.min_range):
            raise ValueError(f"pan_speed {self.pan_speed} rad/s would let a ball at {self.min_range} m slip between "
                             f"fields (max {max_scan_speed(self.min_range):.2f} rad/s)")


@dataclass(frozen=True)
class SearchResult:
    """Outcome of a search. ``p_feg`` (FEG frame, m) and ``q_feg`` (theta1..theta4) are None
    for "No Object"; for "Obstructed", ``p_feg`` is A's line of sight met with the floor."""

    status: str
    p_feg: np.ndarray | None
    q_feg: np.ndarray | None
    first_camera: int | None
    t_start: float
    t_end: float
    rejected: tuple = ()  # triangulated points that failed the floor check
    perturbations_used: int = 0
    timed_out: bool = False
    reason: str = ""

    def to_dict(self) -> dict:
        return {"status": self.status, "p_feg": None if self.p_feg is None else self.p_feg.tolist(),
                "q_feg": None if self.q_feg is None else self.q_feg.tolist(), "first_camera": self.first_camera,
                "t_start": self.t_start, "t_end": self.t_end, "rejected": [p.tolist() for p in self.rejected],
                "perturbations_used": self.perturbations_used, "timed_out": self.timed_out, "reason": self.reason}


class _Ramp:
    """A rest-to-rest trapezoidal move of one joint from q0 to q1 starting at t0."""

    def __init__(self, q0: float, q1: float, t0: float, vmax: float, amax: float):
        self.q0, self.t0 = float(q0), float(t0)
        d = float(q1) - self.q0
        self.sign = 1.0 if d >= 0 else -1.0
        self.d = abs(d)
        self.a = amax
        v = min(vmax, math.sqrt(self.d * amax))
        self.v = v
        self.ta = v / amax if v > 0 else 0.0
        self.tc = (self.d - v * self.ta) / v if v > 0 else 0.0
        self.T = 2 * self.ta + self.tc

    def at(self, t: float) -> tuple[float, float]:
        s = min(max(t - self.t0, 0.0), self.T)
        a, v, ta, tc = self.a, self.v, self.ta, self.tc
        if s < ta:
            x, xd = 0.5 * a * s * s, a * s
        elif s < ta + tc:
            x, xd = 0.5 * a * ta * ta + v * (s - ta), v
        else:
            r = self.T - s
            x, xd = self.d - 0.5 * a * r * r, a * r
        return self.q0 + self.sign * x, self.sign * xd

    def done(self, t: float) -> bool:
        return t - self.t0 >= self.T


@dataclass
class _Cam:
    index: int
    device: JointDevice
    history: EyeHistory
    q: np.ndarray = field(default_factory=lambda: np.zeros(2))
    # motion: ramps per axis (None = hold the axis at hold_q), or a servo set point
    ramps: list = field(default_factory=lambda: [None, None])
    hold_q: np.ndarray = field(default_factory=lambda: np.zeros(2))
    servo_q: np.ndarray | None = None
    # servo bookkeeping
    centred: int = 0
    recent: list = field(default_factory=list)
    last_blob_t: float | None = None
    # raster (scan) or sweep legs: (axis, target) rest-to-rest single-axis moves
    legs: list = field(default_factory=list)
    leg: int = 0
    raster_leg: int = 0  # where the raster was left
    raster_offset: int = 0  # index in the full raster of legs[0]


class EyeSearch:
    """The floor or general search of 3.4.1 as a 400 Hz block (see the module docstring).

    ``gimbals``: both gimbals as the stack sees them (homed angles, 3.2.1);
    ``link``: the vision link (this block takes every packet); ``gravity``:
    camera -> G(q) feed-forward or None; ``floor_z_feg``: the height of an
    object's centre on the floor in the FEG frame (default: the floor,
    ``RoomLayout.feg_height`` below the eyes, plus the ball's radius);
    ``ignore_points_feg``: points (FEG frame, m) whose blobs no camera looks at
    (within ``ignore_point_radius`` of the direction to them; e.g. the sorting
    bins' contents or an object given up on, 3.5).
    """

    def __init__(self, gimbals: Sequence[JointDevice], link, region: SearchRegion, mode: str = FLOOR,
                 params: SearchParams = SearchParams(), gravity: Mapping[int, Callable] | None = None,
                 floor_z_feg: float | None = None, camera: CameraModel = DEFAULT.camera,
                 half_baseline: float = DEFAULT.room.half_baseline, colour: str | None = None,
                 ignore_points_feg: Sequence = ()):
        if mode not in (FLOOR, GENERAL):
            raise ValueError(f"mode must be {FLOOR!r} or {GENERAL!r}, got {mode!r}")
        if len(gimbals) != 2:
            raise ValueError("EyeSearch needs both gimbals")
        self.link, self.region, self.mode, self.params = link, region, mode, params
        self.gravity = dict(gravity or {})
        self.camera, self.D, self.colour = camera, half_baseline, colour
        self.floor_z = (-DEFAULT.room.feg_height + DEFAULT.ball.radius) if floor_z_feg is None else float(floor_z_feg)
        self.cams = [_Cam(k + 1, g, EyeHistory(2, 512, 0.005)) for k, g in enumerate(gimbals)]
        pts = [np.asarray(p, float) for p in ignore_points_feg]
        # per camera: the directions (tilt, pan) of the ignored points
        self._ignored_dirs = {k: [np.array(gg.angles_of_direction(p - gg.rotation_center(k, half_baseline)))
                                  for p in pts] for k in (1, 2)}
        self.state = "start"
        self.t_state = None
        self.t_start = None
        self.a: _Cam | None = None  # the first camera
        self.b: _Cam | None = None
        self.ignored: list[np.ndarray] = []  # B's directions (tilt, pan) to ignore
        self.rejected: list[np.ndarray] = []
        self.perturbation = -1  # index into params.perturbations; -1: none yet
        self.result: SearchResult | None = None
        self.trace: list[tuple] = []  # (t, state, q1 tilt, q1 pan, q2 tilt, q2 pan)
        self._t_scan = None

    # --------------------------------------------------------------- motion helpers
    def _move(self, cam: _Cam, t: float, target, speed: float) -> None:
        """Both axes to ``target`` (NaN = keep the axis) from the current set point."""
        q_now = self._setpoint(cam, t)[0]
        cam.servo_q = None
        cam.ramps = [None, None]
        for ax in range(2):
            if np.isfinite(target[ax]) and abs(target[ax] - q_now[ax]) > 1e-9:
                cam.ramps[ax] = _Ramp(q_now[ax], target[ax], t, speed, self.params.accel)
        cam.hold_q = np.where(np.isfinite(target), target, q_now)

    def _move_done(self, cam: _Cam, t: float) -> bool:
        return all(r is None or r.done(t) for r in cam.ramps)

    def _move_duration(self, cam: _Cam) -> float:
        return max([r.T for r in cam.ramps if r is not None] + [0.0])

    def _hold_here(self, cam: _Cam, t: float) -> None:
        q = self._setpoint(cam, t)[0]
        cam.ramps = [None, None]
        cam.servo_q = None
        cam.hold_q = q.copy()

    def _setpoint(self, cam: _Cam, t: float) -> tuple[np.ndarray, np.ndarray]:
        if cam.servo_q is not None:
            return cam.servo_q.copy(), np.zeros(2)
        q, qd = cam.hold_q.copy(), np.zeros(2)
        for ax, r in enumerate(cam.ramps):
            if r is not None:
                q[ax], qd[ax] = r.at(t)
        return q, qd

    def _start_servo(self, cam: _Cam, q_target: np.ndarray, t: float) -> None:
        cam.ramps = [None, None]
        cam.servo_q = np.asarray(q_target, float).copy()
        cam.centred = 0
        cam.recent = []
        cam.last_blob_t = t

    # --------------------------------------------------------------- legs (raster and sweeps)
    def _raster_legs(self, cam: _Cam) -> list:
        lo, hi = self.region.tilt
        n = max(1, int(math.ceil((hi - lo) / self.params.line_spacing - 1e-9)) + 1)
        tilts = np.linspace(hi, lo, n) if n > 1 else np.array([0.5 * (lo + hi)])  # top line first
        p_lo, p_hi = self.region.pan(cam.index)
        # camera 1 starts at its high pan, camera 2 at its low: each starts on the outer side
        ends = (p_hi, p_lo) if cam.index == 1 else (p_lo, p_hi)
        legs = [("move", tilts[0], ends[0])]
        for i, tl in enumerate(tilts):
            if i > 0:
                legs.append(("tilt", tl, None))
            legs.append(("pan", None, ends[1] if i % 2 == 0 else ends[0]))
        return legs

    def _raster_index(self, cam: _Cam) -> int:
        """Index in the full raster of the leg the camera is on."""
        return cam.raster_offset + max(0, cam.leg - (1 if cam.raster_offset > 0 else 0))

    def _sweep_legs(self, cam: _Cam) -> list:
        p_lo, p_hi = self.region.pan(cam.index)
        q = cam.hold_q[1]
        first, second = (p_hi, p_lo) if abs(p_hi - q) <= abs(p_lo - q) else (p_lo, p_hi)
        return [("pan", None, first), ("pan", None, second)]

    def _start_leg(self, cam: _Cam, t: float) -> None:
        kind, tl, pn = cam.legs[cam.leg]
        speed = self.params.pan_speed if kind == "pan" else self.params.move_speed
        self._move(cam, t, np.array([np.nan if tl is None else tl, np.nan if pn is None else pn]), speed)

    def _run_legs(self, cam: _Cam, t: float) -> bool:
        """Advance the legs; True when the last is done."""
        if cam.leg >= len(cam.legs):
            return True
        if self._move_done(cam, t):
            cam.leg += 1
            if cam.leg >= len(cam.legs):
                self._hold_here(cam, t)
                return True
            self._start_leg(cam, t)
        return False

    # --------------------------------------------------------------- vision
    def _blob_direction(self, cam: _Cam, packet, ignore: bool):
        """(direction (tilt, pan), pixel error) of the largest acceptable blob, or None."""
        q_then = cam.history.at(packet.t_capture)
        if q_then is None:
            return None
        cm = self.camera
        p = self.params
        near = p.follow_nearest and cam.servo_q is not None
        best, best_d = None, math.inf
        for b in packet.blobs:
            if b.pixels < p.min_pixels:
                continue
            d = np.array(servo_exact(q_then[0], q_then[1], b.col, b.row, cm))
            if ignore and any(np.max(np.abs(d - g)) < p.ignore_radius for g in self.ignored):
                continue
            if any(np.max(np.abs(d - g)) < p.ignore_point_radius for g in self._ignored_dirs[cam.index]):
                continue
            found = d, max(abs(b.col - cm.cx), abs(b.row - cm.cy))
            if not near:
                return found
            dist = float(np.max(np.abs(d - cam.servo_q)))
            if dist < best_d:
                best, best_d = found, dist
        return best

    def _servo_packet(self, cam: _Cam, found, t: float) -> None:
        if found is None:
            cam.centred = 0
            cam.recent = []
            return
        d, err = found
        cam.servo_q = d
        cam.last_blob_t = t
        if err <= self.params.centre_tol_px:
            cam.centred += 1
            cam.recent.append(d)
            cam.recent = cam.recent[-self.params.n_centred:]
        else:
            cam.centred = 0
            cam.recent = []

    def _is_centred(self, cam: _Cam) -> bool:
        return cam.centred >= self.params.n_centred

    def _centred_q(self, cam: _Cam) -> np.ndarray:
        return np.mean(np.array(cam.recent), axis=0)

    # --------------------------------------------------------------- the block
    def _enter(self, state: str, t: float) -> None:
        self.state = state
        self.t_state = t

    def _finish(self, status: str, t: float, p=None, q=None, timed_out=False, reason="") -> None:
        self.result = SearchResult(status, None if p is None else np.asarray(p, float).copy(),
                                   None if q is None else np.asarray(q, float).copy(),
                                   None if self.a is None else self.a.index, self.t_start, t,
                                   tuple(self.rejected), max(0, self.perturbation + 1), timed_out, reason)
        self.state = "done"
        for cam in self.cams:
            if cam.servo_q is None:
                self._hold_here(cam, t)

    @property
    def done(self) -> bool:
        return self.result is not None

    def update(self, t: float) -> None:
        p = self.params
        if self.t_start is None:
            self.t_start = t
        for cam in self.cams:
            s = cam.device.read()
            cam.q = s.q.copy()
            cam.history.record(t, s.q)
        packets = [pk for pk in self.link.receive(t) if self.colour is None or pk.colour == self.colour]
        if self.state == "start":
            for cam in self.cams:
                cam.hold_q = cam.q.copy()
                cam.legs = self._raster_legs(cam)
                cam.leg = 0
                cam.raster_offset = 0
                self._start_leg(cam, t)
            self._t_scan = t
            self._enter("scan", t)
            packets = []
        if self.state != "done":
            if t - self.t_start > p.overall_timeout_s:
                self._finish(NO_OBJECT, t, timed_out=True, reason=f"search timed out in state {self.state}")
            else:
                self._step(t, packets)
        self._command(t)
        self.trace.append((t, self.state, *self.cams[0].q, *self.cams[1].q))

    def _fresh(self, packets, cam: _Cam) -> list:
        return [pk for pk in packets if pk.camera == cam.index and pk.t_capture >= self.t_state - 1e-12]

    def _step(self, t: float, packets) -> None:
        p = self.params
        st = self.state
        if st == "scan":
            hits = []
            for cam in self.cams:
                for pk in self._fresh(packets, cam):
                    f = self._blob_direction(cam, pk, ignore=False)
                    if f is not None:
                        hits.append((pk.t_capture, cam.index, f))
            if hits:
                _, idx, f = min(hits, key=lambda h: (h[0], h[1]))
                for cam in self.cams:
                    cam.raster_leg = self._raster_index(cam)
                self.a = self.cams[idx - 1]
                self.b = self.cams[2 - idx]
                self._start_servo(self.a, f[0], t)
                self._hold_here(self.b, t)
                self._enter("acquire", t)
                return
            done = [self._run_legs(cam, t) for cam in self.cams]
            if all(done):
                self._finish(NO_OBJECT, t, reason="region scanned, nothing seen")
            return
        a, b = self.a, self.b
        # A servos on its object in every later state
        for pk in self._fresh(packets, a):
            self._servo_packet(a, self._blob_direction(a, pk, ignore=False), t)
        a_lost = a.last_blob_t is not None and t - a.last_blob_t > p.lost_s
        if st == "acquire":
            if a_lost or t - self.t_state > p.centre_timeout_s:
                self._resume_scan(t)
                return
            if self._is_centred(a):
                self._a_q = self._centred_q(a)
                self.perturbation = -1
                self._second_move(t)
            return
        if a_lost and st in ("second_move", "second_scan", "second_acquire"):
            # the first camera lost its object: back to the raster
            self._resume_scan(t)
            return
        if st == "second_move":
            if self._move_done(b, t) and (np.max(np.abs(b.q - b.hold_q)) < p.reach_tol
                                         or t - self.t_state > self._move_T + p.move_timeout_s):
                b.legs = self._sweep_legs(b)
                b.leg = 0
                self._start_leg(b, t)
                self._enter("second_scan", t)
            return
        if st == "second_scan":
            for pk in self._fresh(packets, b):
                f = self._blob_direction(b, pk, ignore=True)
                if f is not None:
                    self._b_legs = (list(b.legs), b.leg)
                    self._start_servo(b, f[0], t)
                    self._enter("second_acquire", t)
                    return
            if self._run_legs(b, t):
                self._next_perturbation(t)
            return
        if st == "second_acquire":
            for pk in self._fresh(packets, b):
                self._servo_packet(b, self._blob_direction(b, pk, ignore=True), t)
            b_lost = t - b.last_blob_t > p.lost_s
            if b_lost or t - self.t_state > p.centre_timeout_s:
                self._resume_sweep(t)
                return
            if self._is_centred(b) and self._is_centred(a):
                q = self._q_feg(self._centred_q(a), self._centred_q(b))
                pt = triangulate(q)
                ok = pt.valid and (self.mode == GENERAL or abs(pt.p[2] - self.floor_z) <= p.z_tolerance)
                if p.tilt_tolerance is not None and abs(q[0] - q[2]) > p.tilt_tolerance:
                    ok = False
                if ok:
                    self._finish(FOUND, t, pt.p, q)
                    return
                if pt.valid:
                    self.rejected.append(pt.p.copy())
                self.ignored.append(self._centred_q(b))
                self._resume_sweep(t)
            return
        if st == "obstructed":
            if (self._move_done(b, t) and np.max(np.abs(b.q - b.hold_q)) < p.reach_tol) or \
                    t - self.t_state > self._move_T + p.move_timeout_s:
                q = self._q_feg(self._a_q, b.hold_q)
                self._finish(OBSTRUCTED, t, self._p_obstructed, q,
                             reason=f"camera {b.index} found no consistent object after "
                                    f"{len(p.perturbations)} perturbations")
            return

    def _q_feg(self, qa: np.ndarray, qb: np.ndarray) -> np.ndarray:
        q1, q2 = (qa, qb) if self.a.index == 1 else (qb, qa)
        return np.concatenate([q1, q2])

    def _resume_scan(self, t: float) -> None:
        """Back to the raster: the interrupted line is scanned again from its start."""
        for cam in self.cams:
            raster = self._raster_legs(cam)
            i = min(cam.raster_leg, len(raster) - 1)
            if raster[i][0] == "tilt":  # between lines: the next line
                i += 1
            if i == 0:
                cam.legs = raster
                cam.raster_offset = 0
            else:
                cam.raster_offset = i
                tilt = next(lg[1] for lg in reversed(raster[: i + 1]) if lg[1] is not None)
                pan = next(lg[2] for lg in reversed(raster[:i]) if lg[2] is not None)
                cam.legs = [("move", tilt, pan)] + raster[i:]
            cam.leg = 0
            self._start_leg(cam, t)
        self.a = self.b = None
        self.ignored = []
        self._enter("scan", t)

    def _second_move(self, t: float) -> None:
        b = self.b
        dt = self.params.perturbations[self.perturbation] if self.perturbation >= 0 else 0.0
        tilt = float(np.clip(self._a_q[0] + dt, -DEFAULT.feg.tilt_range, DEFAULT.feg.tilt_range))
        self._move(b, t, np.array([tilt, np.nan]), self.params.move_speed)
        self._move_T = self._move_duration(b)
        self._enter("second_move", t)

    def _resume_sweep(self, t: float) -> None:
        b = self.b
        legs, leg = self._b_legs
        b.servo_q = None
        b.hold_q = b.q.copy()
        b.legs, b.leg = legs, min(leg, len(legs) - 1)
        self._start_leg(b, t)
        self._enter("second_scan", t)

    def _next_perturbation(self, t: float) -> None:
        p = self.params
        if self.perturbation + 1 < len(p.perturbations):
            self.perturbation += 1
            self._second_move(t)
            return
        if self.mode == GENERAL:
            self.perturbation = -1  # keep scanning until the object shows or the search times out
            self._second_move(t)
            return
        # floor mode: the view must be blocked; aim B at A's line of sight met with the floor
        a, b = self.a, self.b
        c_a = gg.rotation_center(a.index, self.D)
        u = gg.sight_direction(self._a_q[0], self._a_q[1])
        if u[2] >= -1e-9:
            self._finish(OBSTRUCTED, t, None, None, reason="camera A's line of sight does not meet the floor")
            return
        s = (self.floor_z - c_a[2]) / u[2]
        p_floor = c_a + s * u
        c_b = gg.rotation_center(b.index, self.D)
        target = np.array(gg.angles_of_direction(p_floor - c_b))
        self._p_obstructed = p_floor
        self._move(b, t, target, p.move_speed)
        self._move_T = self._move_duration(b)
        self._enter("obstructed", t)

    def _command(self, t: float) -> None:
        p = self.params
        for cam in self.cams:
            q_d, qd_d = self._setpoint(cam, t)
            fn = self.gravity.get(cam.index)
            ff = np.asarray(fn(cam.q), float) if fn is not None else None
            cam.device.command_servo(q_d, qd_d, p.kp, p.kd, ff)


def run_search(loop, link, gimbals: Sequence[JointDevice], region: SearchRegion, mode: str = FLOOR,
               params: SearchParams = SearchParams(), gravity=None, floor_z_feg: float | None = None,
               rates=DEFAULT.rates, ignore_points_feg: Sequence = ()) -> tuple[SearchResult, EyeSearch]:
    """Run a search in a ``MultiRateLoop`` until it ends (or its overall time-out)."""
    search = EyeSearch(gimbals, link, region, mode, params, gravity, floor_z_feg,
                       ignore_points_feg=ignore_points_feg)
    loop.add_block("eye_search", rates.eye_control_hz, search.update)
    try:
        loop.run_until(loop.time + params.overall_timeout_s + 0.1, stop=lambda: search.done)
    finally:
        loop.remove("eye_search")
    if search.result is None:
        search._finish(NO_OBJECT, loop.time, timed_out=True, reason="loop ended first")
    return search.result, search


__all__ = [
    "FLOOR",
    "FOUND",
    "GENERAL",
    "NO_OBJECT",
    "OBSTRUCTED",
    "EyeSearch",
    "SearchParams",
    "SearchRegion",
    "SearchResult",
    "max_scan_speed",
    "run_search",
]
