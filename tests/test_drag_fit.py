"""DragFit: drag-aware path prediction (the "improved" policy; not in the thesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

from activecatch.config import BallModel
from activecatch.estimation.drag_fit import DragFit, drag_constant, lift_per_spin, simulate_drag
from activecatch.estimation.parabolic import ParabolicFit

K = drag_constant()
G = 9.81
# a Table 5.1-like toss (5.2): state at the first sample, WAM frame
P0 = np.array([1.378, 0.911, 0.428])
V0 = np.array([-1.928, -1.587, 2.335])
DT = 1 / 60


def exact_path(p0, v0, k, times, lift=(0.0, 0.0, 0.0)):
    """High-accuracy reference independent of the RK4 under test (lift: b of b x v, 1/s)."""
    b = np.asarray(lift, float)

    def f(_, y):
        v = y[3:]
        return np.concatenate([v, -k * np.linalg.norm(v) * v + np.cross(b, v) - [0.0, 0.0, G]])

    sol = solve_ivp(f, (0.0, times[-1]), np.concatenate([p0, v0]), t_eval=times, method="DOP853", rtol=1e-12, atol=1e-13)
    return sol.y[:3].T, sol.y[3:].T


def feed(fit, t, Z):
    for ti, zi in zip(t, Z):
        fit.update(ti, zi)
    return fit


def test_drag_constant_from_ball_model():
    b = BallModel()
    expected = 0.5 * b.air_density * b.drag_coefficient * math.pi * b.radius**2 / b.mass
    assert drag_constant() == pytest.approx(expected, rel=1e-15)
    assert drag_constant() == pytest.approx(0.01752, rel=1e-3)  # 6.5 cm, 57 g, C_d 0.5


def test_simulate_drag_against_exact_integration():
    times = np.linspace(0.0, 0.9, 10)
    P, V = simulate_drag(P0, V0, times, K)
    Pe, Ve = exact_path(P0, V0, K, times)
    np.testing.assert_allclose(P, Pe, atol=1e-9)
    np.testing.assert_allclose(V, Ve, atol=1e-9)
    # no drag: RK4 is exact on the parabola
    P, V = simulate_drag(P0, V0, times, 0.0)
    np.testing.assert_allclose(P, P0 + np.outer(times, V0) - np.outer(0.5 * G * times**2, [0, 0, 1]), atol=1e-12)


def test_noiseless_recovery_and_prediction():
    t = np.arange(25) * DT
    t_q = t[-1] + 0.5
    Pe, Ve = exact_path(P0, V0, K, np.append(t, t_q))
    fit = feed(DragFit(), 7.0 + t, Pe[:-1])
    p0, v0 = fit.initial_state
    np.testing.assert_allclose(p0, P0, atol=1e-7)
    np.testing.assert_allclose(v0, V0, atol=1e-6)
    pos, vel = fit.predict(7.0 + t_q)
    np.testing.assert_allclose(pos, Pe[-1], atol=1e-6)
    np.testing.assert_allclose(vel, Ve[-1], atol=1e-5)
    # the same data through the parabola (drag not modelled) miss by centimetres
    par = feed(ParabolicFit(), 7.0 + t, Pe[:-1])
    assert np.linalg.norm(par.predict(7.0 + t_q)[0] - Pe[-1]) > 0.02
    no_drag = feed(DragFit(k=0.0), 7.0 + t, Pe[:-1])
    assert np.linalg.norm(no_drag.predict(7.0 + t_q)[0] - Pe[-1]) > 0.02


def test_noisy_tosses_drag_predictor_beats_parabola_half_a_second_ahead():
    rng = np.random.default_rng(422)
    err_drag, err_par = [], []
    for _ in range(12):
        p0 = P0 + rng.normal(0.0, 0.05, 3)
        v0 = V0 + rng.normal(0.0, 0.2, 3)
        n = int(rng.integers(15, 31))  # the thesis fits over 20-40 points (5.3.1)
        t = np.arange(n) * DT
        t_q = t[-1] + 0.5
        Pe, _ = exact_path(p0, v0, K, np.append(t, t_q))
        Z = Pe[:-1] + rng.normal(0.0, 0.003, (n, 3))
        err_drag.append(np.linalg.norm(feed(DragFit(), t, Z).predict(t_q)[0] - Pe[-1]))
        err_par.append(np.linalg.norm(feed(ParabolicFit(), t, Z).predict(t_q)[0] - Pe[-1]))
    assert np.mean(err_drag) < 0.3 * np.mean(err_par)
    assert np.median(err_drag) < 0.02  # within the hand's ~13 mm tolerance scale


@pytest.mark.parametrize("estimate_k", [False, True])
def test_matches_nonlinear_least_squares(estimate_k):
    rng = np.random.default_rng(9)
    t = np.arange(30) * DT
    k_true = 0.04
    Pe, _ = exact_path(P0, V0, k_true, t)
    Z = Pe + rng.normal(0.0, 0.002, Pe.shape)

    def residual(x):
        k = x[6] if estimate_k else k_true
        return (simulate_drag(x[:3], x[3:6], t, k)[0] - Z).ravel()

    x_start = np.concatenate([P0, V0, [k_true]] if estimate_k else [P0, V0]) + 0.01
    sol = least_squares(residual, x_start, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    kw = dict(k=k_true, estimate_k=estimate_k, min_points_k=15)
    # always re-linearised: converged Gauss-Newton, the same optimum
    exact = feed(DragFit(relinearize_dv=0.0, relinearize_dk=0.0, **kw), t, Z)
    # default: linearised between re-linearisations, off by far less than the noise
    fast = feed(DragFit(**kw), t, Z)
    for fit, tol_p, tol_v in ((exact, 1e-8, 1e-7), (fast, 2e-5, 1e-4)):
        p0, v0 = fit.initial_state
        np.testing.assert_allclose(p0, sol.x[:3], atol=tol_p)
        np.testing.assert_allclose(v0, sol.x[3:6], atol=tol_v)
        assert fit.k == pytest.approx(sol.x[6] if estimate_k else k_true, abs=10 * tol_v)
    np.testing.assert_allclose(fast.predict(t[-1] + 0.5)[0], exact.predict(t[-1] + 0.5)[0], atol=1e-4)


def test_estimates_k_on_clean_data():
    t = np.arange(40) * DT
    for k_true in (0.01, 0.05):
        Pe, _ = exact_path(P0, V0, k_true, t)
        fit = DragFit(k=0.02, estimate_k=True)
        for i, (ti, zi) in enumerate(zip(t, Pe)):
            fit.update(ti, zi)
            if i + 1 < fit.min_points_k:
                assert fit.k == 0.02  # held at the nominal value until enough points
        assert fit.k == pytest.approx(k_true, rel=1e-3)


def test_k_kept_within_bounds():
    t = np.arange(30) * DT
    # data with *negative* drag (speeding up) would pull k below 0
    Pe, _ = exact_path(P0, V0, -0.05, t)
    fit = feed(DragFit(estimate_k=True, min_points_k=10), t, Pe)
    assert fit.k == 0.0


def test_few_points_fall_back_to_parabola():
    t = np.arange(3) * DT
    Pe, _ = exact_path(P0, V0, K, t)
    fit, par = DragFit(), ParabolicFit()
    for i in range(2):
        fit.update(t[i], Pe[i])
        par.update(t[i], Pe[i])
        for tq in (0.1, np.array([0.0, 0.3])):
            for a, b in zip(fit.predict(tq), par.predict(tq)):
                np.testing.assert_array_equal(a, b)
    fit.update(t[2], Pe[2])  # from 3 points: the drag model
    assert not np.array_equal(fit.predict(0.5)[0], par.predict(0.5)[0])


def test_predict_any_order_and_backward():
    t = np.arange(20) * DT
    tq = np.array([0.9, 0.0, 0.1, t[-1], 0.55, -0.05])
    Pe, Ve = exact_path(P0, V0, K, np.append(t, 0.9))
    fit = feed(DragFit(), t, Pe[:-1])
    pos, vel = fit.predict(tq)
    assert pos.shape == vel.shape == (6, 3)
    for i, ti in enumerate(tq):
        p1, v1 = fit.predict(ti)
        np.testing.assert_allclose(pos[i], p1, atol=1e-12)  # (a batch runs backward times in a chain)
        np.testing.assert_allclose(vel[i], v1, atol=1e-12)
        for t_one in (float(ti), np.array([ti])):  # a float's own path: the bits of a one-time array
            p2, v2 = fit.predict(t_one)
            np.testing.assert_array_equal(p1, np.reshape(p2, 3))
            np.testing.assert_array_equal(v1, np.reshape(v2, 3))
    # backward to the samples and forward to 0.9 s agree with the true path
    np.testing.assert_allclose(pos[[1, 2, 3]], [Pe[0], Pe[6], Pe[19]], atol=1e-6)
    np.testing.assert_allclose(pos[0], Pe[-1], atol=1e-6)
    np.testing.assert_allclose(vel[0], Ve[-1], atol=1e-5)


def test_a_time_asked_again_gives_the_same_bits_until_the_next_point():
    """predict keeps its answers per estimate: asked again, the same floats in new arrays;
    after update, the new estimate's (as a fresh fit fed the same points)."""
    rng = np.random.default_rng(3)
    t = np.arange(26) * DT
    Z = exact_path(P0, V0, K, t)[0] + rng.normal(0, 0.002, (26, 3))
    fit = feed(DragFit(estimate_k=True), t[:25], Z[:25])
    times = [float(x) for x in rng.uniform(-0.1, 1.0, 40)]
    first = [fit.predict(ti) for ti in times]
    for ti, (p, v) in zip(times, first):
        p2, v2 = fit.predict(ti)
        assert p2 is not p and v2 is not v
        np.testing.assert_array_equal(p2, p)
        np.testing.assert_array_equal(v2, v)
        p2[0] += 1.0  # the caller's arrays are its own
        np.testing.assert_array_equal(fit.predict(ti)[0], p)
    fit.update(t[25], Z[25])
    fresh = feed(DragFit(estimate_k=True), t, Z)
    for ti in times:
        for a, b in zip(fit.predict(ti), fresh.predict(ti)):
            np.testing.assert_array_equal(a, b)


def test_deterministic():
    rng = np.random.default_rng(1)
    t = 3.0 + np.arange(25) * DT
    Z = exact_path(P0, V0, K, t - 3.0)[0] + rng.normal(0, 0.003, (25, 3))
    a = feed(DragFit(estimate_k=True), t, Z).predict(np.array([3.5, 4.0]))
    b = feed(DragFit(estimate_k=True), t, Z).predict(np.array([3.5, 4.0]))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_reset():
    t = np.arange(10) * DT
    Pe, _ = exact_path(P0, V0, K, t)
    fit = feed(DragFit(), t, Pe)
    fit.reset()
    assert fit.n_points == 0 and fit.parabolic.n_points == 0
    with pytest.raises(ValueError):
        fit.predict(0.0)
    feed(fit, t - 5.0, Pe)  # earlier stamps accepted after a reset
    np.testing.assert_allclose(fit.initial_state[1], V0, atol=1e-6)


def test_bad_input():
    fit = DragFit()
    with pytest.raises(ValueError):
        fit.predict(0.0)
    with pytest.raises(ValueError):
        _ = fit.initial_state
    fit.update(0.0, P0)
    for t, p in [(0.0, P0), (0.1, P0[:2]), (0.1, [0.0, np.nan, 0.0]), (np.inf, P0)]:
        with pytest.raises(ValueError):
            fit.update(t, p)
    assert fit.n_points == 1
    with pytest.raises(ValueError):
        fit.predict(np.zeros((2, 2)))
    for kw in (dict(k=-0.1), dict(step=0.0), dict(min_points=1), dict(min_points_k=2), dict(min_points_lift=2),
               dict(lift_prior_sd=0.0), dict(point_sd=-1.0), dict(relinearize_db=-1.0)):
        with pytest.raises(ValueError):
            DragFit(**kw)


def _information(rng, n):
    """Random SPD information matrices (1/m^2), spread over two orders of magnitude."""
    out = []
    for _ in range(n):
        A = rng.normal(size=(3, 3))
        out.append((A @ A.T + 0.3 * np.eye(3)) * 10.0 ** rng.uniform(3, 5))
    return out


def test_weighted_fit_matches_weighted_nonlinear_least_squares():
    rng = np.random.default_rng(4)
    t = np.arange(30) * DT
    Pe, _ = exact_path(P0, V0, K, t)
    Z = Pe + rng.normal(0.0, 0.003, Pe.shape)
    Ws = _information(rng, len(t))
    Ls = [np.linalg.cholesky(W).T for W in Ws]  # W = L^T L: the whitened residual is L r

    def residual(x):
        P = simulate_drag(x[:3], x[3:6], t, K)[0]
        return np.concatenate([L @ (p - z) for L, p, z in zip(Ls, P, Z)])

    sol = least_squares(residual, np.concatenate([P0, V0]) + 0.01, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    fit = DragFit(relinearize_dv=0.0, relinearize_dk=0.0)
    for ti, zi, W in zip(t, Z, Ws):
        fit.update(ti, zi, W)
    p0, v0 = fit.initial_state
    np.testing.assert_allclose(p0, sol.x[:3], atol=1e-8)
    np.testing.assert_allclose(v0, sol.x[3:6], atol=1e-7)
    # and it is not the equal-weights answer
    equal = feed(DragFit(relinearize_dv=0.0, relinearize_dk=0.0), t, Z)
    assert np.max(np.abs(equal.initial_state[1] - v0)) > 1e-3


def test_equal_information_is_the_unweighted_fit():
    t = np.arange(25) * DT
    Z = exact_path(P0, V0, K, t)[0] + np.random.default_rng(2).normal(0.0, 0.002, (25, 3))
    plain = feed(DragFit(), t, Z)
    scaled = DragFit()
    for ti, zi in zip(t, Z):
        scaled.update(ti, zi, 4.0e4 * np.eye(3))
    np.testing.assert_allclose(scaled.predict(t[-1] + 0.4)[0], plain.predict(t[-1] + 0.4)[0], atol=1e-9)


def test_bad_information_is_refused_and_loses_nothing():
    fit = DragFit()
    fit.update(0.0, P0, np.eye(3))
    bad = [np.ones((2, 2)), np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
           -np.eye(3), np.full((3, 3), np.nan), None]  # None: the first point had weights
    for W in bad:
        with pytest.raises(ValueError):
            fit.update(0.1, P0 + 0.01, W)
    assert fit.n_points == 1
    plain = DragFit()
    plain.update(0.0, P0)
    with pytest.raises(ValueError):
        plain.update(0.1, P0 + 0.01, np.eye(3))  # no weights on the first point: none after
    assert plain.n_points == 1


# a back-spin of ~15 rad/s about the horizontal axis across the throw (b = 3/8 rho V omega / m)
LIFT = 15.0 * lift_per_spin() * np.cross(V0 / np.linalg.norm(V0), [0.0, 0.0, 1.0])


def test_lift_per_spin_from_ball_model():
    b = BallModel()
    volume = 4.0 / 3.0 * math.pi * b.radius**3
    assert lift_per_spin() == pytest.approx(0.375 * b.air_density * volume / b.mass, rel=1e-15)
    assert lift_per_spin() == pytest.approx(1.14e-3, rel=1e-2)


def test_simulate_drag_with_lift_against_exact_integration():
    times = np.linspace(0.0, 0.9, 10)
    P, V = simulate_drag(P0, V0, times, K, lift=LIFT)
    Pe, Ve = exact_path(P0, V0, K, times, LIFT)
    np.testing.assert_allclose(P, Pe, atol=1e-9)
    np.testing.assert_allclose(V, Ve, atol=1e-9)
    assert np.linalg.norm(P[-1] - exact_path(P0, V0, K, times)[0][-1]) > 0.005  # the lift moves the ball


def test_lift_recovered_from_clean_data_and_ignored_without_estimate_lift():
    t = np.arange(30) * DT
    t_q = t[-1] + 0.4
    Pe, _ = exact_path(P0, V0, K, np.append(t, t_q), LIFT)
    # a vanishing prior: the lift as the data say
    fit = DragFit(estimate_lift=True, point_sd=1e-7, min_points_lift=5)
    for i, (ti, zi) in enumerate(zip(t, Pe[:-1])):
        fit.update(ti, zi)
        if i + 1 < 5:
            assert np.all(fit.lift == 0.0)  # held at zero until enough points
    np.testing.assert_allclose(fit.lift, LIFT, atol=1e-5)
    np.testing.assert_allclose(fit.predict(t_q)[0], Pe[-1], atol=5e-5)  # linearised between re-linearisations
    no_lift = feed(DragFit(), t, Pe[:-1])
    assert np.all(no_lift.lift == 0.0)
    assert np.linalg.norm(no_lift.predict(t_q)[0] - Pe[-1]) > 0.003


def test_lift_fit_matches_nonlinear_least_squares_with_its_prior():
    rng = np.random.default_rng(12)
    t = np.arange(30) * DT
    Pe, _ = exact_path(P0, V0, K, t, LIFT)
    Z = Pe + rng.normal(0.0, 0.002, Pe.shape)
    sd_point, sd_lift = 0.002, 0.02

    def residual(x):
        P, _ = simulate_drag(x[:3], x[3:6], t, K, lift=x[6:9])
        return np.concatenate([((P - Z) / sd_point).ravel(), x[6:9] / sd_lift])

    sol = least_squares(residual, np.concatenate([P0, V0, np.zeros(3)]) + 0.01, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    fit = feed(DragFit(estimate_lift=True, min_points_lift=3, point_sd=sd_point, lift_prior_sd=sd_lift,
                       relinearize_dv=0.0, relinearize_db=0.0), t, Z)
    p0, v0 = fit.initial_state
    np.testing.assert_allclose(p0, sol.x[:3], atol=1e-8)
    np.testing.assert_allclose(v0, sol.x[3:6], atol=1e-7)
    np.testing.assert_allclose(fit.lift, sol.x[6:9], atol=1e-7)
    # the prior matters here: without it the lift would sit elsewhere
    assert np.linalg.norm(sol.x[6:9]) < np.linalg.norm(LIFT) + 0.05


def test_lift_and_k_together_on_clean_data():
    t = np.arange(40) * DT
    Pe, _ = exact_path(P0, V0, 0.03, t, LIFT)
    fit = feed(DragFit(k=0.02, estimate_k=True, estimate_lift=True, point_sd=1e-7, min_points_lift=10,
                       relinearize_dv=0.0, relinearize_dk=0.0, relinearize_db=0.0), t, Pe)
    assert fit.k == pytest.approx(0.03, rel=1e-4)
    np.testing.assert_allclose(fit.lift, LIFT, atol=1e-4)


# The RK4 as it was written before the steps were factored out (k s hoisted), kept as the
# reference its bits are checked against.
def _rk4_ball_reference(p, v, duration: float, step: float, k: float, g: float, b: tuple = (0.0, 0.0, 0.0)):
    """Fixed-step RK4 of p'' = (0,0,-g) - k|v|v + b x v over ``duration`` (s, may be negative).

    Plain floats: for a 6-state ODE this beats numpy's per-call overhead.
    Returns (p, v) as tuples.
    """
    n = max(1, math.ceil(abs(duration) / step - 1e-9))
    h = duration / n
    h2, h6 = 0.5 * h, h / 6.0
    px, py, pz = p
    vx, vy, vz = v
    bx, by, bz = b
    sqrt = math.sqrt
    for _ in range(n):
        s = sqrt(vx * vx + vy * vy + vz * vz)
        a1x = -k * s * vx + by * vz - bz * vy
        a1y = -k * s * vy + bz * vx - bx * vz
        a1z = -g - k * s * vz + bx * vy - by * vx
        ux, uy, uz = vx + h2 * a1x, vy + h2 * a1y, vz + h2 * a1z
        s = sqrt(ux * ux + uy * uy + uz * uz)
        a2x = -k * s * ux + by * uz - bz * uy
        a2y = -k * s * uy + bz * ux - bx * uz
        a2z = -g - k * s * uz + bx * uy - by * ux
        wx, wy, wz = vx + h2 * a2x, vy + h2 * a2y, vz + h2 * a2z
        s = sqrt(wx * wx + wy * wy + wz * wz)
        a3x = -k * s * wx + by * wz - bz * wy
        a3y = -k * s * wy + bz * wx - bx * wz
        a3z = -g - k * s * wz + bx * wy - by * wx
        qx, qy, qz = vx + h * a3x, vy + h * a3y, vz + h * a3z
        s = sqrt(qx * qx + qy * qy + qz * qz)
        a4x = -k * s * qx + by * qz - bz * qy
        a4y = -k * s * qy + bz * qx - bx * qz
        a4z = -g - k * s * qz + bx * qy - by * qx
        # position stages: k1 = v, k2 = u, k3 = w, k4 = q
        px += h6 * (vx + 2.0 * (ux + wx) + qx)
        py += h6 * (vy + 2.0 * (uy + wy) + qy)
        pz += h6 * (vz + 2.0 * (uz + wz) + qz)
        vx += h6 * (a1x + 2.0 * (a2x + a3x) + a4x)
        vy += h6 * (a1y + 2.0 * (a2y + a3y) + a4y)
        vz += h6 * (a1z + 2.0 * (a2z + a3z) + a4z)
    return (px, py, pz), (vx, vy, vz)


def test_rk4_steps_give_the_bits_of_the_reference_rk4():
    """_rk4_ball (any span, with and without lift, k = 0, zero velocity components) and
    _rk4_steps' kept nodes (a step per node) against the RK4 written out as before."""
    from activecatch.estimation.drag_fit import _rk4_ball, _rk4_steps

    def bits(x):  # signed zeros told apart
        return np.array(x, dtype=float).tobytes()

    rng = np.random.default_rng(5)
    for trial in range(600):
        p, v = tuple(rng.normal(size=3)), rng.normal(scale=4.0, size=3)
        if trial % 7 == 0:  # a velocity component at (signed) zero
            v[trial % 3] = (0.0, -0.0)[trial % 2]
        v = tuple(v.tolist())
        b = (0.0, 0.0, 0.0) if trial % 3 else tuple(rng.normal(scale=0.5, size=3))  # mostly none (the default)
        k, step = float(rng.uniform(0.0, 0.05)) if trial % 5 else 0.0, 0.002
        span = float(rng.uniform(-0.3, 0.3))
        assert bits(_rk4_ball(p, v, span, step, k, G, b)) == bits(_rk4_ball_reference(p, v, span, step, k, G, b))
        nodes = [(p, v)]
        end = _rk4_steps(p, v, step, 7, k, G, b, nodes)
        ref = [(p, v)]
        for _ in range(7):
            ref.append(_rk4_ball_reference(*ref[-1], step, step, k, G, b))
        assert bits(nodes) == bits(ref) and bits(end) == bits(ref[-1])
