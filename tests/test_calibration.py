"""Tests of the FEG/WAM calibrations (calibration/fit.py, calibration/direct.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from activecatch.calibration import direct, fit
from activecatch.config import DEFAULT
from activecatch.geometry import stereo

D = DEFAULT.room.half_baseline


def _rz(a):
    return Rotation.from_euler("z", a).as_matrix()


def _workspace(rng, n):
    """Ball positions around the WAM (WAM frame, m): in front of it and below the eyes."""
    return np.column_stack([rng.uniform(-0.2, 0.7, n), rng.uniform(-0.6, 0.6, n), rng.uniform(-0.4, 0.5, n)])


# ----------------------------------------------------------------- fit.py


def test_planar_hand_computed():
    # FEG points rotated by +30 deg about z then shifted: wam = Rz(30) feg + t.
    feg = np.array([[1.0, 0.0, 0.2], [0.0, 2.0, -0.1], [-1.0, 0.5, 0.4], [0.3, -0.7, 0.0]])
    R_true, t_true = _rz(math.radians(30)), np.array([0.5, -1.0, 0.25])
    wam = feg @ R_true.T + t_true
    theta = fit.planar_angle(feg, wam)
    assert theta == pytest.approx(math.radians(-30))  # eq. 3.30's matrix is Rz(-theta)
    R, t = fit.fit_planar(feg, wam)
    np.testing.assert_allclose(R, R_true, atol=1e-12)
    np.testing.assert_allclose(t, t_true, atol=1e-12)
    sse, mean = fit.fit_errors(R, t, feg, wam)
    assert sse < 1e-20 and mean < 1e-10


def test_fit_errors_hand_computed():
    feg = np.zeros((2, 3))
    wam = np.array([[0.3, 0.0, 0.0], [0.0, 0.0, 0.4]])
    sse, mean = fit.fit_errors(np.eye(3), np.zeros(3), feg, wam)
    assert sse == pytest.approx(0.09 + 0.16) and mean == pytest.approx(0.35)


def test_rigid_recovers_full_pose_and_guards_reflection():
    rng = np.random.default_rng(3)
    feg = rng.normal(size=(13, 3))
    R_true = Rotation.from_rotvec([0.3, -0.2, 1.1]).as_matrix()
    t_true = np.array([1.0, 2.0, -0.5])
    R, t = fit.fit_rigid(feg, feg @ R_true.T + t_true)
    np.testing.assert_allclose(R, R_true, atol=1e-12)
    np.testing.assert_allclose(t, t_true, atol=1e-12)
    # Mirrored data: the best proper rotation is returned, never a reflection.
    wam = feg * np.array([1.0, 1.0, -1.0])
    R, _ = fit.fit_rigid(feg, wam)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


def test_planar_degrades_when_eyes_are_1_deg_off_level_but_rigid_does_not():
    rng = np.random.default_rng(7)
    feg = _workspace(rng, 13) + np.array([0.0, 1.5, -1.5])  # points as the FEG frame sees them
    # The eye pair mounted 1 deg off level (about the baseline), plus a yaw and offset.
    R_true = _rz(math.radians(-88.0)) @ Rotation.from_euler("x", math.radians(1.0)).as_matrix()
    t_true = np.array([-0.91, 0.02, 1.53])
    noise = rng.normal(scale=0.002, size=feg.shape)  # 2 mm of measurement noise
    wam = feg @ R_true.T + t_true + noise
    sse_p, mean_p = fit.fit_errors(*fit.fit_planar(feg, wam), feg, wam)
    R, t = fit.fit_rigid(feg, wam)
    sse_r, mean_r = fit.fit_errors(R, t, feg, wam)
    assert mean_r < 0.004  # about the noise
    assert mean_p > 2.0 * mean_r and sse_p > 4.0 * sse_r
    assert direct.rotation_angle(R, R_true) < math.radians(0.3)
    # Level eyes: both fits are equally good.
    R_lvl = _rz(math.radians(-88.0))
    wam_lvl = feg @ R_lvl.T + t_true + noise
    mp = fit.fit_errors(*fit.fit_planar(feg, wam_lvl), feg, wam_lvl)[1]
    mr = fit.fit_errors(*fit.fit_rigid(feg, wam_lvl), feg, wam_lvl)[1]
    assert mp == pytest.approx(mr, rel=0.3)


def test_fit_input_validation():
    with pytest.raises(ValueError, match="N x 3"):
        fit.fit_planar(np.zeros((4, 2)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="N x 3"):
        fit.fit_rigid(np.zeros((4, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="at least 3"):
        fit.fit_rigid(np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="at least 2"):
        fit.fit_planar(np.zeros((1, 3)), np.zeros((1, 3)))
    line = np.outer(np.arange(5.0), [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="collinear"):
        fit.fit_rigid(line, line)
    with pytest.raises(ValueError, match="coincident"):
        fit.fit_planar(np.ones((3, 3)), np.ones((3, 3)))
    with pytest.raises(ValueError, match="finite"):
        fit.fit_rigid(np.full((3, 3), np.nan), np.zeros((3, 3)))


# ----------------------------------------------------------------- direct.py


def _true_cameras(yaw2_deg=1.0):
    """The nominal room layout with realistic mounting errors; camera 2 yawed off parallel."""
    c1 = direct.nominal_calibration(1)
    c2 = direct.nominal_calibration(2)
    R1 = c1.R_wam_base @ Rotation.from_rotvec([0.004, -0.003, 0.006]).as_matrix()
    R2 = c2.R_wam_base @ Rotation.from_euler("zx", [math.radians(yaw2_deg), -0.005]).as_matrix()
    return (
        direct.CameraCalibration(1, R1, c1.p_wam_center + [0.01, -0.02, 0.015], pan_offset=0.004),
        direct.CameraCalibration(2, R2, c2.p_wam_center + [-0.015, 0.01, -0.02], pan_offset=-0.003),
    )


def _observe(cams, pts, rng=None, angle_noise=0.0, point_noise=0.0):
    q = np.array([[*cams[0].aim(p), *cams[1].aim(p)] for p in pts])
    if rng is not None:
        q = q + rng.normal(scale=angle_noise, size=q.shape)
        pts = pts + rng.normal(scale=point_noise, size=pts.shape)
    return q, pts


def test_nominal_layout_sees_the_workspace():
    cam = direct.nominal_calibration(1)
    # camera 1 is 0.91 m behind the base and at world y = -D; the WAM frame is
    # yawed half a turn from the world (config.RoomLayout.wam_yaw)
    np.testing.assert_allclose(cam.p_wam_center, [0.91, D, 1.53], atol=1e-12)
    t, p = cam.aim(np.array([-0.5, 0.0, 0.0]))
    assert t < 0 and abs(p) < math.radians(45)  # looks down; pans inward within range


def test_direct_recovers_pose_noiseless():
    truth = _true_cameras()
    pts = _workspace(np.random.default_rng(11), 13)
    q, _ = _observe(truth, pts)
    cals = direct.calibrate_direct(q, pts, fit_pan_offset=True)
    for cal, tru in zip(cals, truth):
        assert cal.success, cal.message
        np.testing.assert_allclose(cal.p_wam_center, tru.p_wam_center, atol=1e-7)
        assert direct.rotation_angle(cal.R_wam_base, tru.R_wam_base) < 1e-7
        assert cal.pan_offset == pytest.approx(tru.pan_offset, abs=1e-7)
        assert cal.rms_angle < 1e-9
    # The two calibrated eyes triangulate new points exactly.
    for p in _workspace(np.random.default_rng(12), 5):
        r = direct.triangulate_wam(*cals, np.array([*truth[0].aim(p), *truth[1].aim(p)]))
        assert r.valid
        np.testing.assert_allclose(r.p, p, atol=1e-6)


def test_direct_noisy_and_beats_the_feg_frame_when_eyes_are_off_parallel():
    rng = np.random.default_rng(5)
    truth = _true_cameras(yaw2_deg=1.0)
    pts = _workspace(rng, 30)
    q, pts_meas = _observe(truth, pts, rng, angle_noise=0.001, point_noise=0.002)  # 3.2.1: 0.001 rad
    cals = direct.calibrate_direct(q, pts_meas)  # pan offsets absorbed by the base rotation
    test_pts = _workspace(rng, 40)
    for cal, tru in zip(cals, truth):
        assert cal.success
        assert np.linalg.norm(cal.p_wam_center - tru.p_wam_center) < 0.02
        assert direct.rotation_angle(cal.R_wam_base, tru.R_wam_base) < math.radians(1.0)
        assert 3e-4 < cal.rms_angle < 3e-3  # about the noise
        # Lines of sight on fresh, noiseless points are right to about the angle noise.
        errs = [cal.angular_error(*tru.aim(p), p) for p in test_pts]
        assert np.mean(errs) < 0.0015
    q_test = np.array([[*truth[0].aim(p), *truth[1].aim(p)] for p in test_pts])
    err_direct = np.mean([np.linalg.norm(direct.triangulate_wam(*cals, qi).p - p) for qi, p in zip(q_test, test_pts)])
    # The thesis's route: triangulate in a FEG frame that assumes parallel eyes, then fit_rigid.
    feg = np.array([stereo.triangulate(qi).p for qi in q])
    R, t = fit.fit_rigid(feg, pts_meas)
    err_feg = np.mean(
        [np.linalg.norm(R @ stereo.triangulate(qi).p + t - p) for qi, p in zip(q_test, test_pts)]
    )
    assert err_direct < 0.01
    assert err_feg > 4.0 * err_direct


def test_direct_from_an_initial_guess_with_few_points():
    truth = _true_cameras()
    pts = _workspace(np.random.default_rng(2), 6)
    q, _ = _observe(truth, pts)
    cal = direct.calibrate_camera(2, q[:, 2:], pts, fit_pan_offset=True, initial=direct.nominal_calibration(2))
    assert cal.success
    np.testing.assert_allclose(cal.p_wam_center, truth[1].p_wam_center, atol=1e-6)
    with pytest.raises(ValueError, match="9"):
        direct.calibrate_camera(2, q[:, 2:], pts)


def test_direct_with_known_mount_offset():
    off = np.array([0.005, -0.004, 0.03])
    t1, _ = _true_cameras()
    t1 = direct.CameraCalibration(1, t1.R_wam_base, t1.p_wam_center, t1.pan_offset, off)
    pts = _workspace(np.random.default_rng(4), 15)
    q = np.array([t1.aim(p) for p in pts])
    # The aim really centres the point: the line of sight from the offset focal point hits it.
    o, u = t1.line_of_sight(*q[0])
    assert np.linalg.norm(np.cross(pts[0] - o, u)) < 1e-10
    cal = direct.calibrate_camera(1, q, pts, fit_pan_offset=True, mount_offset=off)
    np.testing.assert_allclose(cal.p_wam_center, t1.p_wam_center, atol=1e-7)


def test_direct_input_validation():
    with pytest.raises(ValueError, match="camera"):
        direct.calibrate_camera(3, np.zeros((10, 2)), np.zeros((10, 3)))
    with pytest.raises(ValueError, match="N x 2"):
        direct.calibrate_camera(1, np.zeros((10, 3)), np.zeros((10, 3)))
    with pytest.raises(ValueError, match="N x 4"):
        direct.calibrate_direct(np.zeros((10, 3)), np.zeros((10, 3)))
    with pytest.raises(ValueError, match="finite"):
        direct.calibrate_camera(1, np.full((10, 2), np.nan), np.zeros((10, 3)))
