"""The hand-tolerance experiment (5.3.1): settings, the tolerance rule, and the physics."""

from __future__ import annotations

import json

import pytest

from activecatch.behaviours.catching import POLICIES
from activecatch.experiments import hand_tolerance as ht


def test_no_tosses_is_refused_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="tosses"):
        ht.run(tmp_path / "x", tosses=0)
    assert not (tmp_path / "x").exists()


def test_settings_shift_the_aim_or_the_close_command():
    base = POLICIES["improved"]
    assert ht._policy_for("base", "improved") == base
    pol = ht._policy_for(ht.setting_name("y", -10), "improved")
    assert pol.catch_offset_wam == pytest.approx((0.0, -0.010, 0.0))
    late = ht._policy_for(ht.setting_name("dt", 5), "improved")
    assert late.close_lead == pytest.approx(base.close_lead - 0.005)  # closes 5 ms later
    assert late.catch_offset_wam == base.catch_offset_wam


def test_tolerance_is_the_offset_both_sides_keep_half_the_base_rate():
    rates = {-20: 0.2, -10: 0.6, -5: 0.9, 5: 0.8, 10: 0.5, 20: 0.45}
    assert ht.tolerance_from_rates(rates, 1.0) == 10  # -20 falls below 0.5, +20 too
    assert ht.tolerance_from_rates(rates, 0.8) == 10
    assert ht.tolerance_from_rates({-5: 0.1, 5: 1.0}, 1.0) == 0  # one side fails at once
    assert ht.tolerance_from_rates({-5: 1.0, 5: 1.0}, 0.0) == 0
    # a dip further out ends the reach even if a larger offset recovers
    assert ht.tolerance_from_rates({-5: 1, -10: 0.1, -20: 1, 5: 1, 10: 1, 20: 1}, 1.0) == 5


def test_a_side_that_never_falls_below_half_gives_only_a_lower_bound():
    rates = {-20: 0.2, -10: 0.6, -5: 0.9, 5: 0.8, 10: 0.5, 20: 0.45}
    assert ht.side_reaches(rates, 1.0) == {"-": (10, True), "+": (10, True)}
    assert not ht.tolerance_is_lower_bound(rates, 1.0)
    held = {-20: 0.9, -10: 1.0, 10: 1.0, 20: 0.8}  # both sides hold out to the largest offset tried
    assert ht.side_reaches(held, 1.0) == {"-": (20, False), "+": (20, False)}
    assert ht.tolerance_from_rates(held, 1.0) == 20 and ht.tolerance_is_lower_bound(held, 1.0)
    one = {-20: 0.9, -10: 1.0, 10: 1.0, 20: 0.3}  # the late side ends at 10: a bounded tolerance
    assert ht.tolerance_from_rates(one, 1.0) == 10 and not ht.tolerance_is_lower_bound(one, 1.0)
    tie = {-10: 1.0, 10: 1.0, 20: 0.3}  # "-" holds to 10, all it tried; "+" ends at 10: bounded
    assert ht.tolerance_from_rates(tie, 1.0) == 10 and not ht.tolerance_is_lower_bound(tie, 1.0)
    assert ht.side_reaches({-5: 1.0, 5: 1.0}, 0.0) == {"-": (0, True), "+": (0, True)}


def test_the_offsets_tried_bracket_the_thesis_figures_and_reach_past_them():
    for grid, thesis in ((ht.POSITION_OFFSETS_MM, ht.THESIS_POSITION_MM), (ht.TIME_OFFSETS_MS, ht.THESIS_TIME_MS)):
        assert sorted(-v for v in grid if v < 0) == sorted(v for v in grid if v > 0)  # the same both sides
        assert min(v for v in grid if v > 0) <= thesis and max(grid) >= 2 * thesis


def test_the_physics_decides_a_perfectly_aimed_catch_and_a_4_cm_miss():
    # toss 0 of campaign seed 0, the true flight given to the catcher
    seed = 3757552657
    assert ht.tolerance_worker(seed, "improved|base")["caught"]
    miss = ht.tolerance_worker(seed, "improved|" + ht.setting_name("y", 40))
    assert not miss["caught"] and miss["failure_mode"] in ("hit the hand", "passed through the fingers")


def test_the_run_derives_each_tolerance_from_its_settings_rates(tmp_path, monkeypatch):
    # two offsets a side instead of six, on one toss: the whole run, its files and its arithmetic
    monkeypatch.setattr(ht, "POSITION_OFFSETS_MM", (-40, 5))
    monkeypatch.setattr(ht, "TIME_OFFSETS_MS", (-5, 5))
    summary = ht.run(tmp_path, seed=0, tosses=1, workers=1, progress=False)
    assert summary["base_success_rate"] == 1.0  # the toss of the physics test above, aimed true
    assert summary["base_too_low"] is False
    rates = summary["success_rate"]
    assert set(rates) == {"base", "x-40", "x+5", "y-40", "y+5", "z-40", "z+5", "dt-5", "dt+5"}
    for name, rate in rates.items():
        lines = [json.loads(line) for line in (tmp_path / "results" / f"{name}.jsonl").read_text().splitlines()]
        assert [line["setting"] for line in lines] == [name]
        assert rate == sum(bool(line["caught"]) for line in lines) / len(lines)
    for a in ht.AXES:
        assert summary["position_tolerance_mm"][a] == ht.tolerance_from_rates(
            {v: rates[ht.setting_name(a, v)] for v in (-40, 5)}, 1.0)
    assert rates["y-40"] == 0.0 and summary["position_tolerance_mm"]["y"] == 0  # 4 cm off across the fingers
    assert summary["timing_tolerance_ms"] == ht.tolerance_from_rates({-5: rates["dt-5"], 5: rates["dt+5"]}, 1.0)
    assert summary["position_reach_mm"]["y"]["-"] == 0  # the side that set y's tolerance, which is bounded
    assert summary["at_least"]["y"] is False and set(summary["at_least"]) == {"x", "y", "z", "timing"}
    timing = {-5: rates["dt-5"], 5: rates["dt+5"]}
    assert summary["at_least"]["timing"] == ht.tolerance_is_lower_bound(timing, 1.0)
    assert summary["timing_reach_ms"] == {k: r for k, (r, _) in ht.side_reaches(timing, 1.0).items()}
    assert (tmp_path / "hand_tolerance.png").stat().st_size > 0


def test_a_baseline_that_catches_too_little_is_said_to(tmp_path, monkeypatch):
    def only_offsets_catch(seed, spec):  # a baseline of no catches: no tolerance can be read off it
        return {"seed": seed, "policy": spec, "setting": spec.split("|")[1], "caught": not spec.endswith("|base"),
                "failure_mode": None, "sim_seconds": 1.0}

    monkeypatch.setattr(ht, "tolerance_worker", only_offsets_catch)
    monkeypatch.setattr(ht, "POSITION_OFFSETS_MM", (-5, 5))
    monkeypatch.setattr(ht, "TIME_OFFSETS_MS", (-5, 5))
    summary = ht.run(tmp_path, seed=0, tosses=2, workers=1, progress=False)
    assert summary["base_success_rate"] == 0.0 and summary["base_too_low"] is True
    assert summary["position_tolerance_mm"] == {"x": 0, "y": 0, "z": 0} and summary["timing_tolerance_ms"] == 0
