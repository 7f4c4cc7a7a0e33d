"""The thesis's repeatability accounting (5.2) over constructed campaign lines."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activecatch.experiments.campaign import wilson_interval
from activecatch.experiments.repeatability import CUBE_SIDE, in_cube, is_attempt, repeatability


def line(point, caught, mode=None, **extra):
    return {"catch_point_wam": None if point is None else list(point), "caught": caught,
            "failure_mode": None if caught else mode, **extra}


def test_the_cube_is_two_feet():
    assert CUBE_SIDE == pytest.approx(2 * 12 * 0.0254)


def test_attempts_are_tosses_the_arm_went_for():
    assert is_attempt(line((-0.5, 0.0, 0.2), True))
    assert is_attempt(line((-0.5, 0.0, 0.2), False, "passed through the fingers"))
    assert not is_attempt(line((-0.5, 0.0, 0.2), False, "judged uncatchable"))
    assert not is_attempt(line(None, False, "lost by the eyes"))
    assert not is_attempt(line((-0.5, 0.0, 0.2), False, "error", error="RuntimeError: boom"))


def test_cube_membership_is_per_axis_with_its_faces_inside():
    h = CUBE_SIDE / 2
    P = np.array([[h, 0, 0], [-h, h, -h], [h + 1e-6, 0, 0], [0, 0, -h - 1e-6], [0.1, -0.2, 0.3]])
    assert in_cube(P, (0, 0, 0)).tolist() == [True, True, False, False, True]
    with pytest.raises(ValueError, match="positive"):
        in_cube(P, (0, 0, 0), side=0.0)


def test_only_attempts_in_the_cube_round_the_median_count():
    lines = [
        line((-0.50, 0.00, 0.20), True),
        line((-0.45, 0.05, 0.25), False, "passed through the fingers"),
        line((-0.55, -0.05, 0.15), True),
        line((-0.50, 0.02, 0.18), False, "hit the hand"),
        line((-0.48, 0.01, 0.21), True),
        line((-0.10, 0.90, 0.60), True),  # an attempt far from the others' area
        line((-0.50, 0.00, 0.20), False, "judged uncatchable"),  # in the area, but no attempt
        line(None, False, "lost by the eyes"),
    ]
    r = repeatability(lines)
    assert r["tosses"] == 8 and r["attempts"] == 6
    assert r["cube_centre_wam"] == pytest.approx([-0.49, 0.015, 0.205])
    assert r["in_cube"] == 5 and r["caught"] == 3
    assert r["success_rate"] == pytest.approx(0.6)
    assert r["ci95"] == pytest.approx(list(wilson_interval(3, 5)))
    assert r["misses_by_mode"] == {"passed through the fingers": 1, "hit the hand": 1}
    assert r["misses_by_contact"] == {"unknown": 2}  # lines written before the contact was kept
    assert r["longest_catch_run"] == 1  # caught, missed, caught, missed, caught


def test_a_given_centre_replaces_the_median():
    lines = [line((-0.5, 0.0, 0.2), True), line((0.5, 0.0, 0.2), False, "hit the hand")]
    r = repeatability(lines, centre_wam=(0.5, 0.0, 0.2))
    assert r["in_cube"] == 1 and r["caught"] == 0 and r["success_rate"] == 0.0


def test_no_attempts_give_no_rate():
    r = repeatability([line(None, False, "lost by the eyes"), line((0, 0, 0), False, "judged uncatchable")])
    assert r["attempts"] == 0 and r["in_cube"] == 0 and r["success_rate"] is None and r["ci95"] is None
    assert r["longest_catch_run"] == 0


points = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 3)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(points, st.booleans()), min_size=1, max_size=40))
def test_the_count_is_the_caught_share_of_the_attempts_in_the_cube(tosses):
    lines = [line(p, c, "hit the hand") for p, c in tosses]
    r = repeatability(lines)
    P = np.array([p for p, _ in tosses])
    inside = np.all(np.abs(P - np.median(P, axis=0)) <= CUBE_SIDE / 2, axis=1)
    assert r["in_cube"] == int(inside.sum())
    assert r["caught"] == sum(c for (_, c), k in zip(tosses, inside) if k)
    assert r["caught"] + sum(r["misses_by_mode"].values()) == r["in_cube"]
    assert (r["success_rate"] is None) == (r["in_cube"] == 0)
