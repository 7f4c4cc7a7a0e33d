"""Tests of the FEG camera-cable load (sim/feg_cable.py): the torque law by
hand, energy (conservative spring, dissipative friction and hysteresis loop),
the seeded variation between the eyes, and the twin hook."""

from __future__ import annotations

import numpy as np
import pytest

from activecatch.sim import feg_cable as fcab
from activecatch.sim.twin import Twin

P = fcab.CableParams(stiffness=(0.05, 0.08), stiffening=(0.2, 0.3), rest_angle=(0.1, -0.2),
                     hysteresis_torque=(0.01, 0.02), hysteresis_width=(0.02, 0.04),
                     coulomb=(0.004, 0.006), viscous=(0.002, 0.003), spread=0.0, rest_spread=0.0)


def test_spring_torque_by_hand_and_is_minus_gradient_of_its_energy():
    q = np.array([0.6, 0.3])
    x = q - np.array([0.1, -0.2])
    expected = -np.array([0.05, 0.08]) * x - np.array([0.2, 0.3]) * x**3
    np.testing.assert_allclose(fcab.spring_torque(q, P), expected, rtol=1e-14)
    # 0.05*0.5 + 0.2*0.125 = 0.05 N m on the tilt, by hand
    assert fcab.spring_torque(q, P)[0] == pytest.approx(-0.05)
    np.testing.assert_array_equal(fcab.spring_torque([0.1, -0.2], P), [0.0, 0.0])  # relaxed
    h = 1e-6
    for j in range(2):
        dq = np.zeros(2)
        dq[j] = h
        grad = (fcab.spring_energy(q + dq, P) - fcab.spring_energy(q - dq, P)) / (2 * h)
        assert fcab.spring_torque(q, P)[j] == pytest.approx(-grad, rel=1e-7)


def test_friction_dissipates_at_every_velocity():
    v = np.linspace(-20.0, 20.0, 4001)
    tau = np.array([fcab.friction_torque([x, -x], P) for x in v])
    power = tau[:, 0] * v + tau[:, 1] * (-v)
    assert np.all(power <= 0.0)
    assert power[0] < 0.0
    # far above the smoothing velocity: Coulomb + viscous, by hand
    np.testing.assert_allclose(fcab.friction_torque([2.0, -3.0], P), [-0.004 - 0.004, 0.006 + 0.009], rtol=1e-9)


def test_hysteresis_is_bounded_and_a_closed_loop_dissipates():
    qs = 0.2 * np.sin(np.linspace(0.0, 4 * np.pi, 4001))  # two cycles of +/-0.2 rad on both joints
    h = np.zeros(2)
    hs, work = [], 0.0
    for a, b in zip(qs[:-1], qs[1:]):
        h_new = fcab.hysteresis_update(h, np.array([b - a, b - a]), P)
        work += 0.5 * (h + h_new) * (b - a)  # work done by the cable on the joint
        h = h_new
        hs.append(h)
    hs = np.array(hs)
    assert np.all(np.abs(hs) <= np.array([0.01, 0.02]) + 1e-15)
    assert np.all(work < 0.0)
    # well past the width the loop is nearly rectangular: |work| ~ 4 H A per cycle, two cycles
    np.testing.assert_allclose(-work, 2 * 4 * np.array([0.01, 0.02]) * 0.2, rtol=0.25)
    # one step by hand: exact Dahl update
    h1 = fcab.hysteresis_update([0.0, 0.0], [0.01, -0.01], P)
    np.testing.assert_allclose(h1, [-0.01 * (1 - np.exp(-0.5)), 0.02 * (1 - np.exp(-0.25))], rtol=1e-12)


def test_seeded_variation_between_the_eyes():
    nominal = fcab.DEFAULT_CABLE
    a, b = fcab.FegCable(nominal, seed=3), fcab.FegCable(nominal, seed=3)
    c = fcab.FegCable(nominal, seed=4)
    assert a.eyes == b.eyes
    assert a.eyes != c.eyes
    assert a.eyes[0] != a.eyes[1]
    for eye in a.eyes:
        ratio = np.array(eye.stiffness) / np.array(nominal.stiffness)
        assert np.all(np.abs(ratio - 1.0) <= nominal.spread)
        assert np.all(np.abs(np.subtract(eye.rest_angle, nominal.rest_angle)) <= nominal.rest_spread)
    with pytest.raises(ValueError, match="spread"):
        fcab.CableParams(spread=1.0)
    with pytest.raises(ValueError, match="hysteresis_width"):
        fcab.CableParams(hysteresis_width=0.0)
    with pytest.raises(ValueError, match="stiffness"):
        fcab.CableParams(stiffness=-0.1)


def _run_twin(cable_params, n=400, path="loop"):
    twin = Twin()
    cable = fcab.FegCable(cable_params, seed=0).install(twin) if cable_params is not None else None
    twin.gimbals[0].set_q([0.5, 0.4])
    twin.gimbals[1].set_q([-0.3, 0.2])
    if cable is not None:
        cable.reset(twin)
    if path == "loop":
        twin.loop.run_until(n * twin.dt)
    else:
        for _ in range(n):
            twin.step_physics()
    return twin, cable


def test_zero_cable_changes_nothing_and_the_cable_acts_on_the_twin():
    base, _ = _run_twin(None)
    zero, _ = _run_twin(fcab.CableParams.zero())
    ix = base.ix
    dofs = np.concatenate(ix.feg_qpos)
    np.testing.assert_array_equal(zero.data.qpos[dofs], base.data.qpos[dofs])
    loaded, cable = _run_twin(fcab.DEFAULT_CABLE)
    assert np.abs(loaded.data.qpos[dofs] - base.data.qpos[dofs]).max() > 1e-3
    # the torque written before the last step is the law at that step's state
    np.testing.assert_allclose(loaded.data.qfrc_applied[np.concatenate(ix.feg_qvel)], cable.last_torque.ravel())
    # both ways of stepping the twin apply it
    stepped, _ = _run_twin(fcab.DEFAULT_CABLE, path="step")
    np.testing.assert_allclose(stepped.data.qpos[dofs], loaded.data.qpos[dofs], atol=1e-12)
    with pytest.raises(ValueError, match="already"):
        fcab.FegCable().install(loaded)


def test_cable_friction_takes_energy_out_of_a_free_swing():
    """Gimbal 1 let go from a raised, panned pose with no motor torque: with
    the cable's friction and hysteresis added (no spring), less mechanical
    energy (kinetic + gravity, eq. 3.2 and U of feg_dynamics) is left after
    50 ms than without, and no more than the model's own friction allows."""
    from activecatch.control import feg_dynamics as fd

    def gimbal_energy(twin):
        a = fd.parameter_vector(fd.FegParams.from_mjcf(twin.model, "feg1_"))
        q, qd = twin.data.qpos[:2], twin.data.qvel[:2]
        return 0.5 * qd @ fd.mass_matrix(q, a) @ qd + fd.potential_energy(q, a)

    friction_only = fcab.CableParams(stiffness=0.0, stiffening=0.0, spread=0.0, rest_spread=0.0)
    base, _ = _run_twin(None, n=100)
    fric, _ = _run_twin(friction_only, n=100)
    e0 = 0.088 * np.sin(0.5) * np.cos(0.4)  # at rest at the start: potential only, m2 g d = 0.088 N m
    assert gimbal_energy(base) < e0  # the model's own friction already dissipates
    assert gimbal_energy(fric) < gimbal_energy(base) - 1e-4
