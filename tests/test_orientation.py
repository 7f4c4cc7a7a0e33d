"""Tests of object orientation from two major-axis angles (geometry/orientation.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from activecatch.config import DEFAULT
from activecatch.geometry import gimbal, orientation, stereo

CAM = DEFAULT.camera


def _observe(centre, direction, q, half_length=0.05):
    """Project a segment through both cameras: (angles, blob centres)."""
    a, b = centre - half_length * direction, centre + half_length * direction
    angles, centres = [], []
    for cam, (t, pan) in ((1, q[:2]), (2, q[2:])):
        pa, pb, pc = (gimbal.project(x, t, pan, cam) for x in (a, b, centre))
        assert pa.valid and pb.valid and pc.valid
        angles.append(orientation.image_axis_angle(pa.pixel, pb.pixel))
        centres.append(pc.pixel)
    return angles, centres


def test_angle_convention():
    # Counter-clockwise on screen from +column; rows grow downward.
    assert orientation.image_axis_angle([0, 0], [1, 0]) == 0.0
    assert orientation.image_axis_angle([0, 0], [0, -1]) == pytest.approx(math.pi / 2)
    assert orientation.image_axis_angle([0, 0], [0, 1]) == pytest.approx(math.pi / 2)  # a line: mod pi
    assert orientation.image_axis_angle([0, 0], [1, -1]) == pytest.approx(math.pi / 4)
    assert orientation.image_axis_angle([0, 0], [-1, -1]) == pytest.approx(-math.pi / 4)
    with pytest.raises(ValueError):
        orientation.image_axis_angle([0, 0], [0, 0])


def test_rod_leaning_right_has_positive_angle():
    # At home, a rod leaning toward +x (camera right) as it rises looks counter-clockwise.
    c = np.array([gimbal.rotation_center(1)[0], 2.0, 0.0])
    pa = gimbal.project(c - [0.05, 0, 0.05], 0, 0, 1).pixel
    pb = gimbal.project(c + [0.05, 0, 0.05], 0, 0, 1).pixel
    phi = orientation.image_axis_angle(pa, pb)
    # fy = 1.25 fx: 45 deg in space is atan(1.25) on the non-square pixel grid.
    assert phi == pytest.approx(math.atan(CAM.fy / CAM.fx))


def test_vertical_rod_straight_ahead():
    p = np.array([0.1, 2.0, -0.5])
    q = stereo.aim(p).q
    ang, cen = _observe(p, np.array([0.0, 0.0, 1.0]), q)
    est = orientation.object_axis(ang, q, cen)
    assert est.valid and not est.ambiguous
    np.testing.assert_allclose(est.axis, [0, 0, 1], atol=1e-9)
    # Default centres (the eyes fixate the object) give the same answer.
    np.testing.assert_allclose(orientation.object_axis(ang, q).axis, [0, 0, 1], atol=1e-9)


@settings(max_examples=80)
@given(
    st.tuples(st.floats(-0.8, 0.8), st.floats(1.0, 3.5), st.floats(-2.0, 0.5)).map(np.array),
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).map(np.array),
    st.tuples(st.floats(-0.05, 0.05), st.floats(-0.05, 0.05), st.floats(-0.05, 0.05)).map(np.array),
)
def test_recovers_random_segments(centre, direction, gaze_error):
    assume(np.linalg.norm(direction) > 0.2)
    u = direction / np.linalg.norm(direction)
    # The eyes look near, not exactly at, the object: blobs off the image centre.
    aimed = stereo.aim(centre + gaze_error)
    assume(aimed.valid)
    q = aimed.q
    ang, cen = _observe(centre, u, q)
    est = orientation.object_axis(ang, q, cen, min_plane_angle=math.radians(5))
    if est.valid:
        assert abs(abs(est.axis @ u) - 1.0) < 1e-8
        assert est.axis[2] >= -1e-12  # canonical sign
    else:
        # Only near-parallel planes are refused: the axis is then near the epipolar plane
        # through both focal points and the object.
        assert est.ambiguous and est.normal_angle < math.radians(5)
        r1, r2 = gimbal.rotation_center(1) - centre, gimbal.rotation_center(2) - centre
        n_epi = np.cross(r1, r2)
        # the narrower the vergence angle, the farther from that plane an axis
        # can lie while the two image planes stay within 5 deg of parallel
        vergence = math.acos(r1 @ r2 / (np.linalg.norm(r1) * np.linalg.norm(r2)))
        assert abs(u @ n_epi) / np.linalg.norm(n_epi) < 2 * math.sin(math.radians(5)) / math.sin(vergence)


def test_rod_along_baseline_is_ambiguous():
    p = np.array([0.0, 2.0, -0.8])
    q = stereo.aim(p).q
    ang, cen = _observe(p, np.array([1.0, 0.0, 0.0]), q)
    est = orientation.object_axis(ang, q, cen)
    assert not est.valid and est.ambiguous and est.axis is None
    assert est.normal_angle < 1e-6 and "ambiguous" in est.reason


def test_mount_offsets_respected():
    offs = (np.array([0.01, -0.005, 0.02]), np.array([-0.008, 0.004, 0.015]))
    p = np.array([-0.3, 1.8, -0.9])
    u = np.array([0.3, -0.5, 0.8])
    u /= np.linalg.norm(u)
    q = stereo.aim(p).q
    angles, centres = [], []
    for cam, (t, pan) in ((1, q[:2]), (2, q[2:])):
        pr = [gimbal.project(x, t, pan, cam, mount_offset=offs[cam - 1]).pixel for x in (p - 0.05 * u, p + 0.05 * u, p)]
        angles.append(orientation.image_axis_angle(pr[0], pr[1]))
        centres.append(pr[2])
    est = orientation.object_axis(angles, q, centres, mount_offsets=offs)
    assert abs(abs(est.axis @ u) - 1) < 1e-9
    # Offsets move the planes but not their normals: the direction needs no A.4 compensation.
    est0 = orientation.object_axis(angles, q, centres)
    np.testing.assert_allclose(est0.axis, est.axis, atol=1e-12)
    pt, _ = orientation.image_line_plane(angles[0], centres[0], q[0], q[1], 1, mount_offset=offs[0])
    np.testing.assert_allclose(pt, gimbal.camera_pose(q[0], q[1], 1, mount_offset=offs[0])[0])


def test_bad_input():
    with pytest.raises(ValueError):
        orientation.object_axis([0.1], np.zeros(4))
    with pytest.raises(ValueError):
        orientation.image_line_plane(float("nan"), (0, 0), 0, 0, 1)


def test_square_pixel_shape_undoes_the_tall_pixels():
    # a sphere images 1.25 times taller than wide on the board's pixels (vision.packet)
    a, ang = orientation.square_pixel_shape(CAM.fy / CAM.fx, math.pi / 2)
    assert a == pytest.approx(1.0, abs=1e-9)
    # a square blob on the pixel grid is wide on square pixels, its axis horizontal
    a, ang = orientation.square_pixel_shape(1.0, 0.7)
    assert a == pytest.approx(CAM.fy / CAM.fx) and ang == pytest.approx(0.0, abs=1e-9)
    # a thin diagonal line keeps its pixel-grid angle
    a, ang = orientation.square_pixel_shape(50.0, 0.6)
    assert ang == pytest.approx(0.6, abs=1e-3) and a > 40


@pytest.mark.parametrize("yaw_deg", [-80.0, -30.0, 0.0, 45.0, 89.0])
def test_floor_axis_recovers_a_level_rod_from_one_or_both_cameras(yaw_deg):
    # a level segment on the floor 2.3 m ahead of the eyes (FEG frame, z up)
    centre = np.array([0.2, 1.3, -2.1])
    u = np.array([math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg)), 0.0])
    q = stereo.aim(centre).q
    ang, cen = _observe(centre, u, q)
    views = [(1, ang[0], cen[0], q[0], q[1]), (2, ang[1], cen[1], q[2], q[3])]
    for vs in (views, views[:1], views[1:]):
        est = orientation.floor_axis(vs)
        assert est.valid
        assert abs(abs(est.axis @ u) - 1.0) < 1e-9
        assert abs(est.axis[2]) < 1e-12
    # a wrong image angle gives a wrong axis: the test can fail
    bad = orientation.floor_axis([(1, ang[0] + 0.5, cen[0], q[0], q[1])])
    assert abs(bad.axis @ u) < 0.99
    assert not orientation.floor_axis([]).valid
