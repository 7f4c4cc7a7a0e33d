"""The game of catch (4.8, Fig. 4-7): the state machine, a floor recovery and toss back
in the twin, a short seeded game, the audio mixing, the CLI."""

import dataclasses
import json
import math
import shutil
import subprocess
import wave

import mujoco
import numpy as np
import pytest

from activecatch.behaviours import game as G
from activecatch.cli import main
from activecatch.config import DEFAULT
from activecatch.experiments import game as game_exp
from activecatch.experiments import game_audio as ga
from activecatch.sim.thrower import ShiftedThrowerActor, ThrowerActor, sample_toss


# ----------------------------------------------------------------------------- the thrower
def test_a_shifted_toss_holds_the_ball_until_started_then_releases_at_t0_plus_t_release():
    toss = sample_toss(5)
    from activecatch.sim.twin import Twin

    tw = Twin()
    a = ShiftedThrowerActor(toss, tw.ix, tw.dt)
    a.apply(tw.data, 12.3)
    p_held = tw.data.qpos[tw.ix.ball_qpos:tw.ix.ball_qpos + 3].copy()
    assert np.allclose(p_held, toss.hand(0.0)[0])
    assert a.active(50.0) and not a.released
    t_rel = a.start(10.0)
    assert t_rel == pytest.approx(10.0 + toss.t_release)
    ref = ThrowerActor(toss, tw.ix, tw.dt)
    d2 = mujoco.MjData(tw.model)
    a.apply(tw.data, 10.0 + 0.5)
    ref.apply(d2, 0.5)
    assert np.allclose(tw.data.qpos[tw.ix.ball_qpos:tw.ix.ball_qpos + 3], d2.qpos[tw.ix.ball_qpos:tw.ix.ball_qpos + 3])


# ----------------------------------------------------------------------------- the throw
def test_the_throw_plan_reaches_its_target_without_drag_errors():
    p_t = np.array([-1.8, 0.5, 0.35])  # WAM frame: a thrower's hand 1.9 m away at waist height
    plan = G.plan_throw(p_t)
    assert plan.omega > 0 and plan.phi_back < plan.phi_release < 0
    # the release velocity points at the target's azimuth and upward at the chosen elevation
    v = plan.v_release_wam
    az_v, az_t = math.atan2(v[1], v[0]), math.atan2(p_t[1] - plan.p_release_wam[1], p_t[0] - plan.p_release_wam[0])
    assert az_v == pytest.approx(az_t, abs=0.03)
    assert math.atan2(v[2], math.hypot(v[0], v[1])) == pytest.approx(G.GAME.throw_elevation, abs=0.02)
    # fly the release state with drag: it comes down at the target's height near the target
    from activecatch.sim.thrower import drag_constant, fly_with_drag

    p, vv = plan.p_release_wam.copy(), v.copy()
    for _ in range(1000):
        p_new, vv = fly_with_drag(p, vv, 0.002, drag_constant(), 0.002)
        if vv[2] < 0 and p_new[2] <= p_t[2]:
            break
        p = p_new
    assert np.linalg.norm(p_new[:2] - p_t[:2]) < 0.05
    with pytest.raises(ValueError):
        G.plan_throw([np.nan, 0, 0])


# ----------------------------------------------------------------------------- the twin
def _game(seed=3, **kw):
    game, _ = game_exp.build_game(seed, **kw)
    return game


def test_a_ball_on_the_floor_is_found_picked_checked_by_the_eyes_and_tossed_back():
    game = _game()
    tw = game.twin
    qa, va = tw.ix.ball_qpos, tw.ix.ball_qvel
    tw.data.qpos[qa:qa + 3] = (0.55, 0.1, 0.0325)  # in front of the arm, in the grasp's reach
    tw.data.qvel[va:va + 6] = 0.0
    mujoco.mj_forward(tw.model, tw.data)
    toss = sample_toss(game_exp.toss_seeds(3, 1)[0])
    rec = game.play_round(0, toss, start="settle")
    states = [s for _, s in rec.trace]
    assert rec.status == G.DONE, rec.events
    for s in ("floor_search", "pick", "to_zero", "verify", "throw", "flight"):
        assert s in states
    assert rec.floor_recovered and rec.verified_in_hand and rec.thrown_back
    # the ball left the hand and flew toward the thrower (truth); within reach or not, recorded
    assert rec.closest_to_thrower_m is not None and rec.closest_to_thrower_m < 1.0
    assert rec.reached_thrower == (rec.closest_to_thrower_m <= G.GAME.reach_radius)


def test_the_finger_encoders_tell_a_ball_held_at_the_fingers_edges():
    P = G.GAME
    rec = G.RoundRecord(0, 1, 0.0)
    assert not G.held_at_edges(1.0, np.radians([1.2, 1.2]), P, rec)  # centred: both near 1 deg
    assert not G.held_at_edges(1.0, np.radians([-0.2, 2.6]), P, rec)  # off along the palm's x: one each way
    assert rec.events == []
    assert G.held_at_edges(2.0, np.radians([-0.5, -0.4]), P, rec)  # 26 mm off across the fingers
    assert rec.events and rec.events[0][0] == 2.0 and "edges" in rec.events[0][1]


def test_the_finger_encoders_tell_a_ball_held_toward_one_finger():
    P = G.GAME
    rec = G.RoundRecord(0, 1, 0.0)
    assert not G.held_across(1.0, [0.02, 0.02], P, rec)  # centred
    assert not G.held_across(1.0, np.radians([-0.2, 2.6]), P, rec)  # a few degrees apart
    assert rec.events == []
    assert G.held_across(2.0, [-0.18, 0.59], P, rec)  # a floor pick-up 0.75 m out: 40 mm toward finger 1
    assert rec.events and rec.events[0][0] == 2.0 and "toward one of them" in rec.events[0][1]


def test_the_finger_encoders_tell_something_held_from_an_empty_hand():
    P = G.GAME
    assert G.holds_something([0.02, 0.03], P)  # round the ball, centred
    assert G.holds_something([-0.19, 0.62], P)  # off-centre: one finger past, the other stopped by the ball
    assert not G.holds_something([-0.29, -0.3], P)  # both at the squeeze target: empty
    assert not G.holds_something([P.finger_held_q, P.finger_held_q - 0.1], P)


def _hold_ball(game, dy, q_arm=G.WAM_ZERO):
    """The arm at ``q_arm`` (the vertical zero pose unless given) with the ball pinched ``dy`` (m) off
    the grasp centre across the fingers' width, as a catch leaves it (set up with gravity off while
    they close); returns the ball's centre in the palm's frame."""
    tw = game.twin
    tw.data.qpos[tw.ix.wam_qpos] = q_arm
    tw.data.qpos[tw.ix.talon_qpos] = (0.8, 0.35, 0.35)
    mujoco.mj_forward(tw.model, tw.data)
    tw.arm.reset_sensors()
    tw.hand.reset_sensors()
    centre = mujoco.mj_name2id(tw.model, mujoco.mjtObj.mjOBJ_SITE, "talon_grasp_centre")
    palm = mujoco.mj_name2id(tw.model, mujoco.mjtObj.mjOBJ_BODY, "talon_palm")
    y_palm = tw.data.xmat[palm].reshape(3, 3)[:, 1]
    qa, va = tw.ix.ball_qpos, tw.ix.ball_qvel
    tw.data.qpos[qa:qa + 3] = tw.data.site_xpos[centre] + dy * y_palm
    tw.data.qvel[va:va + 6] = 0.0
    mujoco.mj_forward(tw.model, tw.data)
    game._arm_fn = None
    game.move_arm(q_arm, 0.1)
    game.talon = type(game.talon)(tw.hand, device_servo=True)
    game.talon.close(tw.time)
    game._hand_fn = game.talon.update
    g = tw.model.opt.gravity.copy()
    tw.model.opt.gravity[:] = 0.0
    tw.loop.run_until(tw.time + 0.4)
    tw.model.opt.gravity[:] = g
    tw.loop.run_until(tw.time + 0.3)
    R = tw.data.xmat[palm].reshape(3, 3)
    return R.T @ (tw.ball_position() - tw.data.site_xpos[centre])


def _judge(tw):
    from activecatch.experiments.catch import GraspJudge, _geom_ids

    f1, f2 = _geom_ids(tw.model, "talon_finger1"), _geom_ids(tw.model, "talon_finger2")
    return GraspJudge(tw, f1, f2, mujoco.mj_name2id(tw.model, mujoco.mjtObj.mjOBJ_SITE, "talon_grasp_centre"))


def test_the_judge_calls_a_ball_squeezed_between_the_fingers_held():
    game = _game()
    tw = game.twin
    _hold_ball(game, 0.0)
    judge = _judge(tw)
    t0 = tw.time
    while tw.time < t0 + judge.window:
        tw.loop.run_until(tw.time + tw.dt)
        judge.sample(tw.time)
    assert judge.held(tw.time)
    assert not judge.held(t0)  # no samples in the window that ends before the first


def test_the_judge_wants_both_fingers_at_once_not_each_in_turn(monkeypatch):
    """A ball carried against one finger's side, the fingers closed past it, that brushed the other
    in passing moves with the hand and touched both fingers, but was never squeezed between them."""
    import activecatch.experiments.catch as catch

    tw = _game().twin  # at rest: the ball moves with the (still) hand
    judge = _judge(tw)
    fingers = judge.f1 | judge.f2
    script = iter([judge.f1] * 40 + [judge.f2] * 2 + [judge.f1] * 40)
    monkeypatch.setattr(catch, "_ball_contacts", lambda twin, geoms: next(script) if geoms == fingers else set())
    for k in range(82):
        judge.sample(k * tw.dt)
    assert not judge.held(81 * tw.dt)
    judge2 = _judge(tw)
    script = iter(([judge.f1 | judge.f2] * 3 + [judge.f1]) * 21)  # rattling: squeezed most of the time
    for k in range(82):
        judge2.sample(k * tw.dt)
    assert judge2.held(81 * tw.dt)


def test_the_judge_wants_the_ball_held_at_the_windows_end(monkeypatch):
    """A ball squeezed for most of the window that has left the fingers over its last 20 ms is not held
    (thesis toss 327196092 of campaign seed 1 was squeezed in 124 of 200 steps, none of the last 40)."""
    import activecatch.experiments.catch as catch

    tw = _game().twin  # at rest: the ball moves with the (still) hand
    judge = _judge(tw)
    fingers = judge.f1 | judge.f2
    n = round(judge.window / tw.dt)
    n_end = round(judge.end_window / tw.dt)
    script = iter([fingers] * (n - n_end) + [set()] * n_end + [fingers] * n)
    monkeypatch.setattr(catch, "_ball_contacts", lambda twin, geoms: next(script) if geoms == fingers else set())
    for k in range(1, 2 * n + 1):
        judge.sample(k * tw.dt)
    assert not judge.held(n * tw.dt)  # squeezed in 80 % of the window, but not at its end
    assert judge.held(2 * n * tw.dt)  # the next window: squeezed throughout, what came before it not counted


def test_the_judge_wants_the_ball_off_the_floor_in_its_window(monkeypatch):
    """A ball that touched the floor in the window is not held; a touch before the window does not count."""
    import activecatch.experiments.catch as catch

    tw = _game().twin
    judge = _judge(tw)
    fingers = judge.f1 | judge.f2
    n = round(judge.window / tw.dt)
    on_floor = iter([True] + [False] * (2 * n - 1))  # the floor touched at the first sample only
    monkeypatch.setattr(catch, "_ball_contacts",
                        lambda twin, geoms: fingers if geoms == fingers else ({1} if next(on_floor) else set()))
    for k in range(1, 2 * n + 1):
        judge.sample(k * tw.dt)
    assert not judge.held(n * tw.dt)
    assert judge.held(2 * n * tw.dt)


@pytest.mark.parametrize("dy, set_down", [(0.025, True), (0.0, False)])
def test_a_ball_held_at_the_fingers_edges_is_set_down_and_picked_up_again_centred(dy, set_down):
    game = _game()
    off = _hold_ball(game, dy)
    assert abs(off[1] - dy) < 0.004  # held where it was put
    rec = game.play_round(0, sample_toss(game_exp.toss_seeds(3, 1)[0]), start="to_zero")
    states = [s for _, s in rec.trace]
    assert rec.status == G.DONE, rec.events
    assert rec.set_down == set_down and ("set_down" in states) == set_down
    assert rec.verified_in_hand and rec.thrown_back and not rec.floor_recovered
    if set_down:
        for s in ("floor_search", "pick", "to_zero"):
            assert s in states
        assert any("at their edges" in e for _, e in rec.events)
    # the ball left the hand toward the thrower (truth)
    assert rec.closest_to_thrower_m is not None and rec.closest_to_thrower_m < 1.0


def test_a_ball_that_slips_out_in_the_throws_swing_is_found_and_thrown_again():
    game = _game()
    tw = game.twin
    assert np.linalg.norm(_hold_ball(game, 0.0)) < 0.01  # held, centred
    qa, va = tw.ix.ball_qpos, tw.ix.ball_qvel
    swing = {}

    def slip(t):  # 0.2 s into the first swing the ball leaves the hand for the foam in front of the base
        if game.state_name == "throw" and "t" not in swing:
            swing["t"] = t
        if swing.get("t") is not None and t >= swing["t"] + 0.2:
            tw.data.qpos[qa:qa + 7] = (0.55, -0.1, 0.0325, 1, 0, 0, 0)
            tw.data.qvel[va:va + 6] = 0.0
            swing["t"] = None  # once

    tw.loop.add_block("slip", 200.0, slip)
    rec = game.play_round(0, sample_toss(game_exp.toss_seeds(3, 1)[0]), start="to_zero")
    tw.loop.remove("slip")
    states = [s for _, s in rec.trace]
    assert rec.status == G.DONE, rec.events
    assert any("slipped out in the swing" in e for _, e in rec.events)
    i = states.index("throw")
    assert states[i + 1] == "settle"  # told by the finger encoders, before any release
    for s in ("floor_search", "pick", "verify", "throw", "flight"):
        assert s in states[i + 1:]
    assert rec.floor_recovered and rec.thrown_back
    assert rec.closest_to_thrower_m is not None and rec.closest_to_thrower_m < 1.0  # the second throw flew


def test_the_same_setup_plays_the_same_round():
    def one():
        game = _game(seed=4)
        tw = game.twin
        qa = tw.ix.ball_qpos
        tw.data.qpos[qa:qa + 3] = (0.6, -0.1, 0.0325)
        mujoco.mj_forward(tw.model, tw.data)
        rec = game.play_round(0, sample_toss(21), start="settle").to_json()
        return json.dumps(rec, sort_keys=True, default=str), tw.ball_position()

    (a, pa), (b, pb) = one(), one()
    assert a == b and np.array_equal(pa, pb)


def test_a_round_that_cannot_finish_is_stuck_with_its_cause_and_the_game_goes_on():
    # the floor search gets no time: every search times out, the round goes home stuck
    P = G.GameParams(floor_search_timeout=0.05, settle_time=0.1, max_floor_attempts=1)
    game = _game(params=P)
    tw = game.twin
    qa = tw.ix.ball_qpos
    tw.data.qpos[qa:qa + 3] = (0.55, 0.1, 0.0325)
    mujoco.mj_forward(tw.model, tw.data)
    toss = sample_toss(11)
    rec = game.play_round(0, toss, start="settle")
    assert rec.status == G.STUCK
    assert rec.cause and "floor" in rec.cause
    assert [s for _, s in rec.trace][-1] == "recover"
    # the next round starts with the ball back in the (new) thrower's hand
    t_before = tw.time
    rec2_actor_ball = None
    game.params = G.GameParams(ready_timeout=0.5)
    rec2 = game.play_round(1, sample_toss(12))
    rec2_actor_ball = tw.ball_position()
    assert rec2.t_start >= t_before
    assert rec2.status == G.STUCK and "ready" in rec2.cause  # no time to find the hand: stuck, not a hang
    assert np.linalg.norm(rec2_actor_ball - sample_toss(12).hand(0.0)[0]) < 1e-3  # held by the thrower


def test_the_eyes_sight_lines_and_the_away_pose():
    eyes = G.eye_centres_world()
    assert np.allclose(eyes[0], (-0.91, -0.41275, 2.13)) and np.allclose(eyes[1], (-0.91, 0.41275, 2.13))
    # a ball in front of the base, right of the line to the eyes: leaning the arm to world -y or
    # toward the thrower (+x) would cross a sight line; the pose chosen clears both by the margin
    p = np.array([0.35, -0.15, 0.0325])
    q = G.away_pose([p])
    c = {tuple(a): G.sight_clearance(a, p) for a in G.AWAY_POSES}
    assert G.sight_clearance(q, p) == pytest.approx(max(c.values()))
    assert G.sight_clearance(q, p) >= G.GAME.away_clearance
    assert min(c.values()) < G.GAME.away_clearance  # the choice matters
    # the straight-up arm stands nearer the sight lines to the floor just in front of the base
    p2 = np.array([0.45, 0.0, 0.0325])
    assert G.sight_clearance(np.zeros(4), p2) < G.sight_clearance(G.away_pose([p2]), p2)


def test_cause_kinds():
    assert G.cause_kind("ball out of the arm's floor reach (1.12 m from the base, seen by the eyes)") == "out of reach"
    assert G.cause_kind("ball out of the arm's reach on the floor (0.9 m from the base)") == "out of reach"
    assert G.cause_kind("ball in (or against) a sorting bin (bin4, 0.77 m from the base)") == "in a bin"
    assert G.cause_kind("ball not found on the floor (No Object: region scanned)") == "not found"
    assert G.cause_kind("ball not picked up from the floor in 3 attempts") == "pick-up failed"
    assert G.cause_kind("time-out in ready") == "time-out"
    assert G.cause_kind("cannot throw: x") == "other" and G.cause_kind(None) is None
    assert set(G.CAUSE_KINDS) >= {"out of reach", "in a bin", "not found", "pick-up failed"}


def test_the_floor_reach_and_the_bins():
    game = _game()
    ok = {xy: game.floor_reach(np.array([*xy, 0.0325]))[0] for xy in [(0.55, 0.1), (0.78, 0.1), (1.0, 0.0), (0.1, 0.0)]}
    assert ok == {(0.55, 0.1): True, (0.78, 0.1): True, (1.0, 0.0): False, (0.1, 0.0): False}
    assert game.floor_reach(np.array([1.0, 0.0, 0.0325]))[1] == pytest.approx(1.0)
    b = game.twin.model.body("bin1").pos
    assert game.bin_at(np.array([b[0], b[1], 0.04])) == "bin1"
    assert game.bin_at(np.array([b[0], b[1] + 0.14 + 0.02, 0.0325])) == "bin1"  # against its wall
    assert game.bin_at(np.array([0.55, 0.1, 0.0325])) is None
    # a rake toward the base from 8 cm beyond bin1's far wall would drag the hand across the bin
    assert game.rake_blocked_by(np.array([b[0], b[1] - 0.22, 0.0325])) == "bin1"
    assert game.bin_at(np.array([b[0], b[1] - 0.22, 0.0325])) is None  # the ball itself is clear of it
    assert game.rake_blocked_by(np.array([0.04, -0.822, 0.0325])) is None
    assert game.rake_blocked_by(np.array([1.0, 0.0, 0.0325])) is None


def test_a_ball_near_the_reach_limit_is_picked_up():
    # 0.78 m out the forearm tilts ~35 deg and the lower finger meets the foam first: the descent
    # stops short of the grasp point, and the fingers still close round the ball (3.5)
    from activecatch.behaviours.grasp import GraspController
    from activecatch.config import DEFAULT

    game = _game()
    tw = game.twin
    qa = tw.ix.ball_qpos
    tw.data.qpos[qa:qa + 3] = (0.78, 0.1, 0.0325)
    mujoco.mj_forward(tw.model, tw.data)
    game._arm_fn = game._hand_fn = None
    gc = GraspController(tw, game.make_controller("pd"))
    res = gc.grasp(np.array([0.78, 0.1, 0.0325]), None, DEFAULT.ball.radius, truth=tw.ball_position,
                   descend_tol=G.GAME.ball_descend_tol)
    assert res.cause is None and res.lifted, res.phases
    assert tw.ball_position()[2] > 0.5


def _play_from_the_floor(game, p_world):
    """A round begun with the ball at rest at ``p_world`` on the floor: (record, states visited)."""
    tw = game.twin
    qa, va = tw.ix.ball_qpos, tw.ix.ball_qvel
    tw.data.qpos[qa:qa + 3] = p_world
    tw.data.qvel[va:va + 6] = 0.0
    mujoco.mj_forward(tw.model, tw.data)
    rec = game.play_round(0, sample_toss(game_exp.toss_seeds(3, 1)[0]), start="settle")
    return rec, [s for _, s in rec.trace]


@pytest.mark.parametrize("xy", [(0.86, 0.10), (0.195, -0.04)])
def test_a_ball_out_of_the_floor_reach_is_raked_in_and_picked_up(xy):
    """Beyond the arm's floor reach (~0.83 m) or at the pedestal's foot the hand cannot get down
    round the ball, but the closed fingertips reach its top: strokes toward the middle of the reach
    roll it in, and the round goes on as a floor recovery."""
    game = _game()
    p = np.array([*xy, DEFAULT.ball.radius])
    assert not game.floor_reach(p)[0]
    rec, states = _play_from_the_floor(game, p)
    assert "rake" in states and 1 <= rec.rakes <= G.GAME.max_rakes
    assert rec.status == G.DONE and rec.floor_recovered and rec.thrown_back, rec.events


def test_a_ball_whose_descent_stops_short_at_the_reach_edge_is_raked_in():
    """0.82 m out toward world -y the reach test lets the ball through, but the tilted hand's lower
    finger meets the foam and the descent stops short (seen in a 50-round game, three times in a
    row): the next attempt rakes the ball in instead, and the one after picks it up."""
    game = _game()
    p = np.array([0.04, -0.822, DEFAULT.ball.radius])
    assert game.floor_reach(p)[0]
    rec, states = _play_from_the_floor(game, p)
    assert any("timeout: descend" in e for _, e in rec.events)
    assert states.index("rake") > states.index("pick")
    assert rec.status == G.DONE and rec.rakes == 1 and rec.floor_recovered and rec.thrown_back, rec.events


def test_a_ball_behind_a_bin_is_not_raked_into_it_and_the_round_says_why():
    game = _game(seed=14)
    b = game.twin.model.body("bin1").pos
    rec, states = _play_from_the_floor(game, (b[0] - 0.016, b[1] - 0.216, 0.0324))  # where a game's miss lay
    assert rec.status == G.STUCK and rec.rakes == 0 and "rake" not in states
    assert "behind bin1" in rec.cause and G.cause_kind(rec.cause) == "out of reach"


def test_a_ball_picked_up_off_centre_is_set_down_and_picked_up_again_centred():
    """Picked from the floor 0.75 m out, the ball is held 40 mm toward one finger (the fingers at about -0.18
    and 0.59 rad), which a throw's swing can pull out (game seed 6, round 23): it is set down in front of the
    base, picked up again there, centred, and thrown. One pick-up is all the round may try: the one after
    the set-down is not a retry (game seed 10, round 36 was stuck so)."""
    game = _game(params=G.GameParams(max_floor_attempts=1))
    rec, states = _play_from_the_floor(game, (0.6, -0.45, 0.0325))
    assert rec.status == G.DONE, rec.events
    assert rec.set_down and any("toward one of them" in e for _, e in rec.events)
    assert states.count("pick") == 2 and states.index("set_down") < len(states) - states[::-1].index("pick")
    seen = [float(e.split()[4]) for _, e in rec.events if e.startswith("eyes see the ball")]
    assert len(seen) == 2 and seen[1] < seen[0] - 0.01  # the eyes see it nearer the hand the second time
    assert rec.floor_recovered and rec.verified_in_hand and rec.thrown_back
    assert rec.closest_to_thrower_m is not None and rec.closest_to_thrower_m < 1.0


def test_a_ball_picked_up_at_the_fingers_edges_is_set_down_before_the_swing_to_the_zero_pose():
    """Game seed 21, round 20 of 50: the eyes put a ball at rest 0.29 m out 33 mm from the truth, and the
    grasp lifted it pinched at the fingers' edges (their mean angle -4.6 deg); the swing up to the zero
    pose threw it 0.74 m out, beyond the floor reach, and the round was stuck. Read right after the lift,
    as after a catch, the fingers send it to be set down and picked up again."""
    game = _game(seed=21)
    rec, states = _play_from_the_floor(game, (0.2044, -0.2029, 0.0324))
    assert rec.status == G.DONE, rec.events
    assert rec.set_down and any("hold the ball at their edges" in e for _, e in rec.events), rec.events
    first_pick = states.index("pick")
    assert states[first_pick + 1] == "set_down"  # not the swing to the zero pose first
    assert states.count("pick") == 2 and rec.floor_recovered and rec.verified_in_hand and rec.thrown_back


def test_the_open_hand_is_clear_of_a_bin_wall_only_when_its_fingers_close_along_it():
    game = _game()
    x_wall, y_face = -0.30, -0.41  # on bin1's +y wall (scene.xml: x -0.49..-0.21, its face at y -0.41), off bin2
    p = np.array([x_wall, y_face + 0.06, DEFAULT.ball.radius])  # 6 cm in front of the face
    toward, along = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])  # the plates' width axes
    assert not game.open_hand_clear(p, toward)  # fingers closing along y open into the wall
    assert game.open_hand_clear(p, along)  # closing along x, the open hand's width (4 cm a side) fits
    assert not game.open_hand_clear(p + [0.0, -0.025, 0.0], along)  # 3.5 cm from the face it does not
    assert all(game.open_hand_clear(np.array([0.5, 0.0, 0.03]), np.array([math.cos(a), math.sin(a), 0.0]))
               for a in np.linspace(0.0, math.pi, 7))  # open foam in front of the base


@pytest.mark.parametrize("xy, picked", [((-0.2153, -0.3632), True), ((-0.5807, -0.3802), False)])
def test_a_ball_beside_a_bin_is_grasped_with_the_fingers_closing_along_its_wall(xy, picked):
    """Where forced misses left balls at rest 0.42-0.69 m out, 4.5-8 cm from a bin's wall, the open fingers met
    the wall on every descent (three 'timeout: descend' and the round stuck). Turned to close along the wall,
    the grasp picks the ball up; between two bins, where no way is clear, the round says so at once."""
    game = _game()
    rec, states = _play_from_the_floor(game, (*xy, 0.0324))
    if picked:
        assert rec.status == G.DONE and rec.floor_recovered and rec.thrown_back, rec.events
        assert any("to close along a bin's wall" in e for _, e in rec.events)
        assert not any("timeout: descend" in e for _, e in rec.events)
    else:
        assert rec.status == G.STUCK and "pick" not in states, rec.events
        assert "beside a sorting bin" in rec.cause and G.cause_kind(rec.cause) == "in a bin"


def test_a_retry_after_a_grasp_that_closed_on_nothing_goes_the_way_the_ball_was_pushed():
    side = np.array([0.0, 1.0, 0.0])
    missed = np.array([0.1, 0.6, 0.02])
    P = G.GAME
    shift = G.retry_shift(missed, missed + [0.003, 0.008, 0.0], side, P)
    assert shift == pytest.approx(P.retry_shift)
    assert G.retry_shift(missed, missed - [0.0, 0.008, 0.0], side, P) == pytest.approx(-P.retry_shift)
    # pushed along the fingers' closing only, or not seen pushed: no side to prefer
    assert G.retry_shift(missed, missed + [0.02, 0.001, 0.0], side, P) == 0.0
    rec = G.RoundRecord(round=0, toss_seed=0, t_start=0.0)
    G.retry_shift(missed, missed, side, P, rec, 1.5)
    assert rec.events == [(1.5, "grasp: the last grasp closed on nothing; grasping +0 mm across the fingers; "
                                "the eyes saw it pushed no way across the fingers, so no shift")]


def test_the_floor_error_is_split_along_and_across_the_lean():
    text = G.floor_error_text(np.array([0.0, 0.7, 0.02]), np.array([-0.02, 0.705, 0.0324]))
    assert text == "error (truth) 0.021 m: -0.005 along the lean, -0.020 across it"


@pytest.mark.parametrize("shift, picked", [(G.GAME.retry_shift, True), (0.0, False)])
def test_a_ball_the_fingers_closed_beside_is_picked_up_by_a_grasp_shifted_across_them(shift, picked):
    """Game seed 10, round 29 of 50: the eyes put a ball at rest 0.69 m out 21-26 mm across the
    fingers from the truth, and each grasp there closed beside it on nothing. The retry goes the way
    the eyes saw the ball pushed and lifts it; retrying on the same spot is stuck."""
    game = _game(seed=10, params=dataclasses.replace(G.GAME, retry_shift=shift))
    rec, states = _play_from_the_floor(game, (-0.163, 0.681, 0.0324))
    assert any("closed on nothing" in e for _, e in rec.events), rec.events
    if picked:
        assert rec.status == G.DONE and rec.floor_recovered and rec.thrown_back, rec.events
        assert any("grasping +20 mm across the fingers" in e for _, e in rec.events), rec.events
    else:
        assert rec.status == G.STUCK and G.cause_kind(rec.cause) == "pick-up failed", rec.events


def test_rake_poses_are_none_where_the_fingertips_cannot_reach_the_top():
    game = _game()
    assert game.rake_poses(np.array([1.1, 0.0, DEFAULT.ball.radius])) is None
    poses = game.rake_poses(np.array([0.86, 0.1, DEFAULT.ball.radius]))
    assert poses is not None and len(poses) >= 5
    # the stroke ends nearer the base, within the floor reach
    from activecatch.kinematics.wam import endpoint

    p_end = game.twin.config.room.wam_to_world(endpoint(poses[-2]))
    assert math.hypot(p_end[0], p_end[1]) == pytest.approx(math.hypot(0.86, 0.1) - G.GAME.rake_stroke, abs=0.01)


def _far_pose(game, r=0.9, z_wam=0.1):
    """Joints putting the end point ``r`` out toward the thrower (WAM -x), ``z_wam`` above the base."""
    from activecatch.kinematics.wam_ik import position_ik

    res = position_ik(np.array([-r, 0.0, z_wam]), game.q_home)
    assert res.success
    return res.q


def test_bring_in_poses_carry_the_hand_in_at_its_height_only_from_far_out():
    from activecatch.kinematics.wam import endpoint

    game = _game()
    q_far = _far_pose(game)
    poses = game.bring_in_poses(q_far)
    assert poses is not None and poses.shape[1] == 4
    p0 = endpoint(q_far)
    ends = np.array([endpoint(q) for q in poses])
    r = np.hypot(ends[:, 0], ends[:, 1])
    assert np.all(np.diff(r) < 0) and r[-1] == pytest.approx(G.GAME.bring_in_radius, abs=1e-4)
    np.testing.assert_allclose(ends[:, 2], p0[2], atol=1e-4)  # at its height
    np.testing.assert_allclose(ends[:, 0] * p0[1] - ends[:, 1] * p0[0], 0.0, atol=1e-4)  # along the line to the base
    assert np.max(np.abs(np.diff(np.vstack([q_far, poses]), axis=0))) < 0.15  # small steps, one branch
    assert game.bring_in_poses(_far_pose(game, r=0.7)) is None


def test_a_ball_held_far_out_comes_in_with_the_hand():
    from activecatch.kinematics.wam import endpoint

    game = _game()
    tw = game.twin
    q_far = _far_pose(game)
    assert np.linalg.norm(_hold_ball(game, 0.0, q_far)) < 0.03  # held, out at 0.9 m
    game.move_arm(game.bring_in_poses(q_far), G.GAME.bring_in_time)
    tw.loop.run_until(game._path_end + 0.3)
    assert game.arm_arrived(tw.time)
    p_hand = tw.config.room.wam_to_world(endpoint(tw.arm.read().q))
    assert math.hypot(p_hand[0], p_hand[1]) == pytest.approx(G.GAME.bring_in_radius, abs=0.02)
    assert np.linalg.norm(tw.ball_position() - p_hand) < 0.05  # still in the hand


def test_a_short_seeded_game_with_a_forced_miss_runs_to_the_end(tmp_path):
    s = game_exp.run(tmp_path, rounds=2, seed=FORCED_SEED, video=False, force_miss_rounds=(0,))
    data = json.loads((tmp_path / "summary.json").read_text())
    assert data["rounds"] == 2 and len(data["records"]) == 2
    r0 = data["records"][0]
    assert not r0["caught"] and not r0["robot_says_caught"]
    assert r0["status"] == "done" and r0["floor_recovered"] and r0["thrown_back"], r0["events"]
    assert data["floor_recoveries"] >= 1
    assert data["toss_seeds"] == game_exp.toss_seeds(FORCED_SEED, 2)
    assert all(st["cause"] for st in data["stuck"])
    assert data["done"] + len(data["stuck"]) == 2
    assert s["catches"] == sum(r["caught"] for r in data["records"])
    assert any(text == "missed" for _, text in data["cues"])


#: A game seed whose forced miss of round 0 comes to rest within the grasp's reach (found by trial;
#: the forced misses of seeds 0 and 4 rest at the pedestal's foot, out of reach: the next test).
FORCED_SEED = 1


def test_a_forced_miss_at_the_pedestal_is_said_out_of_reach(tmp_path):
    # game seed 0's forced miss comes to rest at the foot of the pedestal, where the arm cannot
    # put its hand down: the round ends stuck with that cause (not "not found", no hang), and
    # the eyes' floor point agrees with where the ball truly lies
    s = game_exp.run(tmp_path, rounds=1, seed=0, video=False, force_miss_rounds=(0,))
    r0 = s["records"][0]
    p_rest = np.array(r0["ball_rest_world"][-1])
    game = _game(seed=0)
    ok, r_base = game.floor_reach(p_rest)
    if ok and game.bin_at(p_rest) is None:  # the ball rests in reach: the round must recover it
        assert r0["status"] == "done" and r0["floor_recovered"], r0["events"]
    else:
        assert r0["status"] == "stuck" and G.cause_kind(r0["cause"]) in ("out of reach", "in a bin"), r0["cause"]
        assert s["stuck_by_kind"][G.cause_kind(r0["cause"])] == 1
        assert "floor_search" in [st for _, st in r0["trace"]]


# ----------------------------------------------------------------------------- audio
def test_cues_are_mixed_at_their_times():
    rate = 8000
    tone = 0.5 * np.sin(2 * math.pi * 440 * np.arange(800) / rate)  # 0.1 s
    track = ga.mix_clips([(0.25, tone, rate), (0.5, tone, rate), (0.95, tone, rate)], 1.0, rate)
    assert len(track) == rate
    loud = np.abs(track) > 0.1
    assert np.flatnonzero(loud)[0] / rate == pytest.approx(0.25, abs=0.002)
    assert not loud[:int(0.249 * rate)].any() and not loud[int(0.37 * rate):int(0.499 * rate)].any()
    assert loud[int(0.5 * rate):int(0.6 * rate)].any() and loud[int(0.96 * rate):].any()
    # overlapping clips add and are clipped
    both = ga.mix_clips([(0.0, tone * 2, rate), (0.0, tone * 2, rate)], 0.1, rate)
    assert np.max(np.abs(both)) == pytest.approx(1.0)
    # another rate is resampled
    assert len(ga.mix_clips([(0.0, np.ones(100), 1000)], 1.0, rate)) == rate


def test_the_track_is_muxed_into_a_video(tmp_path):
    import imageio.v2 as imageio
    import imageio_ffmpeg

    video = tmp_path / "v.mp4"
    w = imageio.get_writer(str(video), fps=10, codec="libx264", macro_block_size=16)
    for k in range(10):
        w.append_data(np.full((64, 64, 3), 20 * k, np.uint8))
    w.close()
    rate = ga.SAMPLE_RATE
    ga.write_wav(tmp_path / "a.wav", ga.mix_clips([(0.2, 0.3 * np.sin(np.arange(2000) * 0.1), rate)], 1.0))
    with wave.open(str(tmp_path / "a.wav")) as f:
        assert f.getnframes() == rate and f.getframerate() == rate
    out = ga.mux_audio(video, tmp_path / "a.wav", tmp_path / "av.mp4")
    info = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-i", str(out)], capture_output=True, text=True).stderr
    assert "Audio:" in info and "Video:" in info


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng not installed")
def test_espeak_cues_render(tmp_path):
    info = ga.render_cues([(0.1, "caught it"), (0.8, "missed"), (1.2, "caught it")], tmp_path, 2.0)
    assert info["cues"] == 3 and info["clips"] == 2
    x, r = ga.read_wav(tmp_path / "game_audio.wav")
    assert len(x) == 2 * r and np.abs(x[int(0.15 * r):int(0.5 * r)]).max() > 0.01


# ----------------------------------------------------------------------------- CLI
@pytest.mark.parametrize("argv", [
    ["game", "--rounds", "0"],
    ["game", "--rounds", "x"],
    ["game", "--seed", "-3"],
    ["game", "--policy", "nope"],
])
def test_cli_bad_input_is_one_line_and_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err and err


def test_cli_audio_without_espeak_is_a_clear_error(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(ga.shutil, "which", lambda name: None)
    assert main(["game", "--rounds", "1", "--audio", "--out", str(tmp_path / "g")]) == 2
    err = capsys.readouterr().err.strip()
    assert "espeak-ng" in err and err.count("\n") == 0
    assert not (tmp_path / "g").exists()


def test_the_judge_asks_the_speed_of_the_whole_window_not_of_its_end(monkeypatch):
    """A ball still settling in the fingers, squeezed throughout, may slide at ~0.7 m/s over the window's last
    20 ms and be held for good (thesis toss 2272943424 of campaign seed 5): the ball moves with the hand on
    average over the window. A ball that slides at 0.4 m/s over the whole window does not."""
    import activecatch.experiments.catch as catch

    tw = _game().twin  # at rest: the grasp centre does not move
    n = round(catch.GraspJudge.window / tw.dt)
    n_end = round(catch.GraspJudge.end_window / tw.dt)
    for speeds, held in (([0.0] * (n - n_end) + [0.7] * n_end, True), ([0.4] * n, False)):
        judge = _judge(tw)
        fingers = judge.f1 | judge.f2
        monkeypatch.setattr(catch, "_ball_contacts", lambda twin, geoms, f=fingers: f if geoms == f else set())
        script = iter(speeds)
        monkeypatch.setattr(tw, "ball_velocity", lambda: np.array([next(script), 0.0, 0.0]))
        for k in range(1, n + 1):
            judge.sample(k * tw.dt)
        assert judge.held(n * tw.dt) is held
