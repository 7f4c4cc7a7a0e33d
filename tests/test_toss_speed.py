"""Faster tosses: the toss bands, the per-band block, a one-toss run and its replay."""

import json
import math

import numpy as np
import pytest

from activecatch.experiments import toss_speed as ts
from activecatch.experiments.campaign import toss_seeds
from activecatch.sim.thrower import ThrowerParams, sample_toss

SEEDS = toss_seeds(11, 25)


def _tosses(band: str):
    return [sample_toss(s, ts.band_thrower(band)) for s in SEEDS]


def _elevation_deg(toss) -> float:
    v = toss.v_release
    return math.degrees(math.atan2(v[2], math.hypot(v[0], v[1])))


@pytest.mark.parametrize("band", list(ts.BANDS))
def test_every_band_throws_from_its_distances_at_its_release_angles(band):
    b = ts.BANDS[band]
    for toss in _tosses(band):
        # the WAM base axis is the world's z axis (config.RoomLayout)
        assert b.distance_range[0] <= math.hypot(*toss.p_release[:2]) <= b.distance_range[1]
        # the ball leaves along the arm's arc: its elevation is the release angle, give or take the
        # execution spread (1 deg sd) and the aim's allowance for drag
        lo, hi = b.release_angle_range_deg
        assert lo - 5.0 < _elevation_deg(toss) < hi + 5.0
        assert ts.FLIGHT_TIME_RANGE[0] <= toss.t_aim <= ts.FLIGHT_TIME_RANGE[1]


def test_farther_and_flatter_bands_throw_faster():
    speed = {b: np.median([np.linalg.norm(t.v_release) for t in _tosses(b)]) for b in ts.BANDS}
    far = ["1.5-2.0m", "2.0-2.5m", "2.5-3.0m", "3.0-3.5m"]
    assert all(speed[a] < speed[b] for a, b in zip(far, far[1:]))
    thesis = np.median([np.linalg.norm(sample_toss(s).v_release) for s in SEEDS])
    assert thesis < speed["flat-20-26deg"] < speed["flat-12-18deg"]
    # flatter tosses from the thesis's distances also arrive sooner
    flight = {b: np.median([t.t_aim for t in _tosses(b)]) for b in ("flat-20-26deg", "flat-12-18deg")}
    assert flight["flat-12-18deg"] < flight["flat-20-26deg"] < np.median([sample_toss(s).t_aim for s in SEEDS])


def test_an_unknown_band_is_refused_with_the_bands_named(tmp_path):
    with pytest.raises(ValueError, match="3.0-3.5m"):
        ts.band_thrower("5-6m")
    with pytest.raises(ValueError):
        ts.run(tmp_path / "x", tosses=1, bands=("1.5-2.0m", "5-6m"))
    assert not (tmp_path / "x").exists()
    assert ts.band_thrower("2.0-2.5m") != ThrowerParams()


def test_the_band_block_counts_the_toss_and_the_trigger():
    def line(caught, speed, flight, trigger, mode=None, by=None):
        return {"caught": caught, "failure_mode": mode, "release_velocity_wam": [speed, 0.0, 0.0],
                "flight_time_to_aim": flight, "t_trigger": trigger, "trigger_by": by, "toss_seed": 1}

    lines = [line(True, 3.0, 0.5, 1.0, by="offsets"), line(False, 4.0, 0.4, None, "lost by the eyes"),
             line(False, 5.0, 0.3, None, "error"), line(True, 6.0, 0.6, 1.2, by="free fall")]
    b = ts.band_block(lines)
    assert b["tosses"] == 4 and b["caught"] == 2
    assert b["release_speed_median"] == pytest.approx(4.5) and b["flight_time_median"] == pytest.approx(0.45)
    assert b["no_trigger"] == 1  # the toss that raised is counted as an error, not as a silent trigger
    assert b["triggered_by_free_fall"] == 1
    assert b["misses_by_mode"]["lost by the eyes"] == 1


@pytest.fixture(scope="module")
def speed_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("speed")
    return out, ts.run(out, seed=3, tosses=1, workers=1, progress=False, bands=("3.0-3.5m",))


def test_a_run_throws_each_band_with_the_eyes_and_the_true_flight(speed_run):
    out, s = speed_run
    assert s["experiment"] == "toss-speed" and s["policy"] == "improved" and s["errors"] == 0
    assert list(s["bands"]) == ["3.0-3.5m"] and s["bands"]["3.0-3.5m"]["thrower"]["distance_range_m"] == [3.0, 3.5]
    lines = {m: json.loads((out / "3.0-3.5m" / m / "results.jsonl").read_text()) for m in ts.MODES}
    assert lines["eyes"]["toss_seed"] == lines["true_flight"]["toss_seed"]
    for m, ln in lines.items():
        assert (ln["toss_band"], ln["toss_mode"]) == ("3.0-3.5m", m)
        assert s["bands"]["3.0-3.5m"][m]["caught"] == int(ln["caught"])
    assert s["caught_with_eyes"]["3.0-3.5m"] == float(lines["eyes"]["caught"])
    p = s["paired"]["3.0-3.5m"]
    assert p["both"] + p["only_reference"] + p["only_this"] + p["neither"] == 1
    assert (out / "toss_speed.png").stat().st_size > 0
    assert json.loads((out / "summary.json").read_text())["experiment"] == "toss-speed"


def test_a_toss_of_the_run_replays_alone(speed_run):
    from activecatch.experiments.catch import simulate_catch, summarise

    out, _ = speed_run
    line = json.loads((out / "3.0-3.5m" / "eyes" / "results.jsonl").read_text())
    again = summarise(simulate_catch(line["toss_seed"], "improved", record=False,
                                     thrower=ts.band_thrower("3.0-3.5m")))
    again = json.loads(json.dumps(again))
    assert {k: line[k] for k in again} == again
