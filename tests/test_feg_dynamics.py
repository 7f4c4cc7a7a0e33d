"""Tests of the FEG model and its regressor (control/feg_dynamics.py) against
MuJoCo's own rigid-body algorithms on the twin's feg.xml.

Coulomb friction: MuJoCo's ``frictionloss`` is a soft constraint, not a
sgn(q') term. The regressor is checked on a model copy with frictionloss
zeroed; the Coulomb columns are checked separately at joint speeds where the
friction constraint saturates at exactly +/-frictionloss (|q'| >= 0.5 rad/s),
and below that MuJoCo's friction is only checked to stay within the bound.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from activecatch.control import feg_dynamics as fd

FEG_XML = str((Path(fd.__file__).resolve().parents[1] / "models" / "feg.xml"))


def _model(frictionloss: bool = True, xml_edit=None) -> mujoco.MjModel:
    if xml_edit is None:
        m = mujoco.MjModel.from_xml_path(FEG_XML)
    else:
        text = Path(FEG_XML).read_text()
        m = mujoco.MjModel.from_xml_string(xml_edit(text))
    if not frictionloss:
        m.dof_frictionloss[:] = 0.0
    return m


def _random_state(rng, min_speed=0.0):
    q = rng.uniform([-1.5, -0.78], [1.5, 0.78])
    qd = rng.uniform(min_speed, 6.0, 2) * rng.choice([-1.0, 1.0], 2)
    qdd = rng.uniform(-60.0, 60.0, 2)
    return q, qd, qdd


def _mj_inverse(m, q, qd, qdd):
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
    mujoco.mj_inverse(m, d)
    return d.qfrc_inverse.copy(), d.qfrc_constraint.copy()


def _a_true(m):
    return fd.parameter_vector(fd.FegParams.from_mjcf(m))


def test_parameter_vector_hand_values():
    a = _a_true(_model())
    md2 = 0.45 * 0.02**2
    expected = [0, 0.00012 + 0.00020 + 0.0001, md2 + 0.00064 - 0.00020, 0, 0, md2 + 0.00064 + 0.0001,
                0.45 * 9.81 * 0.02, 0.004, 0.004, 0.002, 0.002]
    np.testing.assert_allclose(a, expected, rtol=1e-12, atol=1e-15)
    assert len(fd.PARAM_NAMES) == len(fd.PARAM_UNITS) == fd.N_PARAMS == a.size


def test_regressor_equals_mujoco_inverse_dynamics_without_frictionloss():
    m = _model(frictionloss=False)
    a = _a_true(m)
    assert a[7] == a[8] == 0.0
    rng = np.random.default_rng(1)
    for _ in range(50):
        q, qd, qdd = _random_state(rng)
        tau_mj, _ = _mj_inverse(m, q, qd, qdd)
        np.testing.assert_allclose(fd.regressor(q, qd, qd, qdd) @ a, tau_mj, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(fd.inverse_dynamics(q, qd, qdd, a), tau_mj, rtol=1e-10, atol=1e-12)


def _general_inertia(text: str) -> str:
    """Products of inertia on both links and distinct per-joint friction, so
    that every column of Y (a1, a4, a5 included) is exercised."""
    text = text.replace(
        'diaginertia="0.00012 0.00010 0.00010"', 'fullinertia="0.00012 0.00010 0.00011 0.00002 -0.00001 0.000015"'
    )
    text = text.replace(
        'diaginertia="0.00064 0.00020 0.00064"', 'fullinertia="0.00064 0.00025 0.00060 0.00004 -0.00003 0.00005"'
    )
    text = text.replace('<joint name="tilt"', '<joint name="tilt" damping="0.003" armature="0.0002" frictionloss="0.006"')
    return text


def test_regressor_all_columns_with_products_of_inertia():
    m = _model(frictionloss=False, xml_edit=_general_inertia)
    p = fd.FegParams.from_mjcf(m)
    a = fd.parameter_vector(p)
    assert abs(a[0]) > 1e-5 and abs(a[3]) > 1e-5 and abs(a[4]) > 1e-5
    assert a[9] == 0.003 and a[10] == 0.002 and a[1] == pytest.approx(0.00012 + 0.00025 + 0.0002)
    rng = np.random.default_rng(2)
    for _ in range(50):
        q, qd, qdd = _random_state(rng)
        tau_mj, _ = _mj_inverse(m, q, qd, qdd)
        np.testing.assert_allclose(fd.regressor(q, qd, qd, qdd) @ a, tau_mj, rtol=1e-9, atol=1e-12)


def test_mass_matrix_and_gravity_match_mujoco():
    m = _model(xml_edit=_general_inertia)
    a = _a_true(m)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform([-1.5, -0.78], [1.5, 0.78])
        d.qpos[:], d.qvel[:] = q, 0.0
        mujoco.mj_forward(m, d)
        M = np.zeros((2, 2))
        mujoco.mj_fullM(m, d, M)
        np.testing.assert_allclose(fd.mass_matrix(q, a), M, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(fd.gravity_vector(q, a), d.qfrc_bias, rtol=1e-10, atol=1e-14)


def test_coulomb_columns_match_saturated_frictionloss():
    m_f, m_0 = _model(True, _general_inertia), _model(False, _general_inertia)
    a = _a_true(m_f)
    rng = np.random.default_rng(4)
    for _ in range(40):
        q, qd, qdd = _random_state(rng, min_speed=0.5)
        tau_f, frc = _mj_inverse(m_f, q, qd, qdd)
        tau_0, _ = _mj_inverse(m_0, q, qd, qdd)
        # the constraint force of frictionloss is exactly -frictionloss sgn(q') here
        np.testing.assert_allclose(tau_f - tau_0, [a[7] * np.sign(qd[0]), a[8] * np.sign(qd[1])], atol=1e-12)
        np.testing.assert_allclose(-frc, tau_f - tau_0, atol=1e-12)
        np.testing.assert_allclose(fd.regressor(q, qd, qd, qdd) @ a, tau_f, rtol=1e-9, atol=1e-12)
    # below that speed MuJoCo's soft friction never exceeds the Coulomb bound
    for _ in range(40):
        q, qd, qdd = _random_state(rng)
        qd *= 0.01
        _, frc = _mj_inverse(m_f, q, qd, qdd)
        assert np.all(np.abs(frc) <= a[7:9] + 1e-12)


def test_coulomb_smooth_sign():
    a = _a_true(_model())
    f = fd.friction_torque([0.002, -0.002], a, coulomb_eps=0.002)
    np.testing.assert_allclose(f, [0.004 * math.tanh(1.0) + 0.002 * 0.002, -0.004 * math.tanh(1.0) - 0.002 * 0.002])
    np.testing.assert_allclose(fd.friction_torque([0.0, 0.0], a), [0.0, 0.0])
    Y = fd.regressor([0, 0], [0, 0], [1e-9, -1e-9], [0, 0])
    assert Y[0, 7] == 1.0 and Y[1, 8] == -1.0


def _christoffel_C(q, qd, a, h=1e-6):
    """C_ij = sum_k 1/2 (dH_ij/dq_k + dH_ik/dq_j - dH_jk/dq_i) q'_k from finite differences of H."""
    dH = []
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        dH.append((fd.mass_matrix(q + e, a) - fd.mass_matrix(q - e, a)) / (2 * h))
    C = np.zeros((2, 2))
    for i in range(2):
        for j in range(2):
            C[i, j] = sum(0.5 * (dH[k][i, j] + dH[j][i, k] - dH[i][j, k]) * qd[k] for k in range(2))
    return C


def test_coriolis_is_christoffel_and_hdot_minus_2c_skew():
    a = _a_true(_model(xml_edit=_general_inertia))
    rng = np.random.default_rng(5)
    for _ in range(30):
        q, qd, _ = _random_state(rng)
        C = fd.coriolis_matrix(q, qd, a)
        np.testing.assert_allclose(C, _christoffel_C(q, qd, a), atol=1e-11)
        h = 1e-6
        Hdot_fd = (fd.mass_matrix(q + h * qd, a) - fd.mass_matrix(q - h * qd, a)) / (2 * h)
        Hdot = fd.mass_matrix_dot(q, qd, a)
        np.testing.assert_allclose(Hdot, Hdot_fd, atol=1e-11)
        N = Hdot - 2.0 * C
        np.testing.assert_allclose(N, -N.T, atol=1e-15)
        x = rng.normal(size=2)
        assert abs(x @ N @ x) < 1e-15


def test_regressor_slotine_li_form_with_reference_velocity():
    """Y(q, q', qr', qr'') a = H qr'' + C(q, q') qr' + G + D_s sgn(qr') + D_v qr' with qr' != q'."""
    a = _a_true(_model(xml_edit=_general_inertia))
    rng = np.random.default_rng(6)
    for _ in range(30):
        q, qd, _ = _random_state(rng)
        qdr, qddr = rng.uniform(-5, 5, 2), rng.uniform(-50, 50, 2)
        rhs = (fd.mass_matrix(q, a) @ qddr + fd.coriolis_matrix(q, qd, a) @ qdr + fd.gravity_vector(q, a)
               + fd.friction_torque(qdr, a))
        np.testing.assert_allclose(fd.regressor(q, qd, qdr, qddr) @ a, rhs, rtol=1e-12, atol=1e-14)
        out = np.full((2, fd.N_PARAMS), 7.0)
        assert fd.regressor(q, qd, qdr, qddr, out=out) is out
        np.testing.assert_allclose(out @ a, rhs, rtol=1e-12, atol=1e-14)


def test_gravity_is_a_gradient_and_thesis_eq_3_5_is_not():
    a = _a_true(_model())
    h = 1e-6
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform([-1.5, -0.78], [1.5, 0.78])
        grad = [(fd.potential_energy(q + h * e, a) - fd.potential_energy(q - h * e, a)) / (2 * h) for e in np.eye(2)]
        np.testing.assert_allclose(fd.gravity_vector(q, a), grad, atol=1e-9)
    # curl of eq. 3.5 as printed: dG1/dq2 - dG2/dq1 = -2 m2 g d cos q1 sin q2, nonzero off pan = 0
    mgd = a[6]
    g35 = lambda q: mgd * np.array([math.cos(q[0]) * math.cos(q[1]), math.sin(q[0]) * math.sin(q[1])])
    q = np.array([0.4, 0.3])
    curl = ((g35(q + [0, h])[0] - g35(q - [0, h])[0]) - (g35(q + [h, 0])[1] - g35(q - [h, 0])[1])) / (2 * h)
    assert curl == pytest.approx(-2 * mgd * math.cos(0.4) * math.sin(0.3), rel=1e-6)
    # ours: a raised camera (q1 > 0) panned right is pulled back toward pan = 0
    assert fd.gravity_vector([0.5, 0.3], a)[1] < 0.0 < fd.gravity_vector([0.5, -0.3], a)[1]


def test_forward_dynamics_matches_mujoco_and_inverts():
    m = _model(frictionloss=False, xml_edit=_general_inertia)
    a = _a_true(m)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(8)
    for _ in range(20):
        q, qd, _ = _random_state(rng)
        tau = rng.uniform(-0.5, 0.5, 2)
        d.qpos[:], d.qvel[:], d.ctrl[:2] = q, qd, tau  # torque motors; servo actuators off
        mujoco.mj_forward(m, d)
        qdd = fd.forward_dynamics(q, qd, tau, a)
        np.testing.assert_allclose(qdd, d.qacc, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(fd.inverse_dynamics(q, qd, qdd, a), tau, atol=1e-12)


def test_from_mjcf_with_prefix_in_a_rotated_frame():
    xml = f"""<mujoco><asset><model name="feg" file="{FEG_XML}"/></asset><worldbody>
      <body name="rig" pos="-0.91 0 2.13" quat="0.70710678 0 0 -0.70710678">
        <body pos="0.41275 0 0"><attach model="feg" body="base" prefix="feg1_"/></body>
        <body pos="-0.41275 0 0"><attach model="feg" body="base" prefix="feg2_"/></body>
      </body></worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    a_ref = _a_true(_model())
    for prefix in ("feg1_", "feg2_"):
        np.testing.assert_allclose(fd.parameter_vector(fd.FegParams.from_mjcf(m, prefix)), a_ref, rtol=1e-12)
    with pytest.raises(ValueError, match="no 'feg3_yoke'"):
        fd.FegParams.from_mjcf(m, "feg3_")
    tilted = xml.replace('quat="0.70710678 0 0 -0.70710678"', 'quat="0.9 0.43588989 0 0"')
    with pytest.raises(ValueError, match="gravity"):
        fd.FegParams.from_mjcf(mujoco.MjModel.from_xml_string(tilted), "feg1_")


def test_from_mjcf_rejects_other_geometry():
    off_axis = lambda t: t.replace('<inertial pos="0 0.02 0" mass="0.45"', '<inertial pos="0 0.02 0.01" mass="0.45"')
    with pytest.raises(ValueError, match="optical"):
        fd.FegParams.from_mjcf(_model(xml_edit=off_axis))
    other_axis = lambda t: t.replace('<joint name="pan" type="hinge" axis="0 0 1"', '<joint name="pan" type="hinge" axis="0 1 0"')
    with pytest.raises(ValueError, match="pan"):
        fd.FegParams.from_mjcf(_model(xml_edit=other_axis))


def test_feg_params_validation():
    good = dict(m1=0.25, I1=[1e-4, 1e-4, 1e-4], m2=0.45, d=0.02, J2=[6e-4, 2e-4, 6e-4])
    p = fd.FegParams(**good)
    assert p.I1.shape == (3, 3) and p.coulomb.shape == (2,)
    with pytest.raises(ValueError, match="m2"):
        fd.FegParams(**{**good, "m2": float("nan")})
    with pytest.raises(ValueError, match="non-negative"):
        fd.FegParams(**{**good, "m1": -1.0})
    with pytest.raises(ValueError, match="J2"):
        fd.FegParams(**{**good, "J2": [1.0, 2.0]})
    with pytest.raises(ValueError, match="symmetric"):
        fd.FegParams(**{**good, "J2": [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]})
    with pytest.raises(ValueError, match="viscous"):
        fd.FegParams(**good, viscous=[0.1, -0.1])


def test_regressor_into_a_buffer_overwrites_all_of_it():
    rng = np.random.default_rng(7)
    buf = np.full((2, fd.N_PARAMS), np.nan)
    for eps in (0.0, 0.05):
        for _ in range(50):
            args = [rng.normal(0, 1, 2) for _ in range(4)]
            Y = fd.regressor(*args, coulomb_eps=eps, out=buf)
            assert Y is buf and Y.tobytes() == fd.regressor(*args, coulomb_eps=eps).tobytes()
