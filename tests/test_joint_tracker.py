"""Tests of the tracker interface, the eye history and the generalized tracker (3.4.3)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activecatch.estimation.joint_tracker import (
    EyeHistory,
    GeneralizedTracker,
    GeneralizedTrackerParams,
    JointTracker,
    prediction_weight,
)

from tracker_sim import T_D, simulate


# -- interface ---------------------------------------------------------------

def test_generalized_tracker_satisfies_protocol():
    assert isinstance(GeneralizedTracker(4), JointTracker)


def test_prediction_weight_reading_of_eq_3_37():
    e = np.array([0.0, 0.25, -0.5, 1.0, 3.0])
    np.testing.assert_allclose(prediction_weight(e, 1.0), [1.0, 0.75, 0.5, 0.0, 0.0])


# -- eye history (eq. 3.33) -----------------------------------------------------

def test_history_interpolates_and_bounds():
    h = EyeHistory(2, capacity=4, max_extrapolation_s=0.01)
    assert h.at(0.0) is None
    for k in range(6):  # wraps: keeps t = 2..5
        h.record(float(k), np.array([k, -2.0 * k]))
    assert len(h) == 4 and h.t_oldest == 2.0 and h.t_newest == 5.0
    np.testing.assert_allclose(h.at(2.5), [2.5, -5.0])
    np.testing.assert_allclose(h.at(4.75), [4.75, -9.5])
    np.testing.assert_allclose(h.at(5.005), [5.005, -10.01])  # extrapolated within 10 ms
    assert h.at(1.9) is None  # forgotten
    assert h.at(5.02) is None  # too far ahead
    with pytest.raises(ValueError):
        h.record(4.0, np.zeros(2))
    h.record(5.0, np.array([7.0, 7.0]))  # same stamp replaces
    np.testing.assert_allclose(h.latest(), [7.0, 7.0])
    np.testing.assert_allclose(h.at(5.0), [7.0, 7.0])


@settings(max_examples=60, deadline=None)
@given(
    dts=st.lists(st.floats(1e-4, 0.01), min_size=2, max_size=40),
    cap=st.integers(2, 16),
    frac=st.floats(0.0, 1.0),
    a=st.floats(-3.0, 3.0),
    b=st.floats(-10.0, 10.0),
)
def test_history_exact_on_linear_motion(dts, cap, frac, a, b):
    h = EyeHistory(1, capacity=cap)
    ts = np.cumsum(dts)
    for t in ts:
        h.record(t, np.array([a + b * t]))
    kept = ts[-min(cap, len(ts)):]
    t = kept[0] + frac * (kept[-1] - kept[0])
    np.testing.assert_allclose(h.at(t), [a + b * t], atol=1e-9)


def test_measurement_uses_eye_position_at_capture_time():
    tr = GeneralizedTracker(2)
    for k in range(401):  # eyes moving at (1, -2) rad/s
        t = k / 400.0
        tr.record_eye(t, np.array([t, -2.0 * t]))
    assert tr.measure(0.3021, 0.3371, np.array([0.01, 0.02]))
    np.testing.assert_allclose(tr.x, [0.3021 + 0.01, -0.6042 + 0.02])
    # Capture older than the history: rejected.
    small = GeneralizedTracker(1, GeneralizedTrackerParams(history_capacity=8))
    for k in range(20):
        small.record_eye(k / 400.0, np.zeros(1))
    assert not small.measure(0.001, 0.036, np.zeros(1)) and small.n_rejected == 1


def test_nominal_delay_mode_ignores_capture_stamp():
    tr = GeneralizedTracker(1, GeneralizedTrackerParams(use_nominal_delay=True))
    for k in range(401):
        tr.record_eye(k / 400.0, np.array([k / 400.0]))
    tr.measure(0.0, 0.5, np.array([0.0]))  # stamp ignored: p(0.5 - 0.035)
    np.testing.assert_allclose(tr.x, [0.465])


# -- Table 3.1 by hand -------------------------------------------------------------

def test_table_3_1_hand_computed():
    p = GeneralizedTrackerParams(e_x=0.01, e_v=0.1, lambda_min=0.5, lambda_max=0.5)
    tr = GeneralizedTracker(1, p)
    tr.record_eye(0.0, np.zeros(1))
    tr.record_eye(1.0, np.zeros(1))
    tr.measure(0.00, 0.035, np.array([0.0]))
    assert tr.x[0] == 0.0 and tr.v[0] == 0.0 and tr.a[0] == 0.0  # velocity zero at the first point
    tr.measure(0.02, 0.055, np.array([0.004]))
    # x(-) = 0, e = 0.004, w = 0.6, x(+) = 0.0016, d = 0.08 -> v = 0.08, a still 0.
    np.testing.assert_allclose([tr.x[0], tr.v[0], tr.a[0]], [0.0016, 0.08, 0.0], atol=1e-15)
    tr.measure(0.04, 0.075, np.array([0.012]))
    # x(-) = 0.0032, e = 0.0088, w = 0.12, x(+) = 0.010944, d = 0.4672,
    # d_f = 0.2736, v(-) = 0.08, e_v = 0.1936 > E_v -> v(+) = 0.2736, a = 9.68.
    np.testing.assert_allclose([tr.x[0], tr.d_f[0], tr.v[0], tr.a[0]],
                               [0.010944, 0.2736, 0.2736, 9.68], rtol=1e-12)
    # eqs. 3.40-3.42 at the arrival time (t_d = 0.035).
    q, qd, qdd = tr.reference(0.075)
    np.testing.assert_allclose(q, [0.010944 + 0.2736 * 0.035 + 0.5 * 9.68 * 0.035**2])
    np.testing.assert_allclose(qd, [0.2736 + 9.68 * 0.035])
    np.testing.assert_allclose(qdd, [9.68])


def test_t_v_taken_from_stamps():
    p = GeneralizedTrackerParams(e_x=1e-9, lambda_min=0.0, lambda_max=0.0)  # w = 0, no filter
    tr = GeneralizedTracker(1, p)
    tr.record_eye(0.0, np.zeros(1))
    tr.record_eye(1.0, np.zeros(1))
    tr.measure(0.0, 0.04, np.array([0.0]))
    tr.measure(0.05, 0.09, np.array([0.1]))  # an odd 50 ms interval
    np.testing.assert_allclose(tr.v, [2.0])


# -- behaviours ---------------------------------------------------------------------

def test_step_is_followed_after_large_deviation():
    step = 0.1  # >> E_x (about 3.4 mrad)
    tr = GeneralizedTracker(1)
    tr.record_eye(0.0, np.zeros(1))
    tr.record_eye(2.0, np.zeros(1))
    for k in range(20):  # a still target on the centre line
        tr.measure(k / 60.0, k / 60.0 + T_D, np.zeros(1))
    tr.measure(20 / 60.0, 20 / 60.0 + T_D, np.array([step]))
    np.testing.assert_allclose(tr.x, [step], atol=1e-15)  # w = 0: the measurement whole
    # Closed loop with the eyes on the reference: settled on the new value.
    target = lambda t: np.array([0.0 if t < 0.5 else step])  # noqa: E731
    ts, err = simulate(GeneralizedTracker(1), target, 1.5)
    assert np.max(np.abs(err[ts > 1.2])) < 1e-3


def test_small_oscillations_around_still_target_are_damped():
    amp = 0.2 * GeneralizedTrackerParams().e_x
    target = lambda t: np.array([0.05])  # noqa: E731
    jitter = lambda m, t: np.array([amp if m % 2 else -amp])  # noqa: E731
    ts, err = simulate(GeneralizedTracker(1), target, 1.5, noise_fn=jitter)
    damped = np.std(err[ts > 0.5])
    # Without the weighting (E_x tiny: every measurement taken whole) the jitter passes.
    raw = GeneralizedTracker(1, GeneralizedTrackerParams(e_x=1e-9))
    ts, err_raw = simulate(raw, target, 1.5, noise_fn=jitter)
    undamped = np.std(err_raw[ts > 0.5])
    assert damped < 0.25 * amp
    assert undamped > 0.8 * amp
    assert abs(np.mean(err[ts > 0.5])) < amp  # and it sits on the target


def test_constant_velocity_tracked_with_delay_compensated():
    v = np.array([1.0, -2.0])
    target = lambda t: np.array([0.1, -0.1]) + v * t  # noqa: E731
    ts, err = simulate(GeneralizedTracker(2), target, 1.0)
    assert np.max(np.abs(err[ts > 0.3])) < 1e-9  # no lag once the delay is integrated out
    # With 1 mrad centroid noise: the lag (mean error) stays a small part of what
    # an uncompensated tracker would show, v t_d, and so does the scatter.
    rng = np.random.default_rng(3)
    ts, err = simulate(GeneralizedTracker(2), target, 1.0, rng=rng, sigma=1e-3)
    uncompensated_lag = np.abs(v) * T_D
    late = err[ts > 0.3]
    assert np.all(np.abs(np.mean(late, axis=0)) < 0.05 * uncompensated_lag)
    assert np.all(np.sqrt(np.mean(late**2, axis=0)) < 0.25 * uncompensated_lag)


def test_missed_frames():
    tr = GeneralizedTracker(1)
    tr.record_eye(0.0, np.zeros(1))
    tr.record_eye(0.2, np.zeros(1))
    tr.measure(0.0, 0.035, np.array([0.01]))
    before = tr.reference(0.1)
    assert not tr.measure(0.0167, 0.0517, None)
    assert tr.n_missed == 1
    for a, b in zip(before, tr.reference(0.1)):
        np.testing.assert_array_equal(a, b)
    # Every other frame missing: t_v from stamps spans the gap, still no lag.
    v = 2.0
    target = lambda t: np.array([v * t])  # noqa: E731
    ts, err = simulate(GeneralizedTracker(1), target, 1.0,
                       noise_fn=lambda m, t: np.zeros(1), frame_period=1 / 30.0)
    assert np.max(np.abs(err[ts > 0.4])) < 1e-9
    rng = np.random.default_rng(5)
    ts, err = simulate(GeneralizedTracker(1), target, 1.0, rng=rng, drop=0.3)
    assert np.max(np.abs(err[ts > 0.6])) < 1e-6


def test_lambda_schedule_direction():
    p = GeneralizedTrackerParams()
    for increases, lam_far in [(True, p.lambda_max), (False, p.lambda_min)]:
        tr = GeneralizedTracker(1, GeneralizedTrackerParams(lambda_increases_with_offset=increases))
        tr.record_eye(0.0, np.zeros(1))
        tr.record_eye(2.0, np.zeros(1))
        for k in range(40):  # an object held off-centre by 10 mrad
            tr.measure(k / 60.0, k / 60.0 + T_D, np.array([0.01]))
        np.testing.assert_allclose(tr.lam, [lam_far])
        tr2 = GeneralizedTracker(1, GeneralizedTrackerParams(lambda_increases_with_offset=increases))
        tr2.record_eye(0.0, np.zeros(1))
        tr2.record_eye(2.0, np.zeros(1))
        for k in range(40):  # centred
            tr2.measure(k / 60.0, k / 60.0 + T_D, np.zeros(1))
        np.testing.assert_allclose(tr2.lam, [p.lambda_min + p.lambda_max - lam_far])


def test_default_schedule_opens_the_filter_when_lagging():
    """3.4.3: a large integrated offset (the eyes lagging) raises the filter's
    bandwidth, i.e. lowers eq. 3.39's lambda; on a speeding-up target that lags
    less than the literal reading (lambda up, more smoothing)."""
    assert GeneralizedTrackerParams().lambda_increases_with_offset is False
    accel = 8.0  # rad/s^2, about the tracking-limit pass's speed-up at 3 m/s
    target = lambda t: np.array([0.5 * accel * t * t])  # noqa: E731
    rms = {}
    for increases in (False, True):
        tr = GeneralizedTracker(1, GeneralizedTrackerParams(lambda_increases_with_offset=increases))
        ts, err = simulate(tr, target, 0.6)
        rms[increases] = float(np.sqrt(np.mean(err[ts > 0.2] ** 2)))
    assert rms[False] < 0.5 * rms[True]


def test_coast_limit_covers_an_overrun_and_not_a_loss():
    """The reference extrapolates over the longest normal gap (the estimate is t_d
    old, one overrun skips a field: 3.4.3, 5.3.2) and then holds, so a camera
    whose object is hidden waits near where it last saw it instead of carrying
    on at the last rate."""
    assert GeneralizedTrackerParams().coast_limit_s > T_D + 2.0 / 60.0
    half_height = 120.0 / 1828.808  # the window's half-height (rad), config.CameraModel
    rate = 0.5  # rad/s when the object disappears
    drift = {}
    for coast in (GeneralizedTrackerParams().coast_limit_s, 0.25):  # the default, the first choice
        tr = GeneralizedTracker(1, GeneralizedTrackerParams(coast_limit_s=coast))
        for k in range(801):
            tr.record_eye(k / 400.0, np.zeros(1))
        for k in range(20):
            tr.measure(k / 60.0, k / 60.0 + T_D, np.array([rate * k / 60.0]))
        seen = tr.x[0]
        for k in range(20, 44):  # hidden for 0.4 s: packets without a blob
            tr.measure(k / 60.0, k / 60.0 + T_D, None)
        q, qd, _ = tr.reference(44 / 60.0)
        assert qd[0] == 0.0
        drift[coast] = abs(q[0] - seen)
    assert drift[GeneralizedTrackerParams().coast_limit_s] < half_height  # still in view if it reappears there
    assert drift[0.25] > half_height


def test_coast_limit_and_reinitialisation():
    p = GeneralizedTrackerParams()
    tr = GeneralizedTracker(1, p)
    for k in range(801):
        tr.record_eye(k / 400.0, np.zeros(1))
    for k in range(10):
        tr.measure(k / 60.0, k / 60.0 + T_D, np.array([0.5 * k / 60.0]))
    q, qd, qdd = tr.reference(tr.t_k + 2 * p.coast_limit_s)
    assert qd[0] == 0.0 and qdd[0] == 0.0 and np.isfinite(q[0])
    tr.measure(1.5, 1.5 + T_D, np.array([0.3]))
    assert tr.k == 1 and tr.v[0] == 0.0 and tr.x[0] == pytest.approx(0.3)


def test_out_of_order_packet_rejected():
    tr = GeneralizedTracker(1)
    tr.record_eye(0.0, np.zeros(1))
    tr.record_eye(1.0, np.zeros(1))
    assert tr.measure(0.1, 0.135, np.array([0.0]))
    assert not tr.measure(0.05, 0.14, np.array([0.0]))
    assert tr.n_rejected == 1


def test_path_prediction_blend():
    tr = GeneralizedTracker(2)
    tr.record_eye(0.0, np.array([0.1, 0.2]))
    own = tr.reference(0.0)
    fit = lambda t: (np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.array([5.0, 6.0]))  # noqa: E731
    tr.set_path_prediction(fit, 0.25)
    q, qd, qdd = tr.reference(0.0)
    np.testing.assert_allclose(q, 0.75 * own[0] + 0.25 * fit(0)[0])
    np.testing.assert_allclose(qd, 0.25 * fit(0)[1])
    np.testing.assert_allclose(qdd, 0.25 * fit(0)[2])
    tr.set_path_prediction(fit, np.array([1.0, 0.0]))  # per joint
    q, _, _ = tr.reference(0.0)
    np.testing.assert_allclose(q, [1.0, 0.2])
    tr.set_path_prediction(None)
    np.testing.assert_allclose(tr.reference(0.0)[0], own[0])
    with pytest.raises(ValueError):
        tr.set_path_prediction(fit, 1.5)
    tr.set_path_prediction(lambda t: (np.zeros(3), np.zeros(2), np.zeros(2)), 0.5)
    with pytest.raises(ValueError):
        tr.reference(0.0)



def test_path_blend_is_numpys_elementwise_arithmetic_bit_for_bit():
    """The blend in plain floats against (1 - w) * own + w * path in numpy, on random tracks and paths."""
    rng = np.random.default_rng(5)
    tr = GeneralizedTracker(2)
    for k in range(40):
        tr.record_eye(0.01 * k, rng.normal(0, 0.3, 2))
        tr.measure(0.01 * k - 0.005, 0.01 * k, rng.normal(0, 0.01, 2))
    for _ in range(200):
        path = tuple(rng.normal(0, 1, 2) * 10.0 ** rng.integers(-6, 3) for _ in range(3))
        w = rng.uniform(0, 1, 2) if rng.random() < 0.5 else float(rng.uniform(0, 1))
        tr.set_path_prediction(lambda t, path=path: path, w)
        t = 0.4 + rng.uniform(0, 0.05)
        own = tr.estimate(t)
        wa = np.broadcast_to(np.asarray(w, float), (2,))
        for got, a, b in zip(tr.reference(t), own, path):
            assert got.tobytes() == ((1.0 - wa) * a + wa * b).tobytes()


def test_bad_input():
    with pytest.raises(ValueError):
        GeneralizedTrackerParams(lambda_max=1.0)
    with pytest.raises(ValueError):
        GeneralizedTrackerParams(e_x=0.0)
    tr = GeneralizedTracker(2)
    with pytest.raises(ValueError):
        tr.reference(0.0)  # nothing known yet
    tr.record_eye(0.0, np.zeros(2))
    tr.record_eye(1.0, np.zeros(2))
    with pytest.raises(ValueError):
        tr.measure(0.1, 0.05, np.zeros(2))
    with pytest.raises(ValueError):
        tr.measure(0.1, 0.135, np.zeros(3))
    with pytest.raises(ValueError):
        tr.measure(0.1, 0.135, np.array([np.nan, 0.0]))
    with pytest.raises(ValueError):
        tr.record_eye(2.0, np.array([np.inf, 0.0]))
    with pytest.raises(ValueError):
        tr.reference(float("nan"))
