"""Tests of the eye subsystem (behaviours/eyes.py): its plumbing against the arithmetic it replaces, and how it
dates and pairs the two cameras' packets (EyeParams.stamps)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from activecatch.behaviours.eyes import IMPROVED_EYES, THESIS_EYES, EyeParams, EyeSystem, aim_path_in_joint_space
from activecatch.config import DEFAULT
from activecatch.geometry import stereo
from activecatch.geometry.gimbal import sight_direction
from activecatch.hw.interfaces import JointState
from activecatch.vision.packet import Blob, BlobPacket


def test_aim_path_in_joint_space_is_the_matmul_arithmetic_bit_for_bit():
    """fn(t) (np.dot products) against R^T @ (...) and stereo.joint_motion, on random ball paths."""
    rng = np.random.default_rng(8)
    valid = 0
    for _ in range(100):
        angles = rng.normal(0, 0.4, 3)
        c, s = np.cos(angles), np.sin(angles)
        Rz = np.array([[c[0], -s[0], 0], [s[0], c[0], 0], [0, 0, 1]])
        Rx = np.array([[1, 0, 0], [0, c[1], -s[1]], [0, s[1], c[1]]])
        R, p0 = Rz @ Rx, rng.normal(0, 0.5, 3)
        # a ball ~2 m along the eyes' line of sight, in the frame of R
        p_feg0 = 2.0 * np.asarray(sight_direction(rng.normal(0, 0.2), rng.normal(0, 0.2)))
        start, vel = p0 + R @ p_feg0, rng.normal(0, 2, 3)

        def path(t, start=start, vel=vel):
            g = np.array([0.0, 0.0, -9.81])
            return start + vel * t + 0.5 * g * t * t, vel + g * t

        t = float(rng.uniform(0, 0.2))
        p, v = path(t)
        a = (path(t + 1e-3)[1] - v) / 1e-3
        m = stereo.joint_motion(R.T @ (p - p0), R.T @ v, R.T @ a)
        if not m.valid:
            continue
        valid += 1
        q, qd, qdd = aim_path_in_joint_space(path, R, p0)(t)
        assert q.tobytes() == m.q.tobytes() and qd.tobytes() == m.qd.tobytes() and qdd.tobytes() == m.qdd.tobytes()
    assert valid > 50


# ------------------------------------------------ when each image was taken (EyeParams.stamps)
FIELD_S = 1.0 / DEFAULT.rates.camera_hz
EYE_S = 1.0 / DEFAULT.rates.eye_control_hz




class _TurningGimbal:
    """A gimbal whose pan turns at ``pan_rate`` (rad/s), tilt held at 0: its angle at any past
    time is known, so which time the eyes read it at shows in what they measure."""

    joint_names = ("tilt", "pan")
    torque_limit = np.ones(2)

    def __init__(self, pan_rate: float = 0.0):
        self.t, self.pan_rate = 0.0, pan_rate

    def read(self) -> JointState:
        return JointState(self.t, np.array([0.0, self.pan_rate * self.t]), np.array([0.0, self.pan_rate]))

    def command(self, tau) -> None:
        pass

    def command_servo(self, q_d, qd_d, kp, kd, tau_ff=None) -> None:
        pass


class _ScriptedLink:
    """Hands over the packets given, each once its arrival time has come."""

    def __init__(self, packets):
        self.pending = sorted(packets, key=lambda p: p.t_arrival)

    def receive(self, t: float):
        out = [p for p in self.pending if p.t_arrival <= t]
        self.pending = self.pending[len(out):]
        return out


def _run(params: EyeParams, packets, t_end: float, eye_rate: float = 0.0):
    """The eye block at 400 Hz from t = 0 to ``t_end`` over the packets: (stereo samples, the eyes)."""
    gimbals = (_TurningGimbal(eye_rate), _TurningGimbal(eye_rate))
    eyes = EyeSystem(gimbals, _ScriptedLink(packets), params)
    eyes.track()
    samples = []
    for k in range(int(round(t_end / EYE_S)) + 1):
        t = k * EYE_S
        for g in gimbals:
            g.t = t
        eyes.update(t)
        samples += eyes.pop_samples()
    return samples, eyes


def _packets(pan_rate: float, latency, fields: range, skip=(), blind=(), eye_rate: float = 0.0):
    """Both cameras' packets of a ball whose pan angle grows at ``pan_rate`` (rad/s) with the tilt at 0,
    seen by eyes whose pan turns at ``eye_rate``; ``latency(camera, field)`` is each packet's delay.
    ``skip``: the (camera, field) pairs a board overran (no packet); ``blind``: those whose packet
    holds no blob."""
    cm = DEFAULT.camera
    out = []
    for n in fields:
        t_capture = field_time(n)
        for cam in (1, 2):
            if (cam, n) in skip:
                continue
            col = cm.cx - (pan_rate - eye_rate) * t_capture * cm.fx  # eq. 3.32, small angles
            blobs = () if (cam, n) in blind else (Blob(row=cm.cy, col=col, pixels=400, angle=0.0, aspect=1.0),)
            out.append(BlobPacket(cam, "ball", n, t_capture, t_capture + latency(cam, n), blobs))
    return out


def field_time(n: int) -> float:
    return 0.1 + n * FIELD_S


def _field_of(t: float) -> float:
    return round((t - 0.1) / FIELD_S, 6)


def test_the_presets_stamps_the_thesis_on_arrival_and_the_improved_stack_at_capture():
    assert THESIS_EYES.stamps == "arrival" and EyeParams().stamps == "arrival"
    assert IMPROVED_EYES.stamps == "capture"
    with pytest.raises(ValueError, match="stamps"):
        EyeParams(stamps="exposure")
    with pytest.raises(ValueError, match="nominal_delay_s"):
        EyeParams(nominal_delay_s=math.nan)


def test_capture_stamps_pair_each_field_at_its_exposure_whatever_the_latencies():
    """stamps "capture": one sample per field at t_capture, each eye's angle as it measured it, read
    from the eye's position at the exposure (the eyes turn here, so a wrong time would show)."""
    rate, eye_rate = 0.5, 0.3  # rad/s of pan
    lat = lambda cam, n: 0.030 if cam == 1 else 0.041  # noqa: E731
    params = replace(THESIS_EYES, stamps="capture")
    samples, eyes = _run(params, _packets(rate, lat, range(12), eye_rate=eye_rate), 0.4, eye_rate)
    assert [_field_of(s.t) for s in samples] == list(range(12))
    for s in samples:
        assert not s.carried
        assert s.q[1] == pytest.approx(rate * s.t, abs=1e-9) and s.q[3] == pytest.approx(rate * s.t, abs=1e-9)
    assert eyes.cameras[0].tracker.t_k == pytest.approx(field_time(11), abs=1e-12)


@pytest.mark.parametrize("tracker", ["thesis", "kalman"])
def test_arrival_stamps_date_each_image_the_nominal_delay_before_it_arrived(tracker):
    """stamps "arrival", equal latencies: a sample per field, dated t_arrival - t_d. A latency of 40 ms
    read as 35 ms dates the image 5 ms late: the eye's angle is read where the eye was 5 ms after the
    exposure, so the measured direction is off by the eye's own turn in those 5 ms, and the trackers
    are given the late date too (the error 5.3.2 blames for most failed catches)."""
    rate, eye_rate, latency = 0.5, 0.3, 0.040
    params = replace(THESIS_EYES, stamps="arrival", tracker=tracker)
    packets = _packets(rate, lambda cam, n: latency, range(12), eye_rate=eye_rate)
    samples, eyes = _run(params, packets, 0.4, eye_rate)
    assert len(samples) == 12
    late = latency - params.nominal_delay_s
    for s in samples:
        t_capture = s.t - late
        assert _field_of(t_capture) % 1 == 0
        # the ball's true direction at the exposure, plus the eye's turn between the exposure and the date;
        # camera 2 completed the pair at the same stamp: its carry is over zero time
        for k in (1, 3):
            assert s.q[k] == pytest.approx(rate * t_capture + eye_rate * late, abs=1e-9)
    t_last = field_time(11) + late
    if tracker == "thesis":
        assert eyes.cameras[1].tracker.t_k == pytest.approx(t_last, abs=1e-12)
    else:
        assert eyes.cameras[1].tracker._t[-1] == pytest.approx(t_last, abs=1e-12)


def test_arrival_stamps_integrate_the_earlier_camera_over_the_difference_of_the_stamps():
    """Unequal latencies (31 and 39 ms): the sample takes the later camera's stamp and carries the
    earlier camera's angle over the 8 ms between the stamps with that eye's tracker (4.2.2). Both
    images were taken at once, so the carry itself is the error: camera 1's angle comes out 8 ms of
    the ball's motion ahead of camera 2's, once its tracker has the ball's rate."""
    rate = 0.5
    lat = lambda cam, n: 0.031 if cam == 1 else 0.039  # noqa: E731
    params = replace(THESIS_EYES, stamps="arrival")
    samples, _ = _run(params, _packets(rate, lat, range(20)), 0.6)
    assert len(samples) == 20 and all(s.carried for s in samples)
    for k, s in enumerate(samples):
        t_exposure = s.t + params.nominal_delay_s - 0.039  # camera 2's packet came last
        assert s.q[3] == pytest.approx(rate * t_exposure, abs=1e-9)  # camera 2: as measured
        if k >= 10:  # the tracker has the ball's rate by now
            assert s.q[1] - rate * t_exposure == pytest.approx(rate * 0.008, rel=0.15)


def test_arrival_stamps_wait_for_an_overrun_board_and_use_the_other_cameras_newest_field():
    """A board that overran (5.3.2) sends no packet for a field: the next point waits until both
    cameras have new information (4.2.2), and then pairs the late camera with the other camera's
    newest field. Latencies 40 ms (camera 1) and 30 ms (camera 2): camera 2's packet of a field comes
    first, so each sample is made at camera 1's stamp, camera 2 carried 10 ms. Camera 2 skips fields 4
    and 5; at its field 6 camera 1 has fields 4 and 5 unused: the newest, 5, is 6.7 ms from camera 2's
    stamp and is carried; field 4, 23 ms away, would be past max_carry_s (15 ms here). From then on
    camera 1's field n - 1 waits for camera 2's field n: the stamps pair fields that were 16.7 ms
    apart as if they were 6.7 ms apart, one of the errors of stamping on arrival."""
    lat = lambda cam, n: 0.040 if cam == 1 else 0.030  # noqa: E731
    params = replace(THESIS_EYES, stamps="arrival", max_carry_s=0.015)
    samples, _ = _run(params, _packets(0.5, lat, range(10), skip={(2, 4), (2, 5)}), 0.4)
    late1, late2 = 0.040 - params.nominal_delay_s, 0.030 - params.nominal_delay_s
    expected = [field_time(n) + late1 for n in range(4)] + [field_time(n) + late2 for n in range(6, 10)]
    assert [s.t for s in samples] == pytest.approx(expected, abs=1e-9)


def test_arrival_stamps_drop_a_measurement_too_old_to_carry():
    """Both cameras lose the ball (blob-less packets) with camera 1's field 2 still unpaired; camera 2
    sees it again first, at field 8. Camera 1's field 2 is 90 ms older than that stamp, past
    max_carry_s, so it is dropped, and the next sample waits for camera 1's field 8 and is dated by it."""
    lat = lambda cam, n: 0.040 if cam == 1 else 0.030  # noqa: E731
    params = replace(THESIS_EYES, stamps="arrival")
    blind = {(c, n) for c in (1, 2) for n in range(3, 8)} | {(2, 2)}
    samples, _ = _run(params, _packets(0.5, lat, range(11), blind=blind), 0.45)
    after = [s for s in samples if s.t > field_time(3)]
    assert after, "no sample after the ball was seen again"
    first = after[0]
    assert first.t == pytest.approx(field_time(8) + 0.040 - params.nominal_delay_s, abs=1e-9)  # camera 1's stamp
    assert first.carried  # camera 2's field 8, 10 ms earlier by the stamps, carried to it
