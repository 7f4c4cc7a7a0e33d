"""The twin's models: kinematics, geometry, names and stability (issue: digital twin)."""

import math

import mujoco
import numpy as np
import pytest

from activecatch.config import DEFAULT
from activecatch.sim.scene import MODELS_DIR, NAMES, SceneIndex, load_model


def dh_endpoint_independent(q):
    """Table B.1 written out again here, independently of activecatch.kinematics."""
    table = [(0.0, 0.0, math.pi / 2), (0.0, 0.0, -math.pi / 2), (0.5588, 0.04064, math.pi / 2),
             (0.0, -0.02794, -math.pi / 2)]
    T = np.eye(4)
    for theta, (d, a, alpha) in zip(q, table):
        ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                          [0, sa, ca, d], [0, 0, 0, 1]])
    return (T @ np.array([0, 0, 0.46196, 1.0]))[:3], T[:3, :3]


@pytest.fixture(scope="module")
def scene():
    model = load_model()
    return model, mujoco.MjData(model), SceneIndex(model)


def test_wam_endpoint_matches_table_b1(scene):
    model, data, ix = scene
    rng = np.random.default_rng(7)
    lo, hi = np.array(DEFAULT.wam.lower), np.array(DEFAULT.wam.upper)
    for _ in range(50):
        q = rng.uniform(lo, hi)
        data.qpos[ix.wam_qpos] = q
        mujoco.mj_kinematics(model, data)
        base = data.site_xpos[ix.wam_base_site]
        R_world_base = data.site_xmat[ix.wam_base_site].reshape(3, 3)
        p_mj = R_world_base.T @ (data.site_xpos[ix.wam_endpoint_site] - base)
        p_dh, _ = dh_endpoint_independent(q)
        np.testing.assert_allclose(p_mj, p_dh, atol=1e-9)


def test_kinematics_module_matches_independent_dh():
    from activecatch.kinematics.wam import endpoint, endpoint_jacobian

    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-2, 2, 4)
        np.testing.assert_allclose(endpoint(q), dh_endpoint_independent(q)[0], atol=1e-12)
        J = endpoint_jacobian(q)
        eps = 1e-6
        J_fd = np.column_stack([(endpoint(q + eps * e) - endpoint(q - eps * e)) / (2 * eps) for e in np.eye(4)])
        np.testing.assert_allclose(J, J_fd, atol=1e-7)


def test_zero_pose_points_straight_up(scene):
    model, data, ix = scene
    data.qpos[:] = 0
    mujoco.mj_kinematics(model, data)
    up = data.site_xpos[ix.wam_endpoint_site] - data.site_xpos[ix.wam_base_site]
    assert up[2] == pytest.approx(0.5588 + 0.46196)
    assert math.hypot(up[0], up[1]) == pytest.approx(0.04064 - 0.02794)


def test_room_geometry(scene):
    model, data, ix = scene
    data.qpos[:] = 0
    mujoco.mj_forward(model, data)
    room = DEFAULT.room
    cam1 = data.cam_xpos[ix.feg_cameras[0]]
    cam2 = data.cam_xpos[ix.feg_cameras[1]]
    base = data.site_xpos[ix.wam_base_site]
    assert np.linalg.norm(cam1 - cam2) == pytest.approx(0.8255, abs=1e-9)
    assert cam1[2] == pytest.approx(2.13) and cam2[2] == pytest.approx(2.13)
    mid = 0.5 * (cam1 + cam2)
    assert base[0] - mid[0] == pytest.approx(0.91)  # the eyes are 0.91 m behind the base
    assert base[2] == pytest.approx(room.wam_base_height)
    # camera 1 sits at +D along the baseline of the FEG frame (Fig. 3-7)
    p_feg = room.R_world_feg.T @ (cam1 - room.p_world_feg)
    np.testing.assert_allclose(p_feg, [room.half_baseline, 0, 0], atol=1e-12)
    # at home both cameras look along FEG +y, level
    for cam in ix.feg_cameras:
        forward_world = -data.cam_xmat[cam].reshape(3, 3)[:, 2]
        np.testing.assert_allclose(room.R_world_feg.T @ forward_world, [0, 1, 0], atol=1e-12)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert data.geom_xpos[floor][2] == 0.0


def test_joint_ranges_and_names(scene):
    model, _, _ = scene

    def rng_of(name):
        return model.jnt_range[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]

    for name, lo, hi in zip(NAMES.wam_joints, DEFAULT.wam.lower, DEFAULT.wam.upper):
        np.testing.assert_allclose(rng_of(name), [lo, hi])
    for tilt, pan in NAMES.feg_joints:
        np.testing.assert_allclose(rng_of(tilt), [-math.pi / 2, math.pi / 2], atol=1e-4)
        np.testing.assert_allclose(rng_of(pan), [-math.pi / 4, math.pi / 4], atol=1e-4)
    np.testing.assert_allclose(rng_of("talon_forearm"), [-math.pi / 2, math.pi / 2], atol=1e-4)
    for finger in ("talon_finger1", "talon_finger2"):
        lo, hi = rng_of(finger)
        assert hi >= math.radians(70) and lo <= 0
    for cam in NAMES.feg_cameras + (NAMES.overview_camera,):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cam) >= 0
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "ball") >= 0


def test_masses_and_motor_limits(scene):
    model, _, _ = scene
    for body, mass in [("wam_link1", 10.77), ("wam_link2", 3.87), ("wam_link3", 1.80), ("wam_link4", 1.07)]:
        assert model.body_mass[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)] == pytest.approx(mass)
    ball = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "ball")
    assert model.body_mass[ball] == pytest.approx(DEFAULT.ball.mass)
    for motor, limit in zip(NAMES.wam_motors, DEFAULT.wam.peak_joint_torque):
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, motor)
        np.testing.assert_allclose(model.actuator_ctrlrange[i], [-limit, limit])
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "feg1_cam")
    np.testing.assert_array_equal(model.cam_resolution[cam], [256, 240])
    fx = model.cam_intrinsic[cam][0] / model.cam_sensorsize[cam][0] * 256
    assert fx == pytest.approx(DEFAULT.camera.fx, rel=1e-5)


def test_ball_drag_coefficient_from_fluid_model(scene):
    """MuJoCo's ellipsoid model gives the ball a drag coefficient of 0.5."""
    model, data, ix = scene
    m = mujoco.MjModel.from_xml_path(str((MODELS_DIR / "scene.xml").resolve()))
    m.opt.gravity[:] = 0
    d = mujoco.MjData(m)
    v = 4.0
    d.qpos[ix.ball_qpos : ix.ball_qpos + 3] = [1.0, 0.0, 1.5]
    d.qvel[ix.ball_qvel : ix.ball_qvel + 3] = [v, 0.0, 0.0]
    mujoco.mj_forward(m, d)
    force = -d.qfrc_passive[ix.ball_qvel]
    ball = DEFAULT.ball
    cd = 2 * force / (ball.air_density * math.pi * ball.radius**2 * v**2)
    assert cd == pytest.approx(ball.drag_coefficient, rel=0.02)


@pytest.mark.parametrize("xml", ["scene.xml", "wam.xml", "talon.xml", "feg.xml"])
def test_scene_files_step_under_random_commands_without_warnings(xml):
    model = load_model(MODELS_DIR / xml)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(11)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    steps = int(round(2.0 / model.opt.timestep))
    for k in range(steps):
        if k % 20 == 0:
            data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [(i, w.number) for i, w in enumerate(data.warning) if w.number]
    assert np.all(np.isfinite(data.qpos))
