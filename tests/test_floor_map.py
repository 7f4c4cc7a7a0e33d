"""Tests of the floor-map experiment (experiments/floor_map.py, 3.2.4, A.4).

Small lattices (3 x 3 spanning the 6 ft square, 0.9144 m apart) through the
twin's fast vision path, so the whole file runs in seconds.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from activecatch.experiments import floor_map
from activecatch.sim.feg_errors import FegErrors

SIX_FT = 6 * floor_map.FOOT


def test_lattice_points_hand_computed():
    xy = floor_map.lattice_points(3, 0.5, centre=(1.0, -0.2))
    np.testing.assert_allclose(xy[0], [0.5, -0.7])
    np.testing.assert_allclose(xy[4], [1.0, -0.2])
    np.testing.assert_allclose(xy[-1], [1.5, 0.3])
    full = floor_map.lattice_points()
    assert full.shape == (49, 2)
    assert np.ptp(full[:, 0]) == pytest.approx(SIX_FT) and np.ptp(full[:, 1]) == pytest.approx(SIX_FT)
    with pytest.raises(ValueError):
        floor_map.lattice_points(0)


def _map(errors, seed=0):
    return floor_map.map_floor(errors, seed=seed, n=3, spacing=SIX_FT / 2, timeout=2.0)


def _stats(record, key):
    e = record[key] - record["p_true_feg"]
    assert np.all(np.isfinite(e)), f"some points were not centred: {record['status']}"
    return np.ptp(e, axis=0), np.sqrt(np.mean(np.sum(e * e, axis=1)))


def test_zero_errors_give_near_zero_variation():
    rec = _map(FegErrors.none())
    assert rec["status"] == ["centred"] * 9
    variation, rms = _stats(rec, "p_ideal_feg")
    # left: encoder counts (9.6e-5 rad), the blob's pixel grid and the lighting on the ball
    # (its lit top keys best: the eyes aim ~2 mrad high, a bias that drifts ~1 mrad over 6 ft)
    assert variation.max() < 0.008 and rms < 0.015  # rms includes the constant part of the bias


def test_joint_errors_give_a_variation_of_the_thesis_order():
    errors = FegErrors.sample(np.random.default_rng(np.random.SeedSequence([0, 1])))
    rec = _map(errors)
    variation, rms = _stats(rec, "p_ideal_feg")
    # thesis 3.2.4: < 12.7 mm for ~0.003 rad; here 0.001-0.003 rad zero errors, 0.2 % ratios
    assert 0.005 < variation.max() < 0.15
    dq = rec["q_measured"] - rec["q_aim_true"]
    assert 0.001 < np.sqrt(np.mean(dq**2)) < 0.006


def test_a4_compensation_removes_the_mounting_offsets_error():
    offsets = np.array([[0.004, -0.005, 0.003], [-0.005, 0.004, -0.002]])
    rec = _map(FegErrors(mount_offsets=offsets))
    _, rms_ideal = _stats(rec, "p_ideal_feg")
    _, rms_comp = _stats(rec, "p_compensated_feg")
    assert rms_ideal > 0.008  # offsets of a few mm cost about a centimetre
    assert rms_comp < 0.3 * rms_ideal
    # A.4's rotated-frame construction and the exact closest point of the two rays agree
    np.testing.assert_allclose(rec["p_compensated_feg"], rec["p_general_feg"], atol=5e-4)


def test_run_writes_summary_and_figure(tmp_path):
    s = floor_map.run(tmp_path, seed=3, n=2, spacing=SIX_FT, calibration_squares=False, timeout=2.0)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["n_points"] == 4 and s["n_points"] == 4
    assert (tmp_path / "floor_map.png").stat().st_size > 10_000
    for key in ("ideal_geometry", "compensated_A4"):
        assert set(on_disk[key]["range"]) == {"x", "y", "z"}
    assert len(on_disk["feg_errors"]["zero_error_rad"]) == 4
