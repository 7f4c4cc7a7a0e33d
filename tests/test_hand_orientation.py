"""Tests of planning.hand_orientation (the WAM's redundant swivel turning the palm)."""

import numpy as np
import pytest

from activecatch.config import DEFAULT
from activecatch.control import wam_dynamics as wd
from activecatch.kinematics import wam as wam_kin
from activecatch.planning import hand_orientation as ho

HOME = np.array([0.0, 0.4, 0.0, 1.6])


def test_forearm_axis_is_frame4_z():
    q = np.array([0.3, 0.7, -0.4, 1.2])
    z = ho.forearm_axis(q)
    _, R = wam_kin.endpoint_pose(q)
    assert np.allclose(z, R[:, 2])
    # at q = 0 the arm points straight up
    assert np.allclose(ho.forearm_axis(np.zeros(4)), [0, 0, 1], atol=1e-12)


@pytest.mark.parametrize("q3", [-1.5, -0.5, 0.0, 0.8, 2.0])
def test_solve_with_swivel_reaches_point_and_keeps_q3(q3):
    p = wam_kin.endpoint(HOME)
    sol = ho.solve_with_swivel(p, q3, HOME)
    assert sol.success
    assert sol.q[2] == pytest.approx(q3)
    assert np.linalg.norm(wam_kin.endpoint(sol.q) - p) < 1e-6


def test_swivel_turns_forearm_on_a_cone():
    # with the end point fixed, the swivel moves the forearm axis; the elbow angle stays
    p = wam_kin.endpoint(HOME)
    zs = [ho.forearm_axis(ho.solve_with_swivel(p, q3, HOME).q) for q3 in (-1.0, 0.0, 1.0)]
    assert np.degrees(np.arccos(np.clip(zs[0] @ zs[2], -1, 1))) > 30.0
    q4s = [ho.solve_with_swivel(p, q3, HOME).q[3] for q3 in (-1.0, 0.0, 1.0)]
    assert np.ptp(q4s) < 1e-6


def test_palm_posture_improves_on_seed_and_respects_limit():
    p = wam_kin.endpoint(HOME)
    v_rel = np.array([0.0, -1.0, -1.0])  # wants z4 toward +y, +z
    d = -v_rel / np.linalg.norm(v_rel)
    seed_cos = float(ho.forearm_axis(HOME) @ d)
    pp = ho.palm_posture(p, v_rel, HOME, swivel_cost=0.0)
    assert pp.valid and pp.cosine > seed_cos + 0.3
    assert pp.cosine == pytest.approx(float(ho.forearm_axis(pp.q) @ d))
    assert np.linalg.norm(wam_kin.endpoint(pp.q) - p) < 1e-6
    lo, hi = np.array(DEFAULT.wam.lower), np.array(DEFAULT.wam.upper)
    assert np.all(pp.q >= lo) and np.all(pp.q <= hi)
    # the cosine found is no worse than any grid posture (brute force)
    for q3 in np.linspace(lo[2], hi[2], 15):
        s = ho.solve_with_swivel(p, q3, HOME)
        if s.success:
            assert float(ho.forearm_axis(s.q) @ d) <= pp.cosine + 1e-6
    lim = ho.palm_posture(p, v_rel, HOME, swivel_cost=0.0, max_swivel_change=0.3)
    assert abs(lim.q[2] - HOME[2]) <= 0.3 + 1e-9
    assert lim.cosine <= pp.cosine + 1e-9


def test_palm_posture_zero_velocity_is_invalid():
    pp = ho.palm_posture(wam_kin.endpoint(HOME), np.zeros(3), HOME)
    assert not pp.valid
    with pytest.raises(ValueError):
        ho.palm_posture(wam_kin.endpoint(HOME), [1.0, np.nan, 0.0], HOME)


def test_swivel_path_end_conditions_and_derivatives():
    sp = ho.SwivelPath.build(1.0, 0.2, 0.5, 1.4, -0.6)
    q, qd, _ = sp.sample(1.0)
    assert q == pytest.approx(0.2) and qd == pytest.approx(0.5)
    q, qd, _ = sp.sample(1.4 - 1e-12)
    assert q == pytest.approx(-0.6) and qd == pytest.approx(0.0, abs=1e-9)
    assert sp.sample(2.0) == (pytest.approx(-0.6), 0.0, 0.0)
    h, t = 1e-6, 1.17
    assert (sp.sample(t + h)[0] - sp.sample(t - h)[0]) / (2 * h) == pytest.approx(sp.sample(t)[1], rel=1e-6)
    assert (sp.sample(t + h)[1] - sp.sample(t - h)[1]) / (2 * h) == pytest.approx(sp.sample(t)[2], rel=1e-6)
    with pytest.raises(ValueError):
        ho.SwivelPath.build(1.0, 0.0, 0.0, 1.0, 0.0)


def test_joint_desired_with_swivel_is_consistent():
    q0 = np.array([0.2, 0.6, -0.3, 1.5])
    qd_true = np.array([0.4, -0.3, 0.7, 0.5])
    qdd_true = np.array([-1.0, 2.0, 0.5, -1.5])
    p, J, S = wd.endpoint_jacobian_from_frames(wd.frames(q0))
    Jd = wd.endpoint_jacobian_rate(S, p, J, qd_true)
    v, a = J @ qd_true, J @ qdd_true + Jd @ qd_true
    out = ho.joint_desired_with_swivel(p, v, a, (q0[2], qd_true[2], qdd_true[2]), q0 + 0.02)
    assert out.success
    assert np.allclose(out.q, q0, atol=1e-7)
    assert np.allclose(out.qd, qd_true, atol=1e-7)
    assert np.allclose(out.qdd, qdd_true, atol=1e-6)


def test_palm_posture_keeps_limit_margin():
    p = wam_kin.endpoint(HOME)
    v_rel = np.array([0.0, -1.0, -1.0])
    free = ho.palm_posture(p, v_rel, HOME, swivel_cost=0.0)
    lo, hi = np.array(DEFAULT.wam.lower), np.array(DEFAULT.wam.upper)
    m = 0.4
    kept = ho.palm_posture(p, v_rel, HOME, swivel_cost=0.0, limit_margin=m)
    assert kept.valid
    assert np.all(kept.q >= lo + m - 1e-9) and np.all(kept.q <= hi - m + 1e-9)
    assert kept.cosine <= free.cosine + 1e-9


def _bare_catcher(**policy_options):
    import dataclasses

    from activecatch.behaviours.catching import POLICIES, Catcher

    pol = dataclasses.replace(POLICIES["improved"], **policy_options)
    return Catcher(None, None, None, None, None, None, pol, HOME)


def test_catcher_follows_swivel_path_and_end_point():
    c = _bare_catcher(palm_swivel=True)
    p = wam_kin.endpoint(HOME) + np.array([0.02, -0.03, 0.01])
    c._p_d, c._v_d, c._a_d = p, np.zeros(3), np.zeros(3)
    c._swivel = ho.SwivelPath.build(0.0, 0.0, 0.0, 0.4, 0.5)
    for k in range(0, 81):
        t = k * 0.005
        q, qd, _ = c._joint_desired(t)
        c._q_d = q
        assert np.linalg.norm(wam_kin.endpoint(q) - p) < 1e-6
        assert q[2] == pytest.approx(c._swivel.sample(t)[0], abs=1e-9)
    assert q[2] == pytest.approx(0.5)
    # the end point is held while the elbow swivels: J q' = v = 0
    J = wam_kin.endpoint_jacobian(q)
    assert np.allclose(J @ qd, 0.0, atol=1e-9)


def test_catcher_without_swivel_uses_minimum_norm():
    from activecatch.control.wam_controllers import CartesianJointMapper

    c = _bare_catcher()
    ref = CartesianJointMapper(HOME)
    p = wam_kin.endpoint(HOME) + np.array([0.05, 0.02, -0.03])
    c._p_d, c._v_d, c._a_d = p, np.array([0.1, 0.0, 0.0]), np.zeros(3)
    q, qd, qdd = c._joint_desired(0.1)
    r = ref.update(0.1, p, np.array([0.1, 0.0, 0.0]), np.zeros(3))
    assert np.allclose(q, r.q) and np.allclose(qd, r.qd) and np.allclose(qdd, r.qdd)


@pytest.mark.parametrize("fallback", [False, True])
def test_catcher_swivel_beyond_joint_limit(fallback):
    # at this point a swivel past ~1.8 rad needs q2 beyond its 2.0 rad limit
    p = np.array([-0.35, 0.0, 0.0])
    c = _bare_catcher(palm_swivel=True, swivel_min_norm_fallback=fallback)
    start = ho.solve_with_swivel(p, 1.6, HOME)
    assert start.success and not ho.solve_with_swivel(p, 2.4, HOME).success
    c._q_d = start.q
    c._p_d, c._v_d, c._a_d = p, np.zeros(3), np.zeros(3)
    c._swivel = ho.SwivelPath.build(0.0, 1.6, 0.0, 0.3, 2.6)
    lo, hi = np.array(DEFAULT.wam.lower), np.array(DEFAULT.wam.upper)
    for k in range(0, 61):
        q, qd, _ = c._joint_desired(k * 0.005)
        c._q_d = q
        assert np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
        assert np.all(np.isfinite(qd))
    assert np.linalg.norm(wam_kin.endpoint(q) - p) < 1e-5  # held (no motion) or minimum norm: still there
    assert q[2] < 2.0
