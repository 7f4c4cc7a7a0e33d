"""Tests of the FEG controllers (control/feg_controllers.py): hand-computed
laws, the Lyapunov function of A.2.1 on the nominal model, and closed-loop
runs in MuJoCo on the standalone feg.xml (2 kHz servo, 400 Hz adaptation)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from activecatch.control import feg_controllers as fc
from activecatch.control import feg_dynamics as fd

FEG_XML = str(Path(fd.__file__).resolve().parents[1] / "models" / "feg.xml")
SERVO_DT = 1.0 / fc.SERVO_HZ


def traj_3_17(t, w=5.0):
    """Trajectory 1 of 3.1.4 (eq. 3.17) and its derivatives."""
    w2 = 1.7 * w
    q = np.array([0.5 * np.cos(w * t), 0.5 * np.cos(w2 * t)])
    qd = np.array([-0.5 * w * np.sin(w * t), -0.5 * w2 * np.sin(w2 * t)])
    qdd = np.array([-0.5 * w * w * np.cos(w * t), -0.5 * w2 * w2 * np.cos(w2 * t)])
    return q, qd, qdd


def _a_true():
    return fd.parameter_vector(fd.FegParams.from_mjcf(mujoco.MjModel.from_xml_path(FEG_XML)))


def simulate_mujoco(ctrl, desired, q0, T, use_step=False):
    """Run ctrl on the standalone FEG at the 2 kHz servo rate; return times,
    errors q - q_d (before each step) and commanded torques."""
    m = mujoco.MjModel.from_xml_path(FEG_XML)
    m.opt.timestep = SERVO_DT
    d = mujoco.MjData(m)
    d.qpos[:] = q0
    mujoco.mj_forward(m, d)
    n = int(round(T / SERVO_DT))
    ts, errs, taus = np.arange(n) * SERVO_DT, np.zeros((n, 2)), np.zeros((n, 2))
    law = ctrl.step if use_step else ctrl.torque
    for k, t in enumerate(ts):
        q_d, qd_d, qdd_d = desired(t)
        tau = law(t, d.qpos.copy(), d.qvel.copy(), q_d, qd_d, qdd_d)
        errs[k], taus[k] = d.qpos - q_d, tau
        d.ctrl[:2] = tau  # the torque motors (the servo-mode actuators stay off)
        mujoco.mj_step(m, d)
    return ts, errs, taus, d


# --- laws by hand -------------------------------------------------------------------------------


def test_pd_law_by_hand_and_saturation():
    pd = fc.PDController(kp=[4.0, 3.0], kd=[0.1, 0.2])
    tau = pd.torque(0.0, [0.1, -0.05], [1.0, 0.5], [0.12, 0.0], [0.5, 0.0], [0.0, 0.0])
    np.testing.assert_allclose(tau, [-0.1 * 0.5 - 4.0 * (-0.02), -0.2 * 0.5 - 3.0 * (-0.05)])
    big = pd.torque(0.0, [1.0, -1.0], [0, 0], [0, 0], [0, 0], [0, 0])
    np.testing.assert_array_equal(big, [-0.5, 0.5])


def test_pid_integral_from_time_stamps():
    pid = fc.PIDController(kp=2.0, kd=0.0, ki=10.0)
    q_d = [0.0, 0.0]
    z = [0.0, 0.0]
    tau0 = pid.torque(1.0, [0.01, -0.02], z, q_d, z, z)
    np.testing.assert_allclose(tau0, [-0.02, 0.04])  # no integral yet
    tau1 = pid.torque(1.5, [0.01, -0.02], z, q_d, z, z)  # 0.5 s of the held error
    np.testing.assert_allclose(pid.integral, [0.005, -0.01])
    np.testing.assert_allclose(tau1, [-0.02 - 0.05, 0.04 + 0.1])
    pid.torque(100.0, [0.01, -0.02], z, q_d, z, z)  # windup is capped at tau_max / K_I
    np.testing.assert_allclose(pid.integral, [0.05, -0.05])
    with pytest.raises(ValueError, match="backwards"):
        pid.torque(99.0, [0.0, 0.0], z, q_d, z, z)
    pid.reset()
    np.testing.assert_array_equal(pid.integral, [0.0, 0.0])


def test_feedforward_law_by_hand():
    a = _a_true()
    ff = fc.FeedForwardController(a, kp=4.0, kd=0.08, lam=50.0, tau_max=np.inf)
    q, qd = np.array([0.3, -0.2]), np.array([0.5, -1.0])
    q_d, qd_d, qdd_d = np.array([0.31, -0.18]), np.array([0.4, -0.9]), np.array([3.0, -2.0])
    e, ed = q - q_d, qd - qd_d
    qdr, qddr = qd_d - 50.0 * e, qdd_d - 50.0 * ed
    expected = fd.regressor(q, qd, qdr, qddr) @ a - 0.08 * ed - 4.0 * e
    np.testing.assert_allclose(ff.torque(0.0, q, qd, q_d, qd_d, qdd_d), expected, rtol=1e-12)
    # on the desired trajectory it is the inverse dynamics (computed torque)
    np.testing.assert_allclose(
        ff.torque(0.0, q_d, qd_d, q_d, qd_d, qdd_d), fd.inverse_dynamics(q_d, qd_d, qdd_d, a), rtol=1e-12
    )


def test_adapt_integrates_the_law_and_step_runs_at_400_hz():
    ctrl = fc.SlotineLiAdaptiveController()
    args = ([0.3, -0.2], [0.5, -1.0], [0.31, -0.18], [0.4, -0.9], [3.0, -2.0])
    a0 = ctrl.adapt(2.0, *args)
    np.testing.assert_array_equal(a0, np.zeros(fd.N_PARAMS))  # first call starts the clock
    rate = ctrl.adaptation_rate(*args)
    e, ed = np.subtract(args[0], args[2]), np.subtract(args[1], args[3])
    s = ed + 50.0 * e
    Y = fd.regressor(args[0], args[1], np.array(args[3]) - 50.0 * e, np.array(args[4]) - 50.0 * ed)
    np.testing.assert_allclose(rate, -np.diag(fc.DEFAULT_GAMMA) @ Y.T @ s, rtol=1e-12)
    np.testing.assert_allclose(ctrl.adapt(2.0025, *args), 0.0025 * rate, rtol=1e-12)
    with pytest.raises(ValueError, match="backwards"):
        ctrl.adapt(2.0, *args)

    # step(): 2 kHz calls, the estimate moves only on the 400 Hz ticks (every 5th call)
    ctrl = fc.SlotineLiAdaptiveController()
    changed, last = [], ctrl.a_hat.copy()
    for k in range(21):
        ctrl.step(k * SERVO_DT, *args)
        changed.append(not np.array_equal(ctrl.a_hat, last))
        last = ctrl.a_hat.copy()
    assert [k for k, c in enumerate(changed) if c] == [5, 10, 15, 20]
    np.testing.assert_allclose(ctrl.a_hat, 4 * 0.0025 * rate, rtol=1e-9)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.a_hat, np.zeros(fd.N_PARAMS))


def test_thesis_gamma_order_and_scale():
    assert fc.THESIS_GAMMA[6] == 112.28 and len(fc.THESIS_GAMMA) == fd.N_PARAMS  # m2 g d entry
    np.testing.assert_allclose(fc.DEFAULT_GAMMA, fc.GAMMA_SCALE * np.array(fc.THESIS_GAMMA))
    ctrl = fc.SlotineLiAdaptiveController()
    np.testing.assert_allclose(np.diag(ctrl.gamma), fc.DEFAULT_GAMMA)
    assert ctrl.lam == 50.0


def test_bad_input_raises():
    pd = fc.PDController()
    z = [0.0, 0.0]
    with pytest.raises(ValueError, match="q must be"):
        pd.torque(0.0, [0.0, np.nan], z, z, z, z)
    with pytest.raises(ValueError, match="q_d must be"):
        pd.torque(0.0, z, z, [0.0], z, z)
    with pytest.raises(ValueError, match="time"):
        pd.torque(np.inf, z, z, z, z, z)
    with pytest.raises(ValueError, match="kp"):
        fc.PDController(kp=-1.0)
    with pytest.raises(ValueError, match="tau_max"):
        fc.PDController(tau_max=0.0)
    with pytest.raises(ValueError, match="a_hat"):
        fc.FeedForwardController(np.zeros(10))
    with pytest.raises(ValueError, match="positive definite"):
        fc.SlotineLiAdaptiveController(gamma=-np.ones(fd.N_PARAMS))
    with pytest.raises(ValueError, match="lam"):
        fc.SlotineLiAdaptiveController(lam=0.0)


# --- Lyapunov function on the nominal model (A.2.1) ---------------------------------------------

EPS = 0.05  # rad/s, smooth Coulomb sign in plant and regressor (monotone: friction stays dissipative)


def _closed_loop_nominal(ctrl, a_true, q0, T, dt):
    """RK4 on (q, q', a^) with the continuous laws: plant = the analytic model
    (no unmodelled effects), tau = Y a^ - K_D q~' - K_P q~ unsaturated,
    a^' = -Gamma Y^T s."""

    def f(t, x):
        q, qd, ah = x[:2], x[2:4], x[4:]
        q_d, qd_d, qdd_d = traj_3_17(t)
        ctrl.a_hat = ah
        tau = ctrl.unsaturated_torque(t, q, qd, q_d, qd_d, qdd_d)
        qdd = fd.forward_dynamics(q, qd, tau, a_true, coulomb_eps=EPS)
        return np.concatenate([qd, qdd, ctrl.adaptation_rate(q, qd, q_d, qd_d, qdd_d)])

    x = np.concatenate([q0, traj_3_17(0.0)[1], ctrl.a0])
    n = int(round(T / dt))
    xs = [x]
    for k in range(n):
        t = k * dt
        k1 = f(t, x)
        k2 = f(t + dt / 2, x + dt / 2 * k1)
        k3 = f(t + dt / 2, x + dt / 2 * k2)
        k4 = f(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
    return np.arange(n + 1) * dt, np.array(xs)


def _lyapunov_terms(ctrl, a_true, t, x, full):
    q, qd, ah = x[:2], x[2:4], x[4:]
    q_d, qd_d, _ = traj_3_17(t)
    e, ed = q - q_d, qd - qd_d
    s = ed + ctrl.lam * e
    at = ah - a_true
    V = 0.5 * s @ fd.mass_matrix(q, a_true) @ s + 0.5 * at @ np.linalg.solve(ctrl.gamma, at)
    if full:
        V += 0.5 * e @ ((ctrl.kp + ctrl.lam * ctrl.kd) * e)
    # predicted V' (A.18, plus the dissipation of viscous and smooth-Coulomb friction)
    qdr = qd - s
    fric = a_true[9:11] * s + a_true[7:9] * (np.tanh(qd / EPS) - np.tanh(qdr / EPS))
    if full:
        Vdot = -ed @ (ctrl.kd * ed) - ctrl.lam * e @ (ctrl.kp * e) - s @ fric
    else:
        Vdot = -s @ (ctrl.kd * s) - s @ fric
    return V, Vdot


@pytest.mark.parametrize(
    "kp, full",
    [
        (4.0, False),  # K_P = lambda K_D: eq. 3.8, V = 1/2 s^T H s + 1/2 a~^T Gamma^-1 a~
        (10.0, True),  # K_P > lambda K_D: eq. 3.16, V of A.14 with 1/2 q~^T (K_P + lambda K_D) q~
    ],
)
def test_lyapunov_nonincreasing_on_nominal_model(kp, full):
    a_true = _a_true()
    ctrl = fc.SlotineLiAdaptiveController(kp=kp, kd=0.08, lam=50.0, tau_max=np.inf, coulomb_eps=EPS)
    q0 = traj_3_17(0.0)[0] + [0.05, -0.04]
    dt = 2e-4
    ts, xs = _closed_loop_nominal(ctrl, a_true, q0, 0.6, dt)
    V, Vdot = np.array([_lyapunov_terms(ctrl, a_true, t, x, full) for t, x in zip(ts, xs)]).T
    assert np.all(Vdot <= 1e-15)
    if full:  # the controller's own diagnostic is the same V (A.14)
        ctrl.a_hat = xs[-1, 4:]
        q_d, qd_d, _ = traj_3_17(ts[-1])
        assert ctrl.lyapunov(xs[-1, :2], xs[-1, 2:4], q_d, qd_d, a_true) == pytest.approx(V[-1], rel=1e-12)
    assert np.all(np.diff(V) <= 1e-12 * V[0])
    # V' along the solution is the predicted one (a wrong sign in C, G or the adaptation breaks this)
    V_pred = V[0] + np.concatenate([[0.0], np.cumsum(0.5 * (Vdot[1:] + Vdot[:-1]) * dt)])
    np.testing.assert_allclose(V, V_pred, atol=1e-3 * (V[0] - V[-1]))
    assert V[-1] < 0.9 * V[0]
    # and the tracking error is driven down
    e_end = xs[-1, :2] - traj_3_17(ts[-1])[0]
    assert np.linalg.norm(e_end) < 0.1 * np.linalg.norm(xs[0, :2] - traj_3_17(0.0)[0])


def test_adaptation_sign_matters_for_lyapunov():
    """Flipping the adaptation law's sign (the damage of eq. 3.12 aside) makes V grow."""
    a_true = _a_true()
    ctrl = fc.SlotineLiAdaptiveController(kp=4.0, kd=0.08, tau_max=np.inf, coulomb_eps=EPS)
    ctrl.gamma = -ctrl.gamma  # a^' = +Gamma Y^T s, bypassing the SPD check on purpose
    q0 = traj_3_17(0.0)[0] + [0.05, -0.04]
    ts, xs = _closed_loop_nominal(ctrl, a_true, q0, 0.05, 2e-4)
    ctrl.gamma = -ctrl.gamma
    V = np.array([_lyapunov_terms(ctrl, a_true, t, x, False)[0] for t, x in zip(ts, xs)])
    assert np.any(np.diff(V) > 1e-6 * V[0])


# --- MuJoCo twin --------------------------------------------------------------------------------


def test_pd_holds_a_set_point_in_mujoco():
    a = _a_true()
    q_set = np.array([0.3, -0.2])
    z = np.zeros(2)
    pd = fc.PDController()
    ts, errs, taus, d = simulate_mujoco(pd, lambda t: (q_set, z, z), [0.0, 0.0], 1.5)
    # steady state: K_P e = -G(q_set + e), within the Coulomb band |e| <= D_s / K_P
    e_pred = np.zeros(2)
    for _ in range(20):
        e_pred = -fd.gravity_vector(q_set + e_pred, a) / pd.kp
    band = a[7:9] / pd.kp
    assert e_pred[0] < -0.015  # gravity sags the tilt noticeably
    np.testing.assert_array_less(np.abs(errs[-1] - e_pred), band + 1e-4)
    np.testing.assert_array_less(np.abs(errs[-200:] - errs[-1]).max(axis=0), 1e-4)  # at rest
    assert np.abs(d.qvel).max() < 1e-3
    assert np.abs(taus).max() <= fc.TAU_MAX


def test_pid_removes_the_gravity_sag_in_mujoco():
    q_set = np.array([0.3, -0.2])
    z = np.zeros(2)
    _, errs, taus, _ = simulate_mujoco(fc.PIDController(), lambda t: (q_set, z, z), [0.0, 0.0], 2.0)
    assert np.abs(errs[-1]).max() < 2e-3
    assert np.abs(taus).max() <= fc.TAU_MAX


def test_saturation_respected_on_a_large_step():
    z = np.zeros(2)
    for ctrl, use_step in ((fc.PDController(), False), (fc.SlotineLiAdaptiveController(), True)):
        _, _, taus, _ = simulate_mujoco(ctrl, lambda t: (np.array([1.2, -0.7]), z, z), [-0.5, 0.6], 0.3, use_step)
        assert np.abs(taus).max() == pytest.approx(fc.TAU_MAX)  # the limit is reached ...
        assert np.all(np.abs(taus) <= fc.TAU_MAX)  # ... and never exceeded


def _rms_after(ts, errs, t0=1.0):
    late = ts >= t0
    return np.sqrt(np.mean(errs[late] ** 2, axis=0))


def test_adaptive_beats_pd_on_trajectory_3_17_in_mujoco():
    q0 = traj_3_17(0.0)[0]
    T = 2.5
    ts, e_pd, _, _ = simulate_mujoco(fc.PDController(), traj_3_17, q0, T)
    ad = fc.SlotineLiAdaptiveController()  # same PD gains, a^(0) = 0: no initial knowledge (3.1.4)
    ts, e_ad, tau_ad, _ = simulate_mujoco(ad, traj_3_17, q0, T, use_step=True)
    rms_pd, rms_ad = _rms_after(ts, e_pd), _rms_after(ts, e_ad)
    # the thesis reports ~4x; require at least 4x overall and 1.5x on each joint
    assert np.linalg.norm(rms_pd) > 4.0 * np.linalg.norm(rms_ad)
    np.testing.assert_array_less(1.5 * rms_ad, rms_pd)
    assert np.all(np.abs(tau_ad) <= fc.TAU_MAX)
    # the gravity estimate m2 g d has adapted toward its true value
    assert ad.a_hat[6] == pytest.approx(_a_true()[6], rel=0.3)


def test_feedforward_with_true_parameters_tracks_in_mujoco():
    q0 = traj_3_17(0.0)[0]
    ts, e_pd, _, _ = simulate_mujoco(fc.PDController(), traj_3_17, q0, 1.5)
    ts, e_ff, _, _ = simulate_mujoco(fc.FeedForwardController(_a_true()), traj_3_17, q0, 1.5)
    np.testing.assert_array_less(10.0 * _rms_after(ts, e_ff, 0.5), _rms_after(ts, e_pd, 0.5))


@pytest.mark.parametrize("full_gamma", [False, True])
def test_eye_block_adaptation_is_adapt_bit_for_bit(full_gamma):
    """_adapt_at with the reference in plain floats (the 400 Hz eye block's path, np.dot
    products) against adapt() with arrays and ``@``, on random states."""
    rng = np.random.default_rng(6)
    gamma = np.array(fc.DEFAULT_GAMMA) * rng.uniform(0.5, 2.0)
    if full_gamma:
        A = rng.normal(0, 0.1, (fd.N_PARAMS, fd.N_PARAMS))
        gamma = np.diag(gamma) + A @ A.T
    a, b = (fc.SlotineLiAdaptiveController(gamma=gamma) for _ in range(2))
    t = 1.0
    for _ in range(300):
        q, qd, q_d, qd_d, qdd_d = (rng.normal(0, 1, 2) * 10.0 ** rng.integers(-3, 2) for _ in range(5))
        if rng.random() < 0.2:
            q_d, qd_d, qdd_d = q.copy(), qd.copy(), np.zeros(2)  # holding: exact zeros in Y and s
        t += float(rng.choice([0.0, 0.0025, rng.uniform(1e-4, 0.01)]))
        a.adapt(t, q, qd, q_d, qd_d, qdd_d)
        lam = b.lam
        e1, e2, ed1, ed2 = q[0] - q_d[0], q[1] - q_d[1], qd[0] - qd_d[0], qd[1] - qd_d[1]
        Y = b._adapt_at(t, q.tolist(), qd.tolist(), (qd_d[0] - lam * e1, qd_d[1] - lam * e2),
                        (qdd_d[0] - lam * ed1, qdd_d[1] - lam * ed2), np.array([ed1 + lam * e1, ed2 + lam * e2]))
        assert b.a_hat.tobytes() == a.a_hat.tobytes()
        Y_ref = fd.regressor(q, qd, qd_d - lam * (q - q_d), qdd_d - lam * (qd - qd_d))
        assert Y.tobytes() == Y_ref.tobytes()
        assert np.dot(Y, b.a_hat).tobytes() == (Y_ref @ a.a_hat).tobytes()
