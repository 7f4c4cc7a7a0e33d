"""The cross calibration with the eyes' joint errors (calibration/joints.py) and the stack's use of it."""

from __future__ import annotations

import numpy as np
import pytest

from activecatch.behaviours.catching import Calibration
from activecatch.calibration.joints import JointCorrection, fit_planar_with_joints
from activecatch.experiments.catch import calibration_points_wam, stack_calibration
from activecatch.geometry import stereo
from activecatch.sim.feg_errors import FegErrors
from activecatch.sim.twin import Twin

D = Twin().config.room.half_baseline


def _scene():
    tw = Twin()
    return tw, tw.config.room


def _errors(zero, gain=(0.0, 0.0, 0.0, 0.0)):
    return FegErrors(zero_error=np.array(zero, float), gear_error=np.array(gain, float))


def _flight_points(rng, n=200):
    """WAM-frame points over a toss, thrower side (-x) to the catch region."""
    return np.column_stack([rng.uniform(-2.0, -0.4, n), rng.uniform(-0.7, 0.7, n), rng.uniform(-0.2, 0.9, n)])


def _errors_over(cal: Calibration, errors: FegErrors, room, pts) -> np.ndarray:
    out = []
    for p in pts:
        q = stereo.aim_general(room.world_to_feg(room.wam_to_world(p)), D, errors.mount_offsets_pair())
        out.append(np.linalg.norm(cal.to_wam(errors.reported_from_true(q.q), "rays", D) - p))
    return np.array(out)


def test_joint_correction_maps_both_ways():
    c = JointCorrection([0.002, -0.001, 0.0, 0.003], [0.001, -0.002, 0.0005, 0.0])
    q = np.array([0.3, -0.5, 0.2, 0.7])
    np.testing.assert_allclose(c.reported_from_true(c.true_from_reported(q)), q, atol=1e-15)
    e = _errors(c.zero, c.gain)
    np.testing.assert_allclose(c.reported_from_true(q), e.reported_from_true(q), atol=1e-15)


def test_noiseless_fit_recovers_a_vergence_error_the_planar_fit_cannot():
    """The eyes' pans homed 3 mrad apart (opposite zero errors) change the triangulated depth
    with range, a stretch no rigid motion absorbs: the planar fit keeps millimetres of error
    over the flight, the joint fit finds the zero errors and a tenth of that error."""
    tw, room = _scene()
    errors = _errors([0.0, 0.003, 0.0, -0.003])
    rng = np.random.default_rng(3)
    cals = {m: stack_calibration(tw, errors, rng, centroid_noise_px=1e-9, wam_noise=1e-9, triangulation="rays",
                                 method=m)[0] for m in ("planar", "planar_joints")}
    pts = _flight_points(np.random.default_rng(4))
    e_planar = _errors_over(cals["planar"], errors, room, pts)
    e_joints = _errors_over(cals["planar_joints"], errors, room, pts)
    assert np.median(e_planar) > 0.01
    assert np.median(e_joints) < 0.15 * np.median(e_planar)
    np.testing.assert_allclose(cals["planar_joints"].joints.zero[[1, 3]], [0.003, -0.003], atol=5e-4)


def test_with_noise_and_sampled_errors_the_joint_fit_is_better_over_the_flight():
    tw, room = _scene()
    pts = _flight_points(np.random.default_rng(5), 100)
    med = {"planar": [], "planar_joints": []}
    for seed in range(8):
        errors = FegErrors.sample(np.random.default_rng(seed))
        for m in med:
            cal, info = stack_calibration(tw, errors, np.random.default_rng(100 + seed), triangulation="rays", method=m)
            assert info["method"] == m and info["points"] == len(calibration_points_wam())
            med[m].append(np.median(_errors_over(cal, errors, room, pts)))
    assert np.median(med["planar_joints"]) < 0.75 * np.median(med["planar"])


def test_same_data_same_answer_and_bad_input():
    tw, room = _scene()
    errors = FegErrors.sample(np.random.default_rng(1))
    a, _ = stack_calibration(tw, errors, np.random.default_rng(2), method="planar_joints")
    b, _ = stack_calibration(tw, errors, np.random.default_rng(2), method="planar_joints")
    assert np.array_equal(a.R, b.R) and np.array_equal(a.joints.zero, b.joints.zero)
    with pytest.raises(ValueError, match="calibration method"):
        stack_calibration(tw, errors, np.random.default_rng(2), method="magic")

    def tri(q):
        r = stereo.triangulate(q, D)
        return r.p if r.valid else None

    q = np.zeros((3, 4))
    with pytest.raises(ValueError, match="at least 4"):
        fit_planar_with_joints(q, np.zeros((3, 3)), tri)
    with pytest.raises(ValueError, match="N x 4"):
        fit_planar_with_joints(np.zeros((5, 3)), np.zeros((5, 3)), tri)
    with pytest.raises(ValueError, match="zero_sd"):
        fit_planar_with_joints(np.zeros((5, 4)), np.zeros((5, 3)), tri, zero_sd=0.0)
    with pytest.raises(ValueError, match="gain"):
        JointCorrection(np.zeros(4), [-1.0, 0, 0, 0])


def test_calibration_aim_inverts_to_wam():
    tw, room = _scene()
    errors = FegErrors.sample(np.random.default_rng(7))
    cal, _ = stack_calibration(tw, errors, np.random.default_rng(8), triangulation="rays", method="planar_joints")
    p = np.array([-1.2, 0.3, 0.4])
    q_rep = cal.aim(p, D)
    np.testing.assert_allclose(cal.to_wam(q_rep, "rays", D), p, atol=1e-9)
