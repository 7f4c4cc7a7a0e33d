"""The WAM's cable transmissions as springs (sim.wam_cable): structure, stiffness, equilibrium, sensing."""

import json
import math

import mujoco
import numpy as np
import pytest

from activecatch.config import DEFAULT, CableDrive
from activecatch.sim import wam_cable
from activecatch.sim.scene import SceneIndex, load_model
from activecatch.sim.twin import WAM_HOME, Twin

CABLE = CableDrive.uniform(12.0)


def cable_twin(drive: CableDrive = CABLE) -> Twin:
    from dataclasses import replace

    return Twin(replace(DEFAULT, wam_cable=drive))


def test_the_default_arm_is_rigid_and_the_scene_as_written():
    rigid = load_model(cable=wam_cable.RIGID)
    m = load_model()
    assert m.nv == rigid.nv and m.ntendon == rigid.ntendon
    assert not SceneIndex(m).wam_cable
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "wam_r1") < 0
    assert not Twin().ix.wam_cable


def test_each_joint_gets_a_rotor_on_its_axis_a_spring_and_its_motor():
    rigid, m = load_model(cable=wam_cable.RIGID), load_model(cable=CABLE)
    ix = SceneIndex(m)
    assert ix.wam_cable and m.nv == rigid.nv + 4
    d = mujoco.MjData(m)
    d.qpos[ix.wam_qpos] = WAM_HOME
    d.qpos[ix.wam_rotor_qpos] = WAM_HOME
    mujoco.mj_kinematics(m, d)
    inertia = wam_cable.link_inertia_at(rigid, WAM_HOME)
    k, c = CABLE.stiffness_damping(inertia)
    for i in range(1, 5):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"wam_j{i}")
        r = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, wam_cable.rotor_joint(i))
        np.testing.assert_allclose(d.xaxis[r], d.xaxis[j], atol=1e-12)
        np.testing.assert_allclose(d.xanchor[r], d.xanchor[j], atol=1e-12)
        a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"wam_m{i}")
        assert m.actuator_trnid[a, 0] == r  # the motor drives the rotor
        t = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, wam_cable.cable_tendon(i))
        assert m.tendon_stiffness[t] == pytest.approx(inertia[i - 1] * (2 * math.pi * 12.0) ** 2)
        assert m.tendon_damping[t] == pytest.approx(c[i - 1])
        # friction moved to the motor side; the rotor's inertia is the drives', not the rigid armature
        jd, rd = m.jnt_dofadr[j], m.jnt_dofadr[r]
        assert m.dof_armature[jd] == 0.0 and m.dof_frictionloss[jd] == 0.0
        assert m.dof_frictionloss[rd] == rigid.dof_frictionloss[jd]
        n, motors = DEFAULT.wam.gear_ratio[i - 1], DEFAULT.wam.motors_per_joint[i - 1]
        assert m.dof_armature[rd] == pytest.approx(CABLE.drive_inertia[i - 1] * n * n * motors)
    assert k[1] > k[2]  # the shoulder carries the most inertia


def test_a_link_on_a_held_rotor_rings_at_the_locked_rotor_frequency():
    """With every other joint held (huge inertia: the rotors, the other links, the hand's joints),
    no gravity and no damping, a nudged link rings at the chosen frequency: k = I (2 pi f)^2 with
    I its link-side inertia at home."""
    drive = CableDrive.uniform(12.0, damping_ratio=0.0)
    m = load_model(cable=drive)
    ix = SceneIndex(m)
    m.opt.gravity[:] = 0.0
    for j in (1, 3):  # the shoulder and the elbow
        held = [dof for dof in range(m.nv) if dof != ix.wam_qvel[j]]
        armature = m.dof_armature[held].copy()
        m.dof_armature[held] = 1e9
        d = mujoco.MjData(m)
        d.qpos[ix.wam_qpos] = WAM_HOME
        d.qpos[ix.wam_rotor_qpos] = WAM_HOME
        d.qpos[ix.wam_qpos[j]] += 0.01
        t, x = [], []
        for _ in range(2000):  # 1 s
            mujoco.mj_step(m, d)
            t.append(d.time)
            x.append(d.qpos[ix.wam_qpos[j]] - WAM_HOME[j])
        m.dof_armature[held] = armature
        x = np.array(x)
        up = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]
        period = np.diff(np.array(t)[up]).mean()
        assert 1.0 / period == pytest.approx(12.0, rel=0.02)


def test_the_twin_starts_in_equilibrium_with_its_cables_stretched():
    twin = cable_twin()
    ix, m, d = twin.ix, twin.model, twin.data
    link = ix.wam_qvel
    # the cables hold the links against gravity exactly
    np.testing.assert_allclose(d.qfrc_passive[link], d.qfrc_bias[link], atol=1e-9)
    np.testing.assert_allclose(d.qpos[ix.wam_qpos], WAM_HOME, atol=0)
    stretch = d.qpos[ix.wam_rotor_qpos] - d.qpos[ix.wam_qpos]
    assert abs(stretch[1]) > 1e-3  # the shoulder's ~7 N m over ~4000 N m/rad
    # the motors holding that torque keep the links where they are
    for _ in range(200):
        d.ctrl[ix.wam_ctrl] = d.qfrc_bias[link]
        mujoco.mj_step(m, d)
    assert np.abs(d.qpos[ix.wam_qpos] - WAM_HOME).max() < 2e-4


def test_the_resolvers_read_the_motors_not_the_links():
    twin = cable_twin()
    ix = twin.ix
    q_read = twin.arm.read().q
    res = np.array(DEFAULT.wam.joint_resolution)
    np.testing.assert_allclose(q_read, twin.data.qpos[ix.wam_rotor_qpos], atol=0.51 * res.max())
    deflection = twin.data.qpos[ix.wam_rotor_qpos] - twin.arm.true_q()
    assert np.abs(q_read - twin.arm.true_q()).max() > 0.5 * np.abs(deflection).max()
    twin.arm.set_q(np.array([0.2, 0.6, -0.1, 1.2]))  # placing the arm stretches its cables again
    np.testing.assert_allclose(twin.data.qfrc_passive[ix.wam_qvel], twin.data.qfrc_bias[ix.wam_qvel], atol=1e-9)


@pytest.mark.parametrize("bad", [
    lambda: CableDrive((12.0, 12.0, 12.0)),
    lambda: CableDrive((12.0, 12.0, 0.0, 12.0)),
    lambda: CableDrive.uniform(-1.0),
    lambda: CableDrive.uniform("stiff"),
    lambda: CableDrive.uniform(12.0, damping_ratio=-0.1),
    lambda: CableDrive(drive_inertia=(1e-4, 1e-4, 1e-4, 0.0)),
])
def test_bad_cable_parameters_are_refused(bad):
    with pytest.raises(ValueError):
        bad()


def test_the_true_end_point_parts_from_the_resolvers_only_with_cables():
    """One seeded toss each way: on the rigid arm the resolvers' end point is the true one (to
    their quantum); with cables the links sag and lag behind the motors by millimetres."""
    from activecatch.experiments.arm_tracking import arm_series
    from activecatch.experiments.catch import simulate_catch, summarise

    gaps = {}
    for hz in (None, 12.0):
        rec = simulate_catch(5, "improved", record=False, cable_hz=hz)
        sensed, true = arm_series(rec), arm_series(rec, true_endpoint=True)
        gaps[hz] = float(np.linalg.norm(sensed["p_actual"] - true["p_actual"], axis=1).max())
        line = summarise(rec)
        assert line["cable_hz"] == hz and line["arm_tracking_error_true"]["overall_max_m"] is not None
    assert gaps[None] < 3e-4
    assert gaps[12.0] > 1e-3


def test_the_stacks_identified_prior_knows_the_rotors_but_not_the_cables():
    from activecatch.control.wam_controllers import PARAM_NAMES
    from activecatch.experiments.catch import wam_prior

    rigid, cable = wam_prior("model"), wam_prior("model", CABLE)
    differ = {PARAM_NAMES[i] for i in np.flatnonzero(rigid != cable)}
    assert differ and differ <= {"Iyy_1", "Iyy_2", "armature_3", "armature_4"}
    rotors = CABLE.rotor_inertia(DEFAULT.wam)
    assert cable[PARAM_NAMES.index("armature_4")] == pytest.approx(rotors[3])
    assert np.array_equal(wam_prior("cad", CABLE), wam_prior("cad"))  # CAD knows no rotors either way


def test_the_sweep_runs_each_setting_at_each_stiffness_on_the_same_toss(tmp_path, monkeypatch):
    from activecatch.experiments import cable_stiffness as cs

    monkeypatch.setattr(cs, "CABLE_HZ", (None, 20.0))
    monkeypatch.setattr(cs, "SWEPT", ("adaptive_nominal_gains", "pd"))
    s = cs.run(tmp_path, seed=5, tosses=1, workers=1, progress=False)
    assert s["experiment"] == "cable-stiffness" and s["errors"] == 0
    assert set(s["cables"]) == {"rigid", "20Hz"} and s["cables"]["20Hz"]["cable_hz"] == 20.0
    seeds = set()
    for c, hz in (("rigid", None), ("20Hz", 20.0)):
        for k in cs.SWEPT:
            (line,) = [json.loads(x) for x in (tmp_path / c / k / "results.jsonl").read_text().splitlines()]
            assert line["cable_hz"] == hz and line["arm_setting"] == k
            seeds.add(line["toss_seed"])
    assert len(seeds) == 1
    assert s["cables"]["rigid"]["paired_with_rigid"] is None
    assert set(s["cables"]["20Hz"]["paired_with_rigid"]) == set(cs.SWEPT)
    assert s["caught_pd"]["20Hz"] == s["cables"]["20Hz"]["settings"]["pd"]["caught"]
    assert (tmp_path / "cable_stiffness.png").stat().st_size > 0


def test_the_arms_loop_can_run_faster_than_the_thesiss():
    from activecatch.experiments.arm_tracking import arm_series
    from activecatch.experiments.catch import simulate_catch, summarise

    rec = simulate_catch(5, "improved", record=False, cable_hz=12.0, arm_hz=400.0)
    line = summarise(rec)
    assert line["arm_hz"] == 400.0 and line["arm_tracking_error_true"]["overall_max_m"] is not None
    assert np.diff(arm_series(rec)["t"][:20]) == pytest.approx(np.full(19, 1 / 400.0))
    for bad in (0.0, -200.0, 4000.0, float("nan")):
        with pytest.raises(ValueError):
            simulate_catch(5, "improved", record=False, arm_hz=bad)
