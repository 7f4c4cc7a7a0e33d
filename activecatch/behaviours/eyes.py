"""The eyes at work: vision packets in, tracking references and FEG control out,
and synchronised stereo measurements of the ball for the arm (3.4.3, 4.2.2).

One :class:`EyeSystem` runs as the 400 Hz eye-control block (2.2):

1. reads both gimbals and records their positions (the tracker's history, eq. 3.33);
2. takes the vision packets that have arrived, turns each blob's pixel offset into
   joint-angle offsets (eq. 3.32, small-angle or exact) and feeds that camera's
   tracker (Table 3.1, or the Kalman tracker);
3. dates each image (``EyeParams.stamps``): its exposure ("capture"), or, as the
   thesis did, its arrival less the average delay ("arrival", 3.4.3, 5.3.2); and
   pairs the two cameras' measurements into stereo samples (joint angles of the
   ball's direction for both eyes), with one camera's measurement carried by its
   tracker's velocity and acceleration (4.2.2). Dated by exposure, the pairs are
   the fields, and where one board skipped a field (30 Hz overruns, 5.3.2) the
   other camera's last measurement is carried to it; dated by arrival, a sample is
   made once both cameras have news, the earlier carried to the later's stamp;
4. commands each gimbal: the tracker's reference (blended with the fitted path
   when the arm's fit feeds it back, 4.2.2) goes to the low-level 2 kHz PD servo,
   with the adaptive controller's model torque Y a^ as feed-forward, adapted
   at 400 Hz (3.1.3).

The arm side consumes :meth:`EyeSystem.pop_samples` and triangulates.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from activecatch.config import DEFAULT, CameraModel
from activecatch.control import checks
from activecatch.control import feg_controllers as fc
from activecatch.control import feg_dynamics as fd
from activecatch.estimation.joint_tracker import (
    VISION_DELAY_S,
    EyeHistory,
    GeneralizedTracker,
    GeneralizedTrackerParams,
)
from activecatch.estimation.kalman_tracker import KalmanJointTracker, KalmanTrackerParams
from activecatch.geometry import gimbal, stereo
from activecatch.hw.interfaces import Gimbal, VisionLink
from activecatch.vision.packet import BlobPacket

#: how close two cameras' capture stamps must be to count as the same field (s)
SAME_FIELD_S = 1e-3
#: EyeParams.stamps
STAMPS = ("capture", "arrival")


@dataclass(frozen=True)
class EyeParams:
    """Choices of the eye subsystem; ``thesis`` and ``improved`` presets below."""

    tracker: str = "thesis"  # "thesis" (Table 3.1) or "kalman"
    offsets: str = "small_angle"  # eq. 3.32 ("small_angle") or the exact ray ("exact")
    controller: str = "adaptive"  # "adaptive" (3.1.3) or "pd" (3.1.2) feed-forward
    kp: tuple[float, float] = fc.DEFAULT_KP  # the 2 kHz servo's gains (N m/rad)
    kd: tuple[float, float] = fc.DEFAULT_KD  # N m s/rad
    lam: float = fc.DEFAULT_LAMBDA
    gamma_scale: float = 1.0  # on top of feg_controllers.DEFAULT_GAMMA ("large gains during the catch")
    max_carry_s: float = 0.04  # longest interval one camera's measurement is carried (4.2.2)
    # When the stack takes each image to have been taken (3.4.3, 4.2.2, 5.3.2):
    # - "capture": the exposure itself. The cameras share one 60 Hz clock and each packet
    #   carries its field's frame count (2.3), so the field and its time are known: 6.1's
    #   stamps "so that the exact latency time would be known". The two cameras are paired
    #   by field.
    # - "arrival": as the thesis did. Each packet is stamped on arrival (its exact
    #   arrival time, as an interrupt would stamp it, not the eye block's next tick) and
    #   dated the average delay ``nominal_delay_s`` earlier ("the delay ... must be
    #   estimated", 5.3.2). The trackers' own ``use_nominal_delay`` does the same for a
    #   tracker alone and stays off here: the trackers are given the image's time;
    #   a stereo point is made "every time both cameras receive new information" (4.2.2),
    #   the earlier camera's measurement "integrated over the time difference between the
    #   two camera time stamps". The latency's variation with image content then errs the
    #   eyes' angles and the pairing, which 5.3.2 names as the main source of failures.
    stamps: str = "arrival"
    nominal_delay_s: float = VISION_DELAY_S  # t_d, by the phase shift of 3.4.3
    # re-acquire a camera that lost the object (e.g. behind the thrower) by aiming it
    # along the other camera's line of sight at the last stereo range; where both have lost
    # it and no fitted path guides them, aim both at its last triangulated point, as the
    # thesis's eyes hold where the stereo pair last saw it (not in the thesis)
    reacquire: bool = False
    reacquire_after_s: float = 0.05  # the lost camera has had no blob this long (3 fields)
    other_seen_within_s: float = 0.05  # while the other camera saw it this recently
    lost_after_s: float = 0.25  # no blob this long: the camera has lost the object
    thesis_tracker: GeneralizedTrackerParams = field(default_factory=GeneralizedTrackerParams)
    kalman_tracker: KalmanTrackerParams = field(default_factory=KalmanTrackerParams)

    def __post_init__(self) -> None:
        if self.tracker not in ("thesis", "kalman"):
            raise ValueError(f"tracker must be 'thesis' or 'kalman', got {self.tracker!r}")
        if self.offsets not in ("small_angle", "exact"):
            raise ValueError(f"offsets must be 'small_angle' or 'exact', got {self.offsets!r}")
        if self.controller not in ("adaptive", "pd"):
            raise ValueError(f"controller must be 'adaptive' or 'pd', got {self.controller!r}")
        if self.stamps not in STAMPS:
            raise ValueError(f"stamps must be one of {STAMPS}, got {self.stamps!r}")
        if not (math.isfinite(self.nominal_delay_s) and self.nominal_delay_s >= 0.0):
            raise ValueError(f"nominal_delay_s must be finite and >= 0, got {self.nominal_delay_s!r}")


THESIS_EYES = EyeParams()
IMPROVED_EYES = EyeParams(tracker="kalman", offsets="exact", reacquire=True, stamps="capture")


@dataclass(frozen=True)
class StereoSample:
    """Both eyes' directions to the ball at one instant: q = (theta1..theta4), FEG joint space."""

    t: float
    q: np.ndarray
    carried: bool  # one camera's measurement was carried to this instant


@dataclass
class _Camera:
    index: int  # 1 or 2
    gimbal: Gimbal
    tracker: object
    controller: fc.SlotineLiAdaptiveController
    history: EyeHistory
    measured: dict = field(default_factory=dict)  # image time -> ball direction (tilt, pan)
    fresh: tuple | None = None  # stamps "arrival": (image time, direction) not yet in a sample
    last_seen: float | None = None  # arrival time of the last packet with a blob
    packets: int = 0
    blobs: int = 0


class EyeSystem:
    """The two FEGs tracking one coloured object (see the module docstring)."""

    def __init__(
        self,
        gimbals: tuple[Gimbal, Gimbal],
        link: VisionLink,
        params: EyeParams = THESIS_EYES,
        feg_model: fd.FegParams | None = None,
        camera: CameraModel = DEFAULT.camera,
        colour: str | None = None,
    ):
        self.params = params
        self.link = link
        self.camera = camera
        self.colour = colour
        a0 = fd.parameter_vector(feg_model) if feg_model is not None else np.zeros(fd.N_PARAMS)
        gamma = np.array(fc.DEFAULT_GAMMA) * params.gamma_scale
        self.cameras: list[_Camera] = []
        for k, g in enumerate(gimbals):
            if params.tracker == "thesis":
                tracker = GeneralizedTracker(2, params.thesis_tracker)
            else:
                tracker = KalmanJointTracker(2, params.kalman_tracker)
            ctrl = fc.SlotineLiAdaptiveController(kp=params.kp, kd=params.kd, lam=params.lam,
                                                  gamma=gamma, a0=a0.copy())
            # the tracker's eye history, when it keeps the same span, is the one
            # eq. 3.33 needs here too: one record per tick, not two identical ones
            h = tracker.history
            history = h if (h.capacity, h.max_extrapolation_s) == (1024, 0.005) else EyeHistory(2, 1024, 0.005)
            self.cameras.append(_Camera(k + 1, g, tracker, ctrl, history))
        self._samples: list[StereoSample] = []
        self._paired_until = -math.inf
        self._last_p_feg: np.ndarray | None = None  # the latest triangulated object
        self._following = [False, False]
        self.reacquisitions = 0
        self._relooking = False  # both cameras aimed at the last triangulated point (``_relook``)
        self.relooks = 0
        self._guided = False  # a fitted path feeds the trackers (set_path_prediction)
        self._hold: list[np.ndarray | None] = [None, None]
        self._path_memo: dict = {}  # joint-space path values of this tick (set_path_prediction)
        self.tracking = False
        self.adapting = params.controller == "adaptive"
        self.eye_hz = DEFAULT.rates.eye_control_hz
        self.half_baseline = DEFAULT.room.half_baseline

    # ------------------------------------------------------------------ modes
    def hold(self, q_feg) -> None:
        """Hold the eyes at joint angles (theta1..theta4) and stop tracking."""
        q = np.asarray(q_feg, float)
        self._hold = [q[0:2].copy(), q[2:4].copy()]
        self.tracking = False

    def track(self) -> None:
        """Follow the object with the trackers (packets drive the references)."""
        self.tracking = True

    def set_path_prediction(self, fn: Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]] | None,
                            weight: float) -> None:
        """Feed the fitted ball path (in FEG joint space, 4 joints) into both
        trackers' references with the given weight (4.2.2)."""
        memo = self._path_memo = {}
        self._guided = fn is not None
        for k, cam in enumerate(self.cameras):
            if fn is None:
                cam.tracker.set_path_prediction(None)
            else:
                sl = slice(2 * k, 2 * k + 2)

                def part(t, sl=sl, cam=cam):
                    # fn gives all four joints: both cameras' trackers ask for the same
                    # instant in one 400 Hz tick, so it is evaluated once per tick and
                    # instant (the memo is cleared at every update)
                    v = memo.get(t)
                    if v is None:
                        try:
                            v = fn(t)
                        except ValueError as exc:  # the path leaves what the eyes can aim at
                            v = exc
                        memo[t] = v
                    if isinstance(v, ValueError):
                        return cam.tracker.estimate(t)
                    q, qd, qdd = v
                    return q[sl], qd[sl], qdd[sl]

                cam.tracker.set_path_prediction(part, weight)

    # --------------------------------------------------------------- queries
    def pop_samples(self) -> list[StereoSample]:
        out, self._samples = self._samples, []
        return out

    def sees(self, t: float) -> bool:
        """Both cameras have had the object in view within ``lost_after_s``."""
        return all(c.last_seen is not None and t - c.last_seen <= self.params.lost_after_s for c in self.cameras)

    def q_reported(self) -> np.ndarray:
        return np.concatenate([c.gimbal.read().q for c in self.cameras])

    # --------------------------------------------------------------- the block
    def image_time(self, packet: BlobPacket) -> float:
        """When the stack takes the packet's image to have been taken (``EyeParams.stamps``)."""
        if self.params.stamps == "capture":
            return packet.t_capture
        return packet.t_arrival - self.params.nominal_delay_s

    def _offset(self, packet: BlobPacket, q_then: np.ndarray | None) -> np.ndarray | None:
        blob = packet.largest
        if blob is None:
            return None
        cm = self.camera
        if self.params.offsets == "small_angle":
            # eq. 3.32 with pixel_arc = 1/f; rows grow downward, columns to the right
            return np.array([-(blob.row - cm.cy) / cm.fy, -(blob.col - cm.cx) / cm.fx])
        if q_then is None:
            return None
        tilt, pan = stereo.servo_exact(q_then[0], q_then[1], blob.col, blob.row, cm)
        return np.array([tilt, pan]) - q_then

    def _handle(self, packet: BlobPacket, t: float) -> None:
        if self.colour is not None and packet.colour != self.colour:
            return
        cam = self.cameras[packet.camera - 1]
        cam.packets += 1
        t_image = self.image_time(packet)
        q_then = cam.history.at(t_image)  # where the eye was then (eq. 3.33)
        offset = self._offset(packet, q_then)
        if offset is None:
            cam.tracker.measure(t_image, packet.t_arrival, None)
            return
        if q_then is None:
            return
        cam.blobs += 1
        cam.last_seen = packet.t_arrival
        if self.tracking:
            cam.tracker.measure(t_image, packet.t_arrival, offset)
        z = q_then + offset
        if self.params.stamps == "arrival":
            self._pair_on_arrival(cam, t_image, z)
            return
        cam.measured[t_image] = z
        while len(cam.measured) > 8:
            del cam.measured[next(iter(cam.measured))]
        self._pair()

    @staticmethod
    def _find(measured: dict, t: float) -> np.ndarray | None:
        for tc, z in measured.items():
            if abs(tc - t) <= SAME_FIELD_S:
                return z
        return None

    def _carry(self, cam: _Camera, t: float) -> np.ndarray | None:
        """This camera's nearest measurement carried to ``t`` with its tracker's
        velocity and acceleration (4.2.2), if it is near enough in time."""
        if not cam.measured or not cam.tracker.has_track:
            return None
        tc = min(cam.measured, key=lambda x: abs(x - t))
        dt = t - tc
        if abs(dt) > self.params.max_carry_s:
            return None
        return self._integrated(cam, tc, cam.measured[tc], dt)

    @staticmethod
    def _integrated(cam: _Camera, t_from: float, z: np.ndarray, dt: float) -> np.ndarray:
        """Camera ``cam``'s measurement ``z`` of time ``t_from`` carried ``dt`` on with its tracker's
        velocity and acceleration there (4.2.2)."""
        _, v, a = cam.tracker.estimate(t_from)
        return z + v * dt + 0.5 * a * dt * dt

    def _emit(self, t: float, q: np.ndarray, carried: bool, sets_last_point: bool) -> None:
        """A stereo sample; where ``sets_last_point`` and ``reacquire``, its triangulated point is
        the one a lost camera is aimed along (``_follow_other``) or both are aimed at (``_relook``)."""
        self._samples.append(StereoSample(t, q, carried))
        if self.params.reacquire and sets_last_point:
            r = stereo.triangulate(q, self.half_baseline)
            if r.valid:
                self._last_p_feg = r.p

    def _pair(self) -> None:
        """Emit stereo samples, in time order, for every field both cameras
        measured, or one measured while the other (an overrun, 5.3.2) went on
        to a later field without it."""
        c1, c2 = self.cameras
        times = sorted(t for t in set(c1.measured) | set(c2.measured) if t > self._paired_until + SAME_FIELD_S)
        for t in times:
            z1, z2 = self._find(c1.measured, t), self._find(c2.measured, t)
            carried = False
            if z1 is None or z2 is None:
                missing = c1 if z1 is None else c2
                if not any(tc > t + SAME_FIELD_S for tc in missing.measured):
                    break  # its packet for this field may still be on the way
                z = self._carry(missing, t)
                if z is None:
                    self._paired_until = t
                    continue
                z1, z2, carried = (z, z2, True) if z1 is None else (z1, z, True)
            self._paired_until = t
            self._emit(t, np.concatenate([z1, z2]), carried, sets_last_point=not carried)

    def _pair_on_arrival(self, cam: _Camera, t_image: float, z: np.ndarray) -> None:
        """The thesis's pairing (4.2.2, stamps "arrival"): once both cameras have new
        information, a sample at this camera's stamp, the other camera's newest measurement
        integrated over the difference of the stamps with its tracker's velocity and
        acceleration. A camera that overran (5.3.2) holds the sample back until it reports.
        Before its tracker has a track there is nothing to integrate with, and the other
        camera's measurement goes in as it was (``carried`` False)."""
        cam.fresh = (t_image, z)
        other = self.cameras[2 - cam.index]
        if other.fresh is None:
            return
        t_other, z_other = other.fresh
        dt = t_image - t_other
        if dt > self.params.max_carry_s:  # too old to integrate: wait for its next packet
            other.fresh = None
            return
        carried = dt != 0.0 and other.tracker.has_track
        if carried:
            z_other = self._integrated(other, t_other, z_other, dt)
        cam.fresh = other.fresh = None
        q = np.concatenate([z, z_other] if cam.index == 1 else [z_other, z])
        self._emit(t_image, q, carried, sets_last_point=True)  # (nearly every sample here is carried)

    def _follow_other(self, k: int, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Joint angles (and rates) that put camera k on the point of the other
        camera's tracked line of sight at the last stereo range."""
        other = self.cameras[1 - k]
        if self._last_p_feg is None or not other.tracker.has_track:
            return None
        o_other = gimbal.rotation_center(other.index, self.half_baseline)
        o_self = gimbal.rotation_center(k + 1, self.half_baseline)
        rng = float(np.linalg.norm(self._last_p_feg - o_other))

        def angles(tt: float) -> np.ndarray:
            q, _, _ = other.tracker.reference(tt)
            p = o_other + rng * gimbal.sight_direction(q[0], q[1])
            return np.array(gimbal.angles_of_direction(p - o_self))

        h = 1e-3
        q0 = angles(t)
        return q0, (angles(t + h) - q0) / h

    def _relook(self, t: float) -> list[np.ndarray] | None:
        """Both cameras' angles to the last triangulated point where both have lost the object
        (no blob for ``lost_after_s``) and no fitted path guides them; else None. Without
        it each would hold where its own last, perhaps brief, sighting left it, and a ball that
        stays out of view there (hidden by the thrower in the back-swing) is lost for good."""
        if self._last_p_feg is None or self._guided:
            return None
        if any(c.last_seen is not None and t - c.last_seen <= self.params.lost_after_s for c in self.cameras):
            return None
        return [np.array(gimbal.angles_of_direction(
            self._last_p_feg - gimbal.rotation_center(c.index, self.half_baseline))) for c in self.cameras]

    def update(self, t: float) -> None:
        """The 400 Hz eye-control block."""
        self._path_memo.clear()
        states = [c.gimbal.read() for c in self.cameras]
        for cam, s in zip(self.cameras, states):
            if cam.history is not cam.tracker.history:
                cam.history.record(t, s.q)
            cam.tracker.record_eye(t, s.q)
        for packet in self.link.receive(t):
            self._handle(packet, t)
        # the set point is held for one 400 Hz period: aim it at the period's middle
        mid_period = 0.5 / self.eye_hz
        relook = self._relook(t) if self.params.reacquire and self.tracking else None
        if relook is not None and not self._relooking:
            self.relooks += 1
            for cam in self.cameras:
                cam.tracker.reset()  # the next blob starts a fresh track
        self._relooking = relook is not None
        for k, (cam, s) in enumerate(zip(self.cameras, states)):
            follow = None
            if relook is not None:
                follow = relook[k], np.zeros(2)
                self._following[k] = False  # (a follow after the relook starts afresh)
            elif self.params.reacquire and self.tracking:
                other = self.cameras[1 - k]
                lost = cam.last_seen is None or t - cam.last_seen > self.params.reacquire_after_s
                good = other.last_seen is not None and t - other.last_seen <= self.params.other_seen_within_s
                follow = self._follow_other(k, t + mid_period) if lost and good else None
                if follow is not None and not self._following[k]:
                    self.reacquisitions += 1
                    cam.tracker.reset()  # its next blob starts a fresh track
                self._following[k] = follow is not None
            if follow is not None:
                q_d, qd_d, qdd_d = follow[0], follow[1], np.zeros(2)
            elif self.tracking and cam.tracker.has_track:
                q_d, qd_d, qdd_d = cam.tracker.reference(t + mid_period)
            elif self._hold[k] is not None:
                q_d, qd_d, qdd_d = self._hold[k], np.zeros(2), np.zeros(2)
            else:
                q_d, qd_d, qdd_d = s.q, np.zeros(2), np.zeros(2)
            ctrl = cam.controller
            if self.params.controller == "pd":
                tau_ff = fd.gravity_vector(s.q, ctrl.a_hat)
            else:
                # one state and one regressor for both the adaptation and the
                # feed-forward (same arithmetic as ctrl.adapt + fd.regressor), in
                # plain floats per joint: a third of the cost of (2,) arrays
                x = np.array((s.q, s.qd, q_d, qd_d, qdd_d), dtype=float)
                v = x.ravel().tolist()
                if x.shape != (5, 2) or not all(map(math.isfinite, v)):
                    raise ValueError(f"camera {cam.index}: non-finite eye state or set point")
                q, qd, (r1, r2), (w1, w2), (a1, a2) = v[0:2], v[2:4], v[4:6], v[6:8], v[8:10]
                lam = ctrl.lam
                e1, e2, ed1, ed2 = q[0] - r1, q[1] - r2, qd[0] - w1, qd[1] - w2  # q~, q~'
                qd_r, qdd_r = (w1 - lam * e1, w2 - lam * e2), (a1 - lam * ed1, a2 - lam * ed2)
                if self.adapting and ctrl.coulomb_eps == 0.0:
                    s_slide = np.array([ed1 + lam * e1, ed2 + lam * e2])  # s of eq. 3.9
                    Y = ctrl._adapt_at(checks.time_stamp(t), q, qd, qd_r, qdd_r, s_slide)
                else:
                    if self.adapting:
                        ctrl.adapt(t, s.q, s.qd, q_d, qd_d, qdd_d)
                    Y = fd.regressor(q, qd, qd_r, qdd_r)
                tau_ff = np.dot(Y, ctrl.a_hat)  # Y a^, as ``@`` computes it, without matmul's dispatch
            cam.gimbal.command_servo(q_d, qd_d, self.params.kp, self.params.kd, tau_ff)


def aim_path_in_joint_space(path_wam: Callable[[float], tuple[np.ndarray, np.ndarray]],
                            R_wam_feg: np.ndarray, p_wam_feg: np.ndarray):
    """Turn a ball path in the WAM frame into the eyes' joint-space path (4.2.2):
    positions through eqs. 3.23-3.25, velocities and accelerations through the
    inverse Jacobians of A.3. Returns fn(t) -> (q, qd, qdd) or raises on invalid geometry."""

    RT = np.asarray(R_wam_feg).T

    def fn(t: float):
        p_wam, v_wam = path_wam(t)
        eps = 1e-3
        p2, v2 = path_wam(t + eps)
        a_wam = (v2 - v_wam) / eps
        # np.dot: the BLAS product of ``@`` (bit for bit) without matmul's dispatch
        p_feg = np.dot(RT, p_wam - p_wam_feg)
        v_feg = np.dot(RT, v_wam)
        a_feg = np.dot(RT, a_wam)
        m = stereo.joint_motion(p_feg, v_feg, a_feg)
        if not m.valid:
            raise ValueError(m.reason)
        return m.q, m.qd, m.qdd

    return fn

