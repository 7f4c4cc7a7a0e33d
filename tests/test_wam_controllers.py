"""Tests of the WAM controllers (control/wam_controllers.py): the laws by
hand, saturation, the projection, the Lyapunov function of A.2.1 on the
nominal model (own integration), the Cartesian-to-joint mapping, and runs in
the twin (torque mode at 200 Hz, quantised sensors): tracking a catching-like
Cartesian move against PD, and picking up a held ball's mass."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from activecatch.config import DEFAULT
from activecatch.control import wam_controllers as wc
from activecatch.control import wam_dynamics as wd
from activecatch.control.hold import FEG_HOLD_GAINS, TALON_HOLD_GAINS
from activecatch.kinematics import wam, wam_ik
from activecatch.planning.paths import CubicPath
from activecatch.sim.scene import SCENE_XML
from activecatch.sim.twin import TALON_OPEN, WAM_HOME, Twin

TRUE = wd.WamParams.from_mjcf(wd.load_wam_model())
A_TRUE = wc.parameters_of(TRUE)
Z4 = np.zeros(4)


@pytest.fixture(scope="module")
def gamma():
    return wc.default_gamma()


# --- laws by hand -------------------------------------------------------------------------------


def test_pd_law_by_hand_gravity_compensation_and_saturation():
    pd = wc.WamPDController(None, kp=[100.0, 200.0, 50.0, 40.0], kd=[10.0, 5.0, 2.0, 1.0])
    q, qd = np.array([0.1, 0.2, -0.1, 1.0]), np.array([1.0, -1.0, 0.5, 0.0])
    q_d, qd_d = np.array([0.12, 0.2, 0.0, 1.05]), Z4
    tau = pd.torque(0.0, q, qd, q_d, qd_d, Z4)
    np.testing.assert_allclose(tau, [-10.0 + 2.0, 5.0, -1.0 + 5.0, 2.0])
    g = wc.WamPDController(wd.WamModel(TRUE))
    np.testing.assert_allclose(g.torque(0.0, WAM_HOME, Z4, WAM_HOME, Z4, Z4),
                               wd.WamModel(TRUE).gravity_torque(WAM_HOME), atol=1e-12)
    big = g.torque(0.0, WAM_HOME + 1.0, Z4, WAM_HOME, Z4, Z4)
    np.testing.assert_array_equal(big, -np.array(wc.TAU_MAX))
    with pytest.raises(ValueError):
        g.torque(0.0, [0.0, 0.0], Z4, WAM_HOME, Z4, Z4)
    with pytest.raises(ValueError):
        g.torque(np.nan, WAM_HOME, Z4, WAM_HOME, Z4, Z4)


def test_adaptive_law_by_hand(gamma):
    ctrl = wc.WamAdaptiveController(A_TRUE, gamma=gamma, coulomb_eps=0.0, tau_max=np.inf)
    rng = np.random.default_rng(0)
    q, qd, q_d, qd_d, qdd_d = (rng.uniform(-1, 1, 4) for _ in range(5))
    lam = ctrl.lam
    e, ed = q - q_d, qd - qd_d
    qr, qrr = qd_d - lam * e, qdd_d - lam * ed
    s = ed + lam * e
    arm = wd.WamModel(TRUE)
    # with the true parameters, Y a^ is the model's Slotine-Li torque (eq. 3.13)
    expected = arm.slotine_li_torque(q, qd, qr, qrr) - ctrl.kd * ed - ctrl.kp * e
    np.testing.assert_allclose(ctrl.torque(0.0, q, qd, q_d, qd_d, qdd_d), expected, atol=1e-10)
    # a^' = -Gamma Y^T s
    Y = wc.controller_regressor(q, qd, qr, qrr)
    np.testing.assert_allclose(ctrl.adaptation_rate(q, qd, q_d, qd_d, qdd_d), -gamma * (Y.T @ s), rtol=1e-12)
    # adapt: the first call starts the clock; the next integrates over dt
    np.testing.assert_array_equal(ctrl.adapt(1.0, q, qd, q_d, qd_d, qdd_d), A_TRUE)
    ctrl.set_adaptation_gain(3.0)
    a = ctrl.adapt(1.005, q, qd, q_d, qd_d, qdd_d)
    np.testing.assert_allclose(a, np.clip(A_TRUE - 0.005 * 3.0 * gamma * (Y.T @ s), ctrl.lo, ctrl.hi), rtol=1e-12)
    with pytest.raises(ValueError, match="backwards"):
        ctrl.adapt(0.5, q, qd, q_d, qd_d, qdd_d)
    ctrl.set_adaptation_gain(0.0)  # frozen: the feed-forward controller of 3.1.2
    np.testing.assert_array_equal(ctrl.adapt(2.0, q, qd, q_d, qd_d, qdd_d), a)
    with pytest.raises(ValueError):
        ctrl.set_adaptation_gain(-1.0)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.a_hat, A_TRUE)
    assert ctrl.adaptation_gain == 1.0


def test_projection_keeps_estimates_in_bounds_and_only_selected_entries_adapt(gamma):
    mask = np.zeros(wc.N_PARAMS, dtype=bool)
    mask[wc.PAYLOAD] = True
    ctrl = wc.WamAdaptiveController(A_TRUE, gamma=gamma, adapt=mask)
    ctrl.set_adaptation_gain(1e6)
    q_d = WAM_HOME
    # the arm hangs 0.1 rad below its set point for a while: the payload
    # estimate grows until the box stops it; a payload can never turn negative
    for k in range(50):
        ctrl.adapt(k * 0.005, q_d + np.array([0.0, 0.1, 0.0, 0.1]), Z4, q_d, Z4, Z4)
    assert ctrl.payload_mass == pytest.approx(ctrl.hi[wc.PAYLOAD])
    np.testing.assert_array_equal(ctrl.a_hat[:wc.PAYLOAD], A_TRUE[:wc.PAYLOAD])
    for k in range(50, 100):
        ctrl.adapt(k * 0.005, q_d - np.array([0.0, 0.1, 0.0, 0.1]), Z4, q_d, Z4, Z4)
    assert ctrl.payload_mass == 0.0
    lo, hi = wc.default_bounds(A_TRUE)
    friction = [i for i, n in enumerate(wc.PARAM_NAMES) if n.startswith(("viscous", "coulomb", "armature"))]
    assert np.all(lo[friction] == 0.0) and np.all(lo <= A_TRUE) and np.all(A_TRUE <= hi)
    with pytest.raises(ValueError, match="within the bounds"):
        wc.WamAdaptiveController(A_TRUE, gamma=gamma, bounds=(A_TRUE + 1.0, A_TRUE + 2.0))


def test_saturation_respected(gamma):
    ctrl = wc.WamAdaptiveController(A_TRUE, gamma=gamma)
    tau = ctrl.step(0.0, WAM_HOME, Z4, WAM_HOME + np.array([1.0, -1.0, 1.0, -1.0]), Z4, Z4)
    np.testing.assert_array_equal(np.abs(tau), wc.TAU_MAX)
    assert np.all(np.abs(ctrl.unsaturated_torque(0.0, WAM_HOME, Z4, WAM_HOME + 1.0, Z4, Z4)) > wc.TAU_MAX)


# --- Lyapunov function on the nominal model (A.2.1) ---------------------------------------------


def test_lyapunov_function_is_non_increasing_on_the_nominal_model(gamma):
    """Plant: the model itself (with viscous and smooth Coulomb friction),
    integrated with RK4 together with the continuous adaptation law; no
    saturation, no projection; a poor initial estimate."""
    eps = 0.05
    plant_params = wd.WamParams(TRUE.mass, TRUE.first_moment, TRUE.inertia, TRUE.armature, TRUE.viscous,
                                np.array([1.0, 1.0, 0.5, 0.3]))
    plant = wd.WamModel(plant_params, coulomb_eps=eps)
    a_true = wc.parameters_of(plant_params)
    rng = np.random.default_rng(1)
    a0 = a_true * rng.uniform(0.3, 1.7, wc.N_PARAMS)
    a0[wc.PAYLOAD] = 0.0
    huge = (np.full(wc.N_PARAMS, -1e9), np.full(wc.N_PARAMS, 1e9))
    ctrl = wc.WamAdaptiveController(a0, gamma=gamma, bounds=huge, tau_max=np.inf, coulomb_eps=eps)
    ctrl.set_adaptation_gain(wc.CATCH_GAIN_SCALE)

    def desired(t):
        w = np.array([3.0, 4.0, 5.0, 6.0])
        return (WAM_HOME + 0.3 * np.sin(w * t), 0.3 * w * np.cos(w * t), -0.3 * w * w * np.sin(w * t))

    def f(t, x):
        q, qd, a = x[:4], x[4:8], x[8:]
        ctrl.a_hat = a
        q_d, qd_d, qdd_d = desired(t)
        tau = ctrl.unsaturated_torque(t, q, qd, q_d, qd_d, qdd_d)
        return np.concatenate((qd, plant.forward_dynamics(q, qd, tau), ctrl.adaptation_rate(q, qd, q_d, qd_d, qdd_d)))

    def V(t, x):
        ctrl.a_hat = x[8:]
        q_d, qd_d, _ = desired(t)
        return ctrl.lyapunov(x[:4], x[4:8], q_d, qd_d, a_true, plant.mass_matrix(x[:4]))

    x = np.concatenate((WAM_HOME + np.array([0.05, -0.05, 0.05, 0.05]), Z4, a0))
    dt, t = 1e-3, 0.0
    vs = [V(t, x)]
    for _ in range(600):
        k1 = f(t, x)
        k2 = f(t + dt / 2, x + dt / 2 * k1)
        k3 = f(t + dt / 2, x + dt / 2 * k2)
        k4 = f(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        vs.append(V(t, x))
    vs = np.array(vs)
    assert np.all(np.diff(vs) <= 1e-9 * vs[0])
    assert vs[-1] < 0.7 * vs[0]  # and it does decrease
    # the tracking error shrinks
    assert np.linalg.norm(x[:4] - desired(t)[0]) < 0.02


# --- Cartesian paths to joint space -------------------------------------------------------------


def test_cartesian_to_joint_desired_round_trip():
    rng = np.random.default_rng(2)
    for _ in range(10):
        q_true = WAM_HOME + rng.uniform(-0.4, 0.4, 4)
        qd_true, qdd_true = rng.uniform(-1, 1, 4), rng.uniform(-5, 5, 4)
        p, J, Jd = wd.endpoint_state(q_true, qd_true)
        v, a = J @ qd_true, J @ qdd_true + Jd @ qd_true
        out = wc.cartesian_to_joint_desired(WAM_HOME, p, v, a, q_true + rng.uniform(-0.02, 0.02, 4))
        assert out.success and out.error < 1e-7
        np.testing.assert_allclose(wam.endpoint(out.q), p, atol=1e-7)
        p2, J2, Jd2 = wd.endpoint_state(out.q, out.qd)
        np.testing.assert_allclose(J2 @ out.qd, v, atol=1e-9)
        np.testing.assert_allclose(J2 @ out.qdd + Jd2 @ out.qd, a, atol=1e-8)
        # minimum norm: no null-space component, as wam_ik.joint_velocity
        np.testing.assert_allclose(out.qd, wam_ik.joint_velocity(out.q, v), atol=1e-9)
    far = wc.cartesian_to_joint_desired(WAM_HOME, [3.0, 0.0, 0.0], np.zeros(3), np.zeros(3))
    assert not far.success and np.all(np.isfinite(far.q))
    np.testing.assert_array_equal(far.qd, Z4)
    with pytest.raises(ValueError):
        wc.cartesian_to_joint_desired(WAM_HOME, [0.1, np.nan, 0.0], np.zeros(3), np.zeros(3))


def test_joint_position_for_is_the_position_part_of_cartesian_to_joint_desired():
    rng = np.random.default_rng(5)
    for _ in range(20):
        q_true = WAM_HOME + rng.uniform(-0.8, 0.8, 4)
        p = wam.endpoint(q_true) + rng.uniform(-0.05, 0.05, 3)
        seed = q_true + rng.uniform(-0.1, 0.1, 4)
        full = wc.cartesian_to_joint_desired(WAM_HOME, p, np.zeros(3), np.zeros(3), seed)
        q, ok = wc.joint_position_for(WAM_HOME, p, seed)
        assert ok == full.success
        np.testing.assert_array_equal(q, full.q)
    q, ok = wc.joint_position_for(WAM_HOME, [3.0, 0.0, 0.0])  # out of reach
    assert not ok and np.all(np.isfinite(q))
    with pytest.raises(ValueError):
        wc.joint_position_for(WAM_HOME, [0.1, np.inf, 0.0])


def test_mapper_gives_a_consistent_joint_path():
    p0 = wam.endpoint(WAM_HOME)
    path = CubicPath.build(0.0, p0, np.zeros(3), 0.4, p0 + [0.0, 0.45, -0.2], [0.0, 1.69, -0.75])
    mapper = wc.CartesianJointMapper(WAM_HOME)
    dt = 1.0 / wc.CONTROL_HZ
    outs = [mapper.update(k * dt, *path.sample(k * dt)) for k in range(81)]
    assert all(o.success for o in outs)
    q = np.array([o.q for o in outs])
    qd = np.array([o.qd for o in outs])
    qdd = np.array([o.qdd for o in outs])
    # one consistent path, to the O(dt^2) of central differences
    np.testing.assert_allclose((q[2:] - q[:-2]) / (2 * dt), qd[1:-1], atol=2e-3)
    np.testing.assert_allclose((qd[2:] - qd[:-2]) / (2 * dt), qdd[1:-1], atol=0.05)


# --- the twin -----------------------------------------------------------------------------------


def catching_cycle(t0, p0):
    """A catching-like move (4.5.2): 0.5 m in 0.4 s from rest to a velocity
    match (1.5x the mean speed; peak 9.4 m/s^2), braking to rest in 0.2 s,
    a rest-to-rest return in 0.6 s and 0.2 s of hold. Returns the segments
    and the end time."""
    d, T, Td = np.array([0.0, 0.45, -0.2]), 0.4, 0.2
    p1, v1 = p0 + d, 1.5 * d / T
    p2 = p1 + v1 * Td / 2
    segs = [CubicPath.build(t0, p0, np.zeros(3), t0 + T, p1, v1),
            CubicPath.build(t0 + T, p1, v1, t0 + T + Td, p2, np.zeros(3)),
            CubicPath.build(t0 + T + Td, p2, np.zeros(3), t0 + T + Td + 0.6, p0, np.zeros(3))]
    return segs, t0 + T + Td + 0.8


def run_in_twin(ctrl, n_cycles=2, model=None, hz=wc.CONTROL_HZ):
    """Run ``ctrl`` at ``hz`` (200) in the twin (torque mode, quantised sensors)
    on ``n_cycles`` catching cycles after 0.2 s of hold. Returns the log
    (t, |end-point error| in m, max |tau|, max |tau| / limit) and the cycles."""
    twin = Twin(model=model)
    twin.hand.command_servo(TALON_OPEN, np.zeros(3), TALON_HOLD_GAINS["kp"], TALON_HOLD_GAINS["kd"])
    for g in twin.gimbals:
        g.command_servo(g.true_q(), np.zeros(2), FEG_HOLD_GAINS["kp"], FEG_HOLD_GAINS["kd"])
    p0 = wam.endpoint(WAM_HOME)
    cycles, t_end = [], 0.2
    for _ in range(n_cycles):
        segs, t_end = catching_cycle(t_end, p0)
        cycles.append(segs)
    segments = [s for c in cycles for s in c]
    mapper = wc.CartesianJointMapper(WAM_HOME)
    log = []

    def arm_block(t):
        state = twin.arm.read()
        seg = next((s for s in segments if s.t1 <= t < s.t2), None)
        p_d, v_d, a_d = seg.sample(t) if seg is not None else (p0, np.zeros(3), np.zeros(3))
        jd = mapper.update(t, p_d, v_d, a_d)
        assert jd.success
        tau = ctrl.step(t, state.q, state.qd, jd.q, jd.qd, jd.qdd)
        twin.arm.command(tau)
        err = np.linalg.norm(wam.endpoint(twin.arm.true_q()) - p_d)
        log.append((t, err, np.max(np.abs(tau)), np.max(np.abs(tau) / twin.arm.torque_limit)))

    twin.loop.add_block("arm", hz, arm_block)
    twin.loop.run_until(t_end)
    return np.array(log), cycles


def move_errors(log, cycle):
    """Max end-point error over the outward catching move of a cycle and
    over its last 0.2 s (the vital part, 5.1)."""
    t, err = log[:, 0], log[:, 1]
    a, b = cycle[0].t1, cycle[0].t2
    return err[(t >= a) & (t < b)].max(), err[(t >= b - 0.2) & (t < b)].max()


@pytest.fixture(scope="module")
def twin_runs(gamma):
    """PD with the true gravity (the best PD can do) and the adaptive
    controller starting with no knowledge of the arm (a^(0) = 0, as 3.1.4)
    with the catch gains (4.1.2), on the same two catching cycles."""
    pd = wc.WamPDController(wd.WamModel(TRUE))
    ad = wc.WamAdaptiveController(np.zeros(wc.N_PARAMS), gamma=gamma, bounds=wc.default_bounds(None))
    ad.set_adaptation_gain(wc.CATCH_GAIN_SCALE)
    return run_in_twin(pd), run_in_twin(ad)


def test_adaptive_tracks_a_catching_move_within_1cm_and_beats_pd(twin_runs):
    (log_pd, cycles), (log_ad, _) = twin_runs
    pd_all, pd_late = move_errors(log_pd, cycles[1])
    first_all, _ = move_errors(log_ad, cycles[0])
    ad_all, ad_late = move_errors(log_ad, cycles[1])
    # thesis 5.1-5.2: within ~2.5 cm at the start, within 1 cm in the vital later part
    assert first_all < 0.025
    assert ad_late < 0.01
    # after ~1.2 s of adaptation the adaptive controller is clearly better than PD
    assert ad_late < 0.4 * pd_late
    assert ad_all < 0.5 * pd_all


def test_twin_runs_respect_the_motor_limits(twin_runs):
    for log, _ in twin_runs:
        assert np.all(log[:, 3] <= 1.0 + 1e-12)


def test_gains_at_keep_the_200_hz_gains_per_tick_on_slower_loops():
    """gains_at: the defaults at 200 Hz and faster; slower, every gain per tick is the 200 Hz one,
    and lambda keeps under A.20's sampling bound nu_s / 5."""
    g200 = wc.gains_at(200.0)
    assert (g200.lam, g200.kd, g200.kp, g200.gamma_scale) == (wc.DEFAULT_LAMBDA, wc.DEFAULT_KD, wc.DEFAULT_KP, 1.0)
    assert np.array_equal(g200.gamma(), wc.default_gamma())
    g400 = wc.gains_at(400.0)
    assert (g400.lam, g400.kd, g400.kp) == (g200.lam, g200.kd, g200.kp)
    for hz in (150.0, 100.0, 50.0, 13.0):
        g, dt, dt0 = wc.gains_at(hz), 1.0 / hz, 1.0 / 200.0
        assert g.lam * dt == pytest.approx(g200.lam * dt0)
        assert np.allclose(np.array(g.kd) * dt, np.array(g200.kd) * dt0)
        assert np.allclose(np.array(g.kp) * dt**2, np.array(g200.kp) * dt0**2)
        assert np.allclose(g.gamma() * dt, g200.gamma() * dt0)
        assert g.lam <= hz / 5.0
    for bad in (0.0, -100.0, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            wc.gains_at(bad)


@pytest.fixture(scope="module")
def runs_at_100_hz():
    """The adaptive controller from the true parameters (as a catch starts from the model prior,
    adaptation gains x1) on the same two catching cycles at 100 Hz, with the 200 Hz gains and with
    ``gains_at(100)``."""
    logs = []
    for gains in (wc.gains_at(200.0), wc.gains_at(100.0)):
        ctrl = wc.WamAdaptiveController(A_TRUE, kp=gains.kp, kd=gains.kd, lam=gains.lam, gamma=gains.gamma())
        logs.append(run_in_twin(ctrl, hz=100.0))
    return logs


def test_a_100_hz_loop_tracks_with_its_own_gains_and_not_with_the_200_hz_ones(runs_at_100_hz):
    (log_200, cycles), (log_100, _) = runs_at_100_hz
    # measured: the 200 Hz gains go unstable in the second cycle (34 cm off, every motor at its limit);
    # the scaled gains stay within 3 mm in its last 0.2 s and use under a third of the motors' torque
    assert move_errors(log_200, cycles[1])[1] > 0.05
    assert move_errors(log_100, cycles[1])[1] < 0.01
    assert np.all(log_100[:, 3] < 0.6)


def _scene_with_held_ball(mass, radius):
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    ball = spec.body("talon_palm").add_body(name="held_ball", pos=[0.0, 0.0, 0.16196])  # grasp centre
    ball.mass, ball.inertia, ball.ipos, ball.explicitinertial = mass, [0.4 * mass * radius**2] * 3, [0, 0, 0], True
    return spec.compile()


def test_adaptation_picks_up_a_held_balls_mass(gamma):
    """The arm's own parameters known (the prior), the payload estimate
    starts at zero; one catching cycle with the ball held at the grasp centre
    at the catch gains (dynamic weighing, as 3.5's sorting by weight)."""
    m, r = DEFAULT.ball.mass, DEFAULT.ball.radius
    mask = np.zeros(wc.N_PARAMS, dtype=bool)
    mask[wc.PAYLOAD] = True
    estimates = []
    for held in (m, 0.0):
        ctrl = wc.WamAdaptiveController(A_TRUE, gamma=gamma, adapt=mask)
        ctrl.set_adaptation_gain(wc.CATCH_GAIN_SCALE)
        run_in_twin(ctrl, n_cycles=1, model=_scene_with_held_ball(held, r) if held > 0 else None)
        estimates.append(ctrl.payload_mass)
    # measured: 0.046 kg with the 0.057 kg ball, 0.005 kg without (the
    # quantised, lagging velocity estimate biases it by a few grams)
    assert estimates[0] == pytest.approx(m, abs=0.02)
    assert estimates[1] < 0.015
    assert estimates[0] - estimates[1] > 0.6 * m


def test_damped_jjt_shortcut_matches_the_eigenvalue_test():
    """_damped_jjt settles "far from a singularity" with a determinant/trace bound on
    the smallest eigenvalue; it damps exactly where the eigen-solver says to, random
    and near-singular Jacobians alike."""
    from activecatch.control.wam_controllers import _damped_jjt

    rng = np.random.default_rng(3)
    n_damped = 0
    for k in range(3000):
        J = rng.normal(size=(3, 4)) * rng.uniform(0.01, 1.0)
        if k % 3 == 0:  # rows nearly dependent
            J[2] = J[1] * rng.uniform(0.5, 2.0) + rng.normal(size=4) * rng.uniform(0.0, 0.05)
        JJ = J @ J.T
        s2 = float(np.linalg.eigvalsh(JJ)[0])
        want = JJ.copy()
        if s2 < 1e-4:
            want[np.diag_indices(3)] += 1e-4 - max(s2, 0.0)
            n_damped += 1
        assert np.array_equal(_damped_jjt(J, 1e-2), want)
    assert n_damped > 100


def test_mapper_reuses_a_held_set_point_exactly():
    """A set point held still gives the mapper the same inputs every tick: it answers
    from its last result, the same bits as solving again. The FK end point's cache
    hands out copies: changing one does not change later answers."""
    p = wam.endpoint(np.array([0.1, 0.5, -0.2, 1.4]))
    m1 = wc.CartesianJointMapper([0.0, 0.4, 0.0, 1.6])
    m2 = wc.CartesianJointMapper([0.0, 0.4, 0.0, 1.6])
    zero = np.zeros(3)
    for k in range(6):
        a = m1.update(0.005 * k, p, zero, zero)
        m2._last = None  # always solves
        b = m2.update(0.005 * k, p, zero, zero)
        assert np.array_equal(a.q, b.q) and np.array_equal(a.qd, b.qd) and np.array_equal(a.qdd, b.qdd)
    q = np.array([0.2, 0.3, 0.1, 1.2])
    e1 = wam.endpoint(q)
    e1[:] = 0.0
    assert np.array_equal(wam.endpoint(q), wam.endpoint_pose(q)[0])


def test_clip_is_numpys_bit_for_bit():
    """checks.clip (the hot paths' np.clip) gives np.clip's bits, signed zeros
    and NaN included."""
    import itertools

    from activecatch.checks import clip

    vals = [-0.0, 0.0, 1.0, -1.0, np.nan, np.inf, -np.inf, 0.5, -0.5, 2.0, -2.0]
    for x, lo, hi in itertools.product(vals, vals, vals):
        if np.isnan(lo) or np.isnan(hi):
            continue
        a = np.clip(np.array([x]), np.array([lo]), np.array([hi]))
        assert a.tobytes() == clip(np.array([x]), np.array([lo]), np.array([hi])).tobytes(), (x, lo, hi)


def test_kept_endpoint_gives_the_bits_of_a_fresh_evaluation():
    """_position_solve keeps the last q's (p, J, S): a chain of solves each seeded where the
    last converged (the forearm's posture search) gives the bits of solves that keep nothing."""
    rng = np.random.default_rng(7)

    def chain(forget: bool):
        q = np.array(WAM_HOME, float)
        out = []
        for p in rng_targets:
            if forget:
                wc._LAST_ENDPOINT = (None, None)
            q_k, ok = wc.joint_position_for(q, p, q)
            jd = wc.cartesian_to_joint_desired(q, p, rng_vel, -rng_vel, q)
            out.append((q_k, ok, jd.q, jd.qd, jd.qdd))
            if ok:
                q = q_k
        return out

    p0 = wam.endpoint(np.array(WAM_HOME, float))
    rng_targets = [p0 + 0.02 * k * rng.normal(size=3) for k in range(12)]
    rng_vel = rng.normal(size=3)
    for a, b in zip(chain(False), chain(True)):
        assert a[1] == b[1]
        for x, y in zip(a[:1] + a[2:], b[:1] + b[2:]):
            np.testing.assert_array_equal(x, y)
    q = rng.uniform(-1.0, 1.0, 4)
    for x, y in zip(wc._endpoint_at(q), wd.endpoint_jacobian_from_frames(wd.frames(q))):
        np.testing.assert_array_equal(x, y)
        assert not x.flags.writeable


def test_reference_is_eqs_3_9_3_10_to_the_bit():
    """reference() forms q~, q~' and lambda q~, lambda q~' two joints' rows at a time: the
    bits of the equations written one vector at a time."""
    ctl = wc.WamAdaptiveController(np.zeros(wc.N_PARAMS), lam=23.7)
    rng = np.random.default_rng(9)
    for _ in range(50):
        x = wc._state(*rng.normal(size=(5, 4)))
        e, ed = x[0] - x[2], x[1] - x[3]
        want = (e, ed, ed + ctl.lam * e, x[3] - ctl.lam * e, x[4] - ctl.lam * ed)
        for a, b in zip(ctl.reference(x), want):
            assert a.tobytes() == b.tobytes()


def test_base_columns_gathered_from_the_pass_are_the_full_regressors():
    """_controller_regressor gathers the base columns from the pass: the bits of the full
    52-column regressor's base columns, and the payload column."""
    rng = np.random.default_rng(13)
    for i in range(40):
        q, qd, qdr, qddr = rng.uniform(-3.0, 3.0, (4, 4))
        if i % 4 == 0:
            qdr[i % 3] = 0.0  # sgn(0) and a zero row
        mo = wd.link_motion(q, qd, qdr, qddr)
        for eps in (0.0, 0.05):
            Y = wc._controller_regressor(mo, qdr, qddr, eps, None)
            want = np.column_stack((wd.regressor_from_motion(mo, qdr, qddr, eps)[:, wd.BASE.columns],
                                    wd.payload_column(mo)))
            assert Y.tobytes() == want.tobytes()
