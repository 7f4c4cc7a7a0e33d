"""TossTrigger (4.2.1) against hand-made points, synthetic under-hand tosses and the twin's thrower."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pytest

from activecatch.behaviours.catching import POLICIES
from activecatch.config import DEFAULT
from activecatch.estimation.parabolic import ParabolicFit
from activecatch.estimation.trigger import FlightTrigger, TossTrigger
from activecatch.sim.thrower import sample_toss

WAM_BASE_HEIGHT = 0.60  # world z of the WAM frame origin (config.RoomLayout)
G = 9.81


class Toss(NamedTuple):
    t: np.ndarray
    ball: np.ndarray
    hand: np.ndarray
    t_release: float
    p_release: np.ndarray
    v_release: np.ndarray


def underhand_toss(
    *,
    shoulder_radius: float = 2.0,
    azimuth: float = 0.58,
    heading_offset: float = 0.0,
    shoulder_height: float = 1.4,
    arm: float = 0.65,
    phi_hold: float = 0.35,
    phi_back: float = -0.6,
    phi_release: float = 0.9,
    omega_release: float = 5.5,
    t_hold: float = 0.4,
    t_back: float = 0.4,
    t_after: float = 0.6,
    follow_through: float = 0.2,
    dt: float = 1 / 60,
    t_start: float = 0.0,
    sway: float = 0.0,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
    release: bool = True,
):
    """Synthesise an under-hand toss seen at the camera rate, in the WAM frame.

    A straight arm of length ``arm`` swings like a pendulum about a shoulder
    ``shoulder_height`` above the floor, ``shoulder_radius`` from the WAM base axis.
    phi is the arm angle from hanging straight down, positive forward (toward the
    WAM, along the heading). The hand holds the ball at ``phi_hold`` (optionally
    swaying by ``sway`` m), swings back to ``phi_back`` (passing the low point),
    swings forward with a cubic reaching ``omega_release`` at ``phi_release``,
    and lets go. The ball then flies ballistically; the hand follows through and
    decelerates to rest in ``follow_through`` s (or keeps the ball if
    ``release`` is False).

    Returns a Toss: t, ball (n, 3), hand (n, 3) in the WAM frame, t_release, and the
    ball's release position (WAM frame) and velocity.
    """
    u_r = np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    ch, sh = math.cos(heading_offset), math.sin(heading_offset)
    f = np.array([-u_r[0] * ch + u_r[1] * sh, -u_r[0] * sh - u_r[1] * ch, 0.0])  # -u_r turned
    ez = np.array([0.0, 0.0, 1.0])
    shoulder = shoulder_radius * u_r + shoulder_height * ez
    span = phi_release - phi_back
    t_fwd = 1.5 * span / omega_release  # cubic stays monotone with this length
    t0_fwd = t_hold + t_back
    t_rel_local = t0_fwd + t_fwd
    alpha = omega_release / follow_through

    def arm_angle(s):
        """(phi, phi_dot) at local time s."""
        if s < t_hold:
            return phi_hold, 0.0
        if s < t0_fwd:
            u = (s - t_hold) / t_back
            return (
                phi_back + (phi_hold - phi_back) * 0.5 * (1 + math.cos(math.pi * u)),
                -(phi_hold - phi_back) * 0.5 * math.pi / t_back * math.sin(math.pi * u),
            )
        if s < t_rel_local:
            u = (s - t0_fwd) / t_fwd
            # Hermite: phi(0)=back, phi'(0)=0, phi(1)=release, phi'(1)=omega*t_fwd
            m1 = omega_release * t_fwd
            h00, h01, h11 = 2 * u**3 - 3 * u**2 + 1, -2 * u**3 + 3 * u**2, u**3 - u**2  # h10 multiplies phi'(0) = 0
            d00, d01, d11 = 6 * u**2 - 6 * u, -6 * u**2 + 6 * u, 3 * u**2 - 2 * u
            return phi_back * h00 + phi_release * h01 + m1 * h11, (phi_back * d00 + phi_release * d01 + m1 * d11) / t_fwd
        s2 = min(s - t_rel_local, follow_through)
        return phi_release + omega_release * s2 - 0.5 * alpha * s2**2, omega_release - alpha * s2

    def hand(s):
        phi, phid = arm_angle(s)
        p = shoulder + arm * (math.sin(phi) * f - math.cos(phi) * ez)
        v = arm * phid * (math.cos(phi) * f + math.sin(phi) * ez)
        if sway and s < t_hold:
            w = 2 * math.pi * 0.7
            p = p + sway * (math.sin(w * s) * u_r + math.sin(1.3 * w * s + 0.4) * ez)
        return p, v

    p_rel, v_rel = hand(t_rel_local)
    n = int(round((t_rel_local + t_after) / dt)) + 1
    t = t_start + dt * np.arange(n)
    ball, hands = np.empty((n, 3)), np.empty((n, 3))
    for i, ti in enumerate(t):
        s = ti - t_start
        hands[i] = hand(s)[0]
        if s <= t_rel_local or not release:
            ball[i] = hands[i]
        else:
            tf = s - t_rel_local
            ball[i] = p_rel + v_rel * tf - 0.5 * G * tf**2 * ez
    offset = np.array([0.0, 0.0, WAM_BASE_HEIGHT])
    ball -= offset
    hands -= offset
    if noise:
        ball = ball + rng.normal(0.0, noise, ball.shape)
    return Toss(t, ball, hands, t_start + t_rel_local, p_rel - offset, v_rel)


def run_trigger(t, P, trig=None):
    trig = TossTrigger() if trig is None else trig
    fired = [i for i, (ti, pi) in enumerate(zip(t, P)) if trig.update(ti, pi)]
    return trig, fired


# ---------------------------------------------------------------------------- unit
def test_hand_computed_sequence_fires_once():
    trig = TossTrigger(dz=0.25, dr=0.125)
    trig.update(0.0, [1.0, 0.0, 0.0])
    trig.update(0.1, [0.0, 1.25, -0.5])
    assert not trig.update(0.2, [1.125, 0.0, -0.25])  # z on the threshold (strict)
    assert not trig.update(0.3, [1.125, 0.0, 0.0])  # r = 1.125 on the threshold (strict)
    assert not trig.update(0.4, [1.5, 0.0, 0.5])  # high but farther: r_far follows to 1.5
    assert trig.r_far == 1.5
    assert trig.update(0.5, [0.0, 1.3, -0.2])  # z > -0.25 and r = 1.3 < 1.375
    assert trig.triggered and trig.t_trigger == 0.5
    np.testing.assert_array_equal(trig.p_trigger, [0.0, 1.3, -0.2])
    assert not trig.update(0.6, [0.0, 0.5, 1.0])  # once only
    assert trig.t_trigger == 0.5
    trig.reset()
    assert not trig.triggered and trig.z_low is None


def test_both_offsets_required():
    # walking in toward the WAM at constant height: radial passes, z never does
    t = np.arange(200) / 60
    walk = np.stack([2.0 - 0.004 * np.arange(200), np.zeros(200), np.full(200, 0.2)], axis=1)
    assert run_trigger(t, walk)[1] == []
    # lifting the ball straight up by 0.6 m: z passes, radial never does
    lift = np.stack([np.full(200, 2.0), np.zeros(200), 0.2 + 0.003 * np.arange(200)], axis=1)
    assert run_trigger(t, lift)[1] == []


# ----------------------------------------------------------------- synthetic tosses
def test_helper_geometry():
    t, ball, hands, t_rel, *_ = underhand_toss()
    # low point of the swing: arm hanging down, 1.4 - 0.65 m above the floor
    assert ball[:, 2].min() == pytest.approx(0.75 - WAM_BASE_HEIGHT, abs=2e-3)
    i = np.searchsorted(t, t_rel)
    assert ball[i, 2] + WAM_BASE_HEIGHT == pytest.approx(1.0, abs=0.05)  # release ~1 m high
    # after release the ball flies free while the hand follows through and stops
    after = t > t_rel + 0.25
    assert np.all(np.linalg.norm(ball[after] - hands[after], axis=1) > 0.3)
    np.testing.assert_allclose(hands[after][1:], hands[after][:-1], atol=1e-12)


def test_nominal_toss_triggers_just_after_release():
    t, ball, _, t_rel, *_ = underhand_toss()
    trig, fired = run_trigger(t, ball)
    assert len(fired) == 1
    assert t_rel < trig.t_trigger <= t_rel + 0.05  # within 3 frames of release
    # the references are the low point of the swing and the back-swing's reach
    r = np.hypot(ball[:, 0], ball[:, 1])
    assert trig.z_low == pytest.approx(ball[:, 2].min())
    assert trig.r_far == pytest.approx(r.max())


def test_no_trigger_during_back_swing_even_a_deep_one():
    for phi_back in (-0.3, -0.6, -0.95):
        t, ball, _, t_rel, *_ = underhand_toss(phi_back=phi_back)
        trig, fired = run_trigger(t, ball)
        assert len(fired) == 1 and trig.t_trigger > t_rel, phi_back


def test_varied_throwers_trigger_after_release():
    rng = np.random.default_rng(4210)
    for _ in range(40):
        kw = dict(
            shoulder_radius=rng.uniform(1.5, 2.5),  # thrower 1.5-2.5 m from the base (5)
            azimuth=rng.uniform(-1.2, 1.2),
            heading_offset=rng.uniform(-0.15, 0.15),
            shoulder_height=rng.uniform(1.35, 1.45),
            phi_hold=rng.uniform(0.15, 0.5),
            phi_back=rng.uniform(-0.9, -0.3),
            phi_release=rng.uniform(0.8, 0.95),
            omega_release=rng.uniform(5.0, 6.5),
            t_start=rng.uniform(0, 100),
            noise=0.003,
            rng=rng,
        )
        t, ball, _, t_rel, *_ = underhand_toss(**kw)
        trig, fired = run_trigger(t, ball)
        assert len(fired) == 1, kw
        assert t_rel < trig.t_trigger <= t_rel + 0.1, kw


def twin_toss_samples(seed: int, noise: float):
    """A toss of the twin's own thrower (``sim.thrower``: hold, back-swing to 20-40 deg, forward swing,
    release 30-36 deg past the low point) as the catcher sees it: 60 Hz samples at a seeded phase, in the
    WAM frame, with ``noise`` (m) on each axis; the flight without air (the first frames are what matter)."""
    toss = sample_toss(seed)
    rng = np.random.default_rng(seed + 999)
    t = rng.uniform(0.0, 1 / 60) + np.arange(120) / 60
    tf = np.clip(t - toss.t_release, 0.0, None)[:, None]
    flight = toss.p_release + toss.v_release * tf - [0.0, 0.0, 0.5 * G] * tf**2
    held = np.array([toss.hand(ti)[0] for ti in t])
    p_world = np.where((t <= toss.t_release)[:, None], held, flight)
    keep = p_world[:, 2] > 0.3  # until the ball nears the floor
    p_wam = DEFAULT.room.world_to_wam(p_world[keep]) + rng.normal(0.0, noise, (int(keep.sum()), 3))
    return t[keep], p_wam, toss.t_release


@pytest.mark.parametrize("make", [TossTrigger, FlightTrigger], ids=["offsets", "offsets_or_free_fall"])
def test_the_catchers_offsets_on_the_twins_thrower(make):
    """The catching policies' offsets (``CatchPolicy.trigger_dz``, ``trigger_dr``: the thrower lets go
    0.09-0.13 m above the low point of its swing, below the class default's 0.30 m) on 200 tosses of the
    twin's thrower, back-swing and all. Exact samples: never in the hand, and within 4 frames of the
    release. With 5 mm of triangulation noise (5.3.1's order): at most the last sample before the release,
    where the hand moves along the flight's own tangent."""
    ((dz, dr),) = {(p.trigger_dz, p.trigger_dr) for p in POLICIES.values()}  # one pair for every policy
    for seed in range(200):
        for noise, earliest, latest in ((0.0, 0.0, 4 / 60), (0.005, -1 / 60, 4 / 60)):
            t, p_wam, t_release = twin_toss_samples(seed, noise)
            trig, fired = run_trigger(t, p_wam, make(dz, dr))
            assert len(fired) == 1, (seed, noise)
            assert t_release + earliest < trig.t_trigger <= t_release + latest, (seed, noise, trig.t_trigger - t_release)


def test_follow_through_does_not_matter():
    base = underhand_toss(follow_through=0.1)
    slow = underhand_toss(follow_through=0.4)
    np.testing.assert_array_equal(base[1], slow[1])  # same ball path, different hand
    assert not np.allclose(base[2], slow[2])
    assert run_trigger(base[0], base[1])[1] == run_trigger(slow[0], slow[1])[1]


def test_holding_still_or_swaying_never_triggers():
    rng = np.random.default_rng(7)
    # 5 s of holding, 3 cm of sway and 5 mm of triangulation noise
    t, ball, _, t_rel, *_ = underhand_toss(t_hold=5.0, sway=0.03, noise=0.005, rng=rng)
    held = t < 5.0
    assert run_trigger(t[held], ball[held])[1] == []


def test_trigger_sample_is_free_flight():
    """Feeding the trigger sample and later ones to the fit recovers the flight exactly:
    no hand data got in."""
    t, ball, _, t_rel, p_rel, v_rel = underhand_toss()
    trig, fired = run_trigger(t, ball)
    fit = ParabolicFit()
    for ti, pi in zip(t[fired[0] :], ball[fired[0] :]):
        fit.update(ti, pi)
    C = fit.constants_about(t_rel)
    assert C[2, 0] == pytest.approx(-G, abs=1e-7)
    pos, vel = fit.predict(t_rel)
    np.testing.assert_allclose(pos, p_rel, atol=1e-9)  # extrapolates back to the release
    np.testing.assert_allclose(vel, v_rel, atol=1e-8)


def test_triggering_too_early_would_spoil_the_fit():
    """A small dz fires in the hand (the release is 0.25 m above the low point) and the
    hand data then bends the fit: why the default dz exceeds that rise."""
    toss = underhand_toss()
    t_q = toss.t_release + 0.5
    truth = toss.p_release + 0.5 * toss.v_release - [0.0, 0.0, 0.5 * G * 0.25]
    errors = {}
    for dz in (0.10, 0.30):
        trig, fired = run_trigger(toss.t, toss.ball, TossTrigger(dz=dz))
        fit = ParabolicFit()
        for ti, pi in zip(toss.t[fired[0] : fired[0] + 20], toss.ball[fired[0] : fired[0] + 20]):
            fit.update(ti, pi)
        errors[dz] = np.linalg.norm(fit.predict(t_q)[0] - truth)
        assert (trig.t_trigger < toss.t_release) == (dz == 0.10)
    assert errors[0.30] < 1e-9
    assert errors[0.10] > 0.03


# ---------------------------------------------------------------- free fall (FlightTrigger)
def test_free_fall_fires_on_a_flat_toss_the_offsets_miss():
    """Released 14 deg past the low point at 4.9 m/s, the ball never rises 0.13 m above it."""
    toss = underhand_toss(phi_release=0.25, omega_release=7.5, phi_back=-0.5)
    assert run_trigger(toss.t, toss.ball, TossTrigger(dz=0.13))[1] == []
    trig, fired = run_trigger(toss.t, toss.ball, FlightTrigger(dz=0.13))
    assert len(fired) == 1 and trig.fired_by == "free fall"
    # every sample of the window is in flight, and the window is all the wait
    assert toss.t_release - 1e-9 <= trig.t_flight_start < trig.t_trigger <= toss.t_release + (trig.window + 2) / 60
    # from the window's first sample on, the fit recovers the flight: no hand data got in
    fit = ParabolicFit()
    for ti, pi in zip(toss.t, toss.ball):
        if ti >= trig.t_flight_start:
            fit.update(ti, pi)
    pos, vel = fit.predict(toss.t_release)
    np.testing.assert_allclose(pos, toss.p_release, atol=1e-9)
    np.testing.assert_allclose(vel, toss.v_release, atol=1e-8)


def test_free_fall_leaves_the_offsets_first_where_they_fire():
    rng = np.random.default_rng(11)
    for _ in range(20):
        kw = dict(shoulder_radius=rng.uniform(1.5, 2.5), azimuth=rng.uniform(-1.2, 1.2),
                  phi_back=rng.uniform(-0.9, -0.3), phi_release=rng.uniform(0.8, 0.95),
                  omega_release=rng.uniform(5.0, 6.5), noise=0.003, rng=np.random.default_rng(int(rng.integers(99))))
        toss = underhand_toss(**kw)
        offsets, _ = run_trigger(toss.t, toss.ball, TossTrigger())
        both, _ = run_trigger(toss.t, toss.ball, FlightTrigger())
        assert both.fired_by == offsets.fired_by == "offsets", kw
        assert both.t_trigger == offsets.t_trigger == both.t_flight_start, kw


def test_free_fall_never_fires_in_the_hand():
    """Held, swung back and forward, carried through the follow-through and held again,
    flat or steep, slow or fast, with 2 mm of noise (the eyes' frame-to-frame noise is ~1 mm):
    the ball never left the hand."""
    rng = np.random.default_rng(2026)
    for _ in range(40):
        kw = dict(shoulder_radius=rng.uniform(1.5, 3.5), azimuth=rng.uniform(-1.2, 1.2),
                  heading_offset=rng.uniform(-0.15, 0.15), phi_hold=rng.uniform(0.0, 0.5),
                  phi_back=rng.uniform(-0.9, -0.3), phi_release=rng.uniform(0.15, 0.95),
                  omega_release=rng.uniform(4.0, 9.0), follow_through=rng.uniform(0.1, 0.4),
                  t_after=1.0, sway=0.02, noise=0.002, rng=rng, release=False)
        toss = underhand_toss(**kw)
        trig, fired = run_trigger(toss.t, toss.ball, FlightTrigger(dz=10.0))  # the offsets out of the way
        assert fired == [], kw
    # and the same throws let go are seen in free fall within the window
    for phi_release in (0.15, 0.3, 0.5):
        toss = underhand_toss(phi_release=phi_release, omega_release=7.0, noise=0.002, rng=rng)
        trig, fired = run_trigger(toss.t, toss.ball, FlightTrigger(dz=10.0))
        assert len(fired) == 1 and toss.t_release - 1e-9 <= trig.t_flight_start, phi_release
        assert trig.t_trigger <= toss.t_release + (trig.window + 2) / 60, phi_release


@pytest.mark.parametrize("kw", [{"window": 3}, {"accel_tol": 0.0}, {"min_approach_speed": -1.0}, {"gravity": (0, -9.81)}])
def test_free_fall_bad_parameters(kw):
    with pytest.raises(ValueError):
        FlightTrigger(**kw)


@pytest.mark.parametrize(
    "t, p", [(float("nan"), [0, 0, 0]), (1.0, [0, 0]), (1.0, [0, float("nan"), 0]), (0.0, [0, 0, 0])]
)
def test_bad_input(t, p):
    trig = TossTrigger()
    trig.update(0.0, [1.0, 0.0, 0.0])
    with pytest.raises(ValueError):
        trig.update(t, p)


@pytest.mark.parametrize("kw", [dict(dz=0.0), dict(dr=-0.1), dict(dz=float("nan"))])
def test_bad_parameters(kw):
    with pytest.raises(ValueError):
        TossTrigger(**kw)
