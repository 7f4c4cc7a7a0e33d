"""Success rate by release speed and catch distance (5.2) over constructed campaign lines."""

import math

import pytest

from activecatch.experiments.campaign import wilson_interval
from activecatch.experiments.difficulty import (DISTANCE_EDGES, SPEED_EDGES, catch_distance, difficulty,
                                                rate_by_bins, release_speed)


def line(speed, caught, point=(-0.5, 0.0, 0.2), mode=None):
    return {"release_velocity_wam": None if speed is None else [0.6 * speed, 0.0, 0.8 * speed],
            "catch_point_wam": None if point is None else list(point), "caught": caught,
            "failure_mode": None if caught else (mode or "passed through the fingers")}


def test_the_measures():
    assert release_speed(line(3.7, True)) == pytest.approx(3.7)
    assert release_speed({"caught": True}) is None  # a line from before the field
    assert catch_distance(line(3.0, True, point=(0.3, -0.4, 0.9))) == pytest.approx(0.5)  # z plays no part
    assert catch_distance(line(3.0, False, point=None, mode="lost by the eyes")) is None


def test_bins_are_half_open_and_count_catches():
    lines = [line(s, c) for s, c in ((2.5, True), (3.0, True), (3.0, False), (3.49, False), (4.7, True), (9.0, False))]
    lines.append(line(None, True))  # no speed: left out
    bins = rate_by_bins(lines, release_speed, SPEED_EDGES)
    assert [(b["from"], b["to"]) for b in bins] == [(0.0, 3.0), (3.0, 3.5), (3.5, 4.0), (4.0, 4.5), (4.5, None)]
    assert [(b["tosses"], b["caught"]) for b in bins] == [(1, 1), (3, 1), (0, 0), (0, 0), (2, 1)]
    assert bins[1]["success_rate"] == pytest.approx(1 / 3)
    assert bins[1]["ci95"] == pytest.approx(list(wilson_interval(1, 3)))
    assert bins[2]["success_rate"] is None and bins[2]["ci95"] is None
    with pytest.raises(ValueError, match="increasing"):
        rate_by_bins(lines, release_speed, (0.0, 3.0, 3.0))
    with pytest.raises(ValueError, match="at least two"):
        rate_by_bins(lines, release_speed, (1.0,))


def test_distance_counts_attempts_only_and_speed_every_toss():
    lines = [
        line(3.2, True, point=(-0.30, 0.0, 0.2)),
        line(3.2, False, point=(-0.90, 0.0, 0.2)),
        line(3.2, False, point=(-0.30, 0.0, 0.2), mode="judged uncatchable"),  # no attempt: no distance bin
        line(3.2, False, point=None, mode="lost by the eyes"),
    ]
    d = difficulty(lines)
    assert [b["tosses"] for b in d["by_release_speed_m_s"]] == [0, 4, 0, 0, 0]
    by_distance = d["by_catch_distance_m"]
    assert [b["tosses"] for b in by_distance] == [1, 0, 0, 0, 1]
    assert by_distance[0]["caught"] == 1 and by_distance[-1]["caught"] == 0
    assert len(by_distance) == len(DISTANCE_EDGES) - 1 and math.isinf(DISTANCE_EDGES[-1])
