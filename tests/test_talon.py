"""The Talon in the twin: its speeds, and grasps decided by contact physics."""

import math

import mujoco
import numpy as np
import pytest

from activecatch.control.hold import WAM_HOLD_GAINS, JointHold
from activecatch.control.talon_servo import TalonServo
from activecatch.sim.twin import TALON_OPEN, Twin

#: upper arm leaning away from the thrower, forearm vertical: the open hand points up
HAND_UP = np.array([0.0, -1.3, 0.0, 1.6])


def rig(talon_q=TALON_OPEN):
    twin = Twin()
    twin.reset(HAND_UP, talon_q)
    servo = TalonServo(twin.hand)
    arm = JointHold(twin.arm, HAND_UP, **WAM_HOLD_GAINS)
    twin.loop.add_block("servo", twin.config.rates.servo_hz, servo.update)
    twin.loop.add_block("arm", twin.config.rates.arm_control_hz, arm.update)
    centre = mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_SITE, "talon_grasp_centre")
    return twin, servo, arm, centre


def put_ball(twin, p, v=(0, 0, 0)):
    qa, va = twin.ix.ball_qpos, twin.ix.ball_qvel
    twin.data.qpos[qa : qa + 3] = p
    twin.data.qpos[qa + 3 : qa + 7] = (1, 0, 0, 0)
    twin.data.qvel[va : va + 6] = 0
    twin.data.qvel[va : va + 3] = v
    mujoco.mj_forward(twin.model, twin.data)


def test_fingers_close_in_about_a_third_of_a_second():
    twin, servo, _, _ = rig()
    twin.loop.run_until(0.1)
    servo.close(twin.time)
    t0, closed_at = twin.time, None
    while twin.time < t0 + 0.6:
        twin.loop.step()
        if closed_at is None and np.all(twin.hand.true_q()[1:] <= math.radians(2)):
            closed_at = twin.time - t0
    assert closed_at == pytest.approx(0.33, abs=0.04)  # 2.1.3


def test_forearm_turns_180_degrees_in_under_0_3_s():
    twin, servo, _, _ = rig()
    servo.set_forearm(math.pi / 2)
    twin.loop.run_until(0.5)
    servo.set_forearm(-math.pi / 2)
    t0 = twin.time
    while twin.hand.true_q()[0] > -math.pi / 2 + math.radians(1.5):
        twin.loop.step()
        assert twin.time - t0 < 0.3, "the forearm should turn 180 deg in under 0.3 s (2.1.3)"


def test_closed_hand_holds_the_ball_through_a_swing():
    twin, servo, arm, centre = rig()
    put_ball(twin, twin.data.site_xpos[centre].copy())
    twin.loop.run_until(0.25)
    servo.close(twin.time)
    twin.loop.run_until(0.75)
    t0, q0 = twin.time, HAND_UP.copy()
    dist = []
    while twin.time < t0 + 1.0:
        s = min(1.0, (twin.time - t0) / 0.6)
        arm.q_d = q0 + (10 * s**3 - 15 * s**4 + 6 * s**5) * np.array([1.0, 0.6, 0.8, -0.8])
        twin.loop.step()
        dist.append(np.linalg.norm(twin.ball_position() - twin.data.site_xpos[centre]))
    # the ball moved ~1 m with the hand and never left it
    assert max(dist) < 0.04
    assert twin.ball_position()[2] > 0.5


def _palm_offset(twin, centre):
    """The ball's offset from the grasp centre in the palm frame (m)."""
    palm = mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_BODY, "talon_palm")
    R = twin.data.xmat[palm].reshape(3, 3)
    return R.T @ (twin.ball_position() - twin.data.site_xpos[centre])


@pytest.mark.parametrize("dy", [0.015, -0.015])
def test_ball_held_off_centre_along_the_finger_width_does_not_creep_out(dy):
    """Held 15 mm off-centre across the 30 mm wide fingers, the ball is pinched at their edges,
    inside its friction cone (mu = 1): it stays put while the hand holds it still and swings.
    With MuJoCo's default pyramidal cones at impratio 1 it crept out in about 1.5 s."""
    twin, servo, arm, centre = rig()
    palm = mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_BODY, "talon_palm")
    y_palm = twin.data.xmat[palm].reshape(3, 3)[:, 1]
    put_ball(twin, twin.data.site_xpos[centre] + dy * y_palm)
    twin.loop.run_until(0.25)
    servo.close(twin.time)
    twin.loop.run_until(0.75)
    y0 = _palm_offset(twin, centre)[1]
    assert abs(y0) > 0.01  # the grip starts off-centre
    twin.loop.run_until(2.25)  # 1.5 s held still
    y1 = _palm_offset(twin, centre)[1]
    t0, q0 = twin.time, HAND_UP.copy()
    while twin.time < t0 + 1.0:  # then the swing of the test above
        s = min(1.0, (twin.time - t0) / 0.6)
        arm.q_d = q0 + (10 * s**3 - 15 * s**4 + 6 * s**5) * np.array([1.0, 0.6, 0.8, -0.8])
        twin.loop.step()
    off = _palm_offset(twin, centre)
    assert abs(y1 - y0) < 0.003
    assert np.linalg.norm(off) < 0.04 and abs(off[1] - y0) < 0.006


def test_ball_arriving_at_closed_fingers_bounces_off():
    """A late close: the fingers are shut when the ball arrives, so it is not caught."""
    twin, servo, _, centre = rig()
    servo.close(0.0)
    twin.loop.run_until(0.5)
    c = twin.data.site_xpos[centre].copy()
    put_ball(twin, c + np.array([0.25, 0.0, 0.0]), v=(-3.0, 0.0, 0.0))
    twin.loop.run_until(twin.time + 0.6)
    assert np.linalg.norm(twin.ball_position() - twin.data.site_xpos[centre]) > 0.15


def test_open_hand_without_closing_does_not_hold():
    twin, _, arm, centre = rig()
    c = twin.data.site_xpos[centre].copy()
    put_ball(twin, c + np.array([0.0, 0.3, 0.0]), v=(0.0, -3.0, 0.0))  # passes across the open hand
    twin.loop.run_until(0.6)
    assert np.linalg.norm(twin.ball_position() - twin.data.site_xpos[centre]) > 0.15


class _RecordingHand:
    def __init__(self):
        self.calls = []

    def read(self):
        from activecatch.hw.interfaces import JointState

        return JointState(0.0, np.array(TALON_OPEN), np.zeros(3))

    def command_servo(self, q_d, qd_d, kp, kd, tau_ff=None):
        self.calls.append((np.array(q_d), np.array(qd_d)))


def _slew_with_arrays(servo, set_point, dt):
    """The device-servo update's slew in numpy, as it was written before the plain-float version."""
    lim = servo.limits
    speeds = np.array([lim.forearm_speed, lim.finger_speed, lim.finger_speed])
    set_point = set_point + np.minimum(np.maximum(servo._target - set_point, -speeds * dt), speeds * dt)
    period = dt if dt > 0 else 1.0 / 400.0
    rate = np.minimum(np.maximum((servo._target - set_point) / period, -speeds), speeds)
    return set_point, set_point + 0.5 * period * rate, rate


def test_device_servo_slew_in_floats_is_the_array_arithmetic_bit_for_bit():
    hand = _RecordingHand()
    servo = TalonServo(hand, device_servo=True)
    rng = np.random.default_rng(4)
    ref, t = servo._set.copy(), 0.0
    for k in range(300):
        if k % 7 == 0:
            servo.set_forearm(rng.uniform(-2, 2))
            servo.close(t) if rng.random() < 0.5 else servo.open(rng.random())
        t_prev = t
        t += 0.0 if k == 0 else float(rng.choice([0.0025, rng.uniform(1e-4, 0.01)]))
        servo.update(t)
        ref, q_d, rate = _slew_with_arrays(servo, ref, 0.0 if k == 0 else t - t_prev)
        got_q, got_rate = hand.calls[-1]
        assert servo._set.tobytes() == ref.tobytes()
        assert got_q.tobytes() == q_d.tobytes() and got_rate.tobytes() == rate.tobytes()


def test_scalar_clip_is_np_clip_bit_for_bit():
    from activecatch.control.talon_servo import _clip

    rng = np.random.default_rng(9)
    xs = np.concatenate([rng.normal(0, 2, 2000), [0.0, -0.0, 1.0, -1.0, 1.5, -1.5]])
    for lo, hi in ((-1.0, 1.0), (-0.0, 0.0), (0.0, 0.0), (-0.5, -0.5)):
        got = np.array([_clip(x, lo, hi) for x in xs.tolist()])
        assert got.tobytes() == np.clip(xs, lo, hi).tobytes()
