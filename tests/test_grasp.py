"""The grasp sequence of Fig. 3-12 (behaviours.grasp) and the sort experiment (3.5)."""

import math

import mujoco
import numpy as np
import pytest

from activecatch.behaviours import grasp as gr
from activecatch.config import DEFAULT
from activecatch.experiments.catch import make_arm_controller
from activecatch.kinematics.wam import endpoint_jacobian, endpoint_pose
from activecatch.sim.objects import FloorObject, ObjectIndex, build_model
from activecatch.sim.twin import Twin

ROOM = DEFAULT.room


def test_forearm_angle_hand_computed():
    # frame 4 = WAM frame, axis along (1, 1): close along (1, -1)/sqrt2, i.e. -45 deg
    a = np.array([1.0, 1.0, 0.0]) / math.sqrt(2)
    assert gr.forearm_angle(np.eye(3), a) == pytest.approx(-math.pi / 4)
    assert gr.forearm_angle(np.eye(3), np.array([0.0, 1.0, 0.0])) == pytest.approx(0.0)
    assert abs(gr.forearm_angle(np.eye(3), np.array([1.0, 0.0, 0.0]))) == pytest.approx(math.pi / 2)
    with pytest.raises(ValueError):
        gr.forearm_angle(np.eye(3), np.zeros(3))


@pytest.mark.parametrize("yaw", [-1.2, 0.0, 0.7, 1.5])
def test_forearm_angle_puts_the_twin_fingers_across_the_axis(yaw):
    # the fingers of the MuJoCo Talon (palm x) close normal to the object's axis
    p_world = np.array([0.5, 0.2, 0.02])
    p_wam = ROOM.world_to_wam(p_world)
    q, err, tilt = gr.tool_down_ik(p_wam, np.array([0.0, 1.0, 0.0, 1.4]))
    assert err < 1e-4 and tilt < math.radians(35)
    axis_world = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    t = gr.forearm_angle(endpoint_pose(q)[1], axis_world @ ROOM.R_world_wam)
    assert abs(t) <= math.pi / 2 + 1e-12
    tw = Twin()
    tw.arm.set_q(q)
    tw.hand.set_q(np.array([t, 1.0, 1.0]))
    palm = mujoco.mj_name2id(tw.model, mujoco.mjtObj.mjOBJ_BODY, "talon_palm")
    x_palm = tw.data.xmat[palm].reshape(3, 3)[:, 0]
    assert abs(x_palm @ axis_world) < 1e-9
    assert np.allclose(tw.endpoint_world(), p_world, atol=1e-4)


def test_min_jerk_path_rates_match_finite_differences():
    path = gr.JointPath(np.array([[0, 0, 0, 0], [0.2, 0.1, -0.1, 0.3], [0.5, 0.2, 0.0, 0.1]], float), 1.0, 2.0)
    assert np.allclose(path.sample(1.0)[0], path.q[0]) and np.allclose(path.sample(3.0)[0], path.q[-1])
    assert np.allclose(path.sample(3.0)[1], 0.0)
    for t in (1.3, 1.7, 2.4):
        h = 1e-6
        fd = (path.sample(t + h)[0] - path.sample(t - h)[0]) / (2 * h)
        assert np.allclose(path.sample(t)[1], fd, atol=1e-5)


def test_mass_from_recovers_a_synthetic_payload():
    rng = np.random.default_rng(0)
    base, rec = [], []
    for k in range(50):
        q = np.array([0.1, 1.0, 0.0, 1.4]) + 0.05 * math.sin(k / 8)
        qdd = rng.normal(0, 1.0, 4)
        J = endpoint_jacobian(q)
        tau0 = rng.normal(0, 5, 4)
        base.append((k, q, tau0, q, np.zeros(4), qdd))
        rec.append((k, q, tau0 + J.T @ (0.173 * (J @ qdd + [0, 0, gr.G])), q, np.zeros(4), qdd))
    assert gr.GraspController.mass_from(rec, base) == pytest.approx(0.173, rel=1e-9)


def _one(kind, mass, yaw=0.7, p_xy=(0.55, 0.1)):
    size = {"ball": (0.03,), "block": (0.045, 0.024, 0.025), "rod": (0.08, 0.019, 0.019)}[kind]
    h = size[0] if kind == "ball" else size[2]
    o = FloorObject("object0", kind, size, mass, (*p_xy, h), yaw)
    m = build_model([o])
    tw = Twin(model=m)
    return o, tw, ObjectIndex(m, [o]), gr.GraspController(tw, make_arm_controller("pd"))


def _finger_contacts(tw, ix):
    g = ix.geom["object0"]
    names = set()
    for k in range(tw.data.ncon):
        c = tw.data.contact[k]
        other = c.geom2 if c.geom1 == g else c.geom1 if c.geom2 == g else None
        if other is not None:
            names.add(mujoco.mj_id2name(tw.model, mujoco.mjtObj.mjOBJ_GEOM, other) or "")
    return names


def test_a_rod_is_picked_and_lifted_two_feet_by_contact():
    o, tw, ix, gc = _one("rod", 0.15)
    res = gc.grasp(o.p_world, o.axis_world(), o.height, truth=lambda: ix.position(tw.data, "object0"))
    assert res.cause is None and res.lifted
    assert [p[0] for p in res.phases] == ["move above", "orient", "descend", "close", "lift"]
    assert tw.model.neq == 0
    p = ix.position(tw.data, "object0")
    assert tw.endpoint_world()[2] == pytest.approx(gr.LIFT_HEIGHT, abs=0.01)
    assert p[2] > gr.LIFT_HEIGHT - 0.05  # hanging in the fingers, ~0.6 m up
    touching = _finger_contacts(tw, ix)
    assert any(n.startswith("talon_finger1") for n in touching) and any(n.startswith("talon_finger2") for n in touching)


def test_weighing_separates_light_and_heavy():
    est = {}
    for mass in (0.04, 0.28):
        o, tw, ix, gc = _one("block", mass)
        q_w = gr.tool_down_ik(gr.P_WEIGH_WAM, np.array([0.0, 1.0, 0.0, 1.4]))[0]
        gc.hand.close(tw.time)
        base = gc.weigh_motion(q_w)
        res = gc.grasp(o.p_world, o.axis_world(), o.height, truth=lambda: ix.position(tw.data, "object0"))
        assert res.lifted
        est[mass] = gc.mass_from(gc.weigh_motion(q_w), base)
    assert est[0.28] > 3 * est[0.04]
    for m, e in est.items():
        assert e == pytest.approx(m, rel=0.3)


def test_out_of_reach_is_reported_not_attempted():
    o, tw, ix, gc = _one("ball", 0.05, p_xy=(1.6, 0.0))
    res = gc.grasp(o.p_world, None, o.height)
    assert res.cause == "out of reach" and not res.lifted


def test_sort_run_writes_a_consistent_summary(tmp_path):
    import json

    from activecatch.experiments import grasp_sort

    s = grasp_sort.run(tmp_path, seed=1, objects=2)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["objects"] == 2 == len(s["attempts"])
    assert 0 <= s["sorted_correctly"] <= s["picked"] <= 2
    assert all(1 <= a <= grasp_sort.MAX_ATTEMPTS for a in s["attempts"])
    # every attempt either picked its object or counted one failure cause
    assert sum(s["failures"].values()) == sum(a - r["picked"] for a, r in zip(s["attempts"], s["records"]))
    for r in s["records"]:
        if r["picked"]:
            assert r["final_bin"] == r["bin"]
