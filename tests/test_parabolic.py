"""ParabolicFit: recursive least squares of eq. 4.1 / B.1 with the rules of 4.2.2."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activecatch.estimation.parabolic import ParabolicFit

LO, HI = -11.31, -8.31

# Table 5.1 after 30 samples (5.2): rows x, y, z; columns a, v, p.
TABLE_5_1 = np.array(
    [
        [0.0, -1.928, 1.378],
        [0.0, -1.587, 0.911],
        [-10.146, 2.335, 0.428],
    ]
)


def basis(tau):
    tau = np.asarray(tau, float)
    return np.stack([0.5 * tau**2, tau, np.ones_like(tau)], axis=-1)


def samples(C, tau):
    """Positions (n, 3) of constants C (about tau = 0) at times tau."""
    return basis(tau) @ C.T


def batch_fit(tau, P, a_z=None):
    """Batch least squares: x, y linear; z quadratic, or linear in z - a_z tau^2/2 when a_z is fixed."""
    A = basis(tau)
    C = np.zeros((3, 3))
    C[:2, 1:] = np.linalg.lstsq(A[:, 1:], P[:, :2], rcond=None)[0].T
    if a_z is None:
        C[2] = np.linalg.lstsq(A, P[:, 2], rcond=None)[0]
    else:
        C[2, 0] = a_z
        C[2, 1:] = np.linalg.lstsq(A[:, 1:], P[:, 2] - a_z * A[:, 0], rcond=None)[0]
    return C


def run_fit(t, P, **kw):
    fit = ParabolicFit(**kw)
    history = []
    for ti, pi in zip(t, P):
        fit.update(ti, pi)
        history.append(fit.constants_about(t[0]))
    return fit, history


def random_toss(rng, n, noise, t0=0.0):
    C = np.array(
        [
            [0.0, rng.uniform(-3, 3), rng.uniform(-1.5, 1.5)],
            [0.0, rng.uniform(-3, 3), rng.uniform(-1.5, 1.5)],
            [rng.uniform(-12, -8), rng.uniform(0, 4), rng.uniform(-0.3, 0.8)],
        ]
    )
    tau = np.concatenate([[0.0], np.cumsum(rng.uniform(1 / 70, 1 / 25, n - 1))])
    P = samples(C, tau) + rng.normal(0.0, noise, (n, 3))
    return C, t0 + tau, P


def test_matches_batch_least_squares_after_ten_points():
    rng = np.random.default_rng(11)
    for _ in range(20):
        _, t, P = random_toss(rng, 35, noise=0.005, t0=rng.uniform(-50, 50))
        _, hist = run_fit(t, P)
        tau = t - t[0]
        for n in range(11, 36):
            np.testing.assert_allclose(hist[n - 1], batch_fit(tau[:n], P[:n]), rtol=1e-8, atol=1e-9)


def test_first_ten_points_clamped_constrained_least_squares():
    rng = np.random.default_rng(5)
    saw_clamp = saw_free = 0
    for _ in range(40):
        # heavy noise makes the raw 3..10-point a_z stray outside the bounds
        _, t, P = random_toss(rng, 10, noise=0.02)
        fit = ParabolicFit()
        tau = t - t[0]
        for n in range(1, 11):
            fit.update(t[n - 1], P[n - 1])
            if n < 3:
                continue
            C = fit.constants_about(t[0])
            a_free = batch_fit(tau[:n], P[:n])[2, 0]
            assert LO <= C[2, 0] <= HI
            if LO <= a_free <= HI:
                saw_free += 1
                assert not fit.a_z_clamped
                np.testing.assert_allclose(C, batch_fit(tau[:n], P[:n]), rtol=1e-7, atol=1e-9)
            else:
                saw_clamp += 1
                assert fit.a_z_clamped
                bound = LO if a_free < LO else HI
                assert C[2, 0] == bound
                # v_z, p_z: least squares with a_z fixed at the bound
                np.testing.assert_allclose(C, batch_fit(tau[:n], P[:n], a_z=bound), rtol=1e-7, atol=1e-9)
    assert saw_clamp > 20 and saw_free > 20  # both branches exercised


def test_unconstrained_from_eleventh_point():
    # noiseless parabola with a_z = -5, far outside the bounds
    C = np.array([[0.0, 1.0, 0.2], [0.0, -2.0, 0.1], [-5.0, 3.0, 0.4]])
    tau = np.arange(12) / 60.0
    fit, hist = run_fit(tau, samples(C, tau))
    for n in range(3, 11):
        assert hist[n - 1][2, 0] == HI  # clamped to the upper bound
    np.testing.assert_allclose(hist[10], C, atol=1e-9)  # 11th point: free, exact
    np.testing.assert_allclose(hist[11], C, atol=1e-9)


def test_two_points_assume_gravity():
    p1, p2 = np.array([1.3, 0.87, 0.30]), np.array([1.28, 0.85, 0.33])
    fit = ParabolicFit()
    fit.update(2.0, p1)
    fit.update(2.0 + 1 / 60, p2)
    C = fit.constants_about(2.0)
    assert C[2, 0] == -9.81 and C[0, 0] == 0.0 and C[1, 0] == 0.0
    assert fit.a_z_clamped
    # two points, two unknowns per axis: the fit passes through both
    pos, _ = fit.predict(np.array([2.0, 2.0 + 1 / 60]))
    np.testing.assert_allclose(pos, [p1, p2], atol=1e-12)
    # hand-computed v_z: (dz + g dt^2 / 2) / dt
    dt = 1 / 60
    assert C[2, 1] == pytest.approx((0.03 + 0.5 * 9.81 * dt**2) / dt, rel=1e-12)


def test_one_point_position_only():
    fit = ParabolicFit()
    fit.update(0.5, [1.0, 2.0, 3.0])
    C = fit.constants_about(0.5)
    np.testing.assert_array_equal(C, [[0, 0, 1], [0, 0, 2], [0, 0, 3]])
    pos, vel = fit.predict(7.0)
    np.testing.assert_array_equal(pos, [1, 2, 3])
    np.testing.assert_array_equal(vel, [0, 0, 0])


def test_three_points_interpolate():
    P = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.05], [0.2, 0.01, 0.06]])
    t = np.array([0.0, 0.02, 0.05])
    fit, hist = run_fit(t, P, a_z_bounds=(-1e3, 1e3))
    pos, _ = fit.predict(t)
    np.testing.assert_allclose(pos[:, 2], P[:, 2], atol=1e-12)  # quadratic through 3 points


def test_noiseless_exact_recovery_every_count():
    rng = np.random.default_rng(3)
    C = np.array([[0.0, -1.7, 1.2], [0.0, -1.2, 0.7], [-9.6, 2.6, 0.35]])
    tau = np.concatenate([[0.0], np.cumsum(rng.uniform(1 / 70, 1 / 30, 39))])
    _, hist = run_fit(100.0 + tau, samples(C, tau))
    for n in range(3, 41):
        np.testing.assert_allclose(hist[n - 1], C, atol=1e-8)


def test_table_5_1_constants_recovered():
    t = np.arange(30) / 60.0  # 60 Hz from the first sample (t = 0)
    P = samples(TABLE_5_1, t)
    fit, hist = run_fit(t, P)
    np.testing.assert_allclose(fit.constants, TABLE_5_1, atol=1e-9)
    assert hist[1][2, 0] == -9.81  # Table 5.1 row "2": gravity assumed
    # with the thesis's ~10 mm triangulation noise (5.3.1) the 30-point fit stays close
    rng = np.random.default_rng(51)
    fit, _ = run_fit(t, P + rng.normal(0, 0.01, P.shape))
    C = fit.constants
    assert abs(C[2, 0] - TABLE_5_1[2, 0]) < 2.0
    np.testing.assert_allclose(C[:, 1], TABLE_5_1[:, 1], atol=0.3)
    np.testing.assert_allclose(C[:, 2], TABLE_5_1[:, 2], atol=0.02)


def test_constants_follow_time_origin_convention():
    rng = np.random.default_rng(8)
    _, t, P = random_toss(rng, 20, noise=0.003, t0=3.0)
    fit, _ = run_fit(t, P)
    C = fit.constants  # origin t = 0 of the given stamps
    for tq in (3.0, 3.2, 3.9):
        pos, vel = fit.predict(tq)
        np.testing.assert_allclose(C @ [0.5 * tq**2, tq, 1.0], pos, atol=1e-9)
        np.testing.assert_allclose(C[:, :2] @ [tq, 1.0], vel, atol=1e-9)
    Cr = fit.constants_about(3.5)
    pos, vel = fit.predict(3.5)
    np.testing.assert_allclose(Cr[:, 2], pos, atol=1e-12)
    np.testing.assert_allclose(Cr[:, 1], vel, atol=1e-12)
    np.testing.assert_array_equal(fit.acceleration, [0, 0, C[2, 0]])


def test_predict_vectorised_matches_scalar():
    rng = np.random.default_rng(2)
    _, t, P = random_toss(rng, 15, noise=0.003)
    fit, _ = run_fit(t, P)
    tq = np.array([0.4, -0.1, 0.25])
    pos, vel = fit.predict(tq)
    assert pos.shape == vel.shape == (3, 3)
    for i, ti in enumerate(tq):
        p1, v1 = fit.predict(ti)
        np.testing.assert_allclose(pos[i], p1, atol=1e-15)
        np.testing.assert_allclose(vel[i], v1, atol=1e-15)


def test_reset_and_counts():
    fit = ParabolicFit()
    for i in range(5):
        fit.update(i / 60, [0.0, 0.0, i * 0.01])
    assert fit.n_points == 5 and fit.t_first == 0.0 and fit.t_last == pytest.approx(4 / 60)
    fit.reset()
    assert fit.n_points == 0 and fit.t_first is None
    fit.update(-1.0, [1.0, 1.0, 1.0])  # earlier stamps are fine after a reset
    assert fit.n_points == 1


@pytest.mark.parametrize(
    "t, p",
    [
        (0.0, [0.0, 0.0, 0.0]),  # same time as the last point
        (-0.1, [0.0, 0.0, 0.0]),  # earlier
        (float("nan"), [0.0, 0.0, 0.0]),
        (float("inf"), [0.0, 0.0, 0.0]),
        (0.1, [0.0, 0.0]),
        (0.1, [[0.0, 0.0, 0.0]]),
        (0.1, [0.0, float("nan"), 0.0]),
        (0.1, [0.0, 0.0, float("inf")]),
        ("soon", [0.0, 0.0, 0.0]),
    ],
)
def test_bad_input_refused_and_state_kept(t, p):
    fit = ParabolicFit()
    fit.update(0.0, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError):
        fit.update(t, p)
    assert fit.n_points == 1
    np.testing.assert_array_equal(fit.predict(0.0)[0], [1, 2, 3])


def test_bad_queries_and_parameters():
    fit = ParabolicFit()
    with pytest.raises(ValueError):
        fit.predict(0.0)
    with pytest.raises(ValueError):
        _ = fit.constants
    fit.update(0.0, [0, 0, 0])
    with pytest.raises(ValueError):
        fit.predict(np.zeros((2, 2)))
    with pytest.raises(ValueError):
        fit.predict(float("nan"))
    with pytest.raises(ValueError):
        ParabolicFit(a_z_bounds=(-8.0, -11.0))
    with pytest.raises(ValueError):
        ParabolicFit(gravity=-9.81)


finite = dict(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    a_z=st.floats(-15.0, -5.0, **finite),
    v=st.lists(st.floats(-4.0, 4.0, **finite), min_size=3, max_size=3),
    p=st.lists(st.floats(-2.0, 2.0, **finite), min_size=3, max_size=3),
    dts=st.lists(st.floats(0.005, 0.05, **finite), min_size=10, max_size=39),
    t0=st.floats(-1e3, 1e3, **finite),
    seed=st.integers(0, 2**32 - 1),
)
def test_property_batch_equivalence_and_time_shift(a_z, v, p, dts, t0, seed):
    C = np.array([[0.0, v[0], p[0]], [0.0, v[1], p[1]], [a_z, v[2], p[2]]])
    tau = np.concatenate([[0.0], np.cumsum(dts)])
    P = samples(C, tau) + np.random.default_rng(seed).normal(0, 0.005, (tau.size, 3))
    fit, _ = run_fit(t0 + tau, P)
    ref = batch_fit(tau, P)  # n >= 11: unconstrained
    np.testing.assert_allclose(fit.constants_about(t0), ref, rtol=1e-6, atol=1e-6)
    # shifting every stamp by the same amount shifts the predictions with them
    shifted, _ = run_fit(t0 + 7.25 + tau, P)
    tq = t0 + np.array([0.0, tau[-1], tau[-1] + 0.3])
    np.testing.assert_allclose(fit.predict(tq)[0], shifted.predict(tq + 7.25)[0], atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    zs=st.lists(st.floats(-1.0, 1.0, **finite), min_size=3, max_size=10),
    dt=st.floats(0.005, 0.05, **finite),
)
def test_property_bounds_hold_for_first_ten(zs, dt):
    fit = ParabolicFit()
    for i, z in enumerate(zs):
        fit.update(i * dt, [0.0, 0.0, z])
        a = fit.acceleration[2]
        if i == 0:
            assert a == 0.0
        elif i == 1:
            assert a == -9.81
        else:
            assert LO <= a <= HI
        assert np.all(np.isfinite(fit.constants_about(0.0)))
