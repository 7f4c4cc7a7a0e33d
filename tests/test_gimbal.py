"""Tests of the FEG camera model (geometry/gimbal.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activecatch.config import DEFAULT, CameraModel
from activecatch.geometry import gimbal

D = DEFAULT.room.half_baseline
CAM = DEFAULT.camera

tilts = st.floats(-1.4, 1.4)
pans = st.floats(-0.75, 0.75)
cams = st.sampled_from([1, 2])


def test_home_pose_axes():
    p, R = gimbal.camera_pose(0.0, 0.0, 1)
    np.testing.assert_allclose(p, [D, 0, 0])
    np.testing.assert_allclose(R[:, 0], [1, 0, 0], atol=1e-15)  # image right = +x
    np.testing.assert_allclose(R[:, 1], [0, 0, -1], atol=1e-15)  # image down = -z
    np.testing.assert_allclose(R[:, 2], [0, 1, 0], atol=1e-15)  # forward = +y
    p2, _ = gimbal.camera_pose(0.0, 0.0, 2)
    np.testing.assert_allclose(p2, [-D, 0, 0])


def test_sign_conventions():
    _, u = gimbal.line_of_sight(0.3, 0.0, 1)
    assert u[2] > 0 and abs(u[0]) < 1e-15  # positive tilt looks up
    _, u = gimbal.line_of_sight(0.0, 0.3, 2)
    assert u[0] < 0 and abs(u[2]) < 1e-15  # positive pan looks toward -x
    np.testing.assert_allclose(u, [-math.sin(0.3), math.cos(0.3), 0.0])


@given(tilts, pans)
def test_pan_axis_is_tilted_z(t, p):
    # The pan axis is the camera's up axis after tilting: Rx(t) z, whatever the pan.
    R = gimbal.gimbal_rotation(t, p)
    np.testing.assert_allclose(R[:, 2], [0, -math.sin(t), math.cos(t)], atol=1e-14)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0)
    # The image-up axis (-cam y) is that same pan axis.
    _, Rc = gimbal.camera_pose(t, p, 1)
    np.testing.assert_allclose(-Rc[:, 1], R[:, 2], atol=1e-14)


def test_hand_computed_pixel():
    # Camera 1 at home; point 2 m ahead, 0.1 m to the right, 0.05 m up.
    pr = gimbal.project([D + 0.1, 2.0, 0.05], 0.0, 0.0, 1, CAM)
    assert pr.valid and pr.in_view
    assert pr.depth == pytest.approx(2.0)
    np.testing.assert_allclose(pr.pixel, [CAM.cx + CAM.fx * 0.05, CAM.cy - CAM.fy * 0.025])
    # non-square pixels: the same angle is 1.25 times more rows than columns
    assert CAM.fy / CAM.fx == pytest.approx(1.25)


def test_centre_pixel_on_line_of_sight():
    o, u = gimbal.line_of_sight(0.2, -0.4, 2)
    pr = gimbal.project(o + 3.0 * u, 0.2, -0.4, 2)
    np.testing.assert_allclose(pr.pixel, [CAM.cx, CAM.cy], atol=1e-9)


@settings(max_examples=60)
@given(tilts, pans, cams, st.floats(-120, 370), st.floats(-120, 350), st.floats(0.5, 5.0))
def test_pixel_ray_project_round_trip(t, p, cam, col, row, depth):
    off = np.array([0.003, -0.01, 0.02])
    o, u = gimbal.pixel_ray(col, row, t, p, cam, CAM, mount_offset=off)
    assert np.linalg.norm(u) == pytest.approx(1.0)
    pr = gimbal.project(o + depth * u, t, p, cam, CAM, mount_offset=off)
    assert pr.valid
    np.testing.assert_allclose(pr.pixel, [col, row], atol=1e-7)


def test_mount_offset_moves_focal_point_with_camera():
    off = [0.0, 0.0, 0.02]  # 2 cm forward along the optical axis
    p, _ = gimbal.camera_pose(0.0, 0.0, 1, mount_offset=off)
    np.testing.assert_allclose(p, [D, 0.02, 0.0], atol=1e-15)
    p, _ = gimbal.camera_pose(math.pi / 2, 0.0, 1, mount_offset=off)
    np.testing.assert_allclose(p, [D, 0.0, 0.02], atol=1e-15)
    p, _ = gimbal.camera_pose(0.0, math.pi / 2, 2, mount_offset=off)
    np.testing.assert_allclose(p, [-D - 0.02, 0.0, 0.0], atol=1e-15)


def test_behind_camera_is_invalid():
    pr = gimbal.project([D, -1.0, 0.0], 0.0, 0.0, 1)
    assert not pr.valid and pr.pixel is None and "behind" in pr.reason
    assert not gimbal.project([D, 0.0, 0.0], 0.0, 0.0, 1).valid  # at the focal point
    pr = gimbal.project([D + 5.0, 1.0, 0.0], 0.0, 0.0, 1)  # in front but far off the sensor
    assert pr.valid and not pr.in_view


@given(tilts, pans)
def test_angles_of_direction_inverts_sight(t, p):
    t2, p2 = gimbal.angles_of_direction(gimbal.sight_direction(t, p))
    assert t2 == pytest.approx(t, abs=1e-12) and p2 == pytest.approx(p, abs=1e-12)


def test_bad_input():
    with pytest.raises(ValueError, match="camera"):
        gimbal.camera_pose(0.0, 0.0, 3)
    with pytest.raises(ValueError, match="p_feg"):
        gimbal.project([1.0, 2.0], 0.0, 0.0, 1)
    with pytest.raises(ValueError, match="finite"):
        gimbal.camera_pose(float("nan"), 0.0, 1)
    with pytest.raises(ValueError, match="baseline"):
        gimbal.angles_of_direction([1.0, 0.0, 0.0])


def test_other_camera_model():
    cm = CameraModel(width=640, height=480, half_fov_x_rad=math.radians(20), pixel_aspect=1.0)
    pr = gimbal.project([D, 1.0, -0.1], 0.0, 0.0, 1, cm)
    np.testing.assert_allclose(pr.pixel, [cm.cx, cm.cy + cm.fy * 0.1])
