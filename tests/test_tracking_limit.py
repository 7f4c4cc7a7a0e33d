"""Tracking limit (3.4.3): a slow pass is kept in view, a very fast one is lost."""

import json

import numpy as np
import pytest

from activecatch.behaviours.eyes import THESIS_EYES
from activecatch.experiments.tracking_limit import IMPROVED_FAST_EYES, StraightPass, max_kept_speed, run, run_pass


def test_path_speeds_up_smoothly():
    p = StraightPass(5.0)
    ts = np.linspace(0, p.t_end, 4001)
    z = np.array([p.state(t)[0][2] for t in ts])
    vz = np.array([p.state(t)[1][2] for t in ts])
    assert z[0] == pytest.approx(-1.2) and z[-1] == pytest.approx(0.3)
    assert np.allclose(np.gradient(z, ts)[5:-5], vz[5:-5], atol=0.02)
    assert vz.max() == pytest.approx(5.0)
    assert p.state(p.rest + p.T_ramp)[0][2] == pytest.approx(-1.2 + 0.8)


def test_slow_pass_kept_fast_pass_lost():
    slow = run_pass(2.0, THESIS_EYES)
    assert slow["kept_in_view"] and slow["packets"]["1"] > 20
    fast = run_pass(12.0, IMPROVED_FAST_EYES)
    assert not fast["kept_in_view"]
    assert fast["packets_without_blob"]["1"] + fast["packets_without_blob"]["2"] > 0


def test_max_kept_speed():
    res = [{"speed_mps": 1.0, "kept_in_view": True}, {"speed_mps": 2.0, "kept_in_view": True},
           {"speed_mps": 3.0, "kept_in_view": False}, {"speed_mps": 4.0, "kept_in_view": True}]
    assert max_kept_speed(res) == 2.0
    assert max_kept_speed(res[2:3]) is None


def test_the_run_reports_each_trackers_fastest_kept_pass_and_draws_it(tmp_path):
    summary = run(tmp_path, speeds=(2.0, 12.0, 14.0, 16.0), presets={"thesis": THESIS_EYES})
    tracker = summary["trackers"]["thesis"]
    # the sweep stops after two lost passes in a row (16 m/s is never run), and reports the speed below the first
    assert [p["speed_mps"] for p in tracker["passes"]] == [2.0, 12.0, 14.0]
    assert [p["kept_in_view"] for p in tracker["passes"]] == [True, False, False]
    assert tracker["max_speed_mps"] == 2.0 and tracker["tracker"] == THESIS_EYES.tracker
    assert json.loads((tmp_path / "summary.json").read_text())["trackers"]["thesis"]["max_speed_mps"] == 2.0
    assert (tmp_path / "tracking_limit.png").stat().st_size > 0
