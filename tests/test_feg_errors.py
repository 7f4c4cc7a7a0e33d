"""Tests of the eyes' error model in the twin (sim/feg_errors.py) and the visual servo (behaviours/servo.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from activecatch.behaviours.servo import EyeServo
from activecatch.config import DEFAULT
from activecatch.geometry import gimbal
from activecatch.hw.interfaces import JointState
from activecatch.sim.feg_errors import (
    ErroneousGimbal,
    FegErrors,
    apply_feg_errors,
    pitch_misalignment,
)
from activecatch.sim.twin import Twin
from activecatch.vision.packet import Blob, BlobPacket

ENC = DEFAULT.feg.encoder_resolution


@pytest.fixture(scope="module")
def twin():
    return Twin()


def _errors():
    return FegErrors(
        zero_error=[0.002, -0.0015, 0.001, 0.003],
        gear_error=[0.002, -0.001, 0.0005, -0.002],
        mount_offsets=[[0.003, -0.002, 0.004], [-0.001, 0.005, -0.003]],
    )


def test_encoder_model_hand_computed_and_round_trip():
    e = _errors()
    q_true = np.array([-0.6, 0.25, -0.55, -0.1])
    q_rep = e.reported_from_true(q_true)
    assert q_rep[0] == pytest.approx((-0.6 - 0.002) / 1.002)
    assert q_rep[3] == pytest.approx((-0.1 - 0.003) / 0.998)
    np.testing.assert_allclose(e.true_from_reported(q_rep), q_true, atol=1e-15)
    np.testing.assert_array_equal(FegErrors.none().reported_from_true(q_true), q_true)


def test_sample_is_seeded_and_within_ranges():
    a = FegErrors.sample(np.random.default_rng(5))
    b = FegErrors.sample(np.random.default_rng(5))
    np.testing.assert_array_equal(a.zero_error, b.zero_error)
    np.testing.assert_array_equal(a.mount_offsets, b.mount_offsets)
    many = [FegErrors.sample(np.random.default_rng(s)) for s in range(20)]
    z = np.abs(np.array([m.zero_error for m in many]))
    assert z.min() >= 0.001 and z.max() <= 0.003
    assert np.abs(np.array([m.gear_error for m in many])).max() <= 0.002
    assert np.abs(np.array([m.mount_offsets for m in many])).max() <= 0.005
    signs = np.sign(np.array([m.zero_error for m in many]))
    assert (signs > 0).any() and (signs < 0).any()


def test_bad_input_raises():
    with pytest.raises(ValueError):
        FegErrors(zero_error=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        FegErrors(gear_error=[-1.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        FegErrors.sample(np.random.default_rng(0), zero_range=(0.003, 0.001))
    with pytest.raises(ValueError):
        pitch_misalignment(3, 0.01)


def test_zero_errors_are_the_identity(twin):
    gims = apply_feg_errors(twin, FegErrors.none())
    q = np.array([-0.5, 0.2])
    gims[0].set_q(q)
    a, b = gims[0].read(), twin.gimbals[0].read()
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.qd, b.qd)
    for cam in twin.ix.feg_cameras:
        np.testing.assert_array_equal(twin.model.cam_pos[cam], 0.0)


def test_reported_angles_follow_the_model_in_the_twin(twin):
    e = _errors()
    gims = apply_feg_errors(twin, e)
    q_true = np.array([-0.62, 0.31, -0.58, -0.12])
    for k in range(2):
        gims[k].set_q(q_true[2 * k : 2 * k + 2])
    rep = np.concatenate([g.read().q for g in gims])
    # the encoder quantises the true angle first (one count, 9.6e-5 rad), then the model applies
    np.testing.assert_allclose(rep, e.reported_from_true(q_true), atol=ENC)
    assert np.abs(rep - q_true).max() > 0.001  # the errors are really there
    # set_reported_q places the joints so the encoders read what was asked
    gims[1].set_reported_q([-0.4, 0.05])
    np.testing.assert_allclose(gims[1].read().q, [-0.4, 0.05], atol=ENC)
    np.testing.assert_allclose(gims[1].true_q(), e.true_from_reported([0, 0, -0.4, 0.05])[2:], atol=1e-12)


def test_command_is_scaled_by_the_gear_error(twin):
    e = _errors()
    gims = apply_feg_errors(twin, e)
    gims[0].command(np.array([0.1, -0.2]))
    ctrl = twin.data.ctrl[twin.ix.feg_ctrl[0]]
    np.testing.assert_allclose(ctrl, [0.1 / 1.002, -0.2 / 0.999], rtol=1e-12)


def test_cameras_move_off_the_centre_of_rotation_as_gimbal_model(twin):
    e = _errors()
    gims = apply_feg_errors(twin, e)
    q = np.array([-0.45, 0.2, -0.5, -0.15])
    for k in range(2):
        gims[k].set_q(q[2 * k : 2 * k + 2])
    room = twin.config.room
    for k, cam in enumerate(twin.ix.feg_cameras):
        p_feg = room.world_to_feg(twin.data.cam_xpos[cam])
        p_model, R_model = gimbal.camera_pose(q[2 * k], q[2 * k + 1], k + 1, mount_offset=e.mount_offsets[k])
        np.testing.assert_allclose(p_feg, p_model, atol=1e-12)
        # MuJoCo's camera axes (x right, y up, -z forward) against the gimbal's cam frame
        R = room.R_world_feg.T @ twin.data.cam_xmat[cam].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        np.testing.assert_allclose(R, R_model, atol=1e-12)
        assert np.linalg.norm(p_feg - gimbal.rotation_center(k + 1)) == pytest.approx(
            np.linalg.norm(e.mount_offsets[k]))


def test_misalignment_pitches_one_eye(twin):
    e = FegErrors(misalignment=pitch_misalignment(1, math.radians(1.0)))
    gims = apply_feg_errors(twin, e)
    for g in gims:
        g.set_q([0.0, 0.0])
    room = twin.config.room
    axes = [room.R_world_feg.T @ -twin.data.cam_xmat[c].reshape(3, 3)[:, 2] for c in twin.ix.feg_cameras]
    assert math.degrees(math.atan2(axes[0][2], axes[0][1])) == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(axes[1], [0.0, 1.0, 0.0], atol=1e-12)
    apply_feg_errors(twin, FegErrors.none())  # leave the shared twin level


class _FakeDevice:
    """A gimbal without physics: records commands."""

    joint_names = ("tilt", "pan")
    torque_limit = np.array([0.5, 0.5])

    def __init__(self):
        self.q = np.zeros(2)
        self.servo_args = None

    def read(self):
        return JointState(0.0, self.q.copy(), np.zeros(2))

    def command(self, tau):
        self.tau = np.asarray(tau)

    def command_servo(self, q_d, qd_d, kp, kd, tau_ff=None):
        self.servo_args = (q_d, qd_d, kp, kd, tau_ff)


def test_low_level_servo_is_mapped_to_true_joint_units():
    dev = _FakeDevice()
    g = ErroneousGimbal(dev, [0.01, -0.02], [0.01, -0.02])
    g.command_servo([0.5, -0.3], [1.0, 2.0], 2.0, 0.05, [0.1, 0.2])
    q_d, qd_d, kp, kd, ff = dev.servo_args
    np.testing.assert_allclose(q_d, [0.01 + 1.01 * 0.5, -0.02 + 0.98 * -0.3])
    np.testing.assert_allclose(qd_d, [1.01, 1.96])
    np.testing.assert_allclose(kp, [2.0 / 1.01**2, 2.0 / 0.98**2])
    np.testing.assert_allclose(kd, [0.05 / 1.01**2, 0.05 / 0.98**2])
    np.testing.assert_allclose(ff, [0.1 / 1.01, 0.2 / 0.98])
    # the same PD law, seen in reported units: torque at the joint x (1 + g) = reported-unit torque
    q_true = np.array([0.3, -0.1])
    tau_joint = ff - kp * (q_true - q_d)
    q_rep = g.reported_from_true(q_true)
    np.testing.assert_allclose(tau_joint * 1.0 * np.array([1.01, 0.98]),
                               np.array([0.1, 0.2]) - 2.0 * (q_rep - np.array([0.5, -0.3])), atol=1e-12)


# ------------------------------------------------------------------ servo (behaviours/servo.py)


def _packet(cam, t_capture, col, row, latency=0.035):
    return BlobPacket(cam, "orange", 0, t_capture, t_capture + latency, (Blob(row, col, 100, math.pi / 2, 1.25),))


def test_servo_sets_eq_3_32_from_angles_at_capture_time():
    cm = DEFAULT.camera
    dev = _FakeDevice()
    sv = EyeServo({1: dev}, {1: [0.0, 0.0]}, t_start=0.0, tol_px=1.0, n_centred=2, method="small_angle")
    dev.q = np.array([-0.30, 0.10])
    sv.servo_update(0.010)  # the angles when the image is taken
    dev.q = np.array([-0.25, 0.12])  # the eye has moved on by the time the packet arrives
    sv.servo_update(0.045)
    sv.vision_update([_packet(1, 0.010, cm.cx + 10.0, cm.cy - 4.0)], 0.045)
    # eq. 3.32, pixel_arc = 1/f: columns right need a negative pan, rows up a positive tilt
    np.testing.assert_allclose(sv.desired_q(1), [-0.30 + 4.0 / cm.fy, 0.10 - 10.0 / cm.fx], atol=1e-15)
    assert sv.status(0.045) == "running"


def test_servo_reports_centred_after_n_packets_and_times_out_otherwise():
    cm = DEFAULT.camera
    dev = _FakeDevice()
    sv = EyeServo({1: dev}, {1: [0.0, 0.0]}, t_start=0.0, tol_px=1.0, n_centred=3, timeout=1.0)
    for k in range(3):
        t = 0.02 * k
        sv.servo_update(t)
        sv.vision_update([_packet(1, t, cm.cx + 0.4, cm.cy - 0.3)], t)
    assert sv.status(0.1) == "centred"
    assert sv.measured_q(1) is not None
    sv2 = EyeServo({1: dev}, {1: [0.0, 0.0]}, t_start=0.0, tol_px=1.0, n_centred=3, timeout=1.0)
    sv2.servo_update(0.0)
    sv2.vision_update([_packet(1, 0.0, cm.cx + 5.0, cm.cy)], 0.0)
    assert sv2.status(0.5) == "running" and sv2.status(1.0) == "timeout"
    assert sv2.measured_q(1) is None


def test_servo_centres_a_blob_in_the_twin():
    """Closed loop in the twin: a still ball, eyes started ~1 deg off, packets from the
    MuJoCo cameras' poses (a minimal geometric stand-in for the vision link)."""
    import mujoco

    from activecatch.behaviours.servo import ServoSession, gravity_models
    from activecatch.geometry.stereo import aim
    from activecatch.sim.runtime import DelayLine

    tw = Twin()
    cm = tw.config.camera
    p_ball = np.array([1.3, 0.2, tw.config.ball.radius])
    qa = tw.ix.ball_qpos

    def pin(t):
        tw.data.qpos[qa : qa + 3] = p_ball
        tw.data.qvel[tw.ix.ball_qvel : tw.ix.ball_qvel + 6] = 0.0

    pin(0.0)
    mujoco.mj_forward(tw.model, tw.data)
    line = DelayLine()
    frame = [0]

    def capture(t):
        for k, cam in enumerate(tw.ix.feg_cameras):
            v = tw.data.cam_xmat[cam].reshape(3, 3).T @ (p_ball - tw.data.cam_xpos[cam])
            col, row = cm.cx + cm.fx * v[0] / -v[2], cm.cy - cm.fy * v[1] / -v[2]
            line.push(t + 0.035, BlobPacket(k + 1, "orange", frame[0], t, t + 0.035,
                                            (Blob(row, col, 100, math.pi / 2, 1.25),)))
        frame[0] += 1

    class Link:
        def receive(self, t):
            return line.pop_ready(t)

    tw.loop.add_block("pin", 2000.0, pin)
    tw.loop.add_block("capture", 60.0, capture)
    gims = apply_feg_errors(tw, _errors())
    session = ServoSession(tw.loop, Link(), {1: gims[0], 2: gims[1]}, gravity=gravity_models(tw))
    q0 = aim(tw.world_to_feg(p_ball)).q + np.radians([1.0, -0.8, -0.6, 1.0])
    for k in range(2):
        gims[k].set_reported_q(q0[2 * k : 2 * k + 2])
    res = session.centre({1: q0[:2], 2: q0[2:]}, timeout=2.0)
    assert res.centred
    assert max(res.pixel_error.values()) <= 1.0
    # the measured angles are what the erroneous encoders read when the optical axes pass through the ball
    from activecatch.geometry.stereo import aim_general

    e = _errors()
    q_axes = aim_general(tw.world_to_feg(p_ball), mount_offsets=e.mount_offsets_pair()).q
    np.testing.assert_allclose(res.q_feg(), e.reported_from_true(q_axes), atol=3e-4)


class _ArraysOnly:
    """A twin gimbal seen through its array interface only (no plain-float fast path)."""

    def __init__(self, dev):
        self._dev = dev
        self.joint_names, self.torque_limit = dev.joint_names, dev.torque_limit

    def read(self):
        return self._dev.read()

    def command_servo(self, *args):
        self._dev.command_servo(*args)


def test_float_fast_path_is_the_array_path_bit_for_bit(twin):
    """ErroneousGimbal over the twin (plain floats) against the same device through arrays only."""
    e = _errors()
    fast = apply_feg_errors(twin, e)[0]
    slow = ErroneousGimbal(_ArraysOnly(twin.gimbals[0]), e.zero_error[:2], e.gear_error[:2])
    assert fast._fast and not slow._fast
    rng = np.random.default_rng(3)
    dev, c = twin.gimbals[0], twin.data.ctrl
    for _ in range(100):
        twin.data.qpos[dev._qpos] = rng.normal(0.0, 0.5, 2)
        twin.data.time += rng.uniform(1e-4, 3e-3)
        a, b = fast.read(), slow.read()
        assert a.t == b.t and a.q.tobytes() == b.q.tobytes() and a.qd.tobytes() == b.qd.tobytes()
        q_d, qd_d, ff = rng.normal(0, 0.5, 2), rng.normal(0, 2, 2), rng.normal(0, 0.1, 2)
        kp, kd = tuple(rng.uniform(1, 30, 2)), (0.3, 0.4)
        out = []
        for g in (fast, slow):
            g.command_servo(q_d, qd_d, kp, kd, ff if g is fast else ff.copy())
            out.append((c.copy(), twin.model.actuator_gainprm[:, 0].copy(), twin.model.actuator_biasprm[:, 1:3].copy()))
        for x, y in zip(*out):
            assert x.tobytes() == y.tobytes()
    with pytest.raises(ValueError, match="expected 2 torques"):
        fast.command_servo(q_d, qd_d, kp, kd, np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        fast.command_servo(q_d, qd_d, kp, kd, np.array([0.0, math.nan]))
    with pytest.raises(ValueError, match="non-finite"):
        fast.command_servo(np.array([math.inf, 0.0]), qd_d, kp, kd, ff)
    apply_feg_errors(twin, FegErrors.none())
    twin.reset()
