"""Tests of the constant-acceleration Kalman tracker with latency handling (6.2.2)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activecatch.estimation.joint_tracker import GeneralizedTracker, JointTracker
from activecatch.estimation.kalman_tracker import (
    ConstantAccelerationKF,
    KalmanJointTracker,
    KalmanTrackerParams,
    jerk_noise_unit,
    transition,
)

from tracker_sim import T_D, simulate


def ca_target(t):
    """A constant-acceleration joint trajectory for both joints of one gimbal."""
    return np.array([0.2 + 1.0 * t - 1.5 * t * t, -0.1 + 0.5 * t + 2.0 * t * t])


def test_satisfies_protocol():
    assert isinstance(KalmanJointTracker(4), JointTracker)


def test_model_matrices():
    dt = 0.02
    F = transition(dt)
    x = np.array([0.1, 2.0, -3.0])
    np.testing.assert_allclose(F @ x, [0.1 + 2.0 * dt - 1.5 * dt * dt, 2.0 - 3.0 * dt, -3.0])
    # Q is the covariance of the state change from white jerk: check by integrating
    # the impulse response G(s) = (s^2/2, s, 1) over one step numerically.
    s = np.linspace(0.0, dt, 20001)
    G = np.stack([s * s / 2.0, s, np.ones_like(s)])
    Q_num = np.trapezoid(G[:, None, :] * G[None, :, :], s, axis=-1)
    np.testing.assert_allclose(jerk_noise_unit(dt), Q_num, rtol=1e-6)


def test_update_matches_textbook_form():
    n = 2
    x0 = np.array([[0.1, 0.0, 0.0], [-0.2, 1.0, 0.0]])
    P0 = np.stack([np.diag([1e-6, 4.0, 100.0])] * n)
    kf = ConstantAccelerationKF(x0, P0, R=1e-6, q=50.0)
    dt, z = 1 / 60.0, np.array([0.11, -0.18])
    kf.predict(dt)
    kf.update(z)
    F, H, R = transition(dt), np.array([[1.0, 0.0, 0.0]]), 1e-6
    for j in range(n):
        Pp = F @ P0[j] @ F.T + 50.0 * jerk_noise_unit(dt)
        xp = F @ x0[j]
        K = Pp @ H.T / (H @ Pp @ H.T + R)
        np.testing.assert_allclose(kf.x[j], xp + (K * (z[j] - xp[0])).ravel(), rtol=1e-12)
        np.testing.assert_allclose(kf.P[j], (np.eye(3) - K @ H) @ Pp, rtol=1e-9, atol=1e-18)
        np.testing.assert_allclose(kf.x_prior[j], xp, rtol=1e-12)
    # A missed measurement: the posterior is the prior.
    kf.predict(dt)
    kf.update(None)
    np.testing.assert_array_equal(kf.x_post, kf.x_prior)
    np.testing.assert_array_equal(kf.P_post, kf.P_prior)


def test_batch_least_squares_equals_recursive():
    """With no process noise and a diffuse prior on velocity and acceleration the
    filter is the least-squares quadratic fit of the measurements."""
    rng = np.random.default_rng(11)
    p = KalmanTrackerParams(jerk_psd=0.0, sigma_v0=1e3, sigma_a0=1e4, buffer_len=4)
    tr = KalmanJointTracker(1, p)
    tr.record_eye(0.0, np.zeros(1))
    tr.record_eye(1.0, np.zeros(1))
    tc = np.arange(12) / 60.0
    z = 0.3 + 0.8 * tc - 2.0 * tc**2 + p.sigma_z * rng.standard_normal(tc.size)
    for t, zk in zip(tc, z):
        tr.measure(t, t + T_D, np.array([zk]))
    s = tc - tc[-1]  # fit about the last capture time
    A = np.stack([np.ones_like(s), s, 0.5 * s * s], axis=1)
    coef = np.linalg.lstsq(A, z, rcond=None)[0]
    cov = p.sigma_z**2 * np.linalg.inv(A.T @ A)
    np.testing.assert_allclose(tr.x[0], coef, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(tr.P[0], cov, rtol=1e-4)


def test_constant_acceleration_with_noise_and_delay_beats_generalized_tracker():
    for seed in (1, 2):
        ts, e_kf = simulate(KalmanJointTracker(2), ca_target, 1.0, rng=np.random.default_rng(seed), sigma=1e-3)
        ts, e_gt = simulate(GeneralizedTracker(2), ca_target, 1.0, rng=np.random.default_rng(seed), sigma=1e-3)
        late = ts > 0.4
        rms_kf = np.sqrt(np.mean(e_kf[late] ** 2))
        rms_gt = np.sqrt(np.mean(e_gt[late] ** 2))
        assert rms_kf < 0.75 * rms_gt
    # Without noise the model is exact: the delay is integrated out completely.
    ts, e = simulate(KalmanJointTracker(2), ca_target, 1.0)
    assert np.max(np.abs(e[ts > 0.4])) < 1e-6


def _eye_moving(tr):
    for k in range(401):
        t = k / 400.0
        tr.record_eye(t, np.array([0.3 * np.sin(5.0 * t), 0.1 * t]))


def _packets(rng, n=15):
    tc = 0.05 + np.arange(n) / 60.0
    offs = [ca_target(t) - np.array([0.3 * np.sin(5.0 * t), 0.1 * t]) + 1e-3 * rng.standard_normal(2) for t in tc]
    return [(t, t + T_D + 0.01 * rng.random(), o) for t, o in zip(tc, offs)]


@settings(max_examples=25, deadline=None)
@given(i=st.integers(1, 13), lag=st.integers(1, 5), seed=st.integers(0, 2**16))
def test_out_of_sequence_packet_equals_in_order(i, lag, seed):
    rng = np.random.default_rng(seed)
    pk = _packets(rng)
    in_order = KalmanJointTracker(2)
    _eye_moving(in_order)
    for p in pk:
        assert in_order.measure(*p)
    late = KalmanJointTracker(2)
    _eye_moving(late)
    order = list(range(len(pk)))
    order.insert(min(i + lag, len(pk) - 1), order.pop(i))  # packet i arrives after later ones
    for k in order:
        assert late.measure(*pk[k])
    np.testing.assert_allclose(late.x, in_order.x, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(late.P, in_order.P, rtol=1e-10, atol=1e-15)
    for a, b in zip(late.reference(0.5), in_order.reference(0.5)):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)


def test_packets_outside_buffer_rejected():
    rng = np.random.default_rng(0)
    pk = _packets(rng)
    tr = KalmanJointTracker(2, KalmanTrackerParams(buffer_len=4))
    _eye_moving(tr)
    for p in pk[1:]:
        tr.measure(*p)
    x = tr.x
    assert not tr.measure(*pk[0])  # older than the 4 kept posteriors
    assert not tr.measure(*pk[5])  # the same image twice
    assert tr.n_rejected == 2
    np.testing.assert_array_equal(tr.x, x)


def test_missed_frames():
    tr = KalmanJointTracker(1)
    tr.record_eye(0.0, np.zeros(1))
    tr.record_eye(1.0, np.zeros(1))
    for k in range(5):
        tr.measure(k / 60.0, k / 60.0 + T_D, np.array([0.5 * k / 60.0]))
    before = tr.reference(0.2)
    assert not tr.measure(5 / 60.0, 5 / 60.0 + T_D, None)
    assert tr.n_missed == 1
    for a, b in zip(before, tr.reference(0.2)):
        np.testing.assert_array_equal(a, b)
    # the uncertainty grows while coasting
    _, P_near = tr.predicted(5 / 60.0)
    _, P_far = tr.predicted(10 / 60.0)
    assert P_far[0, 0, 0] > P_near[0, 0, 0]
    # 30 % of frames lost: still tracked, with error near that of no loss.
    ts, e_drop = simulate(KalmanJointTracker(2), ca_target, 1.0, rng=np.random.default_rng(4), sigma=1e-3, drop=0.3)
    ts, e_all = simulate(KalmanJointTracker(2), ca_target, 1.0, rng=np.random.default_rng(4), sigma=1e-3)
    late = ts > 0.4
    assert np.sqrt(np.mean(e_drop[late] ** 2)) < 2.0 * np.sqrt(np.mean(e_all[late] ** 2))
    assert np.sqrt(np.mean(e_drop[late] ** 2)) < 5e-3


def test_coast_limit_restarts_track():
    p = KalmanTrackerParams()
    tr = KalmanJointTracker(1, p)
    for k in range(801):
        tr.record_eye(k / 400.0, np.zeros(1))
    for k in range(6):
        tr.measure(k / 60.0, k / 60.0 + T_D, np.array([k / 60.0]))
    q, qd, qdd = tr.reference(tr.t_k + 2 * p.coast_limit_s)
    assert qd[0] == 0.0 and qdd[0] == 0.0
    tr.measure(1.5, 1.5 + T_D, np.array([0.2]))
    np.testing.assert_allclose(tr.x[0], [0.2, 0.0, 0.0])
    np.testing.assert_allclose(np.diag(tr.P[0]), [p.sigma_z**2, p.sigma_v0**2, p.sigma_a0**2])


def test_covariance_stays_symmetric_psd():
    rng = np.random.default_rng(7)
    tr = KalmanJointTracker(2)
    _eye_moving(tr)
    for p in _packets(rng, n=40)[:35]:
        tr.measure(*p)
    P = tr.P
    np.testing.assert_allclose(P, np.swapaxes(P, 1, 2), atol=1e-18)
    assert np.all(np.linalg.eigvalsh(P) > -1e-15)


def test_path_prediction_blend_and_bad_input():
    tr = KalmanJointTracker(2)
    tr.record_eye(0.0, np.zeros(2))
    tr.record_eye(1.0, np.zeros(2))
    tr.measure(0.1, 0.135, np.array([0.2, 0.4]))
    fit = lambda t: (np.ones(2), np.ones(2), np.ones(2))  # noqa: E731
    tr.set_path_prediction(fit, 0.5)
    q, qd, qdd = tr.reference(0.2)
    np.testing.assert_allclose(q, [0.6, 0.7])
    np.testing.assert_allclose(qd, [0.5, 0.5])
    with pytest.raises(ValueError):
        KalmanTrackerParams(sigma_z=0.0)
    with pytest.raises(ValueError):
        KalmanTrackerParams(buffer_len=0)
    with pytest.raises(ValueError):
        tr.measure(0.3, 0.2, np.zeros(2))
    with pytest.raises(ValueError):
        tr.measure(0.3, 0.34, np.zeros(4))
    with pytest.raises(ValueError):
        KalmanJointTracker(2).x
