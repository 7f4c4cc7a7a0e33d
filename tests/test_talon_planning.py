"""Tests of the Talon orientation and closing time (planning/talon.py, 4.6, B.2)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activecatch.config import WamLimits
from activecatch.kinematics.wam import frames
from activecatch.planning.talon import (
    approach_angle,
    close_command_time,
    closing_direction_wam,
    fold_half_turn,
    forearm_angle,
    should_close,
    velocity_in_hand_frame,
)

LO, HI = np.array(WamLimits().lower), np.array(WamLimits().upper)


def test_hand_computed_at_zero_posture():
    # q = 0: frame 4 is the base frame (Table B.1), so v_ee = v_wam.
    q = np.zeros(4)
    np.testing.assert_allclose(velocity_in_hand_frame(q, [1.0, 2.0, 3.0]), [1.0, 2.0, 3.0], atol=1e-15)
    # Ball along x4: fingers must close along y4, forearm +-pi/2.
    assert abs(forearm_angle(q, [2.0, 0.0, -1.0])) == pytest.approx(math.pi / 2)
    # Ball along y4: close along x4, forearm 0 (pi folded by a half turn).
    assert forearm_angle(q, [0.0, -3.0, 5.0]) == pytest.approx(0.0, abs=1e-15)
    # Ball along (1, 1): phi = pi/4, theta = 3 pi/4 folded to -pi/4.
    theta = forearm_angle(q, [1.0, 1.0, 0.0])
    assert theta == pytest.approx(-math.pi / 4)
    np.testing.assert_allclose(closing_direction_wam(q, theta), [1 / math.sqrt(2), -1 / math.sqrt(2), 0], atol=1e-15)


def test_hand_computed_arm_horizontal():
    # q = (0, pi/2, 0, 0): the arm points along -x; frame 4 has x4 = +z_wam,
    # y4 = +y_wam, z4 = -x_wam (forward kinematics of Table B.1).
    q = np.array([0.0, math.pi / 2, 0.0, 0.0])
    R = frames(q)[4][:3, :3]
    np.testing.assert_allclose(R, [[0, 0, -1], [0, 1, 0], [1, 0, 0]], atol=1e-15)
    # A ball falling straight down (-z_wam = -x4) must be met by fingers closing
    # along y4 = y_wam: forearm +-pi/2.
    theta = forearm_angle(q, [0.0, 0.0, -3.0])
    assert abs(theta) == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(np.abs(closing_direction_wam(q, theta)), [0, 1, 0], atol=1e-15)
    # A ball moving along y_wam: close along x4 = z_wam, forearm 0.
    assert forearm_angle(q, [0.0, 2.0, 0.0]) == pytest.approx(0.0, abs=1e-15)


@settings(max_examples=80, deadline=None)
@given(
    q=st.tuples(*(st.floats(lo, hi) for lo, hi in zip(LO, HI))).map(np.array),
    v=st.tuples(*(st.floats(-4.0, 4.0),) * 3).map(np.array),
)
def test_fingers_close_perpendicular_to_the_ball(q, v):
    z4 = frames(q)[4][:3, 2]  # forearm axis from the forward kinematics
    v_perp = v - (v @ z4) * z4
    if np.linalg.norm(v_perp) < 1e-2:
        return
    theta = forearm_angle(q, v)
    assert -math.pi / 2 <= theta <= math.pi / 2
    c = closing_direction_wam(q, theta)
    assert np.linalg.norm(c) == pytest.approx(1.0)
    assert abs(c @ z4) < 1e-12  # the fingers close across the forearm
    assert abs(c @ v) < 1e-9 * max(1.0, np.linalg.norm(v))  # and across the ball's path
    # Equivalently c is +-(z4 x v) normalised.
    n = np.cross(z4, v)
    assert abs(abs(c @ n) / np.linalg.norm(n) - 1.0) < 1e-9


def test_degenerate_velocity_along_the_forearm_uses_fallback():
    q = np.array([0.3, 0.8, 0.2, 1.2])
    z4 = frames(q)[4][:3, 2]
    assert forearm_angle(q, 2.0 * z4, fallback=0.4) == pytest.approx(0.4)
    assert forearm_angle(q, 2.0 * z4, fallback=3.0) == pytest.approx(3.0 - math.pi)
    with pytest.raises(ValueError):
        forearm_angle(q, [1.0, 0.0])


def test_fold_half_turn():
    for raw, folded in ((0.0, 0.0), (math.pi, 0.0), (3 * math.pi / 4, -math.pi / 4), (-2.0, math.pi - 2.0)):
        assert fold_half_turn(raw) == pytest.approx(folded, abs=1e-15)


def test_matches_the_twin_fingers():
    """The finger bodies of the MuJoCo twin (models/wam.xml) sit at +-x of the
    palm; the line between them is the closing direction."""
    mujoco = pytest.importorskip("mujoco")
    xml = Path(__file__).resolve().parents[1] / "activecatch" / "models" / "wam.xml"
    try:
        model = mujoco.MjModel.from_xml_path(str(xml))
    except Exception as exc:  # the twin is being built elsewhere
        pytest.skip(f"twin model does not load: {exc}")
    data = mujoco.MjData(model)
    names = ["wam_j1", "wam_j2", "wam_j3", "wam_j4", "talon_forearm"]
    adr = [model.jnt_qposadr[model.joint(n).id] for n in names]
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(LO, HI)
        v = rng.normal(0.0, 2.0, 3)
        theta = forearm_angle(q, v)
        data.qpos[:] = 0.0
        data.qpos[adr] = np.append(q, theta)
        mujoco.mj_kinematics(model, data)
        d = data.body("talon_finger1_link").xpos - data.body("talon_finger2_link").xpos
        base = data.site("wam_base")
        c = base.xmat.reshape(3, 3).T @ (d / np.linalg.norm(d))  # world to WAM frame
        np.testing.assert_allclose(c, closing_direction_wam(q, theta), atol=1e-9)
        assert abs(c @ v) < 1e-8 * np.linalg.norm(v)


def test_approach_angle_is_measured_from_the_way_into_the_palm():
    # q = 0: frame 4 is the base frame, the forearm axis z4 = +z_wam, the palm toward -z4
    q = np.zeros(4)
    for v, angle in (([0.0, 0.0, -3.0], 0.0), ([2.0, 0.0, 0.0], math.pi / 2), ([0.0, -1.0, 0.0], math.pi / 2),
                     ([0.0, 0.0, 1.0], math.pi), ([1.0, 0.0, -1.0], math.pi / 4), ([0.0, 1.0, 1.0], 3 * math.pi / 4)):
        assert approach_angle(q, v) == pytest.approx(angle, abs=1e-15), v
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = rng.uniform(LO, HI)
        v = rng.normal(0.0, 2.0, 3)
        z4 = frames(q)[4][:3, 2]
        assert approach_angle(q, v) == pytest.approx(math.acos(-(v @ z4) / np.linalg.norm(v)), abs=1e-9)
        assert approach_angle(q, -2.5 * z4) == pytest.approx(0.0, abs=1e-7)
        assert approach_angle(q, np.cross(z4, v)) == pytest.approx(math.pi / 2, abs=1e-9)


def test_the_approach_angle_of_a_ball_moving_from_the_grasp_centre_to_the_twin_palm_is_zero():
    """In the twin (models/talon.xml) the palm plate lies down the forearm axis from the grasp centre."""
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_path(str(Path(__file__).resolve().parents[1] / "activecatch" / "models" / "wam.xml"))
    data = mujoco.MjData(model)
    adr = [model.jnt_qposadr[model.joint(n).id] for n in ("wam_j1", "wam_j2", "wam_j3", "wam_j4", "talon_forearm")]
    rng = np.random.default_rng(12)
    for _ in range(10):
        q = rng.uniform(LO, HI)
        data.qpos[:] = 0.0
        data.qpos[adr] = np.append(q, rng.uniform(-1.5, 1.5))
        mujoco.mj_kinematics(model, data)
        d = data.geom("talon_palm_plate").xpos - data.site("talon_grasp_centre").xpos
        d_wam = data.site("wam_base").xmat.reshape(3, 3).T @ d
        assert approach_angle(q, d_wam) == pytest.approx(0.0, abs=1e-9)


def test_close_command_timing():
    assert close_command_time(10.0) == pytest.approx(10.0 - 0.33)
    assert close_command_time(10.0, close_lead=0.25) == pytest.approx(9.75)
    assert not should_close(9.66, 10.0)
    assert should_close(9.6701, 10.0)
    assert should_close(9.9, 10.0)
    with pytest.raises(ValueError):
        close_command_time(10.0, close_lead=-0.1)


def test_kept_hand_frame_velocity_is_the_fresh_one():
    """velocity_in_hand_frame keeps its last answer: asked again (or after another q or v) it
    gives the bits of R^T v from endpoint_pose, in an array of the caller's own."""
    from activecatch.kinematics.wam import endpoint_pose
    from activecatch.planning import talon

    rng = np.random.default_rng(4)
    qs, vs = rng.uniform(-1.5, 1.5, (3, 4)), rng.normal(size=(3, 3))
    for i, j in rng.integers(0, 3, (30, 2)):
        out = velocity_in_hand_frame(qs[i], vs[j])
        assert out.tobytes() == (endpoint_pose(qs[i])[1].T @ vs[j]).tobytes()
        out[:] = np.nan  # the caller's own array
    assert np.isfinite(talon._LAST_V_EE[1]).all()
