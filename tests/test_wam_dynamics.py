"""Tests of the WAM's rigid-body model (control/wam_dynamics.py): parameters
read from wam.xml, Newton-Euler against MuJoCo's inverse dynamics, mass
matrix and bias forces, the Slotine-Li regressor, skew-symmetry of H' - 2C,
base parameters and the payload column."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from activecatch.control import wam_dynamics as wd
from activecatch.kinematics import wam, wam_ik

LO = np.array([-2.5, -1.9, -2.7, -0.8])
HI = np.array([2.5, 1.9, 2.7, 3.0])


@pytest.fixture(scope="module")
def mj():
    """Standalone wam.xml with the dry friction zeroed (mj_inverse then holds
    no constraint force), and the model's view of it."""
    model = wd.load_wam_model(zero_frictionloss=True)
    params = wd.WamParams.from_mjcf(model)
    return model, mujoco.MjData(model), params, wd.WamModel(params)


def _set_state(model, data, q, qd, qdd, talon_q=wd.TALON_OPEN_Q):
    data.qpos[:] = 0.0
    data.qvel[:] = 0.0
    data.qacc[:] = 0.0
    for name, v in zip(wd.TALON_JOINTS, talon_q):
        data.qpos[model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = v
    data.qpos[:4], data.qvel[:4], data.qacc[:4] = q, qd, qdd


def _random_states(seed, n):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(LO, HI), rng.uniform(-3.0, 3.0, 4), rng.uniform(-3.0, 3.0, 4), rng.uniform(-20.0, 20.0, 4)


# --- parameters ---------------------------------------------------------------------------------


def test_parameters_read_from_mjcf():
    p = wd.WamParams.from_mjcf(wd.load_wam_model())
    # link 4 carries the forearm (1.07 kg) and the Talon (0.35 + 2 x 0.05 kg)
    np.testing.assert_allclose(p.mass, [10.77, 3.87, 1.80, 1.07 + 0.45])
    np.testing.assert_allclose(p.armature, [0.0135, 0.0135, 0.0094, 0.006])
    np.testing.assert_allclose(p.viscous, [0.5, 0.5, 0.2, 0.1])
    np.testing.assert_allclose(p.coulomb, [1.0, 1.0, 0.5, 0.3])
    # the base is yawed half a turn in the world, not tilted: gravity along -z
    np.testing.assert_allclose(p.gravity, [0.0, 0.0, -9.81], atol=1e-12)
    # link 3: centre of mass 0.28 m up the upper arm (z of its body frame); DH
    # frame 3 is that frame moved by Tz(h3) Tx(a3) Rx(+pi/2), so the centre of
    # mass lies at (-a3, -(h3 - 0.28), 0) in it
    np.testing.assert_allclose(p.first_moment[2], 1.80 * np.array([-0.04064, -(0.5588 - 0.28), 0.0]), atol=1e-12)
    # inertia about the frame origin: centroidal (0.046 about the body's y =
    # -z3) plus m (|c|^2 1 - c c^T)
    c = p.first_moment[2] / p.mass[2]
    expected_zz = 0.046 + 1.80 * (c[0] ** 2 + c[1] ** 2)
    assert p.inertia[2][2, 2] == pytest.approx(expected_zz, rel=1e-12)
    assert np.all(np.linalg.eigvalsh(p.inertia[3]) > 0.0)


def test_parameter_vector_round_trip_and_bad_input():
    p = wd.WamParams.from_mjcf(wd.load_wam_model())
    a = p.vector()
    assert a.shape == (wd.N_PARAMS,) and len(wd.PARAM_NAMES) == wd.N_PARAMS
    np.testing.assert_allclose(wd.params_from_vector(a).vector(), a)
    with pytest.raises(ValueError):
        wd.WamParams(np.array([1.0, -1.0, 1.0, 1.0]), np.zeros((4, 3)), np.zeros((4, 3, 3)))
    with pytest.raises(ValueError):
        wd.WamParams(np.ones(4), np.zeros((4, 3)), np.ones((4, 3, 3)) + np.arange(3)[:, None])  # not symmetric
    with pytest.raises(ValueError):
        p.with_payload(-0.1)
    with pytest.raises(ValueError, match="no joint"):
        wd.WamParams.from_mjcf(mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>"))


# --- kinematics ---------------------------------------------------------------------------------


def test_frames_and_endpoint_state_match_kinematics_module():
    for q, qd, _, _ in _random_states(3, 20):
        T = wd.frames(q)
        for Ta, Tb in zip(T, wam.frames(q)):
            np.testing.assert_allclose(Ta, Tb, atol=1e-12)
        p, J, Jd = wd.endpoint_state(q, qd)
        np.testing.assert_allclose(p, wam.endpoint(q), atol=1e-12)
        np.testing.assert_allclose(J, wam.endpoint_jacobian(q), atol=1e-12)
        np.testing.assert_allclose(Jd @ qd, wam_ik.jacobian_dot_qd(q, qd), atol=1e-10)
        h = 1e-6
        Jd_fd = (wam.endpoint_jacobian(q + h * qd) - wam.endpoint_jacobian(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(Jd, Jd_fd, atol=1e-7)


# --- Newton-Euler against MuJoCo ----------------------------------------------------------------


def test_inverse_dynamics_matches_mj_inverse(mj):
    model, data, _, arm = mj
    for q, qd, _, qdd in _random_states(0, 25):
        _set_state(model, data, q, qd, qdd)
        mujoco.mj_inverse(model, data)
        np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), data.qfrc_inverse[:4], atol=1e-9)


def test_talon_pose_is_lumped_into_link_4(mj):
    model, data, _, _ = mj
    closed = (0.7, 0.0, -0.2)  # forearm turned, fingers closed
    arm = wd.WamModel(wd.WamParams.from_mjcf(model, talon_q=closed))
    open_arm = wd.WamModel(wd.WamParams.from_mjcf(model))
    for q, qd, _, qdd in _random_states(1, 10):
        _set_state(model, data, q, qd, qdd, talon_q=closed)
        mujoco.mj_inverse(model, data)
        np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), data.qfrc_inverse[:4], atol=1e-9)
    # the pose matters: the open-hand model is off for the closed hand
    assert np.max(np.abs(open_arm.inverse_dynamics(q, qd, qdd) - data.qfrc_inverse[:4])) > 1e-3


def test_mass_matrix_gravity_and_bias_match_mujoco(mj):
    model, data, params, arm = mj
    H = np.zeros((model.nv, model.nv))
    for q, qd, _, _ in _random_states(2, 15):
        _set_state(model, data, q, qd, np.zeros(4))
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, H)
        np.testing.assert_allclose(arm.mass_matrix(q), H[:4, :4], atol=1e-12)
        # qfrc_bias = C q' + G (MuJoCo keeps damping apart, in qfrc_passive)
        bias = arm.slotine_li_torque(q, qd, qd, np.zeros(4)) - params.viscous * qd
        np.testing.assert_allclose(bias, data.qfrc_bias[:4], atol=1e-10)
        _set_state(model, data, q, np.zeros(4), np.zeros(4))
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(arm.gravity_torque(q), data.qfrc_bias[:4], atol=1e-10)


def test_forward_dynamics_inverts_inverse_dynamics_and_gravity_is_the_potential_gradient(mj):
    _, _, _, arm = mj
    for q, qd, _, qdd in _random_states(4, 5):
        tau = arm.inverse_dynamics(q, qd, qdd)
        np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), qdd, atol=1e-9)
        h = 1e-6
        grad = [(arm.potential_energy(q + h * e) - arm.potential_energy(q - h * e)) / (2 * h) for e in np.eye(4)]
        np.testing.assert_allclose(arm.gravity_torque(q), grad, atol=1e-6)


def test_payload_matches_mujoco_with_a_held_ball():
    spec = mujoco.MjSpec.from_file(str(wd.WAM_XML))
    ball = spec.body("talon_palm").add_body(name="held_ball", pos=[0.0, 0.0, 0.16196])  # grasp centre
    m, r = 0.057, 0.0325
    ball.mass, ball.inertia, ball.ipos, ball.explicitinertial = m, [0.4 * m * r * r] * 3, [0.0, 0.0, 0.0], True
    model = spec.compile()
    model.dof_frictionloss[:] = 0.0
    data = mujoco.MjData(model)
    base = wd.WamParams.from_mjcf(wd.load_wam_model(zero_frictionloss=True))
    arm = wd.WamModel(base.with_payload(m, r))
    bare = wd.WamModel(base)
    for q, qd, qdr, qdd in _random_states(5, 10):
        _set_state(model, data, q, qd, qdd)
        mujoco.mj_inverse(model, data)
        np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), data.qfrc_inverse[:4], atol=1e-9)
        # the payload column is the torque per kilogram of a point at the grasp centre
        mo = wd.link_motion(q, qd, qdr, qdd)
        point = wd.WamModel(base.with_payload(m))
        np.testing.assert_allclose(point.slotine_li_torque(q, qd, qdr, qdd) - bare.slotine_li_torque(q, qd, qdr, qdd),
                                   m * wd.payload_column(mo), atol=1e-10)


# --- Slotine-Li form and regressor --------------------------------------------------------------


def test_link_regressor_feature_map_equals_reference_form():
    rng = np.random.default_rng(6)
    v, vr, ar = (rng.normal(size=(5, 6)) for _ in range(3))
    A_ref = wd.link_regressor_reference(v, vr, ar)
    F = np.concatenate(((v[:, :, None] * vr[:, None, :]).reshape(5, 36), ar), axis=1)
    np.testing.assert_allclose((F @ wd._FEAT_T).reshape(5, 6, 10), A_ref, atol=1e-12)


def test_regressor_times_parameters_is_the_model_torque(mj):
    _, _, params, _ = mj
    p = wd.WamParams(params.mass, params.first_moment, params.inertia, params.armature, params.viscous,
                     np.array([1.0, 1.0, 0.5, 0.3]))
    for eps in (0.0, 0.05):
        arm = wd.WamModel(p, coulomb_eps=eps)
        for q, qd, qdr, qddr in _random_states(7, 10):
            Y = wd.regressor(q, qd, qdr, qddr, coulomb_eps=eps)
            np.testing.assert_allclose(Y @ p.vector(), arm.slotine_li_torque(q, qd, qdr, qddr), atol=1e-10)


def test_rigid_body_torque_is_spatial_newton_euler(mj):
    """tau_j = sum_{i>=j} s_j . (M_i ar_i + v_i x* M_i vr_i), written out here
    with the spatial inertias (independent of the feature map)."""
    _, _, _, arm = mj
    M = arm.spatial_inertias
    for q, qd, qdr, qddr in _random_states(8, 5):
        mo = wd.link_motion(q, qd, qdr, qddr)
        tau = np.zeros(4)
        for i in range(4):
            v, vr, a = mo.W[i]
            h = M[i] @ vr
            f = M[i] @ a + np.concatenate((np.cross(v[:3], h[:3]) + np.cross(v[3:], h[3:]), np.cross(v[:3], h[3:])))
            tau += mo.Jb[i] @ f
        np.testing.assert_allclose(arm.rigid_body_torque(mo), tau, atol=1e-10)


def test_hdot_minus_2c_is_skew_symmetric(mj):
    _, _, _, arm = mj
    for q, qd, _, _ in _random_states(9, 8):
        h = 1e-6
        Hdot = (arm.mass_matrix(q + h * qd) - arm.mass_matrix(q - h * qd)) / (2 * h)
        C = arm.coriolis_matrix(q, qd)
        N = Hdot - 2.0 * C
        assert np.max(np.abs(N + N.T)) < 1e-6 * max(1.0, np.max(np.abs(C)))
        # and C q' is the velocity part of the inverse dynamics
        z = np.zeros(4)
        no_fric = arm.slotine_li_torque(q, qd, qd, z) - arm.gravity_torque(q) - arm.params.viscous * qd
        np.testing.assert_allclose(C @ qd, no_fric, atol=1e-10)


def test_base_parameters_reproduce_the_full_regressor():
    B = wd.BASE
    rng = np.random.default_rng(10)
    rows = []
    for _ in range(30):
        Y = wd.regressor(*(rng.uniform(-3, 3, 4) for _ in range(4)))
        np.testing.assert_allclose(Y[:, B.columns] @ B.beta, Y, atol=1e-9)
        rows.append(Y)
    W = np.vstack(rows)
    assert np.linalg.matrix_rank(W, tol=1e-8 * np.abs(W).max()) == B.n
    assert np.linalg.matrix_rank(W[:, B.columns], tol=1e-8 * np.abs(W).max()) == B.n
    p = wd.WamParams.from_mjcf(wd.load_wam_model())
    a = p.vector()
    q, qd, qdr, qddr = (rng.uniform(-3, 3, 4) for _ in range(4))
    Y = wd.regressor(q, qd, qdr, qddr)
    np.testing.assert_allclose(Y[:, B.columns] @ B.of(a), Y @ a, atol=1e-10)
    np.testing.assert_allclose(Y @ B.full(B.of(a)), Y @ a, atol=1e-10)
    # link 1 turns about one axis at the shoulder: only its inertia about z0 acts
    assert sum(name.endswith("_1") and not name.startswith(("viscous", "coulomb")) for name in B.names) == 1


def test_kept_link_geometry_gives_the_bits_of_a_fresh_pass():
    """link_motion keeps the q-only part of its last few passes: passes that revisit a q
    (as quantised encoders do) give the bits of passes that keep nothing."""
    rng = np.random.default_rng(11)
    qs = rng.uniform(-2.0, 2.0, (6, 4))
    seq = [qs[i] for i in rng.integers(0, 6, 60)]  # revisits, within and beyond what is kept
    rates = rng.uniform(-3.0, 3.0, (60, 3, 4))

    def passes(forget: bool):
        out = []
        for q, (qd, qdr, qddr) in zip(seq, rates):
            if forget:
                wd._GEOMETRY.clear()
            out.append(wd.regressor(q.copy(), qd, qdr, qddr, coulomb_eps=0.05))
        return out

    for a, b in zip(passes(False), passes(True)):
        np.testing.assert_array_equal(a, b)
    assert len(wd._GEOMETRY) <= wd._GEOMETRY_KEEP
    mo = wd.link_motion(qs[0], *rates[0])
    assert not mo.T.flags.writeable
    np.testing.assert_array_equal(mo.T, wd.frames(qs[0]))
