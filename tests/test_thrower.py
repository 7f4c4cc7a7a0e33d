"""The seeded thrower: determinism, the documented envelope, and the swing."""

import math

import numpy as np
import pytest

from activecatch.config import DEFAULT
from activecatch.experiments.toss import simulate_toss, summarise
from activecatch.sim.thrower import ThrowerParams, drag_constant, fly_with_drag, sample_toss

P = ThrowerParams()


def test_same_seed_same_toss_bit_for_bit():
    a, b = simulate_toss(5), simulate_toss(5)
    np.testing.assert_array_equal(a.p_ball_world, b.p_ball_world)
    np.testing.assert_array_equal(a.v_ball_world, b.v_ball_world)
    assert summarise(a) == summarise(b)
    c = simulate_toss(6)
    assert not np.array_equal(a.p_ball_world[-1], c.p_ball_world[-1])


def test_seeds_spread_over_the_documented_envelope():
    tosses = [sample_toss(s) for s in range(300)]
    r = np.array([math.hypot(*t.p_release[:2]) for t in tosses])
    z = np.array([t.p_release[2] for t in tosses])
    az = np.degrees([math.atan2(t.p_release[1], t.p_release[0]) for t in tosses])
    T = np.array([t.t_aim for t in tosses])
    assert r.min() >= 1.5 and r.max() <= 2.5 and r.max() - r.min() > 0.9
    assert z.min() >= 0.85 and z.max() <= 1.15 and abs(z.mean() - 1.0) < 0.02
    assert az.min() >= -35 and az.max() <= 35 and az.max() - az.min() > 60
    assert T.min() >= 0.40 and T.max() <= 0.70 and 0.45 < np.median(T) < 0.60
    # the thrower lets go at a consistent arm angle ahead of the swing's low point (4.2.1)
    angles = np.degrees([t.phi_release for t in tosses])
    assert angles.min() > 27 and angles.max() < 39
    speeds = np.array([np.linalg.norm(t.v_release) for t in tosses])
    assert 2.0 < speeds.min() and speeds.max() < 7.0
    rho = np.array([math.hypot(*t.p_aim[:2]) for t in tosses])
    assert rho.min() >= 0.35 and rho.max() <= 0.75


def test_aim_reaches_the_catchable_region_with_drag():
    """Without execution noise the drag-aware aim meets its point; with it, close by."""
    k = drag_constant(DEFAULT.ball)
    for seed in range(20):
        t = sample_toss(seed)
        p_end, _ = fly_with_drag(t.p_release, t.v_release, t.t_aim, k)
        # spread of 2 % speed and 1 deg direction over ~2 m: within ~10 cm
        assert np.linalg.norm(p_end - t.p_aim) < 0.12


def test_twin_flight_matches_the_drag_model():
    """The MuJoCo ball (fluid model, spin) follows the quadratic-drag flight closely."""
    rec = simulate_toss(3)
    toss = rec.toss
    k = drag_constant(DEFAULT.ball)
    i = np.searchsorted(rec.t, toss.t_release + 0.3)
    p_model, _ = fly_with_drag(toss.p_release, toss.v_release, rec.t[i] - toss.t_release, k)
    # spin's Magnus lift is the only difference: millimetres to a centimetre in 0.3 s
    assert np.linalg.norm(rec.p_ball_world[i] - p_model) < 0.02
    p_nodrag = toss.p_release + toss.v_release * 0.3 + 0.5 * np.array([0, 0, -9.81]) * 0.3**2
    assert np.linalg.norm(rec.p_ball_world[i] - p_nodrag) > np.linalg.norm(rec.p_ball_world[i] - p_model)


def test_swing_has_back_swing_release_and_follow_through():
    toss = sample_toss(12)
    ts = np.arange(0.0, toss.t_release + 0.3, 0.002)
    p = np.array([toss.hand(t)[0] for t in ts])
    r = np.hypot(p[:, 0], p[:, 1])
    i_rel = np.searchsorted(ts, toss.t_release)
    # the back-swing takes the ball farther from the WAM than it starts, and the low
    # point of the swing lies 0.09-0.13 m below the release (a release 30-36 deg ahead of it)
    assert r[:i_rel].max() > r[0] + 0.1
    assert 0.08 < toss.p_release[2] - p[:i_rel, 2].min() < 0.14
    # the hand's state at release is the ball's release state
    p_r, v_r = toss.hand(toss.t_release)
    np.testing.assert_allclose(p_r, toss.p_release, atol=1e-9)
    np.testing.assert_allclose(v_r, toss.v_release, atol=1e-9)
    # follow-through: the hand keeps moving forward after release, then stops
    assert toss.arm_angle(toss.t_release + 0.5 * toss.t_follow)[0] > toss.phi_release
    assert toss.arm_angle(toss.t_release + 2 * toss.t_follow)[1] == 0.0


def test_summary_fields_and_release_time_on_the_grid():
    rec = simulate_toss(2)
    s = summarise(rec)
    for key in ("release_point_wam", "release_velocity_wam", "flight_time_to_closest_approach"):
        assert key in s
    assert s["release_point_wam"][2] == pytest.approx(rec.toss.p_release[2] - DEFAULT.room.wam_base_height)
    # the thrower stands on the WAM frame's -x side (config.RoomLayout.wam_yaw)
    assert s["release_point_wam"][0] < -1.0
    assert 0.3 < s["flight_time_to_closest_approach"] < 1.2
    assert abs(rec.toss.t_release / DEFAULT.rates.physics_dt - round(rec.toss.t_release / DEFAULT.rates.physics_dt)) < 1e-6
    # after release the ball moves freely: its first logged state after release is the release state
    i = np.searchsorted(rec.t, rec.toss.t_release - 1e-12)
    np.testing.assert_allclose(rec.p_ball_world[i], rec.toss.p_release, atol=0.02)


def test_bad_seed_refused():
    with pytest.raises(ValueError):
        sample_toss(-1)
