"""Tests of the twin's joint devices (sim/twin.py): the plain-float hot paths
against the numpy arithmetic they replace, bit for bit."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from activecatch.checks import clip
from activecatch.sim.twin import SimulationUnstable, Twin, _rint


def _bits(a) -> bytes:
    return np.asarray(a, dtype=float).tobytes()


@pytest.fixture(scope="module")
def twin():
    return Twin()


def test_rint_is_np_rint_bit_for_bit():
    rng = np.random.default_rng(0)
    x = np.concatenate([
        rng.normal(0.0, 3.0, 5000),
        rng.integers(-20, 20, 2000) + 0.5,  # halves: to even
        rng.uniform(-0.5, 0.5, 2000),  # zero results keep their sign
        [0.0, -0.0, 0.5, -0.5, 1.5, -2.5, 2.0**52 + 1, -(2.0**60), 1e300, math.inf, -math.inf, math.nan],
    ])
    got = np.array([_rint(v) for v in x.tolist()])
    assert _bits(got) == _bits(np.rint(x))


def test_read_is_the_quantised_filtered_reading(twin):
    """read() against the array arithmetic: rint(q/res)*res, first-order filter on the differences."""
    dev = twin.gimbals[0]
    rng = np.random.default_rng(1)
    twin.reset()
    res = dev._sensor.resolution
    q_prev = np.rint(twin.data.qpos[dev._qpos] / res) * res
    qd = np.zeros(2)
    t_prev = twin.time
    for _ in range(200):
        twin.data.qpos[dev._qpos] = rng.normal(0.0, 0.3, 2) * rng.choice([1.0, 1e-6])
        twin.data.time += rng.uniform(1e-4, 5e-3)
        s = dev.read()
        dt = twin.time - t_prev
        q = np.rint(twin.data.qpos[dev._qpos] / res) * res
        qd += (1.0 - math.exp(-dev._wc * dt)) * ((q - q_prev) / dt - qd)
        q_prev, t_prev = q, twin.time
        assert s.t == t_prev and _bits(s.q) == _bits(q) and _bits(s.qd) == _bits(qd)
        s2 = dev.read()  # same time: the same reading, fresh arrays
        assert _bits(s2.q) == _bits(s.q) and s2.q is not s.q
    twin.reset()


def test_command_servo_writes_clipped_torques_and_set_points(twin):
    dev = twin.hand
    rng = np.random.default_rng(2)
    for _ in range(100):
        q_d, qd_d = rng.normal(0, 1, 3), rng.normal(0, 1, 3)
        ff = rng.normal(0, 2, 3) * dev.torque_limit
        kp, kd = rng.uniform(1, 5, 3), float(rng.uniform(0.1, 1))
        dev.command_servo(q_d, qd_d, kp, kd, ff)
        c, m = twin.data.ctrl, twin.model
        assert _bits(c[dev._servo_p]) == _bits(q_d) and _bits(c[dev._servo_d]) == _bits(qd_d)
        assert _bits(c[dev._ctrl]) == _bits(clip(ff, -dev.torque_limit, dev.torque_limit))
        assert _bits(m.actuator_gainprm[dev._servo_p, 0]) == _bits(kp)
        assert _bits(m.actuator_biasprm[dev._servo_d, 2]) == _bits(np.full(3, -kd))
    dev.command_servo(q_d, qd_d, kp, kd)
    assert not twin.data.ctrl[dev._ctrl].any()


@pytest.mark.parametrize("bad", ["q_d", "qd_d", "ff"])
def test_command_servo_rejects_non_finite_and_misshapen_input(twin, bad):
    dev = twin.hand
    args = {"q_d": np.zeros(3), "qd_d": np.zeros(3), "ff": np.zeros(3)}
    args[bad] = np.array([0.0, math.nan, 0.0])
    with pytest.raises(ValueError, match="non-finite"):
        dev.command_servo(args["q_d"], args["qd_d"], 1.0, 0.1, args["ff"])
    args[bad] = np.zeros(2)
    with pytest.raises(ValueError, match="expected 3"):
        dev.command_servo(args["q_d"], args["qd_d"], 1.0, 0.1, args["ff"])


def test_servo_lists_rejects_the_wrong_number_of_joints(twin):
    dev = twin.gimbals[0]
    gains = ((1.0, 1.0), (0.1, 0.1))
    for args in (([0.0], [0.0, 0.0], None), ([0.0, 0.0], [0.0, 0.0, 0.0], None), ([0.0, 0.0], [0.0, 0.0], [1.0])):
        with pytest.raises(ValueError, match="expected 2"):
            dev.servo_lists(args[0], args[1], gains, args[2])


def test_poses_now_are_the_present_state_s_while_data_s_lag_a_step():
    """After a step MuJoCo's site poses are those of the state before it; ``poses_now`` gives the
    present ones (the catch's ground truth of the hand, experiments/catch.py, reads them)."""
    import mujoco

    twin = Twin()
    m, d = twin.model, twin.data
    site = twin.ix.wam_endpoint_site
    d.qvel[twin.ix.wam_qvel] = [1.5, -1.0, 2.0, 1.0]  # the arm swinging, no torques
    for _ in range(3):
        twin.step_physics()
    fresh = mujoco.MjData(m)
    fresh.qpos[:], fresh.mocap_pos[:], fresh.mocap_quat[:] = d.qpos, d.mocap_pos, d.mocap_quat
    mujoco.mj_kinematics(m, fresh)
    now = twin.poses_now()
    assert np.array_equal(now.site_xpos[site], fresh.site_xpos[site])
    assert np.array_equal(now.xmat, fresh.xmat)
    assert np.array_equal(twin.endpoint_world(), fresh.site_xpos[site])
    # data's own site is a step behind: the end point moved ~1 mm in that 0.5 ms
    assert np.linalg.norm(d.site_xpos[site] - now.site_xpos[site]) > 2e-4
    # poses_now leaves the simulation's own data alone
    before = d.site_xpos.copy()
    twin.poses_now()
    assert np.array_equal(d.site_xpos, before)


def test_a_diverging_state_stops_the_twin_instead_of_restarting_it(twin):
    """MuJoCo resets a state whose acceleration is non-finite or huge and steps on from time 0; the
    twin raises instead, so that no run restarts its toss for ever (cables stiffer than the step)."""
    said = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(said.append)  # MuJoCo's own handler would also write MUJOCO_LOG.TXT here
    try:
        twin.reset()
        twin.advance(4)  # a sound state steps on
        twin.data.qfrc_applied[twin.ix.wam_qvel[0]] = 1e300
        with pytest.raises(SimulationUnstable, match="went unstable"):
            twin.advance(2)
    finally:
        mujoco.set_mju_user_warning(previous)
        twin.data.qfrc_applied[:] = 0.0
        twin.reset()
    assert len(said) == 1 and "unstable" in said[0]
