"""Tests of the calibration experiment (experiments/calibrate.py, 3.3.2, 6.2.1).

The eyes see the ball through a minimal geometric stand-in for the vision link
(the ball's centre projected through the MuJoCo cameras' poses, no lighting or
occlusion): what is under test is the data collection in the twin and the
fits, not the vision boards' noise, which at the 5 mm level would hide the
0.5 deg tilt the planar fit cannot absorb.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from activecatch.calibration.direct import rotation_angle
from activecatch.config import DEFAULT
from activecatch.experiments import calibrate
from activecatch.kinematics.wam import endpoint
from activecatch.sim.feg_errors import FegErrors, pitch_misalignment
from activecatch.sim.runtime import DelayLine
from activecatch.vision.packet import Blob, BlobPacket

POINTS = calibrate.CALIBRATION_POINTS[[0, 3, 4, 7, 8, 9, 10, 11, 12]]


class GeometricLink:
    """Packets of the ball's centre as seen by the twin's cameras, 35 ms late."""

    def __init__(self, twin, seed=0, latency=0.035):
        self.twin, self.latency = twin, latency
        self._line = DelayLine()
        self._n = 0

    def attach(self, loop):
        loop.add_block("capture", self.twin.config.rates.camera_hz, self._capture)

    def _capture(self, t):
        tw, cm = self.twin, self.twin.config.camera
        p = tw.ball_position()
        for k, cam in enumerate(tw.ix.feg_cameras):
            v = tw.data.cam_xmat[cam].reshape(3, 3).T @ (p - tw.data.cam_xpos[cam])  # x right, y up, -z ahead
            col, row = cm.cx + cm.fx * v[0] / -v[2], cm.cy - cm.fy * v[1] / -v[2]
            blobs = (Blob(row, col, 100, math.pi / 2, 1.25),) if abs(col - cm.cx) < 115 and abs(row - cm.cy) < 115 else ()
            self._line.push(t + self.latency, BlobPacket(k + 1, "orange", self._n, t, t + self.latency, blobs))
        self._n += 1

    def receive(self, t):
        return self._line.pop_ready(t)


def test_wam_ik_reaches_every_calibration_point_within_limits():
    lo, hi = np.array(DEFAULT.wam.lower), np.array(DEFAULT.wam.upper)
    room = DEFAULT.room
    eyes = room.world_to_wam(room.p_world_feg)
    for p in calibrate.CALIBRATION_POINTS:
        q = calibrate.wam_ik(p, face=eyes - p)
        assert np.linalg.norm(endpoint(q) - p) < 1e-9
        assert np.all(q > lo) and np.all(q < hi)
        # the safe workspace of 4.4.1
        assert math.hypot(p[0], p[1]) > 0.25 and np.linalg.norm(p) < 1.0
    with pytest.raises(ValueError):
        calibrate.wam_ik([2.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def calibration_cases():
    out = {}
    for name, e in (("level", FegErrors.none()),
                    ("tilted", FegErrors(misalignment=pitch_misalignment(1, math.radians(1.0))))):
        out[name] = calibrate.run_case(e, 0, points_wam=POINTS, settle=0.2, timeout=1.5,
                                       link_factory=lambda tw, s: GeometricLink(tw, s))
    return out


def test_zero_errors_recover_the_true_transform(calibration_cases):
    record, fits = calibration_cases["level"]
    assert record["status"] == ["centred"] * len(POINTS)
    R_true, t_true = calibrate.true_transform()
    for key in ("planar", "rigid"):
        f = fits[key]
        assert f["rotation_error_rad"] < 1e-3, key
        assert f["translation_error_m"] < 2e-3, key
        assert f["mean_error_m"] < 1e-3, key
    assert fits["direct"]["mean_error_m"] < 1e-3
    # no joint errors to find: the joint fit finds none and the same transform
    assert fits["planar_joints"]["mean_error_m"] < 1e-3
    assert np.abs(fits["planar_joints"]["joint_zero_rad"]).max() < 3e-4
    assert fits["planar_joints"]["rotation_error_rad"] < 1e-3
    # the WAM's measurement (kinematics of the resolver angles) is where the ball really is
    assert np.abs(record["p_wam"] - record["p_wam_true"]).max() < 2e-4


def test_planar_fit_degrades_with_one_eye_1_deg_off_parallel_and_rigid_does_not(calibration_cases):
    _, level = calibration_cases["level"]
    _, tilted = calibration_cases["tilted"]
    assert tilted["planar"]["sse_m2"] > 10.0 * tilted["rigid"]["sse_m2"]
    assert tilted["planar"]["mean_error_m"] > 3.0 * level["planar"]["mean_error_m"]
    assert tilted["rigid"]["mean_error_m"] < 1e-3
    # eqs. 3.20-3.22 with the mean tilt see the room turned by half the misalignment about the baseline
    R_p, R_r = np.array(tilted["planar"]["R_wam_feg"]), np.array(tilted["rigid"]["R_wam_feg"])
    assert rotation_angle(R_p, R_r) == pytest.approx(math.radians(0.5), abs=math.radians(0.1))
    # the direct per-camera calibration has no mounting assumption either
    assert tilted["direct"]["mean_error_m"] < 1e-3


def test_run_writes_summary_and_figure(tmp_path):
    s = calibrate.run(tmp_path, seed=1, points_wam=POINTS[:4], settle=0.15, timeout=1.5,
                      link_factory=lambda tw, sd: GeometricLink(tw, sd))
    assert (tmp_path / "summary.json").exists() and (tmp_path / "calibration.png").stat().st_size > 10_000
    assert len(s["cases"]) == 2
    for case in s["cases"].values():
        assert {"planar", "planar_joints", "rigid"} <= set(case["fits"])  # direct needs >= 9 points
        assert case["errors"]["zero_error_rad"] != [0.0] * 4
