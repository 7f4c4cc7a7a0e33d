"""The game of catch (4.8, Fig. 4-7): the robot catches, checks, and tosses the ball back.

Fig. 4-7's infinite loop, one round at a time, as a state machine whose every
state has a time-out and a way home:

``ready``
    the arm goes to the catching home pose, the hand opens, and the eyes search
    the throwers' region for the ball in the thrower's hand (``EyeSearch``,
    general mode, 3.4.1). The thrower holds the ball until the eyes have found
    it (the person waits for the robot to look; the "found" cue of 4.8).
``wait_toss``
    the eyes track the ball (``EyeSystem``) and the catcher of Fig. 4-1
    (``behaviours.catching.Catcher``) waits for the toss trigger (4.2.1).
``catching``
    the catching sequence runs until its outcome is known. The robot decides
    from its own sensors: a ball between the fingers stops them short of
    closing (the Talon's finger encoders); the twin's contact physics
    (``GraspJudge``) gives the game's count of real catches.
``bring_in`` (not in the thesis)
    a hand that ends the attempt more than ``bring_in_beyond`` from the base
    first comes in, still closed and at its height, so that a ball left lying
    on it (beside a finger, or pinched at the fingers' edges) falls, if it
    falls, inside the floor reach (:meth:`CatchGame.bring_in_poses`).
``to_zero``, ``verify``
    caught: the arm goes to its vertical zero position (WAM joints all zero)
    and the eyes look at the hand's end point (forward kinematics of the
    encoders through the inverse of the calibration, 3.3) and triangulate the
    ball there (eqs. 3.20-3.22); within ``verify_radius`` of the end point it
    is in the hand.
``set_down`` (not in the thesis)
    a ball caught or picked up off-centre across the fingers' width is pinched
    at their edges (the finger encoders: the fingers close past
    ``edge_grip_q``, read once the catch is decided or the pick-up has lifted
    the ball, and again at the eyes' check) and the move to the zero pose or
    the throw's swing would pull it out: the arm sets it down on the foam and
    the floor states below pick it up again, centred by the grasp. So is a ball
    the eyes' check finds held toward one finger (``across_grip_q``).
``throw``, ``flight``
    the arm turns to face the thrower, leans back and swings forward in joint
    space, and the Talon opens so the ball leaves on a path to the thrower's
    hand (:func:`plan_throw`); the thrower catches what passes within
    ``reach_radius`` of its hand. A ball that slips out in the swing (both
    fingers close past it before the release, their encoders) is on the floor:
    the round goes on from ``settle``, as after a miss.
``settle``, ``floor_search``, ``arm_away``, ``outer_search``, ``rake``, ``to_pick``, ``pick``
    missed (or the ball was not in the hand): the ball comes to rest (on the
    foam it stops near where it lands, ``models/README.md``), the eyes search
    the floor over the arm's reach with the consistency checks of Fig. 3-10
    (``EyeSearch``, floor mode); if the view is obstructed or nothing is found
    the arm moves out of the eyes' way (4.8: "the WAM moves away and the Eyes
    reexecute the search"; :func:`away_pose`: the pose that keeps the arm
    farthest from both eyes' sight lines to where camera A saw the ball, or to
    the floor over the reach) and the search is run again. "Obstructed" a second
    time: the search's own answer, camera A's line of sight met with the floor
    (3.4.1), is taken as the ball's place. Nothing in the reach region after
    moving away: the floor beyond the reach is searched (``outer_search``) only
    to tell a ball out of reach from one not found. A ball found outside the
    arm's floor reach (:meth:`CatchGame.floor_reach`: beyond ~0.83 m, or at the
    pedestal's foot) whose top the closed fingertips can still reach is raked:
    ``rake`` puts them on the ball's top and drags them toward the middle of the
    reach, so the ball rolls a few centimetres that way (not in the thesis; up to
    ``max_rakes`` strokes, each followed by ``settle`` and a new search,
    :meth:`CatchGame.rake_poses`); so is a ball inside the reach whose grasp
    descent stopped short (the lower finger on the foam at the reach's edge).
    One the fingertips cannot reach, or one in a sorting
    bin (the lab's layout, 3.5), ends the round stuck with that cause, said so
    (:data:`CAUSE_KINDS`). Else the arm goes to a pose above the ball on the
    branch with room to its joint limits (``to_pick``), the grasp sequence of
    Fig. 3-12 picks it up (``GraspController.grasp``) and the round goes on at
    ``to_zero`` (check with the eyes, toss back); a failed pick-up searches
    again, ``max_floor_attempts`` in all (the pick-up after a set-down, or after
    a rake, is not counted: the ball was moved there on purpose). After fingers that closed on
    nothing (the ball lay beside them), the next grasp goes across them the
    way the eyes saw the ball pushed (:func:`retry_shift`). Beside a sorting
    bin the fingers close along its wall, not into it
    (:meth:`CatchGame.ball_grasp_axes`); where they would meet a wall
    whichever way they closed, the round ends stuck, said so. A pick-up that
    lifts the ball pinched at the fingers' edges sets it down (``set_down``).
``recover``
    the way home: the hand opens, the arm goes home, and the round ends
    ``stuck`` with its cause. The game goes on with the next round (the human
    picks the ball up and starts again).

The engine is ``behaviours.state_machine.run_states``: it enters the states, polls
them between short advances of simulated time, applies each state's time-out and
the round's overall limit, and never loops without time moving on.

Time is the loop's simulated time throughout; nothing reads the wall clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from activecatch.behaviours.catching import Calibration, Catcher, CatchPolicy
from activecatch.behaviours.eyes import EyeSystem
from activecatch.behaviours.grasp import GRASP_DEPTH, GraspController, JointPath, tool_down_ik
from activecatch.behaviours.search import FLOOR, FOUND, GENERAL, OBSTRUCTED, EyeSearch, SearchParams, SearchRegion
from activecatch.behaviours.state_machine import DONE, STUCK, Machine, State, run_states
from activecatch.config import DEFAULT
from activecatch.geometry import gimbal as gg
from activecatch.kinematics import wam as wam_kin
from activecatch.kinematics.wam_ik import position_ik
from activecatch.sim.thrower import ShiftedThrowerActor, Toss, drag_constant, fly_with_drag

#: When a catch is judged, after the close command (s): the issue's "held 0.5 s after closing", as
#: ``experiments.catch.HELD_AFTER_CLOSE`` judges a campaign's tosses.
VERDICT_AFTER_CLOSE_S = 0.5

#: The kinds of a stuck round's cause (summary.json's ``stuck_by_kind``).
CAUSE_KINDS = ("out of reach", "in a bin", "not found", "pick-up failed", "time-out", "other")


def lean_axes(p_world) -> tuple[np.ndarray, np.ndarray]:
    """The forearm's lean over a floor point, the horizontal unit vector from the base (at world
    x = y = 0) to it, and the horizontal unit vector across it (the lean turned +90 deg about z):
    the two axes the fingers close on (``GameParams.ball_across_lean_within``)."""
    r = math.hypot(p_world[0], p_world[1])
    lean = np.array([p_world[0] / r, p_world[1] / r, 0.0]) if r > 1e-6 else np.array([1.0, 0.0, 0.0])
    return lean, np.array([-lean[1], lean[0], 0.0])


def floor_error_text(p_found_world, p_ball_world) -> str:
    """The floor search's error against the truth, in all and split along and across the lean
    over the point found (``lean_axes``)."""
    e = np.asarray(p_found_world, float) - np.asarray(p_ball_world, float)
    e[2] = 0.0
    lean, across = lean_axes(p_found_world)
    return (f"error (truth) {np.linalg.norm(e):.3f} m: {e @ lean:+.3f} along the lean, "
            f"{e @ across:+.3f} across it")


def retry_shift(p_missed_world, p_found_world, side, params: "GameParams",
                rec: "RoundRecord | None" = None, t: float = 0.0) -> float:
    """How far (m, along the unit vector ``side``, across the closing fingers) to move the next
    grasp of a ball the last grasp missed: fingers that closed on nothing had the ball beside
    them and pushed it out sideways. The eyes' two points, where the missed grasp went
    (``p_missed_world``) and where they see the ball now, share the eyes' error at that spot, so
    their difference shows which side the ball lies on, though not how far it is
    (``GameParams.retry_shift``). Said in ``rec``'s events."""
    pushed = float((np.asarray(p_found_world, float) - np.asarray(p_missed_world, float)) @ np.asarray(side, float))
    if abs(pushed) < params.retry_push_seen:
        shift = 0.0
        why = "; the eyes saw it pushed no way across the fingers, so no shift"
    else:
        shift = math.copysign(params.retry_shift, pushed)
        why = f", the way the eyes saw it pushed by that grasp ({1000 * pushed:+.0f} mm)"
    if rec is not None:
        rec.events.append((t, f"grasp: the last grasp closed on nothing; grasping {1000 * shift:+.0f} mm across "
                              f"the fingers{why}"))
    return shift


def holds_something(q_fingers, params: "GameParams") -> bool:
    """The finger encoders' verdict on a closed hand: something is between the fingers unless
    both closed past ``finger_held_q``. A ball held off-centre stops one finger and lets the other
    close past it (e.g. [-0.19, 0.62] rad for a ball lifted 0.77 m out, and a caught ball the game
    once dropped as a miss, measured in the twin); the eyes' check at the zero pose then decides."""
    return float(np.max(np.asarray(q_fingers, float))) > params.finger_held_q


def held_at_edges(t: float, q_fingers, params: "GameParams", rec: "RoundRecord | None" = None) -> bool:
    """Whether the finger encoders' angles (rad) say a held ball is pinched at the fingers' edges,
    off-centre across their width (``GameParams.edge_grip_q``); said in ``rec``'s events if so."""
    q_mean = float(np.mean(q_fingers))
    if q_mean >= params.edge_grip_q:
        return False
    if rec is not None:
        rec.events.append((t, f"grip: the fingers at {math.degrees(q_mean):.2f} deg hold the ball at their edges; "
                              f"setting it down to pick it up again"))
    return True


def held_across(t: float, q_fingers, params: "GameParams", rec: "RoundRecord | None" = None) -> bool:
    """Whether the finger encoders' angles (rad) say a held ball sits off-centre along the fingers'
    closing direction: one finger stopped by it early, the other closed past the middle (their
    difference above ``GameParams.across_grip_q``); said in ``rec``'s events if so."""
    q = np.asarray(q_fingers, float)
    spread = float(np.max(q) - np.min(q))
    if spread <= params.across_grip_q:
        return False
    if rec is not None:
        rec.events.append((t, f"grip: the fingers at {math.degrees(q[0]):.0f} and {math.degrees(q[1]):.0f} deg hold "
                              f"the ball off-centre toward one of them; setting it down to pick it up again"))
    return True


def cause_kind(cause: str | None) -> str | None:
    """The kind (``CAUSE_KINDS``) of a stuck round's cause string; None for no cause."""
    if cause is None:
        return None
    c = cause.lower()
    if "out of the arm's" in c:
        return "out of reach"
    if "sorting bin" in c:
        return "in a bin"
    if "not found" in c:
        return "not found"
    if "not picked up" in c:
        return "pick-up failed"
    if "time-out" in c or "round limit" in c:
        return "time-out"
    return "other"


# ---------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class GameParams:
    """Choices of the game (the thesis gives the flow chart of Fig. 4-7, no numbers)."""

    #: the thrower catches a ball whose centre passes within this of its hand (choose:
    #: a person reaches ~0.35 m around the hand without stepping)
    reach_radius: float = 0.35
    #: the thrower's hand, waiting for the ball back: where it let go of its toss
    #: (waist height in front of the person, choose)
    #: eyes' check of the ball in the hand: triangulated within this of the end point
    #: (choose: ball radius + finger span + calibration error, ~3.3 residuals)
    verify_radius: float = 0.10
    #: a finger stopped above this angle holds something (rad, choose: empty they close to
    #: the squeeze target, -0.3 rad, control.talon_servo; round the 6.5 cm ball they
    #: stop near 0, measured in the twin; see :func:`holds_something`)
    finger_held_q: float = -0.15
    #: a caught ball held with the fingers' mean angle below this (rad) is pinched at their edges,
    #: off-centre across their 3 cm width, and the move to the zero pose or a throw's swing pulls it
    #: out: it is set down on the foam and picked up again, centred (choose, measured in the twin over
    #: 50 rounds: at the eyes' check balls within 19 mm of the centre hold the fingers at 1.0-1.35 deg,
    #: balls 21-27 mm off at -0.9 to 0.8 deg, and all four below 0.6 deg slipped out in the swing and
    #: fell short; just after the catch, 0.5-1.6 deg within 19 mm, -3.3 to 0.5 deg at 22-33 mm; just after a
    #: floor pick-up's lift, over 37 pick-ups in 40 forced-miss rounds (game seeds 1-4): 1.1-1.2 deg for 25
    #: balls held centred and 5.7-10.8 deg for 12 held off-centre along the closing, and -4.6 deg for one
    #: pinched at the edges, which the swing to the zero pose threw 0.74 m out, beyond the floor reach
    #: (game seed 21, round 20))
    edge_grip_q: float = math.radians(0.6)
    #: a held ball with the fingers' angles this far apart (rad) sits off-centre toward one finger and
    #: is set down and picked up again too (choose, measured in the twin: a ball picked from the floor
    #: 0.73-0.75 m out is held 40 mm toward one finger with the fingers at -0.18 and 0.59 rad, the eyes
    #: seeing it 57 mm from the hand, and slipped out in a throw's swing (game seed 6, round 23); centred,
    #: after a catch or a pick-up nearer in, the fingers stop within a few degrees of each other)
    across_grip_q: float = 0.4
    #: where such a ball is set down (world x, y, m; choose: open foam in front of the base, toward
    #: the thrower, well inside the floor reach and clear of the bins)
    set_down_world: tuple[float, float] = (0.5, 0.0)
    #: the held ball's lowest point above the foam when the fingers let it go (m, choose)
    set_down_height: float = 0.04
    #: the move from where the ball was found off-centre to above ``set_down_world`` (s, choose: from the
    #: zero pose the joint move swings the hand out to 0.83 m from the base; a ball pinched at the fingers'
    #: edges (-2.9 deg) slipped out and came to rest 0.43 m past the spot, beyond the floor reach, in 2 s,
    #: and 0.34 m past it in 3 s, and was held in 4 s: game seed 21, round 45)
    set_down_time: float = 4.0
    toss_delay: float = 0.3  # s from "found" to the thrower starting the swing (choose)
    settle_time: float = 1.2  # s for a missed ball to come to rest before the floor search (choose)
    # state time-outs, s (choose: each a few times what the state needs in the twin)
    ready_timeout: float = 40.0
    wait_toss_margin: float = 1.0  # after the expected release
    catch_timeout: float = 4.0
    to_zero_timeout: float = 4.0
    verify_timeout: float = 2.0
    throw_timeout: float = 5.0
    set_down_timeout: float = 10.0
    flight_timeout: float = 3.0
    floor_search_timeout: float = 70.0
    arm_away_timeout: float = 4.0
    pick_timeout: float = 30.0
    rake_timeout: float = 12.0
    recover_timeout: float = 5.0
    round_limit: float = 200.0
    #: the arm's controller between catches (choose: PD with the model's gravity; a fresh
    #: adaptive controller taking over a moving arm after a catch adapted itself into
    #: oscillations of the elbow swivel at the straight-up pose)
    mover_controller: str = "pd"
    throw_controller: str = "pd"
    #: pick-ups from the floor a round may try (choose); one after the round's own set-down or a rake
    #: is not counted (game seed 10, round 36: two lifts of three, then a set-down, ended the round stuck)
    max_floor_attempts: int = 3
    #: the grasp's descent onto a ball has arrived this near the grasp point (m, choose: far out the
    #: tilted forearm's lower finger meets the foam and stops the hand up to ~4 cm short at 0.8 m;
    #: the fingers still close round the ball from there, measured in the twin at 0.74-0.82 m)
    ball_descend_tol: float = 0.05
    #: a ball has no major axis (3.5). Within this distance of the base (m) the fingers close across
    #: the forearm's lean (the axis given to the grasp: the horizontal direction from the base to the
    #: ball), so that neither finger tip hangs lower than the other; farther out they close along it
    #: (the grasp's default), which takes up the eyes' error along the lean, the larger there
    #: (choose, measured in the twin with the eyes' errors: along the lean a finger tip pushes a
    #: ball 0.29 m from the base away on the descent; across it, balls 0.55-0.8 m out are pushed
    #: inward on the first tries)
    ball_across_lean_within: float = 0.4
    #: the open hand's footprint on the floor round a ball, which must be clear of the sorting bins'
    #: walls (0.14 m high, above the open fingers' tips) for the grasp's descent: half its length
    #: along the closing fingers and half its width across them (m; talon.xml: the fingers pivot
    #: 0.035 m off the palm's axis and, open at 70 deg, reach 0.135 m out; the housing's radius is
    #: 0.034 m; each with ~6 mm for the eyes' error). Where the fingers would close into a wall the
    #: grasp turns them to close along it (:meth:`CatchGame.clear_width_axis`): in forced-miss games
    #: the open fingers met bin walls 4.5-8 cm from balls 0.42-0.69 m out, three descents in a row
    open_hand_half_length: float = 0.14
    open_hand_half_width: float = 0.04
    #: after a grasp whose fingers closed on nothing, the next grasp of the ball goes
    #: ``retry_shift`` (m) farther across the fingers, the way the eyes saw the ball pushed by
    #: that grasp, when they saw it pushed at least ``retry_push_seen`` (m) that way (``retry_shift``;
    #: choose: a ball beside the plates' edge, 15 mm off the fingers' centre line, is pushed out
    #: sideways, away from it; on seed 10 of a 50-round game the eyes put a ball 0.69 m out 21-26 mm
    #: across the fingers from the truth three times, and saw it pushed 8 mm on by the first grasp)
    retry_shift: float = 0.02
    retry_push_seen: float = 0.004
    #: a floor point is within the arm's floor reach when ``tool_down_ik`` puts the end point within
    #: this of the grasp point (m, choose: 1.6 cm at 0.82 m from the base, where the twin's grasp
    #: still lifts the ball; 3.5 cm at 0.85 m)
    floor_reach_error: float = 0.02
    #: raking a ball out of the floor reach toward it (choose): strokes per round; the closed
    #: fingertips reach ~35 mm past the grasp centre along the hand (measured in the twin), ~25 mm
    #: below it at the 40-50 deg lean of these reaches, so the grasp centre goes ``rake_over_top``
    #: above the ball's top to press the tips ~1.5 cm into it; the stroke drags them this far
    #: toward ``rake_goal_radius`` from the base (the ball, rolling, goes ~4-5 cm)
    max_rakes: int = 3
    rake_over_top: float = 0.01
    rake_stroke: float = 0.25
    rake_goal_radius: float = 0.55
    rake_time: float = 2.5  # s for the stroke (choose)
    #: a hand that ends a catch attempt farther than ``bring_in_beyond`` from the base (horizontally, m)
    #: first comes in, at its height and still closed, to ``bring_in_radius``, before it opens or turns
    #: up: a ball left lying on it (carried against a finger's side, or pinched at the fingers' edges)
    #: then falls where the floor reach (~0.25-0.83 m) can pick it up (choose: on seed 5 of a
    #: 50-round game a ball carried beside a finger after a catch 0.97 m out fell to 1.00 m when the
    #: hand opened there, out of any reach)
    bring_in_beyond: float = 0.75
    bring_in_radius: float = 0.6
    bring_in_time: float = 1.5  # s (choose: ~0.25 m/s, gentle on a ball lying loose on the hand)
    #: an away pose clears a sight line when every point of the straight arm is this far from it
    #: (m, choose: the arm's ~6 cm radius plus the ball's radius plus a margin)
    away_clearance: float = 0.15
    # the throw (plan_throw)
    throw_elevation: float = math.radians(40.0)  # release velocity above horizontal (choose)
    throw_backswing: float = 0.9  # rad the arm leans back further than the release angle (choose)
    throw_follow: float = 0.6  # rad past the cruise to stop in (choose)
    throw_cruise: float = 0.12  # s at constant speed either side of the release (choose)
    #: the fingers start opening this long before the planned release (choose, measured in the
    #: twin: on their stiff geared servo (control.hold.TALON_HOLD_GAINS, 5 N m/rad) the fingers
    #: free the ball soon after the open command; with 0.10 s, tuned for the softer 0.8 N m/rad
    #: servo, the throws came down 0.6-0.8 m long; with 0.05 s six sample throws pass
    #: 0.27-0.34 m from the thrower's hand)
    open_lead: float = 0.05
    #: the release speed the plan asks for, times this (choose: the arm's PD lag and the
    #: fingers' drag on the leaving ball, measured in the twin)
    throw_speed_gain: float = 1.0


GAME = GameParams()
#: The floor search's pose (WAM joints): folded back and down, out of the eyes' view (floor_map).
ARM_AWAY_Q = np.array([0.0, -1.9, 0.0, 0.0])
WAM_ZERO = np.zeros(4)
#: Poses out of the eyes' way (4.8: "the WAM moves away"), the straight arm leant 1.9 rad from the
#: vertical toward world +y, -y, -x (under the eyes) and +x (choose: the end point ~0.28 m above
#: the foam, ~0.97 m out: below the eyes' sight lines to most of the floor around the base, clear
#: of a ball on the floor). With joint 2 > 0 the arm leans toward world azimuth q1 (the WAM is
#: yawed half a turn).
AWAY_POSES = (np.array([math.pi / 2, 1.9, 0.0, 0.0]), np.array([-math.pi / 2, 1.9, 0.0, 0.0]),
              ARM_AWAY_Q, np.array([0.0, 1.9, 0.0, 0.0]))


def eye_centres_world(room=DEFAULT.room) -> list[np.ndarray]:
    """Both cameras' centres of rotation in the world (3.2.2: +-D along the baseline)."""
    return [room.p_world_feg + room.R_world_feg @ gg.rotation_center(k, room.half_baseline) for k in (1, 2)]


def _point_segment_distance(p, a, b) -> float:
    ab = b - a
    s = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + s * ab)))


def sight_clearance(q_arm, p_world, room=DEFAULT.room, n: int = 12) -> float:
    """Smallest distance (m) between the arm (joints ``q_arm``; its shoulder-to-end-point
    line, ``n`` points from 0.15 m out: the shoulder itself does not move) and either eye's
    sight line to the floor point ``p_world``."""
    a = room.wam_to_world(np.zeros(3))
    b = room.wam_to_world(wam_kin.endpoint(np.asarray(q_arm, float)))
    s0 = min(0.15 / max(float(np.linalg.norm(b - a)), 1e-9), 1.0)
    pts = [a + (b - a) * (s0 + (1.0 - s0) * k / (n - 1)) for k in range(n)]
    return min(_point_segment_distance(x, c, np.asarray(p_world, float)) for c in eye_centres_world(room) for x in pts)


def away_pose(points_world, params: "GameParams" = None, room=DEFAULT.room) -> np.ndarray:
    """The pose of ``AWAY_POSES`` that leaves the most of ``points_world`` (floor points:
    where camera A saw the ball, or a grid over the search region) in view of both eyes
    (every sight line clear of the arm by ``away_clearance``); ties: the larger total
    clearance (4.8: "if the object is obstructed, the WAM moves away")."""
    P = params or GAME
    pts = [np.asarray(p, float) for p in points_world]
    best, best_key = AWAY_POSES[0], None
    for q in AWAY_POSES:
        c = [sight_clearance(q, p, room) for p in pts]
        key = (sum(x >= P.away_clearance for x in c), sum(min(x, 1.0) for x in c))
        if best_key is None or key > best_key:
            best, best_key = q, key
    return best.copy()


#: World x-y ranges of the floor searched when the ball is not in the reach region (choose: the
#: room's floor the eyes can turn to, +-45 deg pan, ~2.5 m out in front and to the sides).
OUTER_FLOOR = ((-1.4, 2.6), (-2.0, 2.0))


def thrower_region(seeds=range(1000, 1060), margin: float = 0.06) -> SearchRegion:
    """Joint-space region (both eyes) covering the ball in the thrower's hand before
    the swing, over sample tosses of the documented distribution (choose: 60 seeds
    outside those the game draws, plus ``margin`` rad)."""
    from activecatch.sim.thrower import sample_toss

    room = DEFAULT.room
    return region_seeing([room.world_to_feg(sample_toss(int(s)).hand(0.0)[0]) for s in seeds], margin)


def floor_region(x_range=(-0.75, 0.9), y_range=(-0.8, 0.8), margin: float = 0.04) -> SearchRegion:
    """Joint-space region (both eyes) covering the foam around the arm where a missed
    ball comes to rest, world x-y ranges (choose: the arm's floor reach, ~0.83 m, on
    both sides of the base: misses that pass the hand come down behind it). The
    region beyond the reach (``OUTER_FLOOR``) is searched only to tell a ball out of
    reach from one not found."""
    room = DEFAULT.room
    z = DEFAULT.ball.radius
    pts = [room.world_to_feg(np.array([x, y, z])) for x in np.linspace(*x_range, 5) for y in np.linspace(*y_range, 5)]
    return region_seeing(pts, margin)


def region_seeing(points_feg, margin: float) -> SearchRegion:
    """The joint-space box of both eyes (tilt shared, a pan each) that points them at every one of
    ``points_feg`` (FEG frame), widened by ``margin`` rad and kept inside the gimbals' ranges."""
    room = DEFAULT.room
    tilts, pans = [], ([], [])
    for p_feg in points_feg:
        for k in (1, 2):
            tl, pn = gg.angles_of_direction(p_feg - gg.rotation_center(k, room.half_baseline))
            tilts.append(tl)
            pans[k - 1].append(pn)
    lim_t, lim_p = DEFAULT.feg.tilt_range - 1e-3, DEFAULT.feg.pan_range - 1e-3

    def rng(v, lim):
        return (max(-lim, min(v) - margin), min(lim, max(v) + margin))

    return SearchRegion(rng(tilts, lim_t), rng(pans[0], lim_p), rng(pans[1], lim_p))


# ---------------------------------------------------------------------------- the throw
@dataclass(frozen=True)
class ThrowPlan:
    """Joint-space throw: yaw ``q1`` to face the thrower, joint 2 swings from
    ``phi_back`` through the release angle ``phi_release`` at ``omega`` rad/s."""

    q1: float
    phi_back: float
    phi_release: float
    omega: float
    p_release_wam: np.ndarray
    v_release_wam: np.ndarray
    p_target_wam: np.ndarray

    def to_json(self) -> dict:
        return {"q1": self.q1, "phi_back": self.phi_back, "phi_release": self.phi_release, "omega": self.omega,
                "p_release_wam": self.p_release_wam.tolist(), "v_release_wam": self.v_release_wam.tolist(),
                "p_target_wam": self.p_target_wam.tolist()}


def _arm_point(q1: float, phi: float) -> tuple[np.ndarray, np.ndarray]:
    """End point (WAM frame) and its unit tangent d/dphi for joints (q1, phi, 0, 0)."""
    q = np.array([q1, phi, 0.0, 0.0])
    p = wam_kin.endpoint(q)
    h = 1e-6
    d = (wam_kin.endpoint(q + [0, h, 0, 0]) - wam_kin.endpoint(q - [0, h, 0, 0])) / (2 * h)
    return p, d


def plan_throw(p_target_wam, params: GameParams = GAME) -> ThrowPlan:
    """A throw that lands the ball on ``p_target_wam`` (4.8: "tosses the ball back in the
    direction of the thrower"): the arm straight (joints 3, 4 at zero) turns about
    joint 1 so that joint 2 swings in the vertical plane through the target; the ball
    leaves the end point on the arc's tangent, which points ``throw_elevation`` above
    the horizontal at the release angle; the speed is shot with air drag
    (``sim.thrower.fly_with_drag``) to reach the target's distance at its height."""
    p_t = np.asarray(p_target_wam, float)
    if p_t.shape != (3,) or not np.all(np.isfinite(p_t)):
        raise ValueError("p_target_wam must be a finite 3-vector")
    az = math.atan2(p_t[1], p_t[0])
    # positive joint 2 leans the arm toward -x at q1 = 0 (twin.WAM_HOME): face the target
    q1 = (az - math.pi + math.pi) % (2 * math.pi) - math.pi
    lo, hi = DEFAULT.wam.lower[0], DEFAULT.wam.upper[0]
    if not lo <= q1 <= hi:
        raise ValueError(f"target azimuth needs joint 1 at {q1:.2f} rad, outside its range")
    phi = -params.throw_elevation  # the tangent at -e points e above the horizontal, toward the target
    p0, d = _arm_point(q1, phi)
    u = d / np.linalg.norm(d)
    k = drag_constant()
    horiz_t = np.array([p_t[0], p_t[1]])
    # shoot on the speed: the path's horizontal distance when it comes down to the target's height
    def miss(speed):
        p, v = p0.copy(), speed * u
        dt = 0.005
        for _ in range(2000):
            p_new, v = fly_with_drag(p, v, dt, k, dt)
            if v[2] < 0 and p_new[2] <= p_t[2]:
                w = (p[2] - p_t[2]) / max(p[2] - p_new[2], 1e-9)
                p_hit = p + w * (p_new - p)
                r_hit = float(np.dot(p_hit[:2] - p0[:2], (horiz_t - p0[:2]) / np.linalg.norm(horiz_t - p0[:2])))
                return r_hit - float(np.linalg.norm(horiz_t - p0[:2]))
            p = p_new
        return 1e3
    s_lo, s_hi = 0.5, 15.0
    if miss(s_hi) < 0:
        raise ValueError("the thrower stands too far for the arm's throw")
    for _ in range(40):
        mid = 0.5 * (s_lo + s_hi)
        if miss(mid) < 0:
            s_lo = mid
        else:
            s_hi = mid
    speed = 0.5 * (s_lo + s_hi) * params.throw_speed_gain
    omega = speed / float(np.linalg.norm(d))
    return ThrowPlan(float(q1), float(phi - params.throw_backswing), float(phi), float(omega), p0, speed * u, p_t)


def throw_path(plan: ThrowPlan, q_now, t: float, params: GameParams = GAME, turn_time: float = 1.5):
    """Joint set points of the throw from ``q_now`` at ``t``: a minimum-jerk move to the
    wind-up pose (q1, phi_back, 0, 0), then joint 2 at constant angular acceleration up
    to ``omega``, a cruise at ``omega`` for ``throw_cruise`` either side of the release
    angle (no tangential acceleration there: the opening fingers let the ball go along
    the arc's tangent), then constant deceleration over ``throw_follow``.
    Returns (sample(t) -> (q_d, qd_d, qdd_d), release time, end time)."""
    q_wind = np.array([plan.q1, plan.phi_back, 0.0, 0.0])
    wind = JointPath(np.array([np.asarray(q_now, float), q_wind]), t, turn_time)
    t_swing = wind.end() + 0.3  # a pause at the wind-up (choose)
    c = params.throw_cruise
    dphi = plan.phi_release - c * plan.omega - plan.phi_back  # accelerate up to the cruise
    if dphi <= 0.05:
        raise ValueError("the wind-up is too short for the throw's speed")
    alpha = plan.omega**2 / (2 * dphi)
    t_cruise = t_swing + plan.omega / alpha
    t_rel = t_cruise + c
    t_dec = t_rel + c
    phi_dec = plan.phi_release + c * plan.omega
    beta = plan.omega**2 / (2 * params.throw_follow)
    t_stop = t_dec + plan.omega / beta

    def sample(tt: float):
        if tt <= t_swing:
            return wind.sample(min(tt, wind.end()))
        q, qd, qdd = q_wind.copy(), np.zeros(4), np.zeros(4)
        if tt <= t_cruise:
            s = tt - t_swing
            q[1], qd[1], qdd[1] = plan.phi_back + 0.5 * alpha * s * s, alpha * s, alpha
        elif tt <= t_dec:
            q[1], qd[1] = plan.phi_release + plan.omega * (tt - t_rel), plan.omega
        elif tt <= t_stop:
            s = tt - t_dec
            q[1], qd[1], qdd[1] = phi_dec + plan.omega * s - 0.5 * beta * s * s, plan.omega - beta * s, -beta
        else:
            q[1] = phi_dec + params.throw_follow
        return q, qd, qdd

    return sample, t_rel, t_stop


# ---------------------------------------------------------------------------- the game
class _PreparedSearch:
    """An ``EyeSearch`` that starts with the eyes already at the region's first scan
    line (choose): both eyes are first put at the raster's start and held there for
    ``lead`` s, so the search's first fields see the region and not what the eyes
    looked at before (the homing squares on the far wall, 3.2.1, are the ball's colour)."""

    def __init__(self, game: "CatchGame", region: SearchRegion, mode: str, lead: float = 0.3):
        self.game, self.region, self.mode, self.lead = game, region, mode, lead
        self.t0: float | None = None
        self.search: EyeSearch | None = None
        hi = region.tilt[1]
        self.q_start = [np.array([hi, region.pan1[1]]), np.array([hi, region.pan2[0]])]

    @property
    def done(self) -> bool:
        return self.search is not None and self.search.done

    @property
    def result(self):
        return None if self.search is None else self.search.result

    def update(self, t: float) -> None:
        if self.t0 is None:
            self.t0 = t
        if self.search is None and t - self.t0 < self.lead:
            g = self.game
            for k, gim in enumerate(g.gimbals):
                s = gim.read()
                ff = None if g.gravity is None else np.asarray(g.gravity[k + 1](s.q), float)
                gim.command_servo(self.q_start[k], np.zeros(2), SearchParams().kp, SearchParams().kd, ff)
            self.game.link.receive(t)  # what the eyes saw on the way is not the search's
            return
        if self.search is None:
            g = self.game
            self.search = EyeSearch(g.gimbals, g.link, self.region, self.mode, SearchParams(), g.gravity)
        self.search.update(t)


@dataclass
class RoundRecord:
    """What one round did (JSON-able through ``to_json``)."""

    round: int
    toss_seed: int
    t_start: float
    status: str = STUCK
    cause: str | None = None
    t_release: float | None = None
    caught: bool = False  # the twin's contact physics (GraspJudge)
    robot_says_caught: bool = False  # the finger encoders' verdict
    miss_mode: str | None = None
    floor_searches: int = 0
    floor_recovered: bool = False
    set_down: bool = False  # a ball held off-centre (at the fingers' edges, or toward one) was set down and picked up again
    rakes: int = 0  # strokes that rolled a ball lying out of the floor reach toward it
    verified_in_hand: bool = False
    thrown_back: bool = False
    reached_thrower: bool = False
    closest_to_thrower_m: float | None = None
    ball_rest_world: list = field(default_factory=list)  # true ball position at each floor search
    throw: dict | None = None
    t_end: float | None = None
    trace: list = field(default_factory=list)
    events: list = field(default_factory=list)

    def to_json(self) -> dict:
        d = dict(self.__dict__)
        d["trace"] = [[round(t, 4), s] for t, s in self.trace]
        d["events"] = [[round(t, 4), s] for t, s in self.events]
        return d


class CatchGame:
    """The rounds of Fig. 4-7 on the twin (see the module docstring).

    ``twin``: a ``sim.twin.Twin`` already reset; ``gimbals``: the eyes as the stack
    sees them (with their errors); ``link``: the vision link (attached to the loop
    here); ``cal``: the stack's calibration (3.3); ``make_controller(kind)``: a new arm
    controller ("adaptive" or "pd"); ``feg_model``: the eyes' model parameters;
    ``gravity``: the gimbals' G(q) for the searches; ``cue(t, text)``: the audio cues.
    """

    def __init__(self, twin, gimbals, link, cal: Calibration, pol: CatchPolicy, make_controller, feg_model,
                 gravity=None, params: GameParams = GAME, cue: Callable[[float, str], None] | None = None,
                 judge_factory=None, force_miss: Callable[[int], bool] | None = None):
        from activecatch.control.talon_servo import TalonServo

        self.twin, self.gimbals, self.link, self.cal = twin, tuple(gimbals), link, cal
        self.policy, self.make_controller, self.feg_model = pol, make_controller, feg_model
        self.gravity = gravity
        self.params = params
        self.cue = cue or (lambda t, text: None)
        self.judge_factory = judge_factory
        self.force_miss = force_miss or (lambda r: False)
        self.q_home = np.array(pol.home_q, float) if pol.home_q is not None else np.array([0.0, 0.4, 0.0, 1.6])
        self.talon = TalonServo(twin.hand, device_servo=True)
        self.talon.open()
        self.thrower_region = thrower_region()
        self.floor_region = floor_region()
        self.outer_region = floor_region(*OUTER_FLOOR)
        #: floor points over the reach (the away pose's test when the eyes saw nothing)
        self.reach_grid = [np.array([r * math.cos(a), r * math.sin(a), DEFAULT.ball.radius])
                           for r in (0.3, 0.55, 0.8) for a in np.linspace(-math.pi, math.pi, 12, endpoint=False)]
        self._walls: list[tuple[np.ndarray, np.ndarray]] | None = None  # the bins' walls (_bin_walls)
        self._arm_fn: Callable | None = None
        self._hand_fn: Callable | None = self.talon.update
        self._eyes_fn: Callable | None = None
        self._watch_fns: list[Callable] = []
        self._hold_q = None
        self._mover_ctrl = None
        self._path = None  # callable t -> (q_d, qd_d, qdd_d)
        self._path_end = twin.time
        rates = twin.config.rates
        link.attach(twin.loop)
        twin.loop.add_block("game_eyes", rates.eye_control_hz, self._eyes_block)
        twin.loop.add_block("game_hand", rates.eye_control_hz, self._hand_block)
        twin.loop.add_block("game_arm", rates.arm_control_hz, self._arm_block)
        twin.loop.add_block("game_watch", rates.eye_control_hz, self._watch_block)
        self.move_arm(twin.arm.read().q, 0.1)
        self.state_name = "start"
        self.round_no = 0

    # ---------------------------------------------------------------- blocks
    def _eyes_block(self, t: float) -> None:
        if self._eyes_fn is not None:
            self._eyes_fn(t)
        else:  # hold the eyes where they are
            for k, g in enumerate(self.gimbals):
                s = g.read()
                if self._hold_q is None:
                    self._hold_q = [None, None]
                if self._hold_q[k] is None:
                    self._hold_q[k] = s.q.copy()
                ff = None if self.gravity is None else np.asarray(self.gravity[k + 1](s.q), float)
                g.command_servo(self._hold_q[k], np.zeros(2), SearchParams().kp, SearchParams().kd, ff)

    def _hand_block(self, t: float) -> None:
        if self._hand_fn is not None:
            self._hand_fn(t)

    def _arm_block(self, t: float) -> None:
        if self._arm_fn is not None:
            self._arm_fn(t)

    def _watch_block(self, t: float) -> None:
        for fn in list(self._watch_fns):
            fn(t)

    def _set_eyes(self, fn) -> None:
        self._eyes_fn = fn
        self._hold_q = None

    # ---------------------------------------------------------------- arm motion
    def _mover_tick(self, t: float) -> None:
        q_d, qd_d, qdd_d = self._path(t)
        s = self.twin.arm.read()
        self.twin.arm.command(self._mover_ctrl.step(t, s.q, s.qd, q_d, qd_d, qdd_d))

    def _q_desired_now(self, t: float) -> np.ndarray:
        if self._arm_fn == self._mover_tick and self._path is not None:
            return np.asarray(self._path(t)[0], float)
        return self.twin.arm.read().q

    def move_arm(self, q_goal, duration: float) -> None:
        """Minimum-jerk joint move from the present set point (or the encoders) to ``q_goal`` (4,),
        or through waypoints (K, 4) to the last of them (``JointPath``)."""
        t = self.twin.time
        q0 = self._q_desired_now(t)
        if self._arm_fn != self._mover_tick:
            self._mover_ctrl = self.make_controller(self.params.mover_controller)
        goal = np.atleast_2d(np.asarray(q_goal, float))
        jp = JointPath(np.vstack([q0, goal]), t, max(duration, 1e-3))
        self._path = lambda tt, jp=jp: jp.sample(min(tt, jp.end()))
        self._path_end = jp.end()
        self._path_goal = goal[-1].copy()
        self._arm_fn = self._mover_tick

    def arm_arrived(self, t: float, tol: float = 0.05) -> bool:
        return t >= self._path_end and float(np.max(np.abs(self.twin.arm.read().q - self._path_goal))) < tol

    # ---------------------------------------------------------------- eyes helpers
    def aim_eyes_at_wam(self, p_wam) -> np.ndarray | None:
        """The eyes' joint angles that look at a WAM-frame point, through the calibration."""
        return self.cal.aim(p_wam, DEFAULT.room.half_baseline)

    def triangulate_wam(self, q_feg) -> np.ndarray | None:
        # as the catcher and the calibration do (experiments.game.build_game)
        return self.cal.to_wam(q_feg, self.policy.triangulation, DEFAULT.room.half_baseline)

    def feg_to_world(self, p_feg) -> np.ndarray:
        return DEFAULT.room.wam_to_world(self.cal.R @ np.asarray(p_feg, float) + self.cal.t)

    def _bin_walls(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The sorting bins' walls (3.5; ``models/scene.xml``) as boxes on the floor: (world centre
        x y, half sizes x y), from the model's geoms (the bins are fixed to the world, axis-aligned)."""
        if self._walls is None:
            import mujoco

            m, d = self.twin.model, self.twin.data
            walls = []
            for k in range(1, 5):
                b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"bin{k}")
                for g in range(m.ngeom) if b >= 0 else ():
                    if m.geom_bodyid[g] == b and m.geom_size[g][2] > 0.02:  # the walls, not the floor plate
                        walls.append((np.array(d.geom_xpos[g][:2]), np.array(m.geom_size[g][:2])))
            self._walls = walls
        return self._walls

    def open_hand_clear(self, p_world, width_axis) -> bool:
        """Whether the open hand's footprint over the floor point ``p_world`` (a rectangle,
        ``GameParams.open_hand_half_length`` along the closing fingers, ``open_hand_half_width``
        along ``width_axis``, the plates' width) misses every bin wall: a separating-axis test
        of two rectangles on the floor."""
        P = self.params
        w = np.asarray(width_axis, float)[:2] / math.hypot(width_axis[0], width_axis[1])
        c = np.array([-w[1], w[0]])  # the closing direction
        p = np.asarray(p_world, float)[:2]
        for centre, half in self._bin_walls():
            d = centre - p
            for axis in (np.array([1.0, 0.0]), np.array([0.0, 1.0]), c, w):
                r_hand = P.open_hand_half_length * abs(c @ axis) + P.open_hand_half_width * abs(w @ axis)
                r_wall = half[0] * abs(axis[0]) + half[1] * abs(axis[1])
                if abs(d @ axis) > r_hand + r_wall:
                    break  # separated
            else:
                return False
        return True

    def clear_width_axis(self, p_world, width_axis) -> tuple[np.ndarray, float] | None:
        """(the plates' width axis for a grasp at ``p_world``, its turn from ``width_axis`` in deg):
        ``width_axis`` itself where the open hand is clear of the bins' walls there
        (:meth:`open_hand_clear`), else the nearest to it, in steps of 15 deg either way, that is
        (the fingers close along the wall rather than into it); None where none is."""
        w = np.asarray(width_axis, float)
        for step in range(0, 7):
            for sign in ((1.0,) if step in (0, 6) else (1.0, -1.0)):
                turn = sign * 15.0 * step
                ca, sa = math.cos(math.radians(turn)), math.sin(math.radians(turn))
                cand = w if step == 0 else np.array([ca * w[0] - sa * w[1], sa * w[0] + ca * w[1], 0.0])
                if self.open_hand_clear(p_world, cand):
                    return cand, turn
        return None

    def ball_grasp_axes(self, p_world) -> tuple[np.ndarray | None, np.ndarray | None, float]:
        """How the fingers close on a ball at ``p_world`` (world, on the floor): (the axis for
        ``GraspController.grasp``, None for its default of closing along the forearm's lean;
        the plates' width axis, across the closing fingers; the turn in deg from the lean's rule,
        ``GameParams.ball_across_lean_within``, to close along a bin's wall, 0 for none,
        :meth:`clear_width_axis`). (None, None, 0) where the open fingers meet a wall whichever
        way they close."""
        p = np.asarray(p_world, float)
        r = math.hypot(p[0], p[1])
        lean, across_lean = lean_axes(p)
        across = r < self.params.ball_across_lean_within  # close across the lean, else along it
        axis = lean if across and r > 1e-6 else None
        side = lean if across else across_lean
        clear = self.clear_width_axis(p, side)
        if clear is None:
            return None, None, 0.0
        width, turn = clear
        return (axis, side, 0.0) if turn == 0.0 else (width, width, turn)

    def bin_at(self, p_world, margin: float = DEFAULT.ball.radius) -> str | None:
        """The sorting bin (3.5; the lab's layout, ``models/scene.xml``) whose footprint, grown
        by ``margin``, holds the floor point ``p_world``: the hand cannot get down past its
        walls (the grasp is made for the open foam). None when on the open foam."""
        import mujoco

        m = self.twin.model
        p = np.asarray(p_world, float)
        for k in range(1, 5):
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"bin{k}")
            if b < 0:
                continue
            c = m.body_pos[b]
            half = 0.14  # the bins' half width (scene.xml)
            if abs(p[0] - c[0]) <= half + margin and abs(p[1] - c[1]) <= half + margin:
                return f"bin{k}"
        return None

    def _ik_starts(self, p_wam) -> list[np.ndarray]:
        """Starts for ``tool_down_ik`` over a floor point (choose: the game's home pose, the grasp's
        own facing start, the straight-up zero and the present pose)."""
        lo, hi = DEFAULT.wam.lower[0], DEFAULT.wam.upper[0]
        az = math.atan2(p_wam[1], p_wam[0]) + math.pi
        az = (az + math.pi) % (2 * math.pi) - math.pi
        return [self.q_home, np.array([min(max(az, lo), hi), 1.0, 0.0, 1.4]), WAM_ZERO, self.twin.arm.read().q]

    def _above_poses(self, p_world, radius: float = DEFAULT.ball.radius) -> list[tuple[np.ndarray, float, float]]:
        """Poses 0.2 m above the ball (the grasp's "move above", Fig. 3-12), solved by
        ``tool_down_ik`` as ``GraspController.grasp`` solves them, from each of
        :meth:`_ik_starts`: [(q_above, position error m, room to the joint limits rad)],
        the error the larger of the above and the down (grasp point) pose's."""
        p = self.twin.world_to_wam(np.asarray(p_world, float))
        floor_z = -DEFAULT.room.wam_base_height
        p_grasp = np.array([p[0], p[1], floor_z + max(radius - GRASP_DEPTH, 0.012)])
        lo, hi = np.array(DEFAULT.wam.lower), np.array(DEFAULT.wam.upper)
        out = []
        for q0 in self._ik_starts(p):
            q_a, e_a, _ = tool_down_ik(p_grasp + [0.0, 0.0, 0.2], q0)
            q_d, e_d, _ = tool_down_ik(p_grasp, q_a)
            margin = float(min(np.min(q_a - lo), np.min(hi - q_a), np.min(q_d - lo), np.min(hi - q_d)))
            out.append((q_a, float(max(e_a, e_d)), margin))
        return out

    def _rake_end_radius(self, r: float) -> float:
        """Where a rake's stroke from a ball ``r`` from the base ends: ``rake_stroke`` toward
        ``rake_goal_radius``, or at it if nearer (m, horizontal)."""
        P = self.params
        return r + float(np.clip(P.rake_goal_radius - r, -P.rake_stroke, P.rake_stroke))

    def rake_blocked_by(self, p_world, margin: float = 0.04) -> str | None:
        """The sorting bin a rake of the ball at ``p_world`` would drag the hand across: its stroke
        runs from the ball toward the base (:meth:`rake_poses`), and a bin on that line, its footprint
        grown by ``margin`` (choose: about the palm's half width), stops the hand at its wall (seen in
        a game: a ball 8 cm beyond bin1's far wall, the palm plate against the wall at every stroke).
        None when the stroke's line is clear."""
        p = np.asarray(p_world, float)
        r = math.hypot(p[0], p[1])
        if r < 1e-6:
            return None
        r_end = self._rake_end_radius(r)
        for rr in np.linspace(r, r_end, 26):
            name = self.bin_at(np.array([p[0] * rr / r, p[1] * rr / r, p[2]]), margin=margin)
            if name is not None:
                return name
        return None

    def floor_reach(self, p_world, radius: float = DEFAULT.ball.radius) -> tuple[bool, float]:
        """Whether the grasp of Fig. 3-12 can put the hand down on a ball at ``p_world``
        (the floor reach: a pose above it and one down on it within ``floor_reach_error``,
        :meth:`_above_poses`), and its horizontal distance from the base (m). The reach is
        an annulus, ~0.25-0.83 m from the base (the hand cannot get down at the pedestal's
        foot), less a notch straight behind the base, toward the eyes (joint 1's +-2.6 rad)."""
        p = self.twin.world_to_wam(np.asarray(p_world, float))
        err = min(e for _, e, _ in self._above_poses(p_world, radius))
        return bool(err <= self.params.floor_reach_error), float(math.hypot(p[0], p[1]))

    def pre_grasp_pose(self, p_world, radius: float = DEFAULT.ball.radius) -> np.ndarray | None:
        """Of :meth:`_above_poses` within ``floor_reach_error``, the one with the most room
        to the joint limits (choose: from the straight-up zero pose behind the base
        ``tool_down_ik`` finds joint 3 on its limit, where the descent and the lift jerk the
        ball away); the grasp then starts from it. None when none is within reach."""
        ok = [(q, m) for q, e, m in self._above_poses(p_world, radius) if e <= self.params.floor_reach_error]
        return None if not ok else max(ok, key=lambda x: x[1])[0].copy()

    def rake_poses(self, p_world, radius: float = DEFAULT.ball.radius) -> list[np.ndarray] | None:
        """Joint waypoints of a rake of the ball at ``p_world`` (world, on the floor): above its top,
        the closed fingertips pressed on its top, a straight stroke of ``rake_stroke`` (2 cm steps)
        along the line to the base toward ``rake_goal_radius``, and up, each solved by ``tool_down_ik``
        from the last (the first from :meth:`_ik_starts`). None when no start gives every pose
        within ``floor_reach_error``."""
        P = self.params
        p = np.asarray(p_world, float)
        r = math.hypot(p[0], p[1])
        if r < 1e-6:
            return None
        u = np.array([p[0], p[1], 0.0]) / r
        r_end = self._rake_end_radius(r)
        z_touch = radius + radius + P.rake_over_top  # the ball rests on the foam, its centre a radius up
        points = [u * r + [0.0, 0.0, z_touch + 0.08], u * r + [0.0, 0.0, z_touch]]
        n = max(2, int(math.ceil(abs(r_end - r) / 0.02)))
        points += [u * rr + [0.0, 0.0, z_touch] for rr in np.linspace(r, r_end, n + 1)[1:]]
        points.append(u * r_end + [0.0, 0.0, z_touch + 0.15])
        for q in self._ik_starts(self.twin.world_to_wam(points[0])):  # each pose from the last
            out = []
            for pw in points:
                q, err, _ = tool_down_ik(self.twin.world_to_wam(pw), q)
                if err > P.floor_reach_error:
                    break
                out.append(q)
            else:
                return out
        return None

    def bring_in_poses(self, q_arm) -> np.ndarray | None:
        """Joint waypoints (K, 4) carrying the end point from where ``q_arm`` puts it horizontally in
        along the line to the base, at its height (at least 0.15 m above the foam), to
        ``bring_in_radius``, in 2 cm steps, each solved by ``position_ik`` from the last. None when the
        end point is within ``bring_in_beyond`` of the base, or no step solves."""
        P = self.params
        p = wam_kin.endpoint(np.asarray(q_arm, float))
        r = math.hypot(p[0], p[1])
        if r <= P.bring_in_beyond:
            return None
        z = max(float(p[2]), -DEFAULT.room.wam_base_height + 0.15)
        n = max(2, int(math.ceil((r - P.bring_in_radius) / 0.02)))
        q, out = np.asarray(q_arm, float), []
        for rr in np.linspace(r, P.bring_in_radius, n + 1)[1:]:
            res = position_ik(np.array([p[0] * rr / r, p[1] * rr / r, z]), q)
            if not res.success:
                break
            q = res.q
            out.append(q)
        return np.array(out) if out else None

    def _search(self, region: SearchRegion, mode: str) -> "_PreparedSearch":
        s = _PreparedSearch(self, region, mode)
        self._set_eyes(s.update)
        return s

    # ---------------------------------------------------------------- one round
    def play_round(self, r: int, toss: Toss, start: str = "ready") -> RoundRecord:
        """One round of Fig. 4-7 with this toss; ``start`` another state to begin
        elsewhere (``"settle"``: the ball is already on the floor)."""
        tw, P = self.twin, self.params
        rec = RoundRecord(r, int(toss.seed), tw.time)
        m = Machine()
        # "missed": the ball reached the floor other than by a set-down (a miss, a drop, or a round
        # begun with it there), so picking it up is a floor recovery
        ctx: dict = {"attempts": 0, "missed": start == "settle"}
        actor = ShiftedThrowerActor(toss, tw.ix, tw.dt)
        tw.thrower = actor
        if start != "ready":  # the ball is elsewhere already (on the floor): the thrower stands empty-handed
            actor.released = True
            actor.start(tw.time)
        actor.apply(tw.data, tw.time)
        p_recv_world = np.asarray(toss.p_release, float)  # the thrower's hand waiting for the ball back
        self.round_no = r

        def st(name):
            self.state_name = name

        # ready: arm home, hand open, search the thrower's hand ---------------------------------
        def ready_enter(t):
            st("ready")
            self.talon.open()
            self._hand_fn = self.talon.update
            self.move_arm(self.q_home, 2.0)
            ctx["search"] = self._search(self.thrower_region, GENERAL)
            ctx["searches"] = 1

        def ready_poll(t):
            s = ctx["search"]
            if not s.done:
                return None
            if s.result.status != FOUND:
                if ctx["searches"] >= 2:
                    return m.fail(t, f"ball not found in the thrower's hand ({s.result.reason or s.result.status})")
                ctx["searches"] += 1
                ctx["search"] = self._search(self.thrower_region, GENERAL)
                return None
            if "found_t" not in ctx:
                ctx["found_t"] = t
                self.cue(t, "found the ball")
            return "wait_toss" if self.arm_arrived(t, 0.08) else None

        # wait for the toss trigger ------------------------------------------------------------
        def wait_enter(t):
            st("wait_toss")
            eyes = EyeSystem(self.gimbals, self.link, self.policy.eyes, self.feg_model)
            eyes.track()
            pol = self.policy
            if self.force_miss(r):  # the hand goes 0.5 m off the catch point: a sure miss (tests)
                pol = replace(pol, catch_offset_wam=(0.0, 0.0, 0.5))
            catcher = Catcher(tw.arm, tw.hand, eyes, self.cal, self.make_controller("adaptive"), self.talon,
                              pol, self.q_home)
            ctx["eyes"], ctx["catcher"] = eyes, catcher
            self._set_eyes(eyes.update)
            self._arm_fn, self._hand_fn = catcher.arm_update, catcher.hand_update
            rec.t_release = actor.start(t + P.toss_delay)
            if self.judge_factory is not None:
                ctx["judge"] = self.judge_factory(tw)
            states["wait_toss"].timeout = rec.t_release - t + P.wait_toss_margin

        def wait_poll(t):
            if ctx["catcher"].log.t_trigger is not None:
                self.cue(t, "here it comes")
                return "catching"
            return None

        # the catching sequence ----------------------------------------------------------------
        def catching_poll(t):
            c = ctx["catcher"]
            log = c.log
            judge = ctx.get("judge")
            if log.t_close is not None:
                t_verdict = log.t_close + VERDICT_AFTER_CLOSE_S
                # sampled from the close on: this poll runs every 20 ms, and the judge takes
                # the samples of its own window (its last 0.1 s before the verdict)
                if judge is not None and not ctx.get("judging"):
                    ctx["judging"] = True
                    self._watch_fns.append(judge.sample)
                if t < t_verdict + 0.05:
                    return None
            elif c.phase == "home":
                if t < (log.t_uncatchable or t) + 0.3:
                    return None
            elif t < rec.t_release + 2.5:
                return None
            return decide(t)

        def decide(t):
            judge = ctx.get("judge")
            self._watch_fns.clear()
            log = ctx["catcher"].log
            rec.caught = judge is not None and log.t_close is not None and bool(judge.held(log.t_close + VERDICT_AFTER_CLOSE_S))
            q_fingers = tw.hand.read().q[1:]
            held = ctx["catcher"].talon.closing and holds_something(q_fingers, P)
            rec.robot_says_caught = bool(held)
            if not held:
                log = ctx["catcher"].log
                rec.miss_mode = ("judged uncatchable" if log.uncatchable_reason else
                                 "no close" if log.t_close is None else "not held")
            self.cue(t, "caught it" if held else "missed")
            ctx["eyes"].hold(ctx["eyes"].q_reported())
            self._set_eyes(None)
            self.move_arm(self.twin.arm.read().q, 0.2)  # take the arm over from the catcher, where it is
            self._hand_fn = self.talon.update
            if held and held_at_edges(t, q_fingers, P, rec):
                nxt = "set_down"
            else:
                ctx["missed"] = ctx["missed"] or not held
                nxt = "to_zero" if held else "settle"
            poses = self.bring_in_poses(tw.arm.read().q)
            if poses is None:
                return nxt
            ctx["bring_in"], ctx["after_bring_in"] = poses, nxt
            return "bring_in"

        def bring_in_enter(t):
            st("bring_in")
            self.move_arm(ctx["bring_in"], P.bring_in_time)  # the hand as the catch left it, closed or not

        def bring_in_poll(t):
            return ctx["after_bring_in"] if self.arm_arrived(t, 0.05) else None

        def catching_timeout_poll(t):
            return catching_poll(t)

        # to the vertical zero position, check with the eyes ---------------------------------------
        def to_zero_enter(t):
            st("to_zero")
            self.talon.close(t)
            self.move_arm(WAM_ZERO, 2.0)

        def to_zero_poll(t):
            return "verify" if self.arm_arrived(t, 0.03) else None

        def verify_enter(t):
            st("verify")
            q = tw.arm.read().q
            p_hand = wam_kin.endpoint(q)
            ctx["p_hand_wam"] = p_hand
            q_aim = self.aim_eyes_at_wam(p_hand)
            eyes = EyeSystem(self.gimbals, self.link, self.policy.eyes, self.feg_model)
            if q_aim is not None:
                eyes.hold(q_aim)
            self._set_eyes(eyes.update)
            ctx["veyes"], ctx["v_t_track"], ctx["v_pts"] = eyes, t + 0.3, []

        def verify_poll(t):
            eyes = ctx["veyes"]
            if t >= ctx["v_t_track"] and not eyes.tracking:
                eyes.track()
                eyes.pop_samples()
            if eyes.tracking:
                for s in eyes.pop_samples():
                    p = self.triangulate_wam(s.q)
                    if p is not None:
                        ctx["v_pts"].append(p)
            if t < ctx["v_t_track"] + 0.5:
                return None
            pts = ctx["v_pts"]
            eyes.hold(eyes.q_reported())
            if len(pts) >= 3:
                p = np.median(np.array(pts), axis=0)
                d = float(np.linalg.norm(p - ctx["p_hand_wam"]))
                rec.events.append((t, f"eyes see the ball {d:.3f} m from the hand"))
                if d <= P.verify_radius:
                    rec.verified_in_hand = True
                    rec.floor_recovered = bool(ctx.get("picked")) and ctx["missed"]
                    q_fingers = tw.hand.read().q[1:]
                    if not rec.set_down and (held_at_edges(t, q_fingers, P, rec) or held_across(t, q_fingers, P, rec)):
                        return "set_down"
                    return "throw"
            rec.events.append((t, f"the eyes do not see the ball in the hand ({len(pts)} stereo samples)"))
            ctx["missed"] = True  # dropped
            return "settle"

        # toss it back -----------------------------------------------------------------------------
        def throw_enter(t):
            st("throw")
            p_t = tw.world_to_wam(p_recv_world)
            try:
                plan = plan_throw(p_t, P)
            except ValueError as err:
                ctx["throw_error"] = str(err)
                return
            sample, t_rel, t_stop = throw_path(plan, self._q_desired_now(t), t, P)
            self._mover_ctrl = self.make_controller(P.throw_controller)
            self._path, self._path_end = sample, t_stop
            self._path_goal = sample(t_stop + 1.0)[0]
            self._arm_fn = self._mover_tick
            ctx["t_open"] = t_rel - P.open_lead
            rec.throw = plan.to_json() | {"t_release_planned": t_rel}

        def throw_poll(t):
            if "throw_error" in ctx:
                return m.fail(t, f"cannot throw: {ctx['throw_error']}")
            if self.talon.closing and not holds_something(tw.hand.read().q[1:], P):
                # both fingers closed past the ball (their encoders): it slipped out in the swing and is
                # on the floor; find it and pick it up again, as after a miss
                rec.events.append((t, "throw: the fingers closed past the ball; it slipped out in the swing"))
                ctx["missed"] = True
                return "settle"
            if t >= ctx["t_open"] and self.talon.closing:
                self.talon.open()
                self.cue(t, "back to you")
                rec.thrown_back = True
                ctx["closest"] = math.inf
                self._watch_fns.append(watch_flight)
                return "flight"
            return None

        def watch_flight(t):
            d = float(np.linalg.norm(tw.ball_position() - p_recv_world))
            ctx["closest"] = min(ctx["closest"], d)

        def flight_poll(t):
            if ctx["closest"] <= P.reach_radius:
                rec.reached_thrower = True
            p = tw.ball_position()
            if rec.reached_thrower or p[2] < 2 * DEFAULT.ball.radius + 0.01:
                return finish_flight(t)
            return None

        def finish_flight(t):
            rec.closest_to_thrower_m = float(ctx["closest"])
            self._watch_fns.clear()
            self.move_arm(self.q_home, 2.0)
            return DONE

        # set an off-centre ball down, to pick it up again centred ------------------------------------
        def set_down_enter(t):
            st("set_down")
            rec.set_down = True
            spot = np.array([*P.set_down_world, DEFAULT.ball.radius])
            q_above = self.pre_grasp_pose(spot)
            p_low = tw.world_to_wam(spot) + [0.0, 0.0, P.set_down_height]
            q_low = None if q_above is None else tool_down_ik(p_low, q_above)[0]
            ctx["set_down_q"], ctx["set_down_stage"] = (q_above, q_low), "above"
            if q_above is not None:
                self.move_arm(q_above, P.set_down_time)

        def set_down_poll(t):
            q_above, q_low = ctx["set_down_q"]
            stage = ctx["set_down_stage"]
            if q_above is None:
                return "throw"  # no pose above the spot (not in this room): throw it as held
            if stage == "above" and self.arm_arrived(t, 0.03):
                self.move_arm(q_low, 1.0)
                ctx["set_down_stage"] = "low"
            elif stage == "low" and self.arm_arrived(t, 0.02):
                self.talon.open()
                ctx["set_down_stage"], ctx["set_down_until"] = "open", t + 0.5
            elif stage == "open" and t >= ctx["set_down_until"]:
                self.move_arm(q_above, 1.0)
                ctx["set_down_stage"] = "rise"
            elif stage == "rise" and self.arm_arrived(t, 0.05):
                ctx["placed"] = True  # put there on purpose: the next pick-up is not a retry
                return "settle"
            return None

        # the floor -----------------------------------------------------------------------------
        def settle_enter(t):
            st("settle")
            self.talon.open()
            self._hand_fn = self.talon.update
            self.move_arm(WAM_ZERO, 1.5)
            ctx["settle_until"] = t + P.settle_time

        def settle_poll(t):
            if t < ctx["settle_until"] or t < self._path_end:
                return None
            if not ctx.pop("placed", False):  # after a rake or a set-down the ball lies where it was put
                ctx["attempts"] += 1
            if ctx["attempts"] > P.max_floor_attempts:
                return m.fail(t, f"ball not picked up from the floor in {P.max_floor_attempts} attempts")
            ctx["moved_away"] = False
            return "floor_search"

        def floor_enter(t):
            st("floor_search")
            rec.floor_searches += 1
            rec.ball_rest_world.append(tw.ball_position().round(4).tolist())  # truth, for the record
            ctx["search"] = self._search(self.floor_region, FLOOR)

        def found_on_floor(t, res, where):
            """A floor point from the eyes: pick it up, or say it is out of the arm's reach."""
            ctx["p_floor_world"] = p_found = self.feg_to_world(res.p_feg)
            rec.events.append((t, f"floor search: the ball at {np.round(p_found, 3).tolist()} (world); "
                                  f"{floor_error_text(p_found, tw.ball_position())}"))
            ok, r_base = self.floor_reach(ctx["p_floor_world"])
            bin_name = self.bin_at(ctx["p_floor_world"])
            if ok and bin_name is not None:
                return m.fail(t, f"ball in (or against) a sorting bin ({bin_name}, {r_base:.2f} m from the base): "
                                 f"the hand cannot get down past its walls")
            if ok and self.ball_grasp_axes(ctx["p_floor_world"])[1] is None:
                return m.fail(t, f"ball beside a sorting bin ({r_base:.2f} m from the base): the open fingers "
                                 f"meet its wall whichever way they close")
            # a descent that stopped short of a ball the reach test let through (at the reach's edge the
            # lower finger meets the foam first, farther out in some directions than others): rake it in
            short = ctx.pop("descent_short", False)
            behind = None
            if not ok or short:
                behind = self.rake_blocked_by(ctx["p_floor_world"])
                if bin_name is None and behind is None and rec.rakes < P.max_rakes:
                    ctx["rake"] = self.rake_poses(ctx["p_floor_world"])
                    if ctx["rake"] is not None:
                        rec.events.append((t, f"raking the ball {r_base:.2f} m from the base toward the reach"))
                        return "rake"
            if not ok:
                near = ": too near the pedestal for the hand to get down" if r_base < 0.3 else ""
                near += f", behind {behind}, which a rake toward the base would cross" if behind else ""
                return m.fail(t, f"ball out of the arm's floor reach ({r_base:.2f} m from the base{near}; "
                                 f"seen by the eyes {where})")
            self.cue(t, "found it")
            return "to_pick"

        def search_result(t, label):
            """The floor search's result once it is done (logged), else None."""
            s = ctx["search"]
            if not s.done:
                return None
            rec.events.append((t, f"{label}: {s.result.status} {s.result.reason}".strip()))
            return s.result

        def floor_poll(t):
            res = search_result(t, "floor search")
            if res is None:
                return None
            # "Obstructed" again after the arm moved away: the search's own answer (3.4.1), camera
            # A's line of sight met with the floor, is where the ball is
            if res.status == FOUND or (res.status == OBSTRUCTED and res.p_feg is not None and ctx["moved_away"]):
                if res.status == OBSTRUCTED:
                    rec.events.append((t, "floor search: taking camera A's line of sight on the floor (3.4.1)"))
                return found_on_floor(t, res, "in the reach region")
            if not ctx["moved_away"]:
                # move the arm out of the sight lines: to where camera A saw the ball, else over the reach
                pts = [self.feg_to_world(res.p_feg)] if res.p_feg is not None else self.reach_grid
                ctx["q_away"] = away_pose(pts, P)
                return "arm_away"
            return "outer_search"  # nothing in the reach region: is it beyond?

        def away_enter(t):
            st("arm_away")
            ctx["moved_away"] = True
            self.move_arm(ctx.get("q_away", ARM_AWAY_Q), 2.0)

        def outer_enter(t):
            st("outer_search")
            ctx["search"] = self._search(self.outer_region, FLOOR)

        def outer_poll(t):
            res = search_result(t, "floor search beyond the reach")
            if res is None:
                return None
            if res.p_feg is not None and res.status in (FOUND, OBSTRUCTED):
                return found_on_floor(t, res, "beyond the reach region")
            return m.fail(t, f"ball not found on the floor ({res.status}: {res.reason})")

        def away_poll(t):
            return "floor_search" if self.arm_arrived(t, 0.05) else None

        def rake_enter(t):
            st("rake")
            rec.rakes += 1
            ctx["placed"] = True  # a rake is not a pick-up attempt
            self.talon.close(t)  # the fingertips closed: one rounded tool
            self._hand_fn = self.talon.update
            above, touch, *stroke = ctx["rake"]
            ctx["rake_moves"] = [(above, 2.0), (touch, 1.0), (np.array(stroke[:-1]), P.rake_time), (stroke[-1], 1.0)]
            ctx["rake_next"] = t

        def rake_poll(t):
            if t < ctx["rake_next"] or not self.arm_arrived(t, 0.05):
                return None
            if not ctx["rake_moves"]:
                return "settle"
            goal, duration = ctx["rake_moves"].pop(0)
            self.move_arm(goal, duration)  # the stroke: one path through its waypoints
            ctx["rake_next"] = t + duration
            return None

        def to_pick_enter(t):
            st("to_pick")
            q = self.pre_grasp_pose(ctx["p_floor_world"])
            ctx["q_pre"] = q
            if q is not None:
                self.talon.open()
                self.move_arm(q, 2.0)

        def to_pick_poll(t):
            if ctx["q_pre"] is None:
                p = tw.world_to_wam(ctx["p_floor_world"])
                return m.fail(t, f"ball out of the arm's floor reach ({math.hypot(p[0], p[1]):.2f} m from the base: "
                                 f"no pose above it)")
            return "pick" if self.arm_arrived(t, 0.03) else None

        def pick_enter(t):
            st("pick")
            self._arm_fn = self._hand_fn = None
            self._set_eyes(None)
            gc = GraspController(tw, self.make_controller("pd"))
            try:
                p_b = np.asarray(ctx["p_floor_world"], float)
                axis, side, turn = self.ball_grasp_axes(p_b)
                if side is None:
                    raise ValueError("the open fingers meet a bin's wall whichever way they close")
                if turn:
                    rec.events.append((t, f"grasp: the fingers turned {turn:+.0f} deg to close along a bin's wall"))
                missed = ctx.pop("closed_on_nothing", None)
                if missed is not None:
                    p_shifted = p_b + side * retry_shift(missed, p_b, side, P, rec, t)
                    if self.floor_reach(p_shifted)[0]:
                        p_b = p_shifted
                    else:  # at the reach's edge: a grasp there would end the round out of reach
                        rec.events.append((t, "grasp: the shifted point is beyond the floor reach; "
                                              "grasping where the eyes see the ball"))
                res = gc.grasp(p_b, axis, DEFAULT.ball.radius, descend_tol=P.ball_descend_tol)
            except ValueError as err:
                res = None
                ctx["grasp_error"] = str(err)
            finally:
                tw.loop.remove("grasp_arm")
                tw.loop.remove("grasp_hand")
            q_d = gc.path.sample(tw.time)[0]
            self.talon = type(self.talon)(tw.hand, device_servo=True)
            self.talon.close(tw.time)
            self._hand_fn = self.talon.update
            self._arm_fn = None
            self._path = None
            self.move_arm(q_d, 0.05)
            ctx["grasp"] = res

        def pick_poll(t):
            res = ctx["grasp"]
            if res is None:
                rec.events.append((t, f"grasp: {ctx.pop('grasp_error')}"))
                return "settle"
            rec.events.append((t, f"grasp: {res.cause or 'lifted'}"))
            if res.cause == "out of reach":
                p = tw.world_to_wam(ctx["p_floor_world"])
                return m.fail(t, f"ball out of the arm's reach on the floor ({math.hypot(p[0], p[1]):.2f} m from the base)")
            if res.cause is not None:
                ctx["descent_short"] = res.cause == "timeout: descend"
                return "settle"
            q_fingers = tw.hand.read().q[1:]
            if not holds_something(q_fingers, P):
                rec.events.append((t, f"grasp: the fingers closed on nothing ({np.round(q_fingers, 2).tolist()} rad; "
                                       f"ball at {np.round(tw.ball_position(), 3).tolist()}, truth)"))
                ctx["closed_on_nothing"] = np.array(ctx["p_floor_world"], float)
                return "settle"
            ctx["picked"] = True
            # as after a catch (decide): the swing up to the zero pose would pull out a ball held at the edges
            if not rec.set_down and held_at_edges(t, q_fingers, P, rec):
                return "set_down"
            return "to_zero"

        # the way home ------------------------------------------------------------------------------
        def recover_enter(t):
            st("recover")
            self._watch_fns.clear()
            self.talon.open()
            self._hand_fn = self.talon.update
            self._set_eyes(None)
            self.move_arm(self.q_home, 2.0)

        def recover_poll(t):
            return STUCK if self.arm_arrived(t, 0.1) else None

        states = {
            "ready": State("ready", P.ready_timeout, ready_poll, ready_enter),
            "wait_toss": State("wait_toss", 5.0, wait_poll, wait_enter, way_home="catching"),
            "catching": State("catching", P.catch_timeout, catching_timeout_poll, lambda t: st("catching"),
                              way_home="settle"),
            "bring_in": State("bring_in", P.bring_in_time + 2.0, bring_in_poll, bring_in_enter, way_home="settle"),
            "to_zero": State("to_zero", P.to_zero_timeout, to_zero_poll, to_zero_enter, way_home="verify"),
            "verify": State("verify", P.verify_timeout, verify_poll, verify_enter, way_home="settle"),
            "throw": State("throw", P.throw_timeout, throw_poll, throw_enter),
            "set_down": State("set_down", P.set_down_timeout, set_down_poll, set_down_enter, way_home="settle"),
            "flight": State("flight", P.flight_timeout, flight_poll, lambda t: st("flight"), way_home="flight_end"),
            "flight_end": State("flight_end", 1.0, finish_flight),
            "settle": State("settle", P.settle_time + 4.0, settle_poll, settle_enter),
            "floor_search": State("floor_search", P.floor_search_timeout, floor_poll, floor_enter),
            "arm_away": State("arm_away", P.arm_away_timeout, away_poll, away_enter),
            "outer_search": State("outer_search", P.floor_search_timeout, outer_poll, outer_enter),
            "rake": State("rake", P.rake_timeout, rake_poll, rake_enter, way_home="settle"),
            "to_pick": State("to_pick", P.arm_away_timeout, to_pick_poll, to_pick_enter, way_home="pick"),
            "pick": State("pick", P.pick_timeout, pick_poll, pick_enter),
            "recover": State("recover", P.recover_timeout, recover_poll, recover_enter, way_home=STUCK),
        }
        out = run_states(states, start, lambda: tw.time, lambda dt: tw.loop.run_until(tw.time + dt), m,
                         round_limit=P.round_limit)
        self._watch_fns.clear()
        if out.status == STUCK:
            # the way home, whatever the state: hand open, eyes still, arm home (the human picks the ball up)
            self.talon.open()
            self._hand_fn = self.talon.update
            self._set_eyes(None)
            if self._arm_fn != self._mover_tick:
                self.move_arm(self.twin.arm.read().q, 0.1)
            self.move_arm(self.q_home, 2.0)
            self.cue(tw.time, "I am stuck")
        rec.status, rec.cause, rec.t_end = out.status, out.cause, out.t_end
        rec.trace, rec.events = out.trace, sorted(rec.events + out.events, key=lambda e: e[0])
        return rec
