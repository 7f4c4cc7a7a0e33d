"""The catching sequence end to end in the twin: outcomes decided by the physics."""

from dataclasses import replace

import numpy as np
import pytest

from activecatch.behaviours.catching import POLICIES, CatchPolicy, policy
from activecatch.experiments.catch import MISS_MODES, simulate_catch, summarise, toss_streams


def test_policies_exist_and_bad_names_are_refused():
    assert {"thesis", "improved", "snatch"} <= set(POLICIES)
    assert policy("thesis").path == "cubic" and policy("snatch").path == "filter"
    with pytest.raises(ValueError):
        policy("juggle")
    with pytest.raises(ValueError):
        CatchPolicy("x", fit="spline")
    with pytest.raises(ValueError):
        CatchPolicy("x", fit="drag", fit_weights="median")
    with pytest.raises(ValueError):
        CatchPolicy("x", fit="parabolic", fit_weights="stereo")  # the parabolic fit weighs points alike (B.1)
    with pytest.raises(ValueError):
        CatchPolicy("x", correction_stop=0.0)  # the end correction needs time before the catch
    with pytest.raises(ValueError, match="colour_training"):
        CatchPolicy("x", colour_training="sunlight")
    with pytest.raises(ValueError, match="calibration"):
        CatchPolicy("x", calibration="rigid_please")
    with pytest.raises(ValueError, match="fit_lift"):
        CatchPolicy("x", fit="parabolic", fit_lift=True)  # the parabola has no lift term
    with pytest.raises(ValueError, match="stop_clearance"):
        CatchPolicy("x", stop_clearance=-0.1)
    with pytest.raises(ValueError, match="path shapes"):
        CatchPolicy("x", fallback_shape="spline")
    with pytest.raises(ValueError, match="trigger"):
        CatchPolicy("x", trigger="clap")
    assert policy("thesis").trigger == "offsets"  # 4.2.1 as written
    # the thesis trains and calibrates as written; the improved stack does more of both
    assert (policy("thesis").colour_training, policy("thesis").calibration) == ("one_pose", "planar")
    assert (policy("improved").colour_training, policy("improved").calibration) == ("volume", "planar_joints")


def test_seeded_toss_runs_through_the_sequence_to_an_outcome():
    rec = simulate_catch(3, "thesis")
    s = summarise(rec)
    log = rec.log
    # the trigger fired at the release (within a few fields), from the eyes' own measurements
    assert log.t_trigger is not None and abs(log.t_trigger - rec.toss.t_release) < 0.05
    # the fit grew over 20-40 points (5.2) and its z acceleration is near gravity
    assert 15 <= log.fit_points <= 60
    a_z = log.constants[-1][2][2, 0]
    assert -11.5 < a_z < -8.0
    # the close command came about 0.33 s before the frozen catch time (4.6)
    assert log.t_catch - log.t_close == pytest.approx(0.33, abs=0.015)  # within a 200 Hz tick and a re-plan
    # the phases ran in the order of Fig. 4-1
    phases = [p for _, p in log.phase]
    assert phases[:4] == ["tracking", "catching", "closing", "matching"]
    # the outcome is the physics' verdict, and a miss always has a mode
    assert s["caught"] is rec.caught
    assert rec.caught or rec.mode in MISS_MODES
    # the arm went for the ball: its hand came within a few centimetres of it at the catch time
    i = np.argmin(np.abs(rec.truth["t"] - log.t_catch))
    assert np.linalg.norm(rec.truth["ball"][i] - rec.truth["hand"][i]) < 0.08



def test_after_the_catch_the_hand_follows_the_fit_as_it_stood_at_the_catch():
    """4.7's matching and braking run on the fit of the catch time. Samples taken before it still
    reach the fit for a latency after it; a path read from the live fit jumped with them (42 mm in one
    tick on this toss) and jumped back where braking began from the state it was built with."""
    rec = simulate_catch(4, "thesis", record=False)
    log = rec.log
    assert any(t > log.t_catch for t, _, _ in log.constants)  # the fit changed after the catch time
    t = np.array([a[0] for a in log.arm])
    p_d, v_d = np.array([a[1] for a in log.arm]), np.array([a[3] for a in log.arm])
    after = t[1:] > log.t_catch
    # each tick's step of the desired position is its mean desired velocity times the tick
    step_error = np.linalg.norm(np.diff(p_d, axis=0) - 0.5 * (v_d[1:] + v_d[:-1]) * np.diff(t)[:, None], axis=1)
    assert step_error[after].max() < 1e-3

def test_a_low_fast_catch_stops_clear_of_the_foam_and_holds_the_ball():
    """Toss seed 617 with the true flight: the hand meets the ball 0.62 m above the foam coming down at
    ~2.8 m/s. Matching its velocity, the braking hand ran its housing into the foam and lost the ball;
    with the stop test alpha is lowered until the hand stops 0.2 m up, and the ball is held. The stop
    test is measured alone, the path free to match all of the ball's velocity (alpha_max 1): here the
    improved policy's cap of 0.7 would keep the hand clear by itself."""
    import dataclasses

    from activecatch.config import DEFAULT

    floor = -DEFAULT.room.wam_base_height
    out = {}
    for clearance in (None, 0.2):
        pol = dataclasses.replace(policy("improved"), stop_clearance=clearance, alpha_max=1.0)
        rec = simulate_catch(617, "x", oracle=True, policy_obj=pol)
        z_hand = rec.truth["hand"][:, 2]
        after = rec.truth["t"] > rec.log.t_catch
        out[clearance] = (rec.caught, float(z_hand[after].min()) - floor)
    assert out[None][0] is False and out[None][1] < 0.12  # down at the foam, the ball lost
    assert out[0.2][0] is True and out[0.2][1] > 0.17


def test_the_grasp_judge_watches_every_step_of_the_whole_window_up_to_the_verdict(monkeypatch):
    """The verdict, 0.5 s after the close command, is judged on the 0.1 s before it: 200 physics steps, the
    last at the verdict itself (before session 35 the watch began where a 50 ms stretch of the run ended,
    50-95 ms before it)."""
    import activecatch.experiments.catch as catch

    stamps = []
    original = catch.GraspJudge.sample

    def sample(self, t):
        stamps.append(t)
        original(self, t)

    monkeypatch.setattr(catch.GraspJudge, "sample", sample)
    rec = simulate_catch(764, "improved", record=False, oracle=True)
    t_verdict = rec.log.t_close + catch.HELD_AFTER_CLOSE
    dt = 1.0 / 2000.0
    assert len(stamps) == round(catch.GraspJudge.window / dt)
    assert stamps[-1] == pytest.approx(t_verdict, abs=1e-9)
    assert np.allclose(np.diff(stamps), dt, atol=1e-9)
    assert rec.sim_seconds == pytest.approx(t_verdict, abs=1e-9)


def test_replans_toward_a_fixed_catch_point_keep_their_alpha():
    """Toss seed 764 with the true flight: the catch point never moves, so every 60 Hz re-plan should
    find the path it is already on. Planned from the last tick's state (5 ms old) each re-plan lost
    that time, and alpha fell from 0.66 to 0 in 0.12 s: the ball met a hand nearly at rest and went
    through the fingers. From the state at the re-plan's own time it keeps alpha, and the ball is held."""
    rec = simulate_catch(764, "improved", record=False, oracle=True)
    assert len({(round(t_c, 9), round(r, 9)) for _, t_c, r, _ in rec.log.plans}) == 1  # one catch point
    alphas = [a for _, _, a in rec.log.paths]
    assert len(alphas) >= 5 and alphas[0] > 0.5
    assert max(alphas) - min(alphas) < 1e-9
    assert rec.caught and summarise(rec)["catch_path"] == {"shape": "cubic", "alpha": alphas[-1]}


def test_a_first_plan_inside_the_hold_window_still_gets_its_catch_path():
    """Toss seed 2821730933 (of the campaign with seed 3) with the eyes: the fit is ready late and the first catch plan
    comes 0.25 s before its catch time, inside the improved policy's 0.3 s hold. Held there, the path was
    still 4.3's initial motion, so the catch time froze at that path's end, 80 ms later, where the ball
    is 0.30 m from the base axis: alpha 0 and the ball hit the hand. The first plan gets its path."""
    rec = simulate_catch(2821730933, "improved", record=False)
    first_t, first_t_catch = rec.log.plans[0][:2]
    assert first_t_catch - first_t < policy("improved").final_path_hold  # inside the hold window
    assert rec.log.paths and rec.log.paths[0][0] == first_t and rec.log.paths[0][2] > 0.0
    assert abs(rec.log.t_catch - first_t_catch) < 0.01 and rec.caught


def test_a_flat_toss_is_triggered_by_free_fall_and_fitted_from_the_window():
    """Released 12-18 deg past the low point of the swing, the ball never rises the 0.13 m of
    the offsets (4.2.1); the improved policy's trigger sees it fall, and the fit takes the
    samples that showed it."""
    from activecatch.experiments.campaign import toss_seed
    from activecatch.experiments.toss_speed import band_thrower

    seed, flat = toss_seed(11, 0), band_thrower("flat-12-18deg")
    rec = simulate_catch(seed, "improved", record=False, thrower=flat)
    t_release, log = rec.toss.t_release, rec.log
    assert rec.caught and log.trigger_by == "free fall"
    assert t_release < log.t_trigger < t_release + 0.15
    assert t_release - 0.02 < log.samples[0][0] < log.t_trigger  # the window went into the fit
    offsets = simulate_catch(seed, "improved", record=False, thrower=flat,
                             policy_obj=replace(policy("improved"), trigger="offsets"))
    assert offsets.log.t_trigger is None and offsets.mode == "lost by the eyes"


def test_the_improved_policy_plans_any_catch_its_close_command_can_still_meet():
    """A flat toss (12-18 deg, toss 55 of development campaign seed 11) whose fit is ready ~0.17 s
    before the ball arrives: the improved policy plans it, since the fingers close from half open
    in 0.165 s and the close goes out at the next arm tick, and catches it; with the 0.2 s minimum
    lead it had before, the same toss is judged uncatchable as too soon (4.4.2)."""
    from activecatch.behaviours.catching import IMPROVED_CLOSE_LEAD, IMPROVED_MIN_LEAD
    from activecatch.experiments.campaign import toss_seed
    from activecatch.experiments.toss_speed import band_thrower
    from activecatch.planning.catch_point import Reason

    improved = policy("improved")
    assert improved.close_lead == IMPROVED_CLOSE_LEAD and improved.planner.min_lead == IMPROVED_MIN_LEAD
    assert IMPROVED_MIN_LEAD == pytest.approx(IMPROVED_CLOSE_LEAD + 0.005)
    seed, flat = toss_seed(11, 55), band_thrower("flat-12-18deg")
    rec = simulate_catch(seed, "improved", record=False, thrower=flat)
    assert rec.caught
    # on time: never late, and at most a tick early, as the ball comes in fast (early_close_speed)
    assert IMPROVED_CLOSE_LEAD <= rec.log.t_catch - rec.log.t_close <= IMPROVED_CLOSE_LEAD + 0.005
    assert rec.log.t_close - rec.log.t_trigger < 0.1  # planned soon after the trigger, with little lead to spare
    slower = replace(improved, planner=replace(improved.planner, min_lead=0.2))
    before = simulate_catch(seed, "improved", record=False, thrower=flat, policy_obj=slower)
    assert before.mode == "judged uncatchable" and before.log.uncatchable_reason == Reason.SOON


def test_the_improved_policy_leaves_the_ball_some_speed_into_the_hand():
    """A flat toss (12-18 deg, toss 44 of development campaign seed 11) whose path could match the
    ball's whole velocity (alpha = 1, 4.5.2): the ball then drifts into the hand at the difference of
    the two accelerations, meets the tip of a closing finger ~60 ms before the catch time and is
    knocked away. With the improved policy's alpha of at most 0.7 it comes in at a third of its
    speed, between the fingers, and is caught."""
    from activecatch.experiments.campaign import toss_seed
    from activecatch.experiments.toss_speed import band_thrower

    improved = policy("improved")
    assert improved.alpha_max == 0.7 and policy("thesis").alpha_max == 1.0
    seed, flat = toss_seed(11, 44), band_thrower("flat-12-18deg")
    rec = simulate_catch(seed, "improved", record=False, thrower=flat)
    s = summarise(rec)
    assert rec.caught and s["catch_path"]["alpha"] <= 0.7
    assert s["first_hand_contact"]["between_fingers"]
    full = simulate_catch(seed, "improved", record=False, thrower=flat, policy_obj=replace(improved, alpha_max=1.0))
    f = summarise(full)
    assert f["failure_mode"] == "hit the hand" and f["catch_path"]["alpha"] == 1.0
    contact = f["first_hand_contact"]
    assert contact["part"].endswith("_tip") and not contact["between_fingers"] and contact["after_catch_time_s"] < -0.04
    with pytest.raises(ValueError):
        replace(improved, alpha_max=0.0)


def test_the_improved_policy_closes_a_tick_earlier_on_a_ball_that_meets_the_hand_fast():
    """A flat toss (12-18 deg, toss 29 of development campaign seed 11) whose path can match none of the
    ball's velocity within the arm's 15 m/s^2 (alpha = 0), so it meets the hand at ~4.5 m/s. Closed on the
    first arm tick past the lead, the fingers are still closing as it arrives and it passes through
    them; closed one tick earlier (early_close_speed), it is caught."""
    from activecatch.behaviours.catching import IMPROVED_CLOSE_LEAD
    from activecatch.experiments.campaign import toss_seed
    from activecatch.experiments.toss_speed import band_thrower

    improved = policy("improved")
    assert improved.early_close_speed == 3.5 and policy("thesis").early_close_speed is None
    seed, flat = toss_seed(11, 29), band_thrower("flat-12-18deg")
    rec = simulate_catch(seed, "improved", record=False, thrower=flat)
    s = summarise(rec)
    assert rec.caught and s["catch_path"]["alpha"] < 0.1
    lead = rec.log.t_catch - rec.log.t_close
    assert IMPROVED_CLOSE_LEAD < lead <= IMPROVED_CLOSE_LEAD + 0.005 + 1e-9  # never late, at most a tick early
    late = simulate_catch(seed, "improved", record=False, thrower=flat,
                          policy_obj=replace(improved, early_close_speed=None))
    f = summarise(late)
    assert f["failure_mode"] == "passed through the fingers" and f["first_hand_contact"]["between_fingers"]
    assert f["first_hand_contact"]["relative_speed_m_s"] > 3.5
    assert IMPROVED_CLOSE_LEAD - 0.005 <= late.log.t_catch - late.log.t_close <= IMPROVED_CLOSE_LEAD
    with pytest.raises(ValueError):
        replace(improved, early_close_speed=-1.0)


def test_the_improved_policy_closes_later_on_a_ball_that_comes_down_the_fingers():
    """A toss from 3.0-3.5 m (toss 6 of development campaign seed 11) caught at the far edge of the
    workspace, 0.95 m out, where the stretched arm's forearm points toward the ball: the ball comes in
    within 50 deg of the forearm axis, from the finger tips toward the palm. Closed on time (here a tick
    early, as it also comes in fast), the tips close before it is past them: it strikes one ~15 ms before
    the catch time and passes through the fingers. Closed 20 ms later (steep_close_angle, steep_close_delay),
    it is caught."""
    import math

    from activecatch.behaviours.catching import IMPROVED_CLOSE_LEAD, STEEP_CLOSE_DELAY
    from activecatch.experiments.campaign import toss_seed
    from activecatch.experiments.toss_speed import band_thrower

    improved = policy("improved")
    assert improved.steep_close_angle == pytest.approx(math.radians(50.0)) and improved.steep_close_delay == 0.02
    assert policy("thesis").steep_close_angle is None
    seed, far = toss_seed(11, 6), band_thrower("3.0-3.5m")
    rec = simulate_catch(seed, "improved", record=False, thrower=far)
    s = summarise(rec)
    assert rec.caught and math.hypot(*s["catch_point_wam"][:2]) > 0.9
    # the delay, never early (the catch time moves a little with the plan of the tick that closes)
    lead = rec.log.t_catch - rec.log.t_close
    assert IMPROVED_CLOSE_LEAD - STEEP_CLOSE_DELAY - 0.01 < lead < IMPROVED_CLOSE_LEAD - STEEP_CLOSE_DELAY + 1e-9
    on_time = simulate_catch(seed, "improved", record=False, thrower=far,
                             policy_obj=replace(improved, steep_close_angle=None))
    f = summarise(on_time)
    assert f["failure_mode"] == "passed through the fingers"
    contact = f["first_hand_contact"]
    assert contact["part"].endswith("_tip") and contact["between_fingers"]
    assert -0.02 < contact["after_catch_time_s"] < -0.01
    assert on_time.log.t_catch - on_time.log.t_close >= IMPROVED_CLOSE_LEAD
    for bad in ({"steep_close_angle": 0.0}, {"steep_close_angle": 4.0}, {"steep_close_delay": -0.01},
                {"steep_close_delay": improved.close_lead}):
        with pytest.raises(ValueError):
            replace(improved, **bad)


@pytest.mark.parametrize("name", ["improved", "thesis"])
def test_a_toss_beyond_reach_is_judged_uncatchable_and_the_arm_turns_home(name):
    """Aimed 1.35-1.45 m from the base, beyond the ~1 m outer sphere (4.4.1): stepping back
    from the ball's closest approach to the base, past the points under the floor margin (or
    where the hand could not stop above the foam), every plan is uncatchable (4.4.2). With the
    thesis's 0.3 s least lead the search runs out of time first ("too soon"); the improved
    policy's 0.17 s lets it step back until the ball is outside the outer sphere. Either way the
    arm, which had set off toward the toss (4.3), turns back home and the hand never closes."""
    from activecatch.planning.catch_point import Reason
    from activecatch.sim.thrower import ThrowerParams

    far = replace(ThrowerParams(), target_radius_range=(1.35, 1.45))
    rec = simulate_catch(1, name, record=True, thrower=far)
    log, s = rec.log, summarise(rec)
    assert not rec.caught and s["failure_mode"] == "judged uncatchable"
    assert s["uncatchable_reason"] == {"thesis": Reason.SOON, "improved": Reason.OUTER}[name]
    assert log.plans and not any(catchable for *_, catchable in log.plans)
    assert [p for _, p in log.phase] == ["tracking", "home"] and log.t_close is None
    t, hand, ball = (np.asarray(rec.truth[k]) for k in ("t", "hand", "ball"))
    from_home = np.linalg.norm(hand - hand[0], axis=1)
    assert from_home.max() > 0.2  # the initial motion went out toward the toss
    velocity = (hand[-1] - hand[-3]) / (t[-1] - t[-3])
    assert from_home[-1] < from_home.max() - 0.02 and velocity @ (hand[0] - hand[-1]) > 0.0  # on its way back
    assert np.linalg.norm(hand - ball, axis=1).min() > 0.5


def test_a_thrower_the_eyes_cannot_aim_at_is_refused_with_the_reason():
    """The eyes start on the ball in the thrower's hand; a thrower standing 80 deg round from the
    eyes' axis needs a pan beyond the FEG's +/-45 deg (2.1.2)."""
    from activecatch.sim.thrower import ThrowerParams

    aside = replace(ThrowerParams(), azimuth_range_deg=(80.0, 80.0))
    with pytest.raises(ValueError, match=r"cannot aim at the ball in the thrower's hand \(theta2 \(pan\)"):
        simulate_catch(1, "improved", record=False, thrower=aside)


def test_snatching_waits_at_the_catch_point_where_catching_moves_with_the_ball():
    """Snatching (4.5.1): the second-order filter takes the hand to the catch point, where it waits;
    catching (4.5.2): the cubic path arrives moving along with the ball. Same toss, same catch time."""

    def hand_at_catch(name):
        rec = simulate_catch(4, name, record=True)
        t, hand, ball = (np.asarray(rec.truth[k]) for k in ("t", "hand", "ball"))
        i = int(np.argmin(np.abs(t - rec.log.t_catch)))
        speed = np.linalg.norm(hand[i + 1] - hand[i - 1]) / (t[i + 1] - t[i - 1])
        return rec, float(np.linalg.norm(hand[i] - ball[i])), float(speed)

    snatch, snatch_gap, snatch_speed = hand_at_catch("snatch")
    catch, _, catch_speed = hand_at_catch("thesis")
    assert [p for _, p in snatch.log.phase][:3] == ["tracking", "catching", "closing"]
    assert snatch.log.paths == []  # no cubic to the catch point: the filter drives the hand there
    # before the filter, with too few fit points for a catch point, 4.3's initial motion has moved the hand
    t_arm, p_desired = np.array([a[0] for a in snatch.log.arm]), np.array([a[1] for a in snatch.log.arm])
    (t_tracking, _), (t_catching, _) = snatch.log.phase[:2]
    moving = p_desired[(t_arm >= t_tracking) & (t_arm < t_catching)]
    assert np.linalg.norm(moving[-1] - moving[0]) > 0.005
    assert snatch.log.t_catch == pytest.approx(catch.log.t_catch, abs=0.01)
    assert snatch_gap < 0.1  # the hand went to the ball's catch point
    assert snatch_speed < 1.0 and catch_speed > 2.0  # m/s; this ball arrives at ~4.6 m/s
    # where the filter has not brought the hand to the point by the catch time, the miss says so
    late = simulate_catch(1, "snatch", record=False)
    t_arm = np.array([a[0] for a in late.log.arm])
    p_actual = late.log.arm[int(np.argmin(np.abs(t_arm - late.log.t_catch)))][2]
    assert late.mode == "out of reach" and np.linalg.norm(p_actual - late.log.p_catch) > 0.05


def test_the_aims_offset_moves_the_snatching_hand_as_it_moves_the_catching_hand():
    """``catch_offset_wam`` (the hand-tolerance experiment's aim offset, 5.3.1) shifts the target of
    snatching's second-order filter (4.5.1) as it shifts the cubic's end."""

    def desired_at_catch(off):
        pol = replace(policy("snatch"), catch_offset_wam=off)
        rec = simulate_catch(4, "snatch", record=False, policy_obj=pol)
        t = np.array([a[0] for a in rec.log.arm])
        return rec.log.arm[int(np.argmin(np.abs(t - rec.log.t_catch)))][1]

    moved = desired_at_catch((0.0, 0.04, 0.0)) - desired_at_catch((0.0, 0.0, 0.0))
    assert 0.02 < moved[1] <= 0.04 and abs(moved[0]) < 5e-3 and abs(moved[2]) < 5e-3  # the filter lags a little


def test_the_improved_eyes_look_again_where_both_cameras_lost_the_ball():
    """Toss 2 of a thrower aiming 1.35-1.45 m out, sideways: both cameras lose the ball behind the
    thrower in the back-swing, one sees it briefly and both then held where that sighting left them,
    so the trigger never fired ("lost by the eyes"). Aimed at the last triangulated point instead,
    they find it again: the trigger fires, and the toss, out of reach, is judged uncatchable."""
    from activecatch.sim.thrower import ThrowerParams

    wide = replace(ThrowerParams(), target_radius_range=(1.35, 1.45))
    rec = simulate_catch(2, "improved", record=False, thrower=wide)
    assert rec.log.t_trigger is not None and rec.mode == "judged uncatchable"


def test_same_seed_same_catch():
    a, b = summarise(simulate_catch(4, "thesis", record=False)), summarise(simulate_catch(4, "thesis", record=False))
    assert a == b


def test_streams_are_independent_and_seeded():
    a, b = toss_streams(5), toss_streams(5)
    assert a["vision"].integers(1 << 30) == b["vision"].integers(1 << 30)
    assert toss_streams(6)["errors"].normal() != toss_streams(5)["errors"].normal()


def test_eyes_fall_back_to_their_own_track_where_the_fitted_path_cannot_be_aimed_at():
    from activecatch.behaviours.eyes import EyeSystem, THESIS_EYES
    from activecatch.sim.twin import Twin
    from activecatch.sim.vision_link import TwinVisionLink

    twin = Twin()
    eyes = EyeSystem(twin.gimbals, TwinVisionLink(twin, "fast"), THESIS_EYES)
    for cam in eyes.cameras:
        cam.tracker.record_eye(0.0, np.zeros(2))

    def behind_the_eyes(t):
        raise ValueError("point behind the eyes (y < 0)")

    eyes.set_path_prediction(behind_the_eyes, 0.5)
    for cam in eyes.cameras:
        q, qd, _ = cam.tracker.reference(0.01)  # no exception: the tracker's own reference
        assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd))


def test_forearm_posture_at_the_catch_follows_the_path_to_its_end():
    """forearm_posture="catch": the posture the inverse kinematics reaches at the catch point."""
    from activecatch.behaviours.catching import Calibration, Catcher
    from activecatch.behaviours.eyes import EyeSystem
    from activecatch.control.talon_servo import TalonServo
    from activecatch.experiments.catch import make_arm_controller
    from activecatch.kinematics import wam as wam_kin
    from activecatch.planning.paths import CubicPath
    from activecatch.planning.talon import closing_direction_wam, forearm_angle
    from activecatch.sim.twin import WAM_HOME, Twin
    from activecatch.sim.vision_link import TwinVisionLink

    twin = Twin()
    pol = policy("improved")
    eyes = EyeSystem(twin.gimbals, TwinVisionLink(twin, "fast"), pol.eyes)
    catcher = Catcher(twin.arm, twin.hand, eyes, Calibration(np.eye(3), np.zeros(3)), make_arm_controller(),
                      TalonServo(twin.hand, device_servo=True), pol, WAM_HOME)
    p_home = wam_kin.endpoint(WAM_HOME)
    p_catch, v_catch = p_home + np.array([0.15, -0.2, 0.1]), np.array([1.5, -3.0, -2.0])
    catcher._set_path(CubicPath.build(0.0, p_home, np.zeros(3), 0.4, p_catch, v_catch, alpha=0.5))
    q_catch = catcher._posture_at(0.0, 0.4)
    np.testing.assert_allclose(wam_kin.endpoint(q_catch), p_catch, atol=1e-6)
    # the fingers close across the ball's path at that posture, not at the present one
    c = closing_direction_wam(q_catch, forearm_angle(q_catch, v_catch))
    assert abs(float(c @ v_catch)) < 1e-9
    c_now = closing_direction_wam(q_catch, forearm_angle(WAM_HOME, v_catch))
    assert abs(float(c_now @ v_catch)) > 0.1


def test_replans_from_a_bang_bang_path_keep_its_shape():
    """Toss seed 3245549629 (of the campaign with seed 7) with the eyes: the first catch plan, 0.35 s ahead, can
    match no velocity with the cubic and takes the bang-bang path at alpha 0.66. The re-plans 15 ms later had
    switched back to a cubic, which from the state the bang-bang path had reached matched only alpha 0.11-0.12,
    and the ball went through the fingers. With ``keep_path_shape`` they keep the bang-bang path and the ball is
    held."""
    improved = policy("improved")
    assert improved.keep_path_shape
    switching = simulate_catch(3245549629, "improved", record=False,
                               policy_obj=replace(improved, keep_path_shape=False))
    shapes = [shape for _, shape, _ in switching.log.paths]
    assert shapes[0] == "bang_bang" and "cubic" in shapes[1:]
    assert min(alpha for _, shape, alpha in switching.log.paths[1:] if shape == "cubic") < 0.2
    kept = simulate_catch(3245549629, "improved", record=False)
    assert [shape for _, shape, _ in kept.log.paths] == ["bang_bang"] * len(kept.log.paths)
    assert min(alpha for _, _, alpha in kept.log.paths) > 0.5 and kept.caught


def test_first_hand_contact_names_the_part_the_side_and_the_speed_relative_to_it():
    """The contact kept with every toss (5.2: "impacted the end effector or ... passed through the closing
    fingers"): the ball put against a finger, moving at 1.5 m/s with the hand at rest, is reported on that
    finger at that relative speed, between the fingers from the inner side and outside from the back;
    away from the hand it touches nothing."""
    import mujoco

    from activecatch.experiments.catch import _first_contact, _geom_ids
    from activecatch.sim.twin import TALON_OPEN, WAM_HOME, Twin

    twin = Twin()
    m, d, ix = twin.model, twin.data, twin.ix
    hand = _geom_ids(m, "talon_") | _geom_ids(m, "wam_link")
    radius = m.geom_size[ix.ball_geom][0]

    def touch(geom: str, along_local: tuple[float, float, float]):
        twin.reset(WAM_HOME, TALON_OPEN)
        mujoco.mj_forward(m, d)
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, geom)
        R, half = d.geom_xmat[g].reshape(3, 3), m.geom_size[g]
        # the ball's centre 1 mm inside its radius from the face the direction points out of
        offset = np.asarray(along_local) * (np.abs(along_local) @ half + radius - 0.001)
        d.qpos[ix.ball_qpos : ix.ball_qpos + 3] = d.geom_xpos[g] + R @ offset
        d.qvel[:] = 0.0
        d.qvel[ix.ball_qvel : ix.ball_qvel + 3] = (0.0, 1.5, 0.0)
        mujoco.mj_forward(m, d)
        return _first_contact(twin, hand, 1.25)

    twin.reset(WAM_HOME, TALON_OPEN)
    mujoco.mj_forward(m, d)
    assert _first_contact(twin, hand, 0.0) is None  # the ball starts in the thrower's hand
    inner = touch("talon_finger1_proximal", (-1.0, 0.0, 0.0))  # finger1 sits on the palm's +x: in is -x
    assert inner is not None and inner.t == 1.25 and inner.part == "talon_finger1_proximal"
    assert inner.relative_speed == pytest.approx(1.5, abs=1e-9) and inner.between_fingers
    back = touch("talon_finger2_tip", (-1.0, 0.0, 0.0))  # finger2 mirrors it: its back is -x
    assert back is not None and back.part == "talon_finger2_tip" and not back.between_fingers
    assert touch("talon_finger2_proximal", (1.0, 0.0, 0.0)).between_fingers
    below = touch("talon_housing", (1.0, 0.0, 0.0))
    assert below is not None and below.part == "talon_housing" and not below.between_fingers


def test_a_toss_summary_keeps_its_first_hand_contact_consistent_with_its_mode():
    rec = simulate_catch(3, "thesis", record=False)
    s, c = summarise(rec), summarise(rec)["first_hand_contact"]
    if rec.caught:  # a held ball is between the fingers: it touched them from inside
        assert c is not None and c["part"].startswith("talon_finger") and c["between_fingers"]
    if c is not None:
        assert c["after_release_s"] > 0.0 and c["relative_speed_m_s"] >= 0.0
        assert c["after_catch_time_s"] == pytest.approx(rec.first_hand_contact.t - rec.log.t_catch)
    if s["failure_mode"] == "hit the hand":
        assert c["after_catch_time_s"] < -0.02
    if s["failure_mode"] == "passed through the fingers":
        assert c is None or c["after_catch_time_s"] >= -0.02


def test_the_true_flight_raises_the_adaptation_gains_as_the_trigger_does(monkeypatch):
    """4.1.2: the arm adapts with large gains for the catch. Handed the true flight (``oracle``), the
    catcher starts tracking without the eyes' trigger, and raises them all the same."""
    import activecatch.experiments.catch as catch_module

    made = []
    make = catch_module.make_arm_controller
    monkeypatch.setattr(catch_module, "make_arm_controller", lambda *a, **k: made.append(make(*a, **k)) or made[-1])
    scales = []
    for oracle in (False, True):
        rec = simulate_catch(5, "thesis", record=False, oracle=oracle)
        assert rec.log.trigger_by == ("oracle" if oracle else "offsets")
        scales.append(made[-1].adaptation_gain)
    assert scales == [POLICIES["thesis"].catch_adaptation_gain] * 2 == [5.0, 5.0]

