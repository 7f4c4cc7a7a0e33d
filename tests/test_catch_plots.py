"""Plots of one catch (Figs. 5-7..5-13, Table 5.1) and the snatch-vs-catch measures."""

import csv
from types import SimpleNamespace

import numpy as np
import pytest

from activecatch.behaviours.catching import CatchLog
from activecatch.experiments import arm_tracking as at
from activecatch.experiments import catch_plots as cp
from activecatch.experiments.catch import CatchRecord, simulate_catch
from activecatch.experiments.snatch_vs_catch import timing_sensitivity

G = np.array([0.0, 0.0, -9.81])


def synthetic_record():
    """A hand-made record: a ball on an exact parabola, a hand lagging its path by a known error."""
    t = np.arange(0.0, 1.0, 0.005)
    p0, v0, t_rel = np.array([1.4, 0.9, 0.4]), np.array([-2.0, -1.5, 2.3]), 0.2
    tau = np.clip(t - t_rel, 0.0, None)[:, None]
    ball = p0 + v0 * tau + 0.5 * G * tau**2
    log = CatchLog(t_trigger=0.21, t_close=0.4, t_catch=0.7)
    for k, ts in enumerate(np.arange(0.21, 0.6, 1 / 60)):
        pt = p0 + v0 * (ts - t_rel) + 0.5 * G * (ts - t_rel) ** 2
        log.samples.append((ts, pt + np.array([0.002, 0.0, 0.0])))  # 2 mm measurement bias in x
        C = np.column_stack([G, v0 + G * (0.21 - t_rel), p0 + v0 * (0.21 - t_rel) + 0.5 * G * (0.21 - t_rel) ** 2])
        log.constants.append((ts, k + 1, C))
        if k >= 5:
            log.plans.append((ts, 0.7, 0.6, True))
    log.p_catch = p0 + v0 * 0.5 + 0.5 * G * 0.25
    for ta in np.arange(0.0, 1.0, 0.005):
        pd = np.array([0.5, 0.2, 0.3]) + 0.1 * ta
        err = np.array([0.0, 0.03, 0.0]) if ta < 0.45 else np.array([0.003, 0.0, 0.004])  # 3 cm, then 5 mm
        log.arm.append((ta, pd, pd - err, np.full(3, 0.1), np.zeros(3)))
    truth = {"t": t, "ball": ball, "hand": np.tile([0.5, 0.2, 0.3], (len(t), 1))}
    return CatchRecord(0, "thesis", True, None, log, truth, {}, 1.0, SimpleNamespace(t_release=t_rel))


def test_arm_tracking_error_in_the_last_0p2_s():
    e = at.arm_tracking_error(synthetic_record())
    assert e["max_m"] == pytest.approx(0.005) and e["rms_m"] == pytest.approx(0.005)
    assert e["max_axis_m"] == pytest.approx([0.003, 0.0, 0.004])
    assert e["within_1cm"] is True
    assert e["samples_in_window"] == 41  # 0.50 .. 0.70 s at 200 Hz
    assert e["overall_max_m"] == pytest.approx(0.03)


def test_arm_tracking_error_without_a_catch_time():
    rec = synthetic_record()
    rec.log.t_catch = None
    e = at.arm_tracking_error(rec)
    assert e["max_m"] is None and e["within_1cm"] is None and e["overall_max_m"] == pytest.approx(0.03)


def test_constants_reproduce_the_parabola():
    rec = synthetic_record()
    t_ref = cp.fit_time_origin(rec)
    assert t_ref == pytest.approx(0.21)
    p = cp.evaluate_constants(rec.log.constants[-1][2], rec.truth["t"][100:150], t_ref)
    np.testing.assert_allclose(p, rec.truth["ball"][100:150], atol=1e-12)


def test_measurement_error_and_catch_point_history():
    rec = synthetic_record()
    m = cp.measurement_error(rec)
    np.testing.assert_allclose(m["error"], np.tile([0.002, 0.0, 0.0], (len(m["t"]), 1)), atol=1e-3)
    h = cp.catch_point_history(rec)
    assert len(h["t"]) == len(rec.log.plans)
    np.testing.assert_allclose(h["distance_from_final"], 0.0, atol=1e-12)  # exact fit: the point never moves


def test_table_rows_follow_table_5_1():
    rows = cp.table_5_1_rows(synthetic_record())
    assert [r["n_points"] for r in rows] == [2, 5, 10, 15, 20, 24]  # 24 samples in all: the last row
    assert rows[0]["a_z"] == pytest.approx(-9.81) and rows[0]["t_s"] == pytest.approx(1 / 60)


def test_timing_sensitivity_of_a_waiting_and_a_matching_hand():
    t = np.arange(0.0, 1.0, 0.005)
    ball = np.stack([3.0 * t, np.zeros_like(t), np.ones_like(t)], axis=1)  # 3 m/s along x
    waiting = timing_sensitivity({"t": t, "ball": ball, "hand": np.tile(ball[100], (len(t), 1))}, 0.5)
    assert waiting["hand_ball_distance_m"]["0"] == pytest.approx(0.0, abs=1e-12)
    assert waiting["hand_ball_distance_m"]["5"] == pytest.approx(0.015)  # 5 ms at 3 m/s: more than 1/2 in
    assert waiting["hand_ball_distance_m"]["-10"] == pytest.approx(0.030)
    assert waiting["relative_speed_mps"] == pytest.approx(3.0)
    matching = timing_sensitivity({"t": t, "ball": ball, "hand": ball + [0.0, 0.004, 0.0]}, 0.5)
    assert matching["hand_ball_distance_m"]["10"] == pytest.approx(0.004)
    assert matching["relative_speed_mps"] == pytest.approx(0.0, abs=1e-9)
    none = timing_sensitivity({"t": t, "ball": ball, "hand": ball}, None)
    assert none["hand_ball_distance_m"]["0"] is None


def test_snatch_vs_catch_counts_each_policy_the_thesis_way_too():
    from activecatch.experiments.repeatability import repeatability
    from activecatch.experiments.snatch_vs_catch import _policy_summary

    lines = [{"index": i, "caught": i % 3 != 0, "failure_mode": None if i % 3 else "passed through the fingers",
              "catch_point_wam": [-0.5 + 0.01 * i, 0.0, 0.2], "sim_seconds": 2.0} for i in range(6)]
    lines.append({"index": 6, "caught": False, "failure_mode": "judged uncatchable", "catch_point_wam": None,
                  "sim_seconds": 1.0})
    s = _policy_summary(lines)
    assert s["repeatability"] == repeatability(lines)
    assert s["repeatability"]["attempts"] == 6 and s["repeatability"]["caught"] == 4 and s["tosses"] == 7


def test_synthetic_figures(tmp_path):
    files = cp.write_catch_figures(synthetic_record(), tmp_path)
    assert len(files) == 9


@pytest.fixture(scope="module")
def recorded():
    return simulate_catch(3, "thesis", record=True)


def test_figures_for_one_simulated_catch(recorded, tmp_path):
    files = cp.write_catch_figures(recorded, tmp_path)
    names = {f.rsplit("/", 1)[-1] for f in files}
    assert names == {"catch_3d.png", "catch_xyz.png", "catch_plan.png", "catch_eye_error.png",
                     "catch_arm_error.png", "catch_velocity.png", "catch_acceleration.png",
                     "fit_constants.csv", "fit_constants.md"}
    for f in files:
        if f.endswith(".png"):
            assert (tmp_path / f.rsplit("/", 1)[-1]).stat().st_size > 15_000
    with open(tmp_path / "fit_constants.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(recorded.log.constants) > 0
    assert [int(r["n_points"]) for r in rows] == sorted(int(r["n_points"]) for r in rows)
    assert "| samples |" in (tmp_path / "fit_constants.md").read_text()


def test_simulated_catch_measures(recorded):
    e = at.arm_tracking_error(recorded)
    arm = at.arm_series(recorded)
    norms = np.linalg.norm(arm["p_desired"] - arm["p_actual"], axis=1)
    assert e["overall_max_m"] == pytest.approx(norms.max())
    if recorded.log.t_catch is not None:
        assert e["samples_in_window"] >= 30 and 0 <= e["rms_m"] <= e["max_m"]
    m = cp.measurement_error(recorded)
    assert len(m["t"]) > 5 and np.median(np.linalg.norm(m["error"], axis=1)) < 0.05  # eyes see the ball to cm
    h = cp.catch_point_history(recorded)
    if recorded.log.p_catch is not None and len(h["t"]):
        # the frozen catch point is the last plan's: the rebuild from the logged constants must find it
        assert h["distance_from_final"][-1] < 1e-6
