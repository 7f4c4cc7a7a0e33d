"""Tests of the arm paths (planning/paths.py, thesis 4.5, 4.7, 5.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from activecatch.planning.catch_point import WorkspaceLimits, ball_path_from_constants
from activecatch.planning.paths import (
    ACCEL_LIMIT,
    BangBangPath,
    CubicPath,
    PostCatchParams,
    PostCatchPath,
    SecondOrderFilterParams,
    SecondOrderFilterPath,
    clamp_acceleration,
    cubic_coefficients,
    plan_catch_path,
    plan_end_correction,
    post_catch_lowest_z,
)

LIM = WorkspaceLimits()
vec = st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3).map(np.array)


def poly(coeffs, t):
    j, a, v, p = coeffs
    return p + v * t + a * t**2 / 2 + j * t**3 / 6, v + a * t + j * t**2 / 2


# ---------------------------------------------------------------- cubic ---


def test_cubic_hand_computed_rest_to_rest():
    # x = 3 t^2 - 2 t^3 on [0, 1]: a(0) = 6, jerk = -12.
    j, a, v, p = cubic_coefficients(0.0, [0, 0, 0], [0, 0, 0], 1.0, [1, 0, 0], [0, 0, 0])
    np.testing.assert_allclose(j, [-12, 0, 0])
    np.testing.assert_allclose(a, [6, 0, 0])
    np.testing.assert_allclose(v, 0.0, atol=1e-15)
    np.testing.assert_allclose(p, 0.0, atol=1e-15)


@settings(max_examples=50, deadline=None)
@given(p1=vec, v1=vec, p2=vec, v2=vec, t1=st.floats(-3.0, 3.0), T=st.floats(0.1, 1.5))
def test_corrected_eq_4_8_meets_both_ends(p1, v1, p2, v2, t1, T):
    # Eqs. 4.7-4.10 with the ERRATA eq. 4.8 in an arbitrary time origin (t1 != 0).
    t2 = t1 + T
    c = cubic_coefficients(t1, p1, v1, t2, p2, v2)
    for t, p, v in ((t1, p1, v1), (t2, p2, v2)):
        pt, vt = poly(c, t)
        np.testing.assert_allclose(pt, p, atol=1e-8)
        np.testing.assert_allclose(vt, v, atol=1e-8)


def test_misprinted_eq_4_8_fails_where_corrected_holds():
    # The printed 4.8 reads (p2 - p1 - v1)/(t2 - t1) inside the braces; with it
    # the end conditions are missed, so the ERRATA reading is the one that works.
    t1, t2 = 0.4, 1.0
    p1, v1, p2, v2 = (np.array(x, float) for x in ([0, 0, 0], [1, 0, 0], [0.5, 0.2, 0], [0, 1, 0]))
    T = t2 - t1
    j = -6 / T**2 * (2 / T * (p2 - p1) - v2 - v1)
    a_bad = 2 / T * (-(1 / 6) * j * (t2**2 + t1 * t2 - 2 * t1**2) + (p2 - p1 - v1) / T)
    v_bad = v1 - a_bad * t1 - 0.5 * j * t1**2
    p_bad = p1 - v_bad * t1 - 0.5 * a_bad * t1**2 - j * t1**3 / 6
    assert not np.allclose(poly((j, a_bad, v_bad, p_bad), t2)[0], p2, atol=1e-3)
    assert np.allclose(poly(cubic_coefficients(t1, p1, v1, t2, p2, v2), t2)[0], p2)


@pytest.mark.parametrize("alpha", [1.0, 0.6, 0.0])
def test_cubic_path_meets_alpha_scaled_velocity(alpha):
    t1, t2 = 1000.25, 1000.75  # large absolute times: local-time constants
    p1, v1, p2, v2 = [0.5, -0.4, 0.1], [0.2, 0.0, -0.3], [0.3, 0.5, -0.1], [-1.9, -1.6, -2.5]
    path = CubicPath.build(t1, p1, v1, t2, p2, v2, alpha)
    p, v, _ = path.sample(t1)
    np.testing.assert_allclose(p, p1, atol=1e-12)
    np.testing.assert_allclose(v, v1, atol=1e-12)
    p, v, _ = path.sample(t2)
    np.testing.assert_allclose(p, p2, atol=1e-12)
    np.testing.assert_allclose(v, alpha * np.array(v2), atol=1e-12)
    # Same polynomial as eqs. 4.7-4.10 in absolute time (those constants lose
    # ~1e-5 m to cancellation at t ~ 1000 s, hence the local time), and the
    # samples are consistent derivatives of each other (central differences).
    c = cubic_coefficients(t1, p1, v1, t2, p2, v2, alpha)
    tm, h = 1000.5, 1e-4
    np.testing.assert_allclose(path.sample(tm)[0], poly(c, tm)[0], atol=1e-4)
    pm, pp = path.sample(tm - h), path.sample(tm + h)
    np.testing.assert_allclose((pp[0] - pm[0]) / (2 * h), path.sample(tm)[1], atol=1e-6)
    np.testing.assert_allclose((pp[1] - pm[1]) / (2 * h), path.sample(tm)[2], atol=1e-6)
    P, V, A = path.sample_many([tm])
    np.testing.assert_allclose(P[0], path.sample(tm)[0])


def test_cubic_rejects_bad_input():
    with pytest.raises(ValueError):
        CubicPath.build(1.0, [0, 0, 0], [0, 0, 0], 1.0, [1, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError):
        CubicPath.build(0.0, [0, 0, 0], [0, 0, 0], 1.0, [1, 0, 0], [0, 0, 0], alpha=1.5)
    with pytest.raises(ValueError):
        cubic_coefficients(0.0, [0, 0], [0, 0, 0], 1.0, [1, 0, 0], [0, 0, 0])


def test_alpha_reduction_keeps_path_inside_workspace():
    # Catch point near the outer sphere with the ball coming in toward the
    # base: matching its full velocity swings the path out of the sphere first.
    t1, t2 = 0.0, 0.4
    p1, v1 = [0.55, 0.0, 0.1], [0.0, 0.0, 0.0]
    p2, v2 = [0.85, 0.3, 0.0], [-4.0, -1.5, -2.0]
    full = CubicPath.build(t1, p1, v1, t2, p2, v2, 1.0)
    ts = np.linspace(t1, t2, 200)
    assert not np.all(LIM.contains(full.sample_many(ts)[0]))
    path = plan_catch_path(t1, p1, v1, t2, p2, v2, LIM)
    assert path.within_workspace and 0.0 < path.alpha < 1.0
    assert np.all(LIM.contains(path.sample_many(np.linspace(t1, t2, 400))[0]))
    # The previous alpha of the sequence (alpha / 0.9) would leave it.
    prev = CubicPath.build(t1, p1, v1, t2, p2, v2, min(1.0, path.alpha / 0.9))
    assert not np.all(LIM.contains(prev.sample_many(np.linspace(t1, t2, 81))[0]))
    np.testing.assert_allclose(path.sample(t2)[1], path.alpha * np.array(v2), atol=1e-12)


def test_alpha_one_kept_when_inside_and_zero_flagged_when_hopeless():
    ok = plan_catch_path(0.0, [0.5, 0.3, 0.1], [0, 0, 0], 0.5, [0.4, 0.4, 0.0], [-0.3, 0.2, -0.5], LIM)
    assert ok.alpha == 1.0 and ok.within_workspace
    # The arm starts inside the inner cylinder: no alpha helps.
    bad = plan_catch_path(0.0, [0.0, 0.0, 1.0], [0, 0, 0], 0.5, [0.5, 0.3, 0.0], [1, 0, 0], LIM)
    assert bad.alpha == 0.0 and not bad.within_workspace


def test_accept_lowers_alpha_until_the_path_passes_it():
    t1, t2 = 0.0, 0.5
    p1, v1, p2, v2 = [0.5, 0.3, 0.1], [0, 0, 0], [0.4, 0.4, 0.0], [-0.3, 0.2, -0.5]
    assert plan_catch_path(t1, p1, v1, t2, p2, v2, LIM).alpha == 1.0
    seen = []

    def slow_enough(path):  # e.g. the hand must stop in time after the catch
        seen.append(path.alpha)
        return path.alpha <= 0.5

    path = plan_catch_path(t1, p1, v1, t2, p2, v2, LIM, accept=slow_enough)
    assert path.within_workspace and path.alpha == pytest.approx(0.9**7)  # the first alpha <= 0.5
    assert seen == pytest.approx([0.9**k for k in range(8)])
    hopeless = plan_catch_path(t1, p1, v1, t2, p2, v2, LIM, accept=lambda p: False)
    assert hopeless.alpha == 0.0 and not hopeless.within_workspace


def test_alpha_max_skips_the_tries_above_it_and_no_other():
    t1, t2 = 0.0, 0.5
    p1, v1, p2, v2 = [0.5, 0.3, 0.1], [0, 0, 0], [0.4, 0.4, 0.0], [-0.3, 0.2, -0.5]
    seen = []

    def record(path):
        seen.append(path.alpha)
        return True

    capped = plan_catch_path(t1, p1, v1, t2, p2, v2, LIM, alpha_max=0.7, accept=record)
    # 1, 0.9, 0.81, 0.729 are above the cap: the first try is 0.9^4, the same float as the uncapped search's fifth
    assert seen == [1.0 * 0.9 * 0.9 * 0.9 * 0.9] and capped.alpha == seen[0] and capped.within_workspace
    np.testing.assert_allclose(capped.sample(t2)[1], capped.alpha * np.array(v2), atol=1e-12)
    # where the uncapped search ends below the cap, the capped one gives the same path, bit for bit
    slow = plan_catch_path(t1, p1, v1, t2, p2, v2, LIM, accept=lambda p: p.alpha <= 0.5)
    slow_capped = plan_catch_path(t1, p1, v1, t2, p2, v2, LIM, accept=lambda p: p.alpha <= 0.5, alpha_max=0.7)
    assert slow_capped.alpha == slow.alpha == pytest.approx(0.9**7)
    np.testing.assert_array_equal(slow_capped.sample(0.3)[0], slow.sample(0.3)[0])
    # a cap under the floor leaves only alpha = 0
    assert plan_catch_path(t1, p1, v1, t2, p2, v2, LIM, alpha_max=0.05).alpha == 0.0
    for bad in (0.0, -0.1, 1.5, float("nan")):
        with pytest.raises(ValueError):
            plan_catch_path(t1, p1, v1, t2, p2, v2, LIM, alpha_max=bad)


def test_acceleration_limit_reported_and_clamped():
    gentle = CubicPath.build(0.0, [0.5, 0.3, 0.1], [0, 0, 0], 0.6, [0.4, 0.4, 0.0], [-0.3, 0.2, -0.5])
    hard = CubicPath.build(0.0, [0.5, 0.3, 0.1], [0, 0, 0], 0.3, [0.3, -0.4, -0.2], [-2.0, -1.5, -2.5])
    for path in (gentle, hard):  # exact max equals a dense brute-force max
        A = path.sample_many(np.linspace(path.t1, path.t2, 2001))[2]
        np.testing.assert_allclose(path.max_abs_acceleration(), np.abs(A).max(axis=0), rtol=1e-9)
    assert gentle.respects_acceleration_limit()
    assert not hard.respects_acceleration_limit(ACCEL_LIMIT)
    _, _, a = hard.sample_clamped(hard.t1)
    assert np.all(np.abs(a) <= ACCEL_LIMIT) and np.any(np.abs(hard.sample(hard.t1)[2]) > ACCEL_LIMIT)
    np.testing.assert_allclose(clamp_acceleration([20.0, -16.0, 3.0]), [15.0, -15.0, 3.0])
    with pytest.raises(ValueError):
        clamp_acceleration([1, 2, 3], limit=0.0)


def _alphas_tried(factor: float = 0.9, floor: float = 0.1) -> list[float]:
    tried, a = [], 1.0
    while a >= floor:
        tried.append(a)
        a *= factor
    return tried + [0.0]


def test_late_replan_takes_the_alpha_needing_least_acceleration():
    # 40 ms before the catch, the arm already moving at 2 m/s toward the point: no alpha
    # keeps to 15 m/s^2, and alpha = 0 (stop dead at the catch point) asks the most.
    t1, t2 = 0.0, 0.04
    p1, v1 = [0.45, 0.2, 0.05], [-2.0, 0.0, -1.0]
    p2, v2 = [0.37, 0.2, 0.01], [-3.5, 0.0, -2.0]
    peaks = {a: float(np.max(CubicPath.build(t1, p1, v1, t2, p2, v2, a).max_abs_acceleration()))
             for a in (0.0, 0.5, 1.0)}
    assert min(peaks.values()) > ACCEL_LIMIT and peaks[0.0] == max(peaks.values())
    path = plan_catch_path(t1, p1, v1, t2, p2, v2, LIM, accel_limit=ACCEL_LIMIT)
    assert path.within_workspace and path.alpha > 0.0
    # the least of the tried alphas (1, 0.9, 0.81, ..., then 0)
    best = min(float(np.max(CubicPath.build(t1, p1, v1, t2, p2, v2, a).max_abs_acceleration()))
               for a in _alphas_tried())
    assert float(np.max(path.max_abs_acceleration())) == pytest.approx(best)
    # where an alpha does keep to the limit the largest such alpha is still the answer
    easy = plan_catch_path(0.0, [0.5, 0.3, 0.1], [0, 0, 0], 0.5, [0.4, 0.4, 0.0], [-0.3, 0.2, -0.5], LIM,
                           accel_limit=ACCEL_LIMIT)
    assert easy.alpha == 1.0


@settings(max_examples=80, deadline=None)
@given(p1=vec, v1=vec, p2=vec, v2=vec, T=st.floats(0.03, 0.8), cut=st.floats(0.0, 1.0),
       limit=st.sampled_from([5.0, ACCEL_LIMIT, 40.0]))
def test_search_with_accept_and_limit_matches_its_rule_tried_in_full(p1, v1, p2, v2, T, cut, limit):
    """The search asks ``accept`` only where it can change the answer; the answer must be the rule's,
    found by trying every alpha: the first alpha inside, accepted and within the limit; else, of those
    inside and accepted, the one with the least peak (the first of equal peaks); else alpha = 0."""
    asked = []

    def accept(path):  # a test that cuts some alphas out, as the catcher's stop test does
        asked.append(path.alpha)
        return not (cut - 0.3 < path.alpha < cut + 0.1)

    got = plan_catch_path(0.0, p1, v1, T, p2, v2, LIM, accel_limit=limit, accept=accept)
    asked_by_search = len(asked)
    ts = np.linspace(0.0, T, max(2, math.ceil(T / 0.005) + 1))
    paths = [CubicPath.build(0.0, p1, v1, T, p2, v2, a) for a in _alphas_tried()]
    inside = [bool(np.all(LIM.contains(p.sample_many(ts)[0]))) and accept(p) for p in paths]
    peaks = [float(np.max(p.max_abs_acceleration())) for p in paths]
    first = next((p for p, ok, pk in zip(paths, inside, peaks) if ok and pk <= limit), None)
    least = min(((pk, k) for k, (ok, pk) in enumerate(zip(inside, peaks)) if ok), default=None)
    want = first if first is not None else paths[least[1]] if least is not None else paths[-1]
    assert got.alpha == want.alpha
    assert got.within_workspace == (first is not None or least is not None or inside[-1])
    assert asked_by_search <= len(set(asked[:asked_by_search]))  # never twice for one alpha


# ------------------------------------------------------------ bang-bang ---


@settings(max_examples=60, deadline=None)
@given(p1=vec, v1=vec, p2=vec, v2=vec, t1=st.floats(-3.0, 3.0), T=st.floats(0.05, 1.5),
       alpha=st.floats(0.0, 1.0))
def test_bang_bang_meets_both_ends_with_less_peak_than_the_cubic(p1, v1, p2, v2, t1, T, alpha):
    t2 = t1 + T
    bb = BangBangPath.build(t1, p1, v1, t2, p2, v2, alpha)
    (pa, pb), (va, vb), _ = bb.sample_many(np.array([t1, t2]))
    for got, want in ((pa, p1), (va, v1), (pb, p2), (vb, alpha * v2)):
        np.testing.assert_allclose(got, want, atol=1e-8)
    cubic = CubicPath.build(t1, p1, v1, t2, p2, v2, alpha)
    assert np.all(bb.max_abs_acceleration() <= cubic.max_abs_acceleration() + 1e-9)
    # one switch per axis, +u then -u, and the sampled path integrates its own acceleration
    ts = np.linspace(t1, t2, 4001)
    P, V, A = bb.sample_many(ts)
    assert np.all((np.diff(np.sign(A), axis=0) != 0).sum(axis=0) <= 1)
    np.testing.assert_allclose(np.abs(A), np.broadcast_to(np.abs(bb.u), A.shape))
    dt = ts[1] - ts[0]  # the trapezoid rule is exact but for the step with the switch
    np.testing.assert_allclose(np.diff(P, axis=0), 0.5 * (V[1:] + V[:-1]) * dt,
                               atol=float(np.max(np.abs(bb.u))) * dt * dt + 1e-9)


def test_bang_bang_hand_computed_cases():
    # rest to rest over 1 m in 1 s: 4 m/s^2 switched at half time (the cubic: 6)
    bb = BangBangPath.build(0.0, [0, 0, 0], [0, 0, 0], 1.0, [1, 0, 0], [0, 0, 0])
    assert bb.u[0] == pytest.approx(4.0) and bb.tau[0] == pytest.approx(0.5)
    # 1 m/s more in place over 1 s: u = (1 + sqrt 2), tau = (1 + 1/u) / 2 (the cubic: 4)
    bb = BangBangPath.build(0.0, [0, 0, 0], [0, 0, 0], 1.0, [0, 0, 0], [1, 0, 0])
    u = -(1.0 + math.sqrt(2.0))  # back first, then forward
    assert bb.u[0] == pytest.approx(u) and bb.tau[0] == pytest.approx(0.5 * (1.0 + 1.0 / u))
    # a uniform acceleration is one phase: 2 m/s^2 the whole time
    bb = BangBangPath.build(0.0, [0, 0, 0], [0, 0, 0], 1.0, [1, 0, 0], [2, 0, 0])
    assert bb.u[0] == pytest.approx(2.0) and bb.tau[0] == pytest.approx(1.0)
    # nothing to do: no acceleration
    bb = BangBangPath.build(0.0, [0.3, 0, 0], [1, 0, 0], 1.0, [1.3, 0, 0], [1, 0, 0])
    np.testing.assert_allclose(bb.u, 0.0, atol=1e-12)
    with pytest.raises(ValueError):
        BangBangPath.build(0.0, [0, 0, 0], [0, 0, 0], 0.0, [1, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError):
        BangBangPath.build(0.0, [0, 0, 0], [0, 0, 0], 1.0, [1, 0, 0], [0, 0, 0], alpha=1.5)


def test_fallback_shape_matches_velocity_where_the_cubic_cannot():
    # 0.35 s before the catch, the hand at rest 0.3 m short of the catch point on x, the ball coming back
    # at 4.5 m/s: the cubic to rest needs 6 x 0.3 / 0.35^2 = 14.7 m/s^2, and any alpha > 0 more, so none
    # keeps to 15 m/s^2; the bang-bang path needs 9.8 to rest and can take on part of the ball's velocity
    t1, t2 = 0.0, 0.35
    p1, v1, p2, v2 = [0.3, 0.0, 0.2], [0, 0, 0], [0.6, 0.0, 0.2], [-4.5, 0.0, 0.0]
    kw = dict(accel_limit=ACCEL_LIMIT)
    cubic = plan_catch_path(t1, p1, v1, t2, p2, v2, LIM, **kw)
    assert cubic.alpha == 0.0 and isinstance(cubic, CubicPath)
    path = plan_catch_path(t1, p1, v1, t2, p2, v2, LIM, fallback_shape="bang_bang", **kw)
    assert isinstance(path, BangBangPath) and path.within_workspace and 0.0 < path.alpha < 1.0
    assert path.respects_acceleration_limit(ACCEL_LIMIT)
    # the fallback is not searched where the cubic matches some velocity
    easy = (0.0, [0.5, 0.3, 0.1], [0, 0, 0], 0.5, [0.4, 0.4, 0.0], [-0.3, 0.2, -0.5], LIM)
    assert isinstance(plan_catch_path(*easy, fallback_shape="bang_bang", **kw), CubicPath)
    # as the only shape it also keeps the largest alpha within the limit
    only = plan_catch_path(t1, p1, v1, t2, p2, v2, LIM, shape="bang_bang", **kw)
    assert only.alpha == path.alpha
    with pytest.raises(ValueError, match="path shape"):
        plan_catch_path(*easy, shape="quintic")


@settings(max_examples=60, deadline=None)
@given(vec, vec, vec, st.floats(0.02, 0.3))
def test_end_correction_meets_its_target_or_the_acceleration_limit(d1, w1, target, T):
    d1, w1, target = d1 * 0.01, w1 * 0.1, target * 0.02  # cm offsets, dm/s rates
    c = plan_end_correction(1.0, d1, w1, 1.0 + T, target, ACCEL_LIMIT)
    p1, v1, _ = c.sample(1.0)
    p2, v2, _ = c.sample(1.0 + T)
    np.testing.assert_allclose(p1, d1, atol=1e-12)
    np.testing.assert_allclose(v1, w1, atol=1e-12)
    np.testing.assert_allclose(v2, 0.0, atol=1e-9)  # the held path's end velocity is kept
    # the end lies on the step from d1 toward the target
    step, moved = target - d1, p2 - d1
    k = float(moved @ step / (step @ step)) if step @ step > 0 else 0.0
    np.testing.assert_allclose(moved, k * step, atol=1e-9)
    assert -1e-9 <= k <= 1 + 1e-9
    if k < 1 - 1e-9 and k > 1e-9:  # cut short: by the limit, which it then just meets
        assert float(np.max(c.max_abs_acceleration())) == pytest.approx(ACCEL_LIMIT)
    if k > 1e-9:
        assert float(np.max(c.max_abs_acceleration())) <= ACCEL_LIMIT + 1e-6


def test_end_correction_small_and_early_is_taken_whole_late_and_large_is_cut():
    early = plan_end_correction(0.0, np.zeros(3), np.zeros(3), 0.2, [0.0, 0.01, -0.01])
    np.testing.assert_allclose(early.sample(0.2)[0], [0.0, 0.01, -0.01], atol=1e-12)
    # 3 cm in 30 ms needs 6 * 0.03 / 0.03^2 = 200 m/s^2: cut to the 15 m/s^2 fraction
    late = plan_end_correction(0.0, np.zeros(3), np.zeros(3), 0.03, [0.03, 0.0, 0.0])
    assert late.sample(0.03)[0][0] == pytest.approx(0.03 * ACCEL_LIMIT / 200.0)
    with pytest.raises(ValueError):
        plan_end_correction(0.1, np.zeros(3), np.zeros(3), 0.1, np.zeros(3))
    with pytest.raises(ValueError):
        plan_end_correction(0.0, np.zeros(3), [np.nan, 0, 0], 0.1, np.zeros(3))


# ----------------------------------------------------- second-order filter ---


def test_filter_constant_lambda_matches_critically_damped_solution():
    lam = 8.0
    prm = SecondOrderFilterParams(lambda_low=lam, lambda_high=lam, accel_limit=None)
    p0, pc = np.array([0.6, -0.2, 0.3]), np.array([0.3, 0.4, -0.1])
    f = SecondOrderFilterPath(prm, 0.0, p0)
    dt = 2e-4
    for k in range(1, 15001):
        p, v, _ = f.update(k * dt, pc, np.zeros(3), 1.0)
        if k % 1000 == 0:
            t = k * dt  # x - x_c = e0 (1 + lam t) exp(-lam t) from rest
            np.testing.assert_allclose(p, pc + (p0 - pc) * (1 + lam * t) * math.exp(-lam * t), atol=1e-3)
    np.testing.assert_allclose(p, pc, atol=1e-7)  # converged after 3 s
    np.testing.assert_allclose(v, 0.0, atol=1e-6)


def test_filter_velocity_matching_tracks_moving_target_snatching_stops():
    vc = np.array([-1.0, 0.5, 0.0])
    for match in (True, False):
        prm = SecondOrderFilterParams(lambda_low=10.0, lambda_high=10.0, match_velocity=match)
        f = SecondOrderFilterPath(prm, 0.0, [0.5, 0.0, 0.0])
        for k in range(1, 401):
            t = k * 0.005
            p, v, a = f.update(t, np.array([0.2, 0.2, 0.0]) + vc * t, vc, 1.0)
            assert np.all(np.abs(a) <= ACCEL_LIMIT)
        target = np.array([0.2, 0.2, 0.0]) + vc * t
        # The target sampled at the end of each step is held over it: one step
        # (|v_c| dt = 5.6 mm) of discretisation lead.
        tol = 1.01 * np.linalg.norm(vc) * 0.005
        if match:  # zero steady-state error on a constant-velocity target
            assert np.linalg.norm(p - target) < tol
            np.testing.assert_allclose(v, vc, atol=1e-4)
        else:  # without the x_c' term it lags by 2 v / lambda = 0.2 |v_c|
            assert np.linalg.norm(p - (target - 2.0 * vc / 10.0)) < tol


def test_filter_lambda_follows_eq_4_5():
    prm = SecondOrderFilterParams(lambda_low=5.0, lambda_high=20.0, lambda_tau=0.05, near_distance=0.3)
    f = SecondOrderFilterPath(prm, 0.0, [0.5, 0.0, 0.0])
    assert f.lam == 5.0
    f.update(0.005, [0.5, 0, 0], [0, 0, 0], hand_ball_distance=1.0)
    assert f.lam == pytest.approx(5.0)
    fstep = 1 - math.exp(-0.005 / 0.05)
    f.update(0.010, [0.5, 0, 0], [0, 0, 0], hand_ball_distance=0.1)
    assert f.lam == pytest.approx(5.0 + fstep * 15.0)
    for k in range(3, 200):
        f.update(k * 0.005, [0.5, 0, 0], [0, 0, 0], hand_ball_distance=0.1)
    assert f.lam == pytest.approx(20.0, abs=1e-3)
    with pytest.raises(ValueError):
        f.update(0.0, [0.5, 0, 0], [0, 0, 0], 0.1)  # time going back


# --------------------------------------------------- matching, deceleration ---

C_BALL = np.array([[0.0, -1.5, 1.2], [0.0, -1.0, 0.9], [-9.81, 2.0, 0.3]])


def test_matching_coincides_with_ball_for_50_ms_then_rests_on_a_line():
    path = ball_path_from_constants(C_BALL, 0.0)
    t_c = 0.55
    far = PostCatchParams(floor_field_height=-10.0, radial_field_radius=0.0)  # fields off
    post = PostCatchPath(path, t_c, far)
    for t in np.linspace(t_c, t_c + 0.05, 6):
        p, v, a = post.sample(t)
        np.testing.assert_allclose(p, path.predict(t)[0])
        np.testing.assert_allclose(v, path.predict(t)[1])
        np.testing.assert_allclose(a, C_BALL[:, 0])
    p_m, v_m = path.predict(t_c + 0.05)
    u = v_m / np.linalg.norm(v_m)
    # Continuous position and velocity at the end of matching.
    p, v, _ = post.sample(t_c + 0.05 + 1e-6)
    np.testing.assert_allclose(p, p_m, atol=1e-5)
    np.testing.assert_allclose(v, v_m, atol=2e-5)
    s = np.linalg.norm(v_m)
    for t in np.linspace(t_c + 0.06, t_c + 1.0, 30):
        p, v, a = post.sample(t)
        d = p - p_m
        np.testing.assert_allclose(d - (d @ u) * u, 0.0, atol=1e-9)  # along the ball's direction
        assert np.all(np.abs(a) <= ACCEL_LIMIT + 1e-12)
    # At rest after s / brake, having gone s^2 / (2 brake) (Euler: within a step).
    p_end, v_end, _ = post.sample(t_c + 0.05 + s / far.brake + 0.01)
    np.testing.assert_allclose(v_end, 0.0, atol=1e-9)
    assert (p_end - p_m) @ u == pytest.approx(s**2 / (2 * far.brake), abs=s * far.dt)
    # Deterministic in t whatever the call order.
    a1 = post.sample(t_c + 0.2)
    post.sample(t_c + 0.9)
    np.testing.assert_allclose(post.sample(t_c + 0.2)[0], a1[0])


def test_matching_from_the_hands_own_state_keeps_its_velocity():
    # 4.7 after a cubic that met the ball with alpha = 0.6: the hand takes the ball's
    # acceleration from its own state, its velocity does not jump to the ball's.
    path = ball_path_from_constants(C_BALL, 0.0)
    t_c = 0.55
    p_b, v_b = path.predict(t_c)
    p_h, v_h = p_b + np.array([0.004, -0.002, 0.0]), 0.6 * v_b
    fields_off = PostCatchParams(floor_field_height=-10.0, radial_field_radius=0.0)
    post = PostCatchPath(path, t_c, fields_off, hand_state=(p_h, v_h))
    p, v, a = post.sample(t_c)
    np.testing.assert_allclose(p, p_h)
    np.testing.assert_allclose(v, v_h)
    for t in np.linspace(t_c, t_c + 0.05, 6):
        p, v, a = post.sample(t)
        np.testing.assert_allclose(a, C_BALL[:, 0])
        np.testing.assert_allclose(v, v_h + C_BALL[:, 0] * (t - t_c), atol=1e-9)
    # on the ball's own state it is the ball's path, as without a hand state
    same = PostCatchPath(path, t_c, fields_off, hand_state=(p_b, v_b))
    plain = PostCatchPath(path, t_c, fields_off)
    for t in (t_c, t_c + 0.03, t_c + 0.2, t_c + 0.6):
        np.testing.assert_allclose(same.sample(t)[0], plain.sample(t)[0], atol=1e-12)


def test_floor_field_pushes_up_and_keeps_hand_above_floor():
    # A low catch moving fast sideways: braking along the velocity gives only
    # 12 * 2 / 3.2 = 7.5 m/s^2 upward and takes the hand under the floor; the
    # field adds up to the 15 m/s^2 limit. After matching (t = 0.5):
    # p = (0.5, 0.3, -0.38), v = (-2.5, 0, -2.0).
    C = np.array([[0.0, -2.5, 1.75], [0.0, 0.0, 0.3], [-9.81, 2.905, -0.606125]])
    path = ball_path_from_constants(C, 0.0)
    t_c = 0.45
    prm = PostCatchParams()
    z_field = prm.floor_z + prm.floor_field_height
    off = PostCatchPath(path, t_c, PostCatchParams(floor_field_height=-10.0))
    on = PostCatchPath(path, t_c, prm)
    ts = np.arange(t_c, t_c + 1.5, 0.002)
    z_off = np.array([off.sample(t)[0][2] for t in ts])
    z_on = np.array([on.sample(t)[0][2] for t in ts])
    assert z_off.min() < prm.floor_z
    assert z_on.min() > prm.floor_z
    # Inside the field the field's z acceleration is positive.
    for t in ts:
        p, v, _ = on.sample(t)
        if p[2] < z_field - 1e-6:
            assert on.field_acceleration(p, v)[2] > 0.0


def test_lowest_stop_is_the_post_catch_paths_lowest_point():
    # the floor-field case above: the hand comes down fast and low; the lowest point, followed
    # coarsely until the path stops descending, is that of the path sampled finely
    C = np.array([[0.0, -2.5, 1.75], [0.0, 0.0, 0.3], [-9.81, 2.905, -0.606125]])
    path = ball_path_from_constants(C, 0.0)
    t_c = 0.45
    prm = PostCatchParams()
    p_b, v_b = path.predict(t_c)
    fine = PostCatchPath(path, t_c, prm)
    z_fine = min(fine.sample(t)[0][2] for t in np.arange(t_c, t_c + 1.0, 0.001))
    z_low = post_catch_lowest_z(path, t_c, p_b, v_b, prm)
    assert z_low == pytest.approx(z_fine, abs=0.01)
    assert prm.floor_z < z_low < p_b[2] - 0.1
    # slower hands (alpha < 1) stop higher; a hand at rest barely drops (gravity for 0.05 s of matching)
    zs = [post_catch_lowest_z(path, t_c, p_b, a * v_b, prm) for a in (1.0, 0.6, 0.3, 0.0)]
    assert zs == sorted(zs)
    assert p_b[2] - zs[-1] < 0.03
    # a hand moving up does not come down below the catch point
    assert post_catch_lowest_z(path, t_c, p_b, np.array([0.0, 0.0, 2.0]), prm) == pytest.approx(p_b[2])


def test_radial_field_pushes_away_from_the_base():
    # Ball heading through the base axis at constant height.
    C = np.array([[0.0, -2.0, 0.8], [0.0, 0.0, 0.05], [0.0, 0.0, 0.2]])
    path = ball_path_from_constants(C, 0.0)
    prm = PostCatchParams()
    ts = np.arange(0.2, 1.5, 0.002)
    post = PostCatchPath(path, 0.2, prm)  # x = 0.4 at the catch, 0.3 after matching
    off = PostCatchPath(path, 0.2, PostCatchParams(radial_field_radius=0.0))
    r = np.array([np.hypot(*post.sample(t)[0][:2]) for t in ts])
    r_off = np.array([np.hypot(*off.sample(t)[0][:2]) for t in ts])
    # The brake alone stops at x = 0.3 - 2^2 / 24, r = 0.143, and stays there.
    assert r_off.min() == pytest.approx(np.hypot(0.3 - 4 / 24, 0.05), abs=0.003)
    assert r.min() > r_off.min() + 0.04
    assert r[-1] > r.min() + 0.05  # pushed back out toward the field's edge
    p, v, _ = post.sample(0.4)
    assert np.hypot(p[0], p[1]) < prm.radial_field_radius
    assert post.field_acceleration(p, v)[:2] @ p[:2] > 0.0  # outward


class _PostCatchPathArrays(PostCatchPath):
    """The braking phase as it was written on numpy arrays, the reference for the float form."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._p, self._v = self._p0.copy(), self._v0.copy()

    def field_acceleration(self, p: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Software force fields of 4.7 at desired state (p, v)."""
        prm = self.params
        a = np.zeros(3)
        z_field = prm.floor_z + prm.floor_field_height
        if p[2] < z_field:
            a[2] += prm.floor_stiffness * (z_field - p[2]) - prm.floor_damping * min(v[2], 0.0)
        r = math.hypot(p[0], p[1])
        if r < prm.radial_field_radius:
            if r > 1e-9:
                n = np.array([p[0], p[1], 0.0]) / r
            else:  # on the axis: push back the way it came, else along +x
                s = math.hypot(v[0], v[1])
                n = np.array([-v[0], -v[1], 0.0]) / s if s > 1e-9 else np.array([1.0, 0.0, 0.0])
            v_r = float(v @ n)
            a += n * (prm.radial_stiffness * (prm.radial_field_radius - r) - prm.radial_damping * min(v_r, 0.0))
        return a

    def _acceleration(self, p: np.ndarray, v: np.ndarray) -> np.ndarray:
        prm = self.params
        speed = float(np.sqrt(v @ v))
        # Clip the fields first so that the brake still acts on a hand that
        # the floor field pushes back up (no bounce through the field).
        a = clamp_acceleration(self.field_acceleration(p, v), prm.accel_limit)
        if speed > 0.0:
            # Never brake past rest within one step (no reversal, no chatter).
            a -= v / speed * min(prm.brake, speed / prm.dt)
        return clamp_acceleration(a, prm.accel_limit)

    def _step(self, p, v, h):
        a = self._acceleration(p, v)
        v_new = v + a * h
        return p + v_new * h, v_new, a

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity, acceleration at time t >= t_catch."""
        if not np.isfinite(t):
            raise ValueError("t must be finite")
        if t <= self.t_match_end:
            p, v = self._matched(t)
            return p, v, self._ball_acceleration(t)
        h = self.params.dt
        k_target = int(math.floor((t - self.t_match_end) / h + 1e-9))
        if k_target < self._k:  # going back in time: restart the integration
            self._k, self._p, self._v = 0, self._p0.copy(), self._v0.copy()
        while self._k < k_target:
            self._p, self._v, _ = self._step(self._p, self._v, h)
            self._k += 1
        rest = (t - self.t_match_end) - self._k * h
        if rest > 1e-12:
            return self._step(self._p, self._v, rest)
        return self._p.copy(), self._v.copy(), self._acceleration(self._p, self._v)


def test_braking_on_floats_gives_the_bits_of_the_array_form():
    """PostCatchPath's braking phase (fields, brake, clipping) on float triples against the
    numpy form it replaced, over random catches near the floor and the base axis, sampled
    forward, backward and between steps; and field_acceleration at random states."""
    rng = np.random.default_rng(2)
    prm = PostCatchParams()
    for _ in range(20):
        C = np.column_stack((rng.uniform(-0.5, 0.5, 3) - [0.0, 0.0, 4.905], rng.uniform(-3.0, 3.0, 3),
                             rng.uniform(-0.6, 0.6, 3) - [0.0, 0.0, 0.5]))
        path = ball_path_from_constants(C, 0.0)
        t_c = float(rng.uniform(0.0, 0.2))
        hand = (rng.uniform(-0.5, 0.5, 3), rng.uniform(-2.0, 2.0, 3))
        for kw in ({}, {"hand_state": hand}):
            new, ref = PostCatchPath(path, t_c, prm, **kw), _PostCatchPathArrays(path, t_c, prm, **kw)
            ts = t_c + np.concatenate((np.sort(rng.uniform(0.0, 0.8, 30)), rng.uniform(0.0, 0.8, 10)))
            for t in ts:
                for a, b in zip(new.sample(float(t)), ref.sample(float(t))):
                    assert np.asarray(a).tobytes() == np.asarray(b).tobytes()
    post = PostCatchPath(ball_path_from_constants(np.zeros((3, 3)), 0.0), 0.0, prm)
    for _ in range(500):
        p = rng.uniform(-0.4, 0.4, 3) * rng.choice([1.0, 1e-10], 3) - [0.0, 0.0, 0.7]
        v = rng.uniform(-2.0, 2.0, 3) * rng.choice([1.0, 1e-10, 0.0], 3)
        assert post.field_acceleration(p, v).tobytes() == _PostCatchPathArrays.field_acceleration(post, p, v).tobytes()
