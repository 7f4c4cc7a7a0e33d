"""The multi-rate runtime and the twin's sensors."""

import numpy as np
import pytest

from activecatch.config import DEFAULT
from activecatch.sim.runtime import DelayLine, MultiRateLoop, PeriodicSchedule
from activecatch.sim.twin import WAM_HOME, Twin


def test_blocks_fire_at_their_rates():
    loop = MultiRateLoop(lambda: None)
    fired = {"servo": [], "eyes": [], "arm": [], "cameras": []}
    rates = DEFAULT.rates
    for name, hz in [("servo", rates.servo_hz), ("eyes", rates.eye_control_hz),
                     ("arm", rates.arm_control_hz), ("cameras", rates.camera_hz)]:
        loop.add_block(name, hz, lambda t, name=name: fired[name].append(t))
    loop.run_until(1.0)
    assert [len(fired[k]) for k in ("servo", "eyes", "arm", "cameras")] == [2000, 400, 200, 60]
    np.testing.assert_allclose(np.diff(fired["eyes"]), 1 / 400, atol=1e-12)
    np.testing.assert_allclose(np.diff(fired["arm"]), 1 / 200, atol=1e-12)
    # 60 Hz on a 2 kHz grid: each frame within one physics step after its nominal time
    lateness = np.array(fired["cameras"]) - np.arange(60) / 60
    assert np.all(lateness >= -1e-12) and np.all(lateness < rates.physics_dt)


def test_schedule_refuses_periods_below_the_step():
    with pytest.raises(ValueError):
        PeriodicSchedule(period=1e-4, dt=5e-4)
    loop = MultiRateLoop(lambda: None)
    with pytest.raises(ValueError):
        loop.add_block("too fast", 4000.0, lambda t: None)


def test_delay_line_releases_in_time_order():
    line = DelayLine()
    line.push(0.05, "b")
    line.push(0.03, "a")
    line.push(0.05, "c")
    assert line.pop_ready(0.02) == []
    assert line.pop_ready(0.04) == ["a"]
    assert line.pop_ready(0.05) == ["b", "c"]
    assert len(line) == 0


def test_wam_resolvers_quantise_positions():
    twin = Twin()
    res = np.array(DEFAULT.wam.joint_resolution)
    q = WAM_HOME + np.array([1e-4, -3e-4, 7e-5, 2e-4])
    twin.arm.set_q(q)
    reading = twin.arm.read()
    counts = reading.q / res
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    assert np.all(np.abs(reading.q - q) <= res / 2 + 1e-15)
    assert not np.allclose(reading.q, q)  # the quantum is visible at this resolution
    # 12 bits on the motor through a 1:30 reduction
    assert res[0] == pytest.approx(2 * np.pi / 4096 / 30)


def test_velocity_estimate_follows_motion():
    twin = Twin()
    twin.reset()
    # a free-swinging gimbal pan (no torque): the estimate tracks the true velocity
    va = twin.ix.feg_qvel[0][1]
    twin.data.qvel[va] = 2.0
    for _ in range(200):  # read at the 2 kHz servo rate, as the low-level servo does
        twin.step_physics()
        twin.gimbals[0].read()
    true_qd = twin.data.qvel[va]
    assert twin.gimbals[0].read().qd[1] == pytest.approx(true_qd, rel=0.05)
    assert twin.gimbals[0].read().t == pytest.approx(twin.time)


def test_servo_mode_holds_a_set_point_and_torque_mode_releases_it():
    twin = Twin()
    twin.reset()
    g = twin.gimbals[0]
    target = np.array([-0.3, 0.2])
    g.command_servo(target, np.zeros(2), kp=[4.0, 4.0], kd=[0.08, 0.08])
    twin.loop.run_until(0.5)
    assert np.all(np.abs(g.true_q() - target) < 0.03)  # PD sags by m g d cos(q) / kp ~ 0.02 rad
    g.command(np.zeros(2))  # servo off: the camera sags under its own weight
    twin.loop.run_until(1.5)
    assert abs(g.true_q()[0] - target[0]) > 0.1
    with pytest.raises(ValueError):
        twin.arm.command_servo(np.zeros(4), np.zeros(4), 1.0, 0.1)


def test_commands_saturate_and_reject_bad_input():
    twin = Twin()
    twin.arm.command(np.array([1e3, -1e3, 0.0, 0.0]))
    np.testing.assert_allclose(twin.data.ctrl[twin.ix.wam_ctrl][:2], [45.0, -90.0])  # J2: two motors
    with pytest.raises(ValueError):
        twin.arm.command(np.zeros(3))
    with pytest.raises(ValueError):
        twin.gimbals[0].command(np.array([np.nan, 0.0]))
