"""Tests of the WAM inverse kinematics (kinematics/wam_ik.py)."""

from __future__ import annotations

import numpy as np
import pytest

from activecatch.config import WamLimits
from activecatch.kinematics import wam_ik
from activecatch.kinematics.wam import endpoint, endpoint_jacobian
from activecatch.planning.catch_point import WorkspaceLimits

LIMITS = WamLimits()
LO, HI = np.array(LIMITS.lower), np.array(LIMITS.upper)


def workspace_points(n, seed):
    """Points of the safe catching workspace (4.4.1), all around the base."""
    rng = np.random.default_rng(seed)
    lim = WorkspaceLimits()
    pts = []
    while len(pts) < n:
        p = rng.uniform([-1.0, -1.0, lim.z_min], [1.0, 1.0, lim.z_max])
        if lim.contains(p)[0] and np.linalg.norm(p) <= 0.98:
            pts.append(p)
    return np.array(pts)


def test_fk_of_ik_over_the_catching_workspace():
    q_seed = np.zeros(4)
    for p in workspace_points(120, seed=1):
        res = wam_ik.position_ik(p, q_seed)
        assert res.success, (p, res)
        np.testing.assert_allclose(endpoint(res.q), p, atol=1e-6)
        assert np.all(res.q >= LO) and np.all(res.q <= HI)


def test_round_trip_from_random_postures_with_nearby_seed():
    rng = np.random.default_rng(2)
    for _ in range(60):
        q_true = rng.uniform(LO + 0.1, HI - 0.1)
        p = endpoint(q_true)
        res = wam_ik.position_ik(p, q_true + rng.normal(0.0, 0.1, 4))
        assert res.success and res.error < 1e-6
        np.testing.assert_allclose(endpoint(res.q), p, atol=1e-6)


def test_limits_respected_and_failure_reported():
    # Beyond the arm's reach (sum of the two link lengths with offsets).
    far = wam_ik.position_ik([1.05, 0.0, 0.0], np.zeros(4))
    assert not far.success and far.reason == "beyond reach"
    # A reachable point that the elbow limit forbids: with the elbow range cut to
    # [0, 0.2] the end point cannot come within ~0.99 m of the shoulder.
    tight = WamLimits(lower=(-2.6, -2.0, -2.8, 0.0), upper=(2.6, 2.0, 2.8, 0.2))
    res = wam_ik.position_ik([0.4, 0.2, 0.1], np.zeros(4), limits=tight, max_iter=60)
    assert not res.success and res.reason
    assert res.q[3] >= 0.0 and res.q[3] <= 0.2
    # A seed outside the limits is clipped first; the answer stays within them.
    res = wam_ik.position_ik([0.5, 0.3, 0.0], [5.0, -5.0, 5.0, 5.0])
    assert np.all(res.q >= LO) and np.all(res.q <= HI)
    with pytest.raises(ValueError):
        wam_ik.position_ik([0.5, 0.3], np.zeros(4))
    with pytest.raises(ValueError):
        wam_ik.position_ik([0.5, 0.3, np.nan], np.zeros(4))


def test_combined_fk_and_jacobian_match_wam_module():
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(LO, HI)
        p, J = wam_ik._fk_and_jacobian(q)
        np.testing.assert_allclose(p, endpoint(q), atol=1e-14)
        np.testing.assert_allclose(J, endpoint_jacobian(q), atol=1e-14)
    assert wam_ik.MAX_REACH == pytest.approx(np.hypot(0.5588, 0.04064) + np.hypot(0.02794, 0.46196))


def test_joint_velocity_against_finite_differences():
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(20):
        q = rng.uniform(LO + 0.2, HI - 0.2)
        v = rng.normal(0.0, 1.0, 3)
        qd = wam_ik.joint_velocity(q, v)
        fd = (endpoint(q + h * qd) - endpoint(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(fd, v, atol=1e-6)
        # Minimum norm: no component along the Jacobian's null space.
        J = endpoint_jacobian(q)
        n = np.linalg.svd(J)[2][-1]
        assert abs(n @ qd) < 1e-9 * max(1.0, np.linalg.norm(qd))


def test_jacobian_rate_and_joint_acceleration_against_finite_differences():
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(LO + 0.2, HI - 0.2)
        qd = rng.normal(0.0, 1.5, 4)
        h = 1e-6
        Jdot = (endpoint_jacobian(q + h * qd) - endpoint_jacobian(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(wam_ik.jacobian_dot_qd(q, qd), Jdot @ qd, atol=1e-7)
        a = rng.normal(0.0, 5.0, 3)
        qdd = wam_ik.joint_acceleration(q, qd, a)
        # p(t) = FK(q + qd t + qdd t^2 / 2): its second central difference is a.
        h = 1e-4
        q_of = lambda t: q + qd * t + 0.5 * qdd * t * t  # noqa: E731
        acc = (endpoint(q_of(h)) - 2 * endpoint(q_of(0.0)) + endpoint(q_of(-h))) / h**2
        np.testing.assert_allclose(acc, a, atol=2e-4)


def test_warm_started_ik_follows_a_cartesian_path_smoothly():
    # A 200 Hz line through the workspace: each solve starts from the last one;
    # joint steps stay small (no branch flips) and FK matches every sample.
    ts = np.arange(0.0, 0.5, 0.005)
    P = np.array([0.6, -0.3, 0.3]) + np.outer(ts, [-0.4, 1.2, -0.8])
    q = wam_ik.position_ik(P[0], np.zeros(4)).q
    for p in P[1:]:
        res = wam_ik.position_ik(p, q)
        assert res.success and res.iterations <= 6
        assert np.max(np.abs(res.q - q)) < 0.05
        q = res.q


def test_singular_posture_gives_bounded_rates():
    # Elbow "straight" (end point at full reach): the radial direction is lost.
    q4s = np.linspace(-0.9, 0.9, 1801)
    q4 = q4s[np.argmax([np.linalg.norm(endpoint(np.array([0.3, 0.8, 0.0, x]))) for x in q4s])]
    q = np.array([0.3, 0.8, 0.0, q4])
    p = endpoint(q)
    assert np.linalg.svd(endpoint_jacobian(q))[1][-1] < 1e-2
    qd = wam_ik.joint_velocity(q, p / np.linalg.norm(p))  # 1 m/s straight out
    # Damped pseudo-inverse: gain at most 1 / threshold = 100 rad per metre.
    assert np.all(np.isfinite(qd)) and np.linalg.norm(qd) <= 100.0
