"""Tests of the catch time / point search (planning/catch_point.py, thesis 4.4)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activecatch.planning.catch_point import (
    CatchPointParams,
    CatchPointPlanner,
    ParabolicBallPath,
    Reason,
    WorkspaceLimits,
    ball_path_from_constants,
    closest_approach_time,
)

G = 9.81
LIM = WorkspaceLimits()
T0 = 3.0  # fit origin (absolute time) used throughout
# The geometric rules of 4.4.2 alone; the deceleration check has its own test.
GEOM = CatchPointParams(stop_deceleration=None)


def planner(**kw):
    return CatchPointPlanner(CatchPointParams(stop_deceleration=None, **kw))


def toss(p_xy0, v_xy, z_at, t_at, vz=2.5, t_origin=T0):
    """Parabola with x-y p_xy0 + v_xy tau and z(tau) = z_at at tau = t_at."""
    z0 = z_at - vz * t_at + 0.5 * G * t_at**2
    C = np.array(
        [[0.0, v_xy[0], p_xy0[0]], [0.0, v_xy[1], p_xy0[1]], [-G, vz, z0]], dtype=float
    )
    return ball_path_from_constants(C, t_origin)


def test_parabolic_path_matches_eq_4_1():
    C = np.array([[0.0, -1.928, 1.378], [0.0, -1.587, 0.911], [-10.146, 2.335, 0.428]])
    path = ParabolicBallPath(C, t_origin=1.0)
    p, v = path.predict(1.5)
    tau = 0.5
    np.testing.assert_allclose(p, C @ [tau**2 / 2, tau, 1.0])
    np.testing.assert_allclose(v, C[:, :2] @ [tau, 1.0])
    np.testing.assert_allclose(path.acceleration(7.0), C[:, 0])
    with pytest.raises(ValueError):
        ParabolicBallPath(np.zeros((3, 2)))
    with pytest.raises(ValueError):
        ParabolicBallPath(np.full((3, 3), np.nan))


def test_closest_approach_eq_4_2():
    # |p| (-p^ . v^) / |v|: from (2, 0) at 1 m/s toward the base: 2 s after t0.
    assert closest_approach_time([2.0, 0.0, 5.0], [-1.0, 0.0, 9.0], 1.0) == pytest.approx(3.0)
    # Passing (1, 1) moving along -x: closest at x = 0, 1 s later.
    assert closest_approach_time([1.0, 1.0, 0.0], [-1.0, 0.0, 0.0], 0.0) == pytest.approx(1.0)
    # Moving away: the closest approach was in the past.
    assert closest_approach_time([1.0, 0.0, 0.0], [2.0, 0.0, 0.0], 0.0) == pytest.approx(-0.5)
    assert closest_approach_time([1.0, 0.0, 0.0], [0.0, 0.0, 3.0], 0.0) is None


def test_normal_path_catches_at_closest_approach():
    path = toss([1.5, 0.5], [-2.0, 0.0], z_at=0.2, t_at=0.75)
    plan = planner().plan(path, t_now=T0, t_origin=T0)
    assert plan.catchable and plan.reason == ""
    assert plan.t_catch == pytest.approx(T0 + 0.75)
    np.testing.assert_allclose(plan.p_catch, [0.0, 0.5, 0.2], atol=1e-12)
    np.testing.assert_allclose(plan.v_catch, path.predict(T0 + 0.75)[1])
    assert not plan.far_adjusted and not plan.frozen


def test_path_through_inner_cylinder_steps_back_to_its_edge():
    path = toss([1.5, 0.1], [-2.0, 0.0], z_at=0.2, t_at=0.75)
    prm = GEOM
    plan = CatchPointPlanner(prm).plan(path, T0, T0)
    assert plan.catchable
    # Stepped back a whole number of steps from the closest approach ...
    k = (T0 + 0.75 - plan.t_catch) / prm.step
    assert k == pytest.approx(round(k)) and round(k) > 0
    # ... to the first point outside the cylinder: hand-computed |x| >= sqrt(.25^2 - .1^2).
    x_edge = np.sqrt(0.25**2 - 0.1**2)
    tau_edge = (1.5 - x_edge) / 2.0
    assert plan.t_catch - T0 <= tau_edge < plan.t_catch - T0 + prm.step
    assert np.hypot(*plan.p_catch[:2]) >= LIM.inner_radius


def test_low_path_steps_back_above_floor_margin():
    path = toss([1.5, 0.5], [-2.0, 0.0], z_at=-0.55, t_at=0.75)
    prm = GEOM
    plan = CatchPointPlanner(prm).plan(path, T0, T0)
    assert plan.catchable
    assert plan.p_catch[2] >= LIM.z_min
    assert path.predict(plan.t_catch + prm.step)[0][2] < LIM.z_min  # the first one above


def test_short_toss_below_floor_is_not_rejected_as_far():
    # At the closest approach the ball is far under the floor, |p| > 1 m, but
    # earlier in its flight it passes through the workspace.
    path = toss([1.2, 0.4], [-1.0, 0.0], z_at=-1.2, t_at=1.2, vz=3.0)
    assert np.linalg.norm(path.predict(T0 + 1.2)[0]) > LIM.outer_radius
    plan = planner().plan(path, T0, T0)
    assert plan.catchable
    assert LIM.violation(plan.p_catch) is None


def test_too_high_is_uncatchable():
    path = toss([1.5, 0.5], [-2.0, 0.0], z_at=0.78, t_at=0.75)  # |p| = 0.93, z > 0.75
    plan = planner().plan(path, T0, T0)
    assert not plan.catchable and plan.reason == Reason.HIGH
    assert plan.t_catch is None and plan.p_catch is None


def test_too_far_is_uncatchable():
    path = toss([1.5, 1.1], [-2.0, 0.0], z_at=0.0, t_at=0.75)
    plan = planner().plan(path, T0, T0)
    assert not plan.catchable and plan.reason == Reason.OUTER


def test_too_soon_is_uncatchable():
    path = toss([1.5, 0.5], [-2.0, 0.0], z_at=0.2, t_at=0.75)
    pl = planner()
    assert pl.plan(path, T0 + 0.44, T0).catchable  # 0.31 s lead
    plan = pl.plan(path, T0 + 0.46, T0)  # 0.29 s lead
    assert not plan.catchable and plan.reason == Reason.SOON
    # A ball moving away from the base: the closest approach is already past.
    away = toss([0.5, 0.3], [1.0, 0.0], z_at=0.2, t_at=0.4)
    assert pl.plan(away, T0, T0).reason == Reason.SOON


def test_far_point_is_caught_earlier():
    path = toss([1.5, 0.85], [-2.0, 0.0], z_at=0.0, t_at=0.75)
    prm = GEOM
    plan = CatchPointPlanner(prm).plan(path, T0, T0)
    assert plan.catchable and plan.far_adjusted
    assert plan.t_catch == pytest.approx(T0 + 0.75 - prm.far_advance)
    assert plan.p_catch[2] > 0.0  # higher in the arc
    no_adjust = planner(far_advance=0.0).plan(path, T0, T0)
    assert no_adjust.t_catch == pytest.approx(T0 + 0.75) and not no_adjust.far_adjusted


def test_vertical_drop_without_horizontal_motion():
    # Eq. 4.2 is undefined; the search starts at the look-ahead and steps back
    # to the floor margin.
    C = np.array([[0.0, 0.0, 0.5], [0.0, 0.0, 0.2], [-G, 0.0, 0.6]])
    plan = planner().plan(ball_path_from_constants(C, T0), T0, T0)
    assert plan.catchable
    assert LIM.z_min <= plan.p_catch[2] < LIM.z_min + G * 0.5 * 0.01


def test_freeze_fixes_the_time_and_follows_the_fit():
    planner = CatchPointPlanner(GEOM)
    path = toss([1.5, 0.5], [-2.0, 0.0], z_at=0.2, t_at=0.75)
    first = planner.plan(path, T0, T0)
    planner.freeze(first.t_catch)
    assert planner.frozen_time == first.t_catch
    # A new fit whose closest approach is 0.1 s later: the time stays, the point moves.
    later = toss([1.7, 0.5], [-2.0, 0.0], z_at=0.2, t_at=0.85)
    plan = planner.plan(later, T0 + 0.5, T0)  # lead 0.25 s < 0.3 s is fine once frozen
    assert plan.catchable and plan.frozen
    assert plan.t_catch == first.t_catch
    np.testing.assert_allclose(plan.p_catch, later.predict(first.t_catch)[0])
    assert not np.allclose(plan.p_catch, first.p_catch)
    # A fit that puts the frozen point inside the cylinder: uncatchable, go home.
    inside = toss([1.5, 0.1], [-2.0, 0.0], z_at=0.2, t_at=0.75)
    bad = planner.plan(inside, T0 + 0.5, T0)
    assert not bad.catchable and bad.reason == Reason.FROZEN + Reason.INNER
    planner.unfreeze()
    assert planner.plan(path, T0, T0).t_catch == first.t_catch
    with pytest.raises(ValueError):
        planner.freeze(float("nan"))


def test_frozen_point_is_judged_against_the_frozen_workspace():
    # a policy that searches outside a 0.45 m cylinder but lets the frozen point drift to the
    # arm's 0.25 m safety cylinder (CatchPointParams.frozen_limits)
    wide = CatchPointParams(stop_deceleration=None, limits=WorkspaceLimits(inner_radius=0.45),
                            frozen_limits=WorkspaceLimits())
    strict = CatchPointParams(stop_deceleration=None, limits=WorkspaceLimits(inner_radius=0.45))
    path = toss([1.5, 0.3], [-2.0, 0.0], z_at=-0.1, t_at=0.75)
    drifted = toss([1.5, 0.2], [-2.0, 0.0], z_at=-0.1, t_at=0.75)  # 0.1 m nearer the base axis
    for params, keeps in ((wide, True), (strict, False)):
        planner = CatchPointPlanner(params)
        first = planner.plan(path, T0, T0)
        assert first.catchable and np.hypot(*first.p_catch[:2]) >= 0.45
        planner.freeze(first.t_catch)
        p_xy = drifted.predict(first.t_catch)[0][:2]
        assert 0.25 < np.hypot(*p_xy) < 0.45
        plan = planner.plan(drifted, T0 + 0.4, T0)
        assert plan.catchable == keeps
        if not keeps:
            assert plan.reason == Reason.FROZEN + Reason.INNER
    # past the safety cylinder the wide policy gives up too
    planner = CatchPointPlanner(wide)
    planner.freeze(planner.plan(path, T0, T0).t_catch)
    assert not planner.plan(toss([1.3, 0.0], [-2.0, 0.0], z_at=-0.1, t_at=0.75), T0 + 0.4, T0).catchable


def test_a_frozen_point_that_falls_under_the_floor_margin_or_a_broken_fit_is_uncatchable():
    planner = CatchPointPlanner(GEOM)
    path = toss([1.5, 0.5], [-2.0, 0.0], z_at=0.2, t_at=0.75)
    planner.freeze(planner.plan(path, T0, T0).t_catch)
    sunk = toss([1.5, 0.5], [-2.0, 0.0], z_at=-0.55, t_at=0.75)  # the new fit: 0.75 m lower
    plan = planner.plan(sunk, T0 + 0.5, T0)
    assert not plan.catchable and plan.reason == Reason.FROZEN + Reason.LOW

    class Broken:  # a fit gone non-finite (e.g. a singular update upstream)
        def predict(self, t):
            return np.full(3, np.nan), np.zeros(3)

    assert planner.plan(Broken(), T0 + 0.5, T0).reason == Reason.BAD_PATH
    planner.unfreeze()
    assert planner.plan(Broken(), T0, T0).reason == Reason.BAD_PATH


def test_deceleration_constraint_catches_fast_balls_higher():
    # At the closest approach the ball falls at ~4.9 m/s: after 0.05 s of
    # matching, braking at 15 m/s^2 would need ~0.9 m, more than the room above
    # the floor, so the catch is moved back to where the hand can stop.
    path = toss([1.5, 0.5], [-2.0, 0.0], z_at=0.2, t_at=0.75)
    prm = CatchPointParams()
    plan = CatchPointPlanner(prm).plan(path, T0, T0)
    assert plan.catchable and plan.t_catch < T0 + 0.75
    assert prm.stop_height(path, plan.t_catch) >= prm.floor_z
    assert prm.stop_height(path, plan.t_catch + prm.step) < prm.floor_z  # the first that fits
    # Hand-computed stop height: z and vz after 0.05 s of matching, vz^2 / (2 * 15).
    tm = plan.t_catch + 0.05
    p, v = path.predict(tm)
    assert prm.stop_height(path, plan.t_catch) == pytest.approx(p[2] - v[2] ** 2 / 30.0)


def test_bad_parameters_raise():
    with pytest.raises(ValueError):
        WorkspaceLimits(inner_radius=1.2, outer_radius=1.0)
    with pytest.raises(ValueError):
        CatchPointParams(step=0.0)
    with pytest.raises(ValueError):
        planner().plan(toss([1, 0], [-1, 0], 0.0, 0.5), float("inf"), T0)


@settings(max_examples=60, deadline=None)
@given(
    x0=st.floats(1.2, 2.5),
    y0=st.floats(-1.5, 1.5),
    vx=st.floats(-5.0, -0.5),
    vy=st.floats(-2.0, 2.0),
    vz=st.floats(0.5, 4.0),
    z0=st.floats(-0.2, 0.8),
    lag=st.floats(0.0, 0.4),
)
def test_any_catch_point_meets_every_constraint(x0, y0, vx, vy, vz, z0, lag):
    C = np.array([[0.0, vx, x0], [0.0, vy, y0], [-G, vz, z0]])
    path = ball_path_from_constants(C, T0)
    prm = CatchPointParams()
    plan = CatchPointPlanner(prm).plan(path, T0 + lag, T0)
    if plan.catchable:
        assert LIM.violation(plan.p_catch) is None
        assert prm.stop_height(path, plan.t_catch) >= prm.floor_z
        assert plan.t_catch - (T0 + lag) >= prm.min_lead - 1e-9
        np.testing.assert_allclose(plan.p_catch, path.predict(plan.t_catch)[0])
    else:
        assert plan.reason in (Reason.OUTER, Reason.HIGH, Reason.SOON)
        assert plan.t_catch is None
