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
    # the sort's classification (3.5): light below HEAVY_MASS, heavy at or above it
    from activecatch.sim.objects import HEAVY_MASS

    assert est[0.04] < HEAVY_MASS <= est[0.28]
    for m, e in est.items():
        assert e == pytest.approx(m, rel=0.3)


def test_out_of_reach_is_reported_not_attempted():
    o, tw, ix, gc = _one("ball", 0.05, p_xy=(1.6, 0.0))
    res = gc.grasp(o.p_world, None, o.height)
    assert res.cause == "out of reach" and not res.lifted


def test_sort_run_writes_a_consistent_summary(tmp_path):
    import json

    from activecatch.experiments import grasp_sort

    s = grasp_sort.run(tmp_path, seed=1, objects=2, video=False)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["objects"] == 2 == len(s["attempts"])
    assert 0 <= s["sorted_correctly"] <= s["picked"] <= 2
    assert all(0 <= a <= grasp_sort.MAX_ATTEMPTS for a in s["attempts"])
    # the eyes found the objects: every attempt went for a real object, found by the search
    assert s["camera_path"] == "fast" and s["camera_fields"] > 0
    assert s["attempts_total"] >= 1 and all(a["target"] is not None for a in s["attempt_log"])
    assert all(a["search"] in ("Found", "Obstructed") for a in s["attempt_log"])
    # every attempt either put its object in the bin it chose or counted one failure cause
    final = {r["name"]: r["final_bin"] for r in s["records"]}
    ok = sum(1 for a in s["attempt_log"] if a["cause"] is None and final[a["target"]] == a["bin"])
    assert sum(s["failures"].values()) == s["attempts_total"] - ok
    for r in s["records"]:
        if r["picked"]:
            assert r["final_bin"] == r["bin"]


def _eyes_on(kind, yaw=0.7, p_xy=(0.55, 0.1), mass=0.1):
    """One object on the floor, the eyes aimed at its true centre, the fast path keying it."""
    from activecatch.behaviours.grasp_eyes import FloorEyes, floor_region
    from activecatch.behaviours.servo import gravity_models
    from activecatch.experiments import grasp_sort
    from activecatch.geometry.stereo import aim
    from activecatch.sim.objects import AZIMUTH_HALF_WIDTH, RADIUS_RANGE

    o, tw, ix, gc = _one(kind, mass, yaw, p_xy)
    tw.arm.set_q(grasp_sort.Q_SEARCH)  # out of the eyes' view
    gc.path = gr.JointPath(np.array([grasp_sort.Q_SEARCH]), tw.time, 1e-3)
    link = grasp_sort._make_link(tw, [o], 0, rendered=False)
    eyes = FloorEyes(tw, link, tw.gimbals, gravity_models(tw), floor_region(ROOM, RADIUS_RANGE, AZIMUTH_HALF_WIDTH),
                     -ROOM.feg_height + grasp_sort.OBJECT_CENTRE_Z)
    q = aim(ROOM.world_to_feg(np.array(o.p_world))).q
    for k, g in enumerate(tw.gimbals):
        g.set_q(q[2 * k : 2 * k + 2])
    eyes.point(q)
    return o, tw, ix, gc, eyes


@pytest.mark.parametrize("yaw", [-1.2, 0.3, 1.1])
def test_the_eyes_see_a_rod_as_elongated_and_its_axis_and_the_fingers_across_it(yaw):
    o, tw, ix, gc, eyes = _eyes_on("rod", yaw=yaw, p_xy=(0.5, -0.2))
    looks = eyes.look(radius_px=25.0)  # aimed at the true centre, not servoed on the blob's
    assert all(lk.sees for lk in looks)
    shape = eyes.shape(looks)
    assert shape["spherical"] is False and shape["aspect"] > 2.5
    a = np.array(shape["axis_world"])
    err = math.degrees(math.acos(min(1.0, abs(a @ o.axis_world()))))
    assert err < 8.0
    # the forearm angle from the eyes' axis closes the fingers across the true axis
    q, _, _ = gr.tool_down_ik(ROOM.world_to_wam(np.array(o.p_world)), np.array([0.0, 1.0, 0.0, 1.4]))
    R = endpoint_pose(q)[1]
    t = gr.forearm_angle(R, a @ ROOM.R_world_wam)
    tw.arm.set_q(q)
    tw.hand.set_q(np.array([t, 1.0, 1.0]))
    palm = mujoco.mj_name2id(tw.model, mujoco.mjtObj.mjOBJ_BODY, "talon_palm")
    closing = tw.data.xmat[palm].reshape(3, 3)[:, 0]
    assert abs(closing @ o.axis_world()) < math.sin(math.radians(10.0))


def test_the_eyes_tell_a_ball_from_a_rod_by_aspect():
    from activecatch.behaviours.grasp_eyes import EyeGraspParams

    limit = EyeGraspParams().spherical_aspect
    aspects = {}
    for kind in ("ball", "rod"):
        _, _, _, _, eyes = _eyes_on(kind, yaw=0.2, p_xy=(0.45, 0.3))
        shape = eyes.shape(eyes.look(radius_px=25.0))
        aspects[kind] = shape["aspect"]
        assert shape["spherical"] is (kind == "ball")
    assert aspects["ball"] < limit < aspects["rod"]
    assert aspects["ball"] >= 1.0


def test_fast_path_sees_the_objects_as_the_rendered_board_does():
    # the fast camera path keys the floor objects (boxes and spheres) as the board keys a
    # MuJoCo render of the same view: centre, size, square-pixel aspect and axis
    from activecatch.geometry.orientation import square_pixel_shape
    from activecatch.vision.board import VisionBoard

    o, tw, ix, gc, eyes = _eyes_on("rod", yaw=0.5, p_xy=(0.5, -0.2))
    from activecatch.experiments import grasp_sort

    link_r = grasp_sort._make_link(tw, [o], 0, rendered=True)
    try:
        board = VisionBoard(1, link_r.colour_table, link_r.board_params, np.random.default_rng(0))
        frames = link_r._cameras.capture(tw.data)
        for k in range(2):
            (bf,) = eyes.link._fast.analyse(tw.data, k).blobs[eyes.link.colour_table.names[0]]
            (br,) = board.analyse(frames[k].image).blobs[link_r.colour_table.names[0]]
            assert math.hypot(bf.col - br.col, bf.row - br.row) < 1.0
            assert bf.pixels == pytest.approx(br.pixels, rel=0.03)
            (af, phf), (ar, phr) = square_pixel_shape(bf.aspect, bf.angle), square_pixel_shape(br.aspect, br.angle)
            assert af == pytest.approx(ar, rel=0.03) and af > 2.5
            assert abs((phf - phr + math.pi / 2) % math.pi - math.pi / 2) < math.radians(2.0)
    finally:
        link_r.close()
