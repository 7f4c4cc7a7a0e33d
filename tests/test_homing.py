"""Homing of the eyes (3.2.1): joint limits to ~0.003 rad, calibration squares to ~0.001 rad."""

import numpy as np
import pytest

from activecatch.behaviours.homing import (
    STOP_REPEATABILITY,
    HomingParams,
    calibration_squares_feg,
    home_eyes,
    homed_gimbals,
    true_offsets,
)
from activecatch.experiments.delay import build_eye_rig
from activecatch.sim.feg_errors import FegErrors


def _rig(seed: int, zero_error):
    rng = np.random.default_rng(seed)
    errors = FegErrors.sample(rng).with_(zero_error=np.asarray(zero_error, float))
    rig = build_eye_rig(seed, errors=errors)
    for g in rig.gimbals:  # power-up anywhere in the range
        g.set_q(rng.uniform(-0.5, 0.5, 2))
    return rig, errors


def test_calibration_squares_match_the_scene():
    import mujoco

    from activecatch.sim.twin import Twin

    tw = Twin()
    for k, p_feg in enumerate(calibration_squares_feg()):
        gid = mujoco.mj_name2id(tw.model, mujoco.mjtObj.mjOBJ_GEOM, f"calib_square{k + 1}")
        centre = tw.world_to_feg(tw.model.geom_pos[gid])
        # the face toward the eyes is half the box's depth nearer than its centre
        assert np.allclose(p_feg, centre - np.array([0.0, tw.model.geom_size[gid][0], 0.0]), atol=1e-9)
        # straight ahead of its camera at home
        assert p_feg[0] == pytest.approx(0.41275 if k == 0 else -0.41275)
        assert p_feg[2] == pytest.approx(0.0, abs=1e-9)


def test_exact_stops_give_the_true_zero():
    """Without the limit-switch error the soft stops' penetration cancels in the mid-point."""
    rig, errors = _rig(1, [0.3, -0.25, -0.4, 0.2])
    res = home_eyes(rig.twin.loop, rig.gimbals, np.random.default_rng(0), None,
                    HomingParams(stop_repeatability=0.0), rig.gravity)
    assert res.status == "coarse only"
    assert np.max(np.abs(res.coarse - true_offsets(errors))) < 1e-4
    # both stops of each axis were found: the measured span, in joint angle, is the joint's range
    # plus the soft stops' penetration (a few mrad under the push torque at each end)
    for cam, (j_tilt, j_pan) in ((1, (0, 1)), (2, (2, 3))):
        st = res.stop_readings[cam]
        tilt_span = (st["tilt_high"] - st["tilt_low"]) * (1 + errors.gear_error[j_tilt])
        pan_span = (st["pan_high"] - st["pan_low"]) * (1 + errors.gear_error[j_pan])
        assert np.pi < tilt_span < np.pi + 0.01
        assert np.pi / 2 < pan_span < np.pi / 2 + 0.01


def test_homing_recovers_the_zero_offsets():
    rig, errors = _rig(2, [-0.35, 0.3, 0.25, -0.2])
    res = home_eyes(rig.twin.loop, rig.gimbals, np.random.default_rng(7), rig.link, gravity=rig.gravity)
    assert res.status == "homed", res.reason
    truth = true_offsets(errors)
    coarse_err = res.coarse - truth
    fine_err = res.fine - truth
    # limits: the mean of two readings each within +/-0.003 rad
    assert np.max(np.abs(coarse_err)) <= STOP_REPEATABILITY + 2e-4
    assert np.max(np.abs(coarse_err)) > 1e-4  # the switch error was applied
    # calibration squares: ~0.001 rad (parallax of the 5 mm focal-point offsets at 4.85 m, centroid bias)
    assert np.max(np.abs(fine_err)) <= 1.5e-3
    assert np.sqrt(np.mean(fine_err**2)) < np.sqrt(np.mean(coarse_err**2))
    # the homed gimbals read the true angles to that accuracy
    homed = homed_gimbals(rig.gimbals, res.offsets)
    q_true = np.concatenate([g.true_q() for g in rig.gimbals])
    q_homed = np.concatenate([h.read().q for h in homed])
    assert np.max(np.abs(q_homed - q_true)) < 2e-3


def test_bad_input():
    with pytest.raises(ValueError):
        HomingParams(speed=0.0)
    with pytest.raises(ValueError):
        HomingParams(tilt_limits=(1.0, -1.0))
    with pytest.raises(ValueError):
        homed_gimbals((None, None), [0.0, np.nan, 0.0, 0.0])
