"""Catching: the sequence of Fig. 4-1, run by the stack on the hardware interfaces.

Blocks (2.2):

* 400 Hz: the eyes (``behaviours.eyes.EyeSystem``) and the Talon's set points;
* 200 Hz: this module's :meth:`Catcher.arm_update`: stereo samples from the eyes
  are triangulated (eqs. 3.20-3.22) and mapped into the WAM frame by the
  calibration (3.3); before release they feed the toss trigger (4.2.1; with
  ``CatchPolicy.trigger = "offsets_or_free_fall"`` also a free-fall test, whose
  samples then start the fit), after
  it the recursive fit (4.2.2, B.1). The arm starts toward the peak of the
  toss with little data (4.3); once the fit has enough points the catch point
  is chosen at every new fit (4.4) and a cubic path to it, matching the ball's
  velocity scaled by alpha (4.5.2), is followed through the inverse kinematics
  by the arm controller; the forearm turns so the fingers close across the
  ball's path (4.6, B.2), the close command goes out ``close_lead`` before the
  catch time (on the first arm tick past it; with ``early_close_speed`` a tick
  earlier for a ball that meets the hand fast), which is then frozen; for
  0.05 s the hand takes the ball's acceleration (from its own state, so the
  matched path and the hand's velocity stay continuous when alpha < 1), then
  decelerates along its path with force fields above the floor and around the
  base (4.7). An uncatchable ball sends the arm home.

In the last ``final_path_hold`` before the catch no new cubic is planned (it
would need accelerations no arm has); with ``final_correction`` each new fit
instead shifts the held path's end point to the fit's point at the frozen
catch time by a small cubic offset within the acceleration limit
(``paths.plan_end_correction``), so the last 0.3 s of data still steer the
hand (not in the thesis).

With ``CatchPolicy.palm_swivel`` (not in the thesis; 4.1.1 and 6.2.4 say a
palm would help) the arm's redundant degree of freedom, the elbow's swivel
(joint 3), is planned at every new cubic so that the ball's expected motion
relative to the hand at the catch, (1 - alpha) v_catch, points into the palm
(-z of frame 4; ``planning.hand_orientation``); joints 1, 2, 4 then follow the
same Cartesian path as the minimum-norm mapping does.

Everything the catcher knows comes through the interfaces (gimbal and arm
encoders, vision packets) and its own models; the twin's ground truth is
only used by the experiment that judges the outcome.
"""

from __future__ import annotations

import copy
import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from activecatch.control.wam_controllers import CartesianJointMapper, cartesian_to_joint_desired, joint_position_for
from activecatch.behaviours.eyes import IMPROVED_EYES, THESIS_EYES, EyeParams, EyeSystem, aim_path_in_joint_space
from activecatch.calibration.joints import JointCorrection
from activecatch.config import DEFAULT, GRAVITY
from activecatch.estimation.drag_fit import DragFit
from activecatch.estimation.parabolic import ParabolicFit
from activecatch.estimation.trigger import FlightTrigger, TossTrigger
from activecatch.geometry import stereo
from activecatch.hw.interfaces import Arm, Hand
from activecatch.kinematics import wam as wam_kin
from activecatch.planning.catch_point import CatchPlan, CatchPointParams, CatchPointPlanner, WorkspaceLimits
from activecatch.planning.paths import (
    ACCEL_LIMIT,
    PATH_SHAPES,
    CatchPath,
    CubicPath,
    PostCatchParams,
    PostCatchPath,
    SecondOrderFilterParams,
    SecondOrderFilterPath,
    clamp_acceleration,
    plan_catch_path,
    plan_end_correction,
    post_catch_lowest_z,
)
from activecatch.planning.hand_orientation import SwivelPath, joint_desired_with_swivel, palm_posture
from activecatch.planning.talon import approach_angle, forearm_angle


COLOUR_TRAININGS = ("one_pose", "volume")
#: How the eyes are calibrated to the arm (experiments.catch.stack_calibration): the thesis's
#: planar fit (eqs. 3.29-3.31), or that fit with the eyes' joint errors (calibration.joints).
CALIBRATIONS = ("planar", "planar_joints")
#: the toss triggers (CatchPolicy.trigger)
TRIGGERS = ("offsets", "offsets_or_free_fall")


@dataclass(frozen=True)
class CatchPolicy:
    """What a catcher does; ``POLICIES`` holds the named ones."""

    name: str
    eyes: EyeParams = THESIS_EYES
    fit: str = "parabolic"  # "parabolic" (4.2.2) or "drag"
    # the drag fit's weights: "equal" (all points alike, as the thesis's fit) or "stereo", each point
    # by the inverse of its triangulation covariance (stereo.point_covariance; not in the thesis).
    # Measured for the improved policy (2026-12-13, seeds 300-399 and 600-799): 274/300 with "stereo"
    # against 272/300 with "equal", within chance; what misses is the blobs' per-toss centroid bias
    # (a partly keyed ball, up to ~2.4 mrad on both eyes' tilts alike), which weights do not remove.
    # Not adopted.
    fit_weights: str = "equal"
    fit_sigma_angle: float = 1e-3  # rad per joint, for "stereo" (the blobs' centroids: ~0.2-1 mrad)
    fit_sigma_floor: float = 0.003  # m, for "stereo" (errors that do not grow with range: calibration)
    # the drag fit also estimates the spinning ball's lift, b x v (DragFit estimate_lift; not in the thesis).
    # The twin's balls spin (sim.thrower) and the model is exact for them (noise-free, 0.3 s ahead: 0.08 mm
    # against 3 mm without it), but with the eyes' points the lift is too weakly observed to pay: 99 + 187
    # against 98 + 187 of 300 for the improved policy (seeds 300-399, 600-799, 2026-12-14). Not adopted.
    fit_lift: bool = False
    path: str = "cubic"  # "cubic" (catching, 4.5.2) or "filter" (snatching, 4.5.1)
    # the catching path's shape (planning.paths.PATH_SHAPES): "cubic", eqs. 4.6-4.11, or "bang_bang", on each
    # axis the least peak acceleration a path of its duration can have (not in the thesis); and the shape
    # searched where the first can match no velocity within accel_limit (alpha = 0), taken if it can
    # (plan_catch_path; None: none)
    path_shape: str = "cubic"
    fallback_shape: str | None = None
    # re-plans from a catch path of the fallback shape search that shape first, path_shape as its fallback
    # (not in the thesis). Else a re-plan 15 ms after a bang-bang path matched alpha 0.66 can switch to a cubic
    # that matches 0.12 from the state the bang-bang path reached (toss 3245549629, campaign seed 7)
    keep_path_shape: bool = False
    # how the boards' colour is trained (2.3): "one_pose", the ball shown up close to camera 1, or
    # "volume", shown to both cameras at points spread over the flight (sim.vision_link; not in the thesis).
    # The thesis policy does worse with "volume" (34 against 45 of 100, seeds 300-399; 40 with true positions):
    # the one-pose table's low centroid offsets part of its drag-free parabola's error
    colour_training: str = "one_pose"
    # "planar" (eqs. 3.29-3.31) or "planar_joints", the eyes' joint errors fitted too (CALIBRATIONS)
    calibration: str = "planar"
    triangulation: str = "closed_form"  # eqs. 3.20-3.22 ("closed_form") or two rays ("rays")
    close_lead: float = DEFAULT.talon.finger_close_time  # 4.6: ~0.33 s before the catch
    # the close command goes out on the first arm tick at or past t_catch - close_lead, so up to a tick late. When
    # the ball is to meet the hand at least this fast, (1 - alpha) |v_catch| in m/s, it goes out one tick earlier:
    # never late, up to a tick early (not in the thesis; None: never)
    early_close_speed: float | None = None
    # where the ball is to come down the fingers from their tips, its path relative to the hand within this
    # angle (rad) of the forearm axis (planning.talon.approach_angle), the close goes out steep_close_delay (s)
    # later instead, and never early: the tips, bent inward to cage the ball, close across its way in
    # (models/talon.xml). Not in the thesis; None: never
    steep_close_angle: float | None = None
    steep_close_delay: float = 0.0
    min_fit_points: int = 6  # fit points before the catch point is trusted (4.3)
    eye_path_weight: float = 0.5  # weight of the fit in the eyes' reference (4.2.2)
    eye_path_after_points: int = 10
    planner: CatchPointParams = field(default_factory=CatchPointParams)
    post_catch: PostCatchParams = field(default_factory=PostCatchParams)
    filter_path: SecondOrderFilterParams = field(default_factory=SecondOrderFilterParams)
    # trigger offsets (4.2.1, choose): the thrower lets go 0.09-0.13 m above the
    # low point of the swing (sim.thrower), so 0.13 m fires at or just after release
    trigger_dz: float = 0.13
    trigger_dr: float = 0.10
    # "offsets": 4.2.1's test alone; "offsets_or_free_fall": also fire when the last samples fit free
    # fall toward the WAM (estimation.trigger.FlightTrigger, not in the thesis), for tosses that leave
    # too flat to rise trigger_dz above the swing's low point, and fit from the first of them
    trigger: str = "offsets"
    replan_alpha_factor: float = 0.9
    # the largest alpha a path may match (4.5.2 starts at 1; not in the thesis): near 1 the ball comes into the
    # hand slowly, along the difference of the two accelerations rather than its own velocity, and strikes a
    # closing finger tip before it is between the fingers
    alpha_max: float = 1.0
    initial_motion_time: float = 0.35  # s to the first target of 4.3
    catch_adaptation_gain: float = 5.0  # scale of the arm's adaptation gains during the catch (4.1.2)
    # the scale from the catch time on, while the hand matches and brakes with the ball (4.7); None: the
    # catch gain stays, as in the thesis (experiments.arm_control: adaptation then can shake the ball out)
    adaptation_gain_after_catch: float | None = None
    # reduce alpha (4.5.2) also to keep the cubic within the 15 m/s^2 of 5.1
    alpha_for_acceleration: bool = True
    # in the last this-much before the catch the arm keeps its path: a new cubic
    # then needs accelerations no arm has (hundreds of m/s^2) and alpha falls to 0
    final_path_hold: float = 0.08
    # where the arm waits for the toss (WAM joints); None: the twin's home pose
    home_q: tuple[float, float, float, float] | None = None
    # where the hand goes relative to the predicted catch point (WAM frame); nonzero
    # only to measure the hand's tolerance (5.3.1)
    catch_offset_wam: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # use the arm's redundant joint (the elbow's swivel, planning.hand_orientation) so the
    # ball's expected motion relative to the hand, (1 - alpha) v_catch, goes into the palm
    palm_swivel: bool = False
    swivel_max_change: float = math.inf  # rad of joint 3 per plan, from the present q3
    swivel_cost: float = 0.05  # score penalty per rad of swivel (hand_orientation.palm_posture)
    # replans move the swivel's target within swivel_max_change of the first plan's target
    # (True) or of the present posture (False)
    swivel_commit: bool = False
    swivel_limit_margin: float = 0.0  # rad kept from the joint limits by the catch posture
    # where the swivel's path leaves the joint limits: hold the last joints (False) or take
    # the minimum-norm solution and restart the swivel's path from it (True)
    swivel_min_norm_fallback: bool = False
    # limit on the commanded Cartesian acceleration, per axis (5.1: "the maximum acceleration for the WAM is
    # limited to 15 m/s^2"), and on the catch paths' plan where some alpha keeps to it (alpha_for_acceleration;
    # the second-order filter integrates the clipped acceleration). 4.3's first moves and the move home are
    # planned without it: their desired position and velocity follow the cubic, only the command is clipped
    accel_limit: float = ACCEL_LIMIT
    # while the path is held (final_path_hold), each new fit moves the held path's end point to
    # the fit's point at the frozen catch time (paths.plan_end_correction; not in the thesis),
    # until this long before the catch
    final_correction: bool = False
    correction_stop: float = 0.02  # s
    # the arm posture the forearm angle is computed for (4.6, B.2): "now", the present desired
    # posture (as the thesis), or "catch", the posture the inverse kinematics reaches at the catch
    # by following the planned path from the present one (not in the thesis)
    forearm_posture: str = "now"
    # keep turning the forearm after the close command (True) or hold it from then (False)
    forearm_until_catch: bool = False
    # the lowest the desired path of 4.7 may take the hand's grasp centre after the catch, m above
    # the foam (None: no test, as the thesis). The cubic's alpha is lowered until the hand, matching
    # the ball for 0.05 s and then braking, stops that high (planning.paths.post_catch_lowest_z), or
    # within 3 cm below a catch point lower than that. Not in the thesis; 4.7 reports the real arm's
    # deceleration running into the floor
    stop_clearance: float | None = None
    # how far the fingers open while waiting, as a fraction of their ~70 deg (2.1.3); the
    # close takes that fraction of the 0.33 s, so close_lead should too (not in the thesis)
    finger_open_fraction: float = 1.0

    def __post_init__(self) -> None:
        if self.fit not in ("parabolic", "drag"):
            raise ValueError(f"fit must be 'parabolic' or 'drag', got {self.fit!r}")
        if self.path not in ("cubic", "filter"):
            raise ValueError(f"path must be 'cubic' or 'filter', got {self.path!r}")
        for shape in (self.path_shape, self.fallback_shape):
            if shape is not None and shape not in PATH_SHAPES:
                raise ValueError(f"path shapes must be among {sorted(PATH_SHAPES)}, got {shape!r}")
        if self.triangulation not in stereo.TRIANGULATIONS:
            raise ValueError(f"triangulation must be one of {stereo.TRIANGULATIONS}, got {self.triangulation!r}")
        if self.fit_weights not in ("equal", "stereo"):
            raise ValueError(f"fit_weights must be 'equal' or 'stereo', got {self.fit_weights!r}")
        if self.fit_weights == "stereo" and self.fit != "drag":
            raise ValueError("fit_weights 'stereo' needs fit 'drag'")
        if self.colour_training not in COLOUR_TRAININGS:
            raise ValueError(f"colour_training must be one of {COLOUR_TRAININGS}, got {self.colour_training!r}")
        if self.calibration not in CALIBRATIONS:
            raise ValueError(f"calibration must be one of {CALIBRATIONS}, got {self.calibration!r}")
        if self.trigger not in TRIGGERS:
            raise ValueError(f"trigger must be one of {TRIGGERS}, got {self.trigger!r}")
        if self.fit_lift and self.fit != "drag":
            raise ValueError("fit_lift needs fit 'drag'")
        if self.forearm_posture not in ("now", "catch"):
            raise ValueError(f"forearm_posture must be 'now' or 'catch', got {self.forearm_posture!r}")
        if self.stop_clearance is not None and not self.stop_clearance >= 0.0:
            raise ValueError(f"stop_clearance must be None or >= 0 m, got {self.stop_clearance!r}")
        if not self.correction_stop > 0.0:  # a correction must end before the catch time
            raise ValueError(f"correction_stop must be > 0 s, got {self.correction_stop!r}")
        if not 0.0 < self.alpha_max <= 1.0:
            raise ValueError(f"alpha_max must lie in (0, 1], got {self.alpha_max!r}")
        if not 0.0 < self.finger_open_fraction <= 1.0:
            raise ValueError("finger_open_fraction must lie in (0, 1]")
        if self.early_close_speed is not None and not self.early_close_speed >= 0.0:
            raise ValueError(f"early_close_speed must be non-negative (or None), got {self.early_close_speed!r}")
        if self.steep_close_angle is not None and not 0.0 < self.steep_close_angle <= math.pi:
            raise ValueError(f"steep_close_angle must lie in (0, pi] rad (or be None), got {self.steep_close_angle!r}")
        if not 0.0 <= self.steep_close_delay < self.close_lead:
            raise ValueError(f"steep_close_delay must lie in [0, close_lead) s, got {self.steep_close_delay!r}")


#: A waiting pose for ``palm_swivel``: within 3 mm of the twin's home end point (WAM_HOME = (0, 0.4, 0, 1.6)) with
#: joint 3 at 2.4 rad, the forearm pointing up toward the incoming ball (hand_orientation.solve_with_swivel).
PALM_HOME_Q = (-0.5, 1.57, 2.4, 1.6)

#: the improved policy's close command: the fingers wait half open, so they close in half the Talon's 0.33 s (4.6)
IMPROVED_CLOSE_LEAD = 0.5 * DEFAULT.talon.finger_close_time
#: the least lead of a catch the improved policy plans: its close command, which ``Catcher.arm_update`` checks from
#: the arm tick after the first plan, still goes out on time (the thesis's 0.3 s, 4.4.2, is the policy ``thesis``'s).
#: It stays 0.17 s at other arm rates (--arm-hz): the close lead plus one tick of the run's own rate instead caught
#: 146 of 150 both ways at 400 Hz and 63 against 65 of 150 at 100 Hz (toss-speed band flat-12-18deg, development
#: seed 11, session 32), where two tosses judged too soon had been caught with a close up to a tick late. (That
#: 100 Hz run had the 200 Hz arm gains; with ``wam_controllers.gains_at`` the rule of now catches 128 of the 150.)
IMPROVED_MIN_LEAD = IMPROVED_CLOSE_LEAD + 1.0 / DEFAULT.rates.arm_control_hz

#: the improved policy's ``steep_close_angle``: the ball's path relative to the hand within 50 deg of the forearm axis
STEEP_CLOSE_ANGLE = math.radians(50.0)
#: and its ``steep_close_delay``: four 200 Hz arm ticks
STEEP_CLOSE_DELAY = 0.02

POLICIES: dict[str, CatchPolicy] = {
    # as written in the thesis
    "thesis": CatchPolicy("thesis"),
    # the thesis's snatching: a second-order filter to the catch point, no velocity matching (4.1.1, 5.1)
    "snatch": CatchPolicy("snatch", path="filter"),
    # the team's best (measured on toss seeds 100-139 with real eyes, 2026-12-13: 25/40 against the
    # thesis policy's 14/40): latency-aware Kalman tracking, exact focal-point offsets and two-ray
    # triangulation, the drag-aware fit (catch-point error at the close command 15 mm median against
    # 104 mm for the parabola), a catch point kept 0.45 m from the base axis (the thesis's 0.25 m
    # cylinder lets it fold the elbow to its stop while braking) and the path held for the last
    # 0.2 s (later re-plans ask for more than the arm can follow), and the arm's adaptation at its
    # nominal gains rather than 4.1.2's fivefold (133/200 against 124/200 on seeds 100-139, 200-259, 300-399).
    # Then (seeds 200-259 and 300-399, 2026-12-13, session 3): a frozen point may drift into the 0.45 m margin
    # as far as the arm's 0.25 m safety cylinder instead of sending the arm home (42/60 -> 46/60 on 200-259),
    # and the held path's end point follows the fit (final_correction) with the path held from 0.3 s
    # before the catch (133/160 against 122/160 for the 0.2 s hold without the correction); the forearm
    # angle for the posture at the catch, turned until then (oracle 97/100 against 93/100 on 300-399); the
    # fingers wait half open (35 deg, the ball still clears them by ~3 cm a side), so the close takes
    # 0.165 s, is commanded later, on a better fit, and a catch 0.2 s ahead is not too soon
    # (257/300 against 243/300 on seeds 300-599).
    # Then (session 5, seeds 300-399 and 600-799, 92 + 180 of 300 before): the boards' colour trained over the
    # flight, both cameras (colour_training "volume": the ball's lamp-side crescent keys, 94 + 181), and the eyes'
    # joint zero and gear-ratio errors fitted in the cross calibration (calibration "planar_joints": 98 + 187)
    # Then (session 6; 98 + 187 + 193 of seeds 300-399, 600-799, 800-999 before): a third of the true-flight misses
    # were balls caught and then lost as the braking hand ran its housing into the foam (4.7 reports the same of
    # the real arm); alpha is lowered until the hand can stop with its grasp centre 0.2 m above the foam
    # (stop_clearance; the housing is 0.16 m behind it): 100 + 192 + 196, true flight 191 -> 196 of 600-799
    # Then (session 7; 388 + 193 of seeds 600-999, 1000-1199 before): re-plans start from the desired state at
    # their own time, not the last tick's (Catcher._state_now: each 60 Hz re-plan had lost 5 ms, and alpha decayed
    # toward 0 even with a fixed catch point), 388 + 197; and where the cubic can match no velocity within the
    # 15 m/s^2 (alpha = 0: the ball meets a hand at rest at 4-5 m/s and slides out along the closing plates), the
    # bang-bang path, which needs the least acceleration, if it can match some (fallback_shape): 391 + 198, true
    # flight 197 of 600-799 with and without. As the only shape the bang-bang path does worse
    # (planning.paths.BangBangPath), and so does taking it wherever the cubic's alpha is below 0.3.
    # And a first catch plan that comes inside the 0.3 s hold gets its path (the catch time had frozen at the end
    # of 4.3's initial motion): 391 + 198 unchanged, 292 -> 296 of 300 on fresh campaign seed 5.
    # Then (session 8): re-plans keep the bang-bang shape once a plan took it (keep_path_shape): 392 + 198, and
    # 295 of 300 with and without on fresh campaign seed 8
    # Then (session 13, experiments.toss_speed): tosses released 12-26 deg past the low point of the swing, flatter
    # than the thesis's thrower, rise too little for 4.2.1's offsets; the free-fall test fires on them
    # (trigger="offsets_or_free_fall"). Development seed 11, 30 tosses a band: 12-18 deg 27/30, 20-26 deg 29/30;
    # where the offsets fire they fire first, so other tosses keep their lines (40 of 40 on campaign seed 11)
    # Then (session 22): a catch is too soon only when the close command could no longer go out on time: the close
    # from half open (0.165 s) plus the arm tick at which the first plan's close is checked, 0.17 s, not 0.2 s
    # (IMPROVED_MIN_LEAD). Development seed 11, 150 tosses a band: 12-18 deg 114 -> 121, 20-26 deg 129 -> 134, every
    # gain a toss judged too soon before and nothing lost; 300 tosses of the thesis's thrower keep their lines
    # Then (session 23): on flat tosses the cubic could match all of the ball's velocity (alpha 0.9-1): the ball then
    # drifts into the hand at the difference of the two accelerations and meets a closing finger tip 30-80 ms before
    # the catch time (14 of 14 such development tosses hit the hand). alpha at most 0.7 (the first try 0.656):
    # development seed 11, 150 a band, 12-18 deg 121 -> 130 and 20-26 deg 134 -> 141 (0.75: 127, 139; 0.6: 132, 142;
    # 0.5: 131, 142); 271 of 300 tosses of the thesis's thrower keep their lines, and all 300 their outcome
    # Then (session 24): of the flat tosses that passed through the fingers most came in at 3.5-5.5 m/s relative to
    # the hand (alpha near 0), and the fingers, closed on the first arm tick past the lead, up to 5 ms late, were
    # still closing. Where the ball is to meet the hand at 3.5 m/s or more, the close goes out a tick earlier
    # (early_close_speed): development seed 11, 150 a band, 12-18 deg 130 -> 141 and 20-26 deg 141 -> 144, 293 of 300
    # tosses of the thesis's thrower keep their lines and all 300 their outcome (3 m/s: 142, 144, 283 lines; 4 m/s:
    # 138, 144). Every close one tick earlier (close_lead 0.17) catches 142 and 142 but loses 3 of those 300
    # (the slow balls then meet a finger tip), and one tick later 92 of 150 at 12-18 deg
    # Then (session 27, toss-speed 3.0-3.5 m): caught at the far edge of the workspace, the stretched arm's forearm
    # points toward the ball, which comes down the fingers from their tips and strikes a closing tip ~15 ms before
    # the catch time. Development seed 11, 150 tosses: the 8 with the plan's approach (planning.talon.approach_angle)
    # within 54 deg of the forearm axis all missed, and all but 2 of the rest were caught. Closed later where it is
    # within 50 deg (steep_close_angle), 138 of 150 with the eyes -> 143 (5 ms later), 144 (10 ms), 145 (15 and
    # 20 ms); seed 10, 141 -> 141, 142, 143, 144. 20 ms (steep_close_delay), nothing lost in either band
    "improved": CatchPolicy("improved", eyes=IMPROVED_EYES, fit="drag", triangulation="rays",
                            colour_training="volume", calibration="planar_joints", stop_clearance=0.2,
                            trigger="offsets_or_free_fall",
                            fallback_shape="bang_bang", keep_path_shape=True,
                            final_path_hold=0.3, final_correction=True, catch_adaptation_gain=1.0,
                            forearm_posture="catch", forearm_until_catch=True,
                            finger_open_fraction=0.5, close_lead=IMPROVED_CLOSE_LEAD, alpha_max=0.7,
                            early_close_speed=3.5, steep_close_angle=STEEP_CLOSE_ANGLE,
                            steep_close_delay=STEEP_CLOSE_DELAY,
                            planner=CatchPointParams(limits=WorkspaceLimits(inner_radius=0.45),
                                                     frozen_limits=WorkspaceLimits(), min_lead=IMPROVED_MIN_LEAD)),
}


def policy(name: str) -> CatchPolicy:
    try:
        return POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown policy {name!r}; choose from {sorted(POLICIES)}") from None


@dataclass(frozen=True)
class Calibration:
    """The stack's FEG-to-WAM transform, p_wam = R p_feg + t (3.3), the cameras' known
    focal-point offsets (A.4) and, where the calibration estimated them, the eyes' joint
    errors (``calibration.joints``; None: the reported angles are used as they are)."""

    R: np.ndarray
    t: np.ndarray
    mount_offsets: tuple[np.ndarray, np.ndarray] | None = None
    joints: JointCorrection | None = None

    def q_true(self, q_reported) -> np.ndarray:
        """The eyes' joint angles for the geometry, from the reported ones (rad)."""
        q = np.asarray(q_reported, float)
        return q if self.joints is None else self.joints.true_from_reported(q)

    def to_wam(self, q_reported, triangulation: str, half_baseline: float) -> np.ndarray | None:
        """The WAM-frame point the eyes' reported angles look at (``stereo.triangulate_by``);
        None where the rays do not meet."""
        r = stereo.triangulate_by(triangulation, self.q_true(q_reported), half_baseline, self.mount_offsets)
        return self.R @ r.p + self.t if r.valid else None

    def aim(self, p_wam, half_baseline: float) -> np.ndarray | None:
        """The reported joint angles at which the eyes look at a WAM-frame point (eqs.
        3.23-3.25 through the offsets); None where they cannot."""
        p_feg = self.R.T @ (np.asarray(p_wam, float) - self.t)
        q = stereo.aim_general(p_feg, half_baseline, self.mount_offsets)
        if not q.valid:
            return None
        return q.q if self.joints is None else self.joints.reported_from_true(q.q)


@dataclass
class CatchLog:
    """What happened, for plots and for judging the outcome."""

    t_trigger: float | None = None
    trigger_by: str | None = None  # the trigger's test that fired (estimation.trigger)
    t_close: float | None = None
    t_catch: float | None = None  # the frozen catch time
    p_catch: np.ndarray | None = None
    v_catch: np.ndarray | None = None
    uncatchable_reason: str = ""
    t_uncatchable: float | None = None
    fit_points: int = 0
    samples: list = field(default_factory=list)  # (t, p_wam measured)
    constants: list = field(default_factory=list)  # (t, n_points, C_prb) Table 5.1
    plans: list = field(default_factory=list)  # (t, t_catch, |p_catch|, catchable) Fig. 5-9
    paths: list = field(default_factory=list)  # (t, shape, alpha) of each catch path planned (4.5.2)
    arm: list = field(default_factory=list)  # (t, p_desired, p_actual (FK of encoders), v_desired, a_desired)
    phase: list = field(default_factory=list)  # (t, phase name)


class OracleFit:
    """A stand-in for the fit that knows the ball's true path (for measuring
    what the arm and hand can do when prediction is perfect, e.g. the hand's
    tolerance, 5.3.1). It "receives" one point per camera field after the
    trigger, so the catcher's timing is the same as with real data."""

    def __init__(self, path, t_trigger: float, field_hz: float = DEFAULT.rates.camera_hz):
        self._path = path
        self.t_first = float(t_trigger)
        self.t_last = float(t_trigger)
        self._dt = 1.0 / field_hz
        self.n_points = 0

    def advance(self, t: float) -> bool:
        n = int((t - self.t_first) / self._dt) + 1 if t >= self.t_first else 0
        if n > self.n_points:
            self.n_points, self.t_last = n, self.t_first + (n - 1) * self._dt
            return True
        return False

    def predict(self, t):
        return self._path.predict(t)


class _PredictedPath:
    """The fit seen only as a ball path (``predict``), for the planners: the fit's other
    attributes (e.g. ``ParabolicFit.acceleration``) are not a path's."""

    __slots__ = ("_fit",)

    def __init__(self, fit):
        self._fit = fit

    def predict(self, t):
        return self._fit.predict(t)


class Catcher:
    """The catching sequence of Fig. 4-1 on an arm, a hand and the eyes."""

    PHASES = ("waiting", "tracking", "catching", "closing", "matching", "decelerating", "home", "done")

    def __init__(self, arm: Arm, hand: Hand, eyes: EyeSystem, calibration: Calibration,
                 arm_controller, talon_servo, pol: CatchPolicy, q_home, half_baseline: float = DEFAULT.room.half_baseline):
        self.arm, self.hand, self.eyes = arm, hand, eyes
        self.cal = calibration
        self.controller = arm_controller
        self.talon = talon_servo
        self.policy = pol
        self.q_home = np.asarray(q_home, float)
        self.half_baseline = half_baseline
        self.trigger = (TossTrigger(pol.trigger_dz, pol.trigger_dr) if pol.trigger == "offsets"
                        else FlightTrigger(pol.trigger_dz, pol.trigger_dr))
        # the samples before the one being tested, (t, p_wam, q), as far back as the trigger's flight can start
        self._before_trigger: deque = deque(maxlen=self.trigger.window - 1)
        self.fit = ParabolicFit() if pol.fit == "parabolic" else DragFit(estimate_lift=pol.fit_lift)
        self.planner = CatchPointPlanner(pol.planner)
        self.ik = CartesianJointMapper(self.q_home)
        if self.talon is not None:  # arm-only uses pass no Talon servo
            self.talon.open(pol.finger_open_fraction)  # the waiting hand shape
        self._q_d = self.q_home.copy()
        self.log = CatchLog()
        self.phase = "waiting"
        p0 = wam_kin.endpoint(self.q_home)
        self._p_d, self._v_d, self._a_d = p0.copy(), np.zeros(3), np.zeros(3)
        self._home_p = p0
        self._path: CatchPath | None = None
        self._on_catch_path = False  # whether _path ends at a catch point (_set_path)
        self._correction: CubicPath | None = None  # offset added to the held path (final_correction)
        self._filter: SecondOrderFilterPath | None = None
        self._post: PostCatchPath | None = None
        self._plan: CatchPlan | None = None
        self._forearm = 0.0
        self._eye_feed = False
        self._swivel: SwivelPath | None = None
        self._q_catch: np.ndarray | None = None  # planned posture at the catch (palm_swivel)
        self._q_forearm: np.ndarray | None = None  # the posture the forearm angle is for ("catch")
        self._qd_d = np.zeros(4)
        self._qdd_d = np.zeros(4)
        self._t_arm: float | None = None  # the last arm tick's time (arm_update)
        self._true_path = None  # use_true_positions

    # ------------------------------------------------------------ measurement
    def _triangulate(self, q: np.ndarray) -> np.ndarray | None:
        return self.cal.to_wam(q, self.policy.triangulation, self.half_baseline)

    def _information(self, q: np.ndarray) -> np.ndarray | None:
        """The triangulated point's information matrix in the WAM frame (fit_weights "stereo")."""
        pol = self.policy
        cov = stereo.point_covariance(self.cal.q_true(q), pol.fit_sigma_angle, pol.fit_sigma_floor, self.half_baseline)
        if cov is None:
            return None
        R = self.cal.R
        cov_wam = R @ cov @ R.T
        return np.linalg.inv(0.5 * (cov_wam + cov_wam.T))

    def use_true_positions(self, path) -> None:
        """Feed the fit the ball's true position at each stereo sample's time from the release
        on (``path.predict``, ``path.t[0]`` the release), instead of the triangulated one (the
        trigger gets the same points): the eyes and their timing stay as they are. For the
        estimation budget (``experiments.estimation_budget``), never for a real catcher."""
        self._true_path = path

    def use_oracle(self, path, t_trigger: float) -> None:
        """Replace the eyes and the fit by the ball's true path (see OracleFit)."""
        self.fit = OracleFit(path, t_trigger)
        self.log.t_trigger, self.log.trigger_by = float(t_trigger), "oracle"

    def _take_samples(self, t: float) -> bool:
        """Triangulate the eyes' new stereo samples; True when the fit changed."""
        if isinstance(self.fit, OracleFit):
            self.eyes.pop_samples()
            changed = self.fit.advance(t)
            if changed and self.phase == "waiting":  # the true flight's "trigger": as the eyes' below
                self._set_phase(t, "tracking")
                self._set_arm_adaptation(self.policy.catch_adaptation_gain)  # large gains for the catch (4.1.2)
            self.log.fit_points = self.fit.n_points
            return changed
        changed = False
        for s in self.eyes.pop_samples():
            p = self._triangulate(s.q)
            if p is None:
                continue
            if self._true_path is not None and s.t >= self._true_path.t[0]:
                p = np.asarray(self._true_path.predict(s.t)[0], float)
            if self.log.t_trigger is None:
                if self.trigger.update(s.t, p):
                    self.log.t_trigger, self.log.trigger_by = s.t, self.trigger.fired_by
                    self._set_phase(t, "tracking")
                    self._set_arm_adaptation(self.policy.catch_adaptation_gain)  # large gains for the catch (4.1.2)
                    # a trigger that saw free fall over several samples hands them all to the fit
                    for ts, ps, qs in self._before_trigger:
                        if ts >= self.trigger.t_flight_start:
                            changed |= self._fit_sample(ts, ps, qs)
                    self._before_trigger.clear()
                else:
                    self._before_trigger.append((s.t, p, s.q))
                    continue
            changed |= self._fit_sample(s.t, p, s.q)
        if changed:
            self.log.fit_points = self.fit.n_points
            if isinstance(self.fit, ParabolicFit):
                C = self.fit.constants_about(self.fit.t_first)
            else:
                C = self.fit.parabolic.constants_about(self.fit.t_first)
            self.log.constants.append((t, self.fit.n_points, C))
        return changed

    def _fit_sample(self, t_s: float, p: np.ndarray, q) -> bool:
        """Log one free-flight sample and add it to the fit; True when the fit took it."""
        if self.log.t_catch is not None and t_s > self.log.t_catch:
            return False  # the free flight ends at the catch
        self.log.samples.append((t_s, p))
        if self.fit.n_points and t_s <= self.fit.t_last:
            return False
        if self.policy.fit_weights == "stereo":
            info = self._information(q)
            if info is None:
                return False
            self.fit.update(t_s, p, info)
        else:
            self.fit.update(t_s, p)
        return True

    def _ball_path(self) -> "_PredictedPath":
        return _PredictedPath(self.fit)

    # ---------------------------------------------------------------- phases
    def _set_arm_adaptation(self, scale: float) -> None:
        """Scale the arm controller's adaptation gains, if it adapts (PD does not)."""
        if hasattr(self.controller, "set_adaptation_gain"):
            self.controller.set_adaptation_gain(scale)

    def _set_phase(self, t: float, name: str) -> None:
        self.phase = name
        self.log.phase.append((t, name))

    def _go_home(self, t: float, reason: str) -> None:
        self.log.uncatchable_reason = reason
        self.log.t_uncatchable = t
        self._set_path(CubicPath.build(t, *self._state_now(t), t + 0.8, self._home_p, np.zeros(3)))
        self._set_phase(t, "home")

    def _plan_catch(self, t: float) -> None:
        pol = self.policy
        if pol.final_correction and self.planner.frozen_time is None and self._on_catch_path \
                and self._plan is not None and self._plan.t_catch <= t + pol.final_path_hold:
            # once the catch path is held its end time is the catch time (final_correction)
            self.planner.freeze(self._path.t2)
        plan = self.planner.plan(self._ball_path(), t, self.fit.t_first)
        self.log.plans.append((t, plan.t_catch, None if plan.p_catch is None else float(np.linalg.norm(plan.p_catch)),
                               plan.catchable))
        if not plan.catchable:
            # 4.4.2 sends the arm home. Before its first catch plan the arm takes a verdict only from a fit of
            # twice the points a plan needs: until then it keeps 4.3's motion and waits for the next fit
            if self.phase in ("catching", "closing") or self.fit.n_points >= 2 * pol.min_fit_points:
                self._go_home(t, plan.reason)
            return
        self._plan = plan
        # the path is held in the last final_path_hold, but a first catch plan that comes that late still
        # gets its path: holding the initial motion's would freeze the catch time at that path's end
        if pol.path == "cubic" and (plan.t_catch > t + pol.final_path_hold or not self._on_catch_path):
            self._set_path(self._path_to(t, plan.t_catch, plan.p_catch, plan.v_catch), to_catch=True)
            self.log.paths.append((t, self._path.shape, self._path.alpha))
            if pol.palm_swivel:
                self._plan_swivel(t, plan)
        elif pol.path == "cubic" and pol.final_correction and self._path is not None \
                and self._path.t2 - t >= pol.correction_stop:
            self._correct_end(t, plan.p_catch)
        elif pol.path == "filter" and self._filter is None:
            self._filter = SecondOrderFilterPath(pol.filter_path, t, *self._state_now(t))
        if self.phase == "tracking":
            self._set_phase(t, "catching")

    def _state_now(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The desired (p, v) at t, where a path planned now starts (p(t1), v(t1) of 4.5.2): the present
        path sampled at t. The state of the last tick is a tick (5 ms) old, and a path planned from it
        at t loses that time at every re-plan: on toss 764 with the true flight and a fixed catch point,
        the cubic's alpha fell with each 60 Hz re-plan, from 0.66 to 0 in 0.12 s."""
        if self._path is None or self._filter is not None or self.phase in ("matching", "decelerating"):
            return self._p_d, self._v_d
        p, v, _ = self._planned(t)
        return p, (v if t <= self._path.t2 else np.zeros(3))

    def _set_path(self, path: CatchPath, to_catch: bool = False) -> None:
        """Follow ``path`` from now; ``to_catch``: it ends at a catch point (not home, not 4.3's first target)."""
        self._path, self._correction, self._on_catch_path = path, None, to_catch

    def _planned(self, t: float):
        """The cubic's desired (p, v, a) at t (held at its end), with the end-point correction."""
        p, v, a = self._path.sample(min(t, self._path.t2))
        c = self._correction
        if c is not None:
            dp, dv, da = c.sample(min(t, c.t2))
            p = p + dp
            if t < c.t2:
                v, a = v + dv, a + da
        return p, v, a

    def _posture_at(self, t: float, t_catch: float, step: float = 0.025) -> np.ndarray:
        """The desired joints at ``t_catch``: the inverse kinematics (the mapper's Newton on the
        position from the last solution, minimum-norm) run along the planned path from now."""
        q = self._q_d.copy()
        n = max(1, math.ceil((t_catch - t) / step))
        for k in range(1, n + 1):
            p, _, _ = self._planned(t + (t_catch - t) * k / n)
            q_k, ok = joint_position_for(q, p, q)
            if not ok:
                break
            q = q_k
        return q

    def _correct_end(self, t: float, p_catch) -> None:
        """Move the held path's end point to the fit's latest catch point (final_correction)."""
        path, c = self._path, self._correction
        target = np.asarray(p_catch) + np.asarray(self.policy.catch_offset_wam) - path.sample(path.t2)[0]
        d1, w1, _ = c.sample(t) if c is not None else (np.zeros(3), np.zeros(3), None)
        self._correction = plan_end_correction(t, d1, w1, path.t2, target, self.policy.accel_limit)

    def _path_to(self, t: float, t2: float, p2, v2) -> CatchPath:
        """The path (the cubic of eqs. 4.6-4.11, or the policy's shapes) from the desired state now to
        (p2, alpha v2) at t2 (4.5.2)."""
        pol = self.policy
        shape, fallback = pol.path_shape, pol.fallback_shape
        if pol.keep_path_shape and self._on_catch_path and fallback is not None and self._path.shape == fallback:
            shape, fallback = fallback, shape
        return plan_catch_path(t, *self._state_now(t), t2, np.asarray(p2) + np.asarray(pol.catch_offset_wam), v2,
                               pol.planner.limits, alpha_factor=pol.replan_alpha_factor,
                               alpha_max=pol.alpha_max,
                               accel_limit=pol.accel_limit if pol.alpha_for_acceleration else None,
                               accept=None if pol.stop_clearance is None else self._stops_clear,
                               shape=shape, fallback_shape=fallback)

    def _stops_clear(self, path: CatchPath) -> bool:
        """Whether the hand, meeting the ball as ``path`` ends, stops after the catch (4.7) no lower
        than ``stop_clearance`` above the foam, or than 3 cm below a catch point lower than that."""
        pol = self.policy
        p2, v2, _ = path.sample(path.t2)
        z_min = min(pol.post_catch.floor_z + pol.stop_clearance, float(p2[2]) - 0.03)
        if p2[2] + min(float(v2[2]), 0.0) * 0.3 >= z_min + 0.5:  # far above: no need to follow it
            return True
        return post_catch_lowest_z(self._ball_path(), path.t2, p2, v2, pol.post_catch) >= z_min

    def _relative_velocity(self, plan: CatchPlan) -> np.ndarray:
        """The ball's expected velocity relative to the hand at the catch, (1 - alpha) v_catch (4.5.2)."""
        alpha = self._path.alpha if self._path is not None else 0.0
        return (1.0 - alpha) * np.asarray(plan.v_catch, float)

    def _plan_swivel(self, t: float, plan: CatchPlan) -> None:
        """Posture at the catch with the forearm against the relative velocity, and the swivel's
        path to it (planning.hand_orientation)."""
        pol = self.policy
        seed = self._q_catch if pol.swivel_commit and self._q_catch is not None else self._q_d
        pp = palm_posture(plan.p_catch, self._relative_velocity(plan), seed,
                          swivel_cost=pol.swivel_cost, max_swivel_change=pol.swivel_max_change,
                          limit_margin=pol.swivel_limit_margin)
        if not pp.valid:
            return
        self._q_catch = pp.q
        self._swivel = SwivelPath.build(t, float(self._q_d[2]), float(self._qd_d[2]), plan.t_catch, float(pp.q[2]))

    def _joint_desired(self, t: float):
        """The inverse kinematics: minimum-norm (CartesianJointMapper), or with the swivel's path."""
        if self._swivel is None:
            jd = self.ik.update(t, self._p_d, self._v_d, self._a_d)
            q, qd, qdd = jd.q, jd.qd, jd.qdd
        else:
            dt = 0.0 if self._t_arm is None else t - self._t_arm
            seed = self._q_d + dt * self._qd_d + 0.5 * dt * dt * self._qdd_d
            jd = joint_desired_with_swivel(self._p_d, self._v_d, self._a_d, self._swivel.sample(t), seed)
            if jd.success:
                q, qd, qdd = jd.q, jd.qd, jd.qdd
            elif not self.policy.swivel_min_norm_fallback:  # hold where the arm was asked to be
                q, qd, qdd = self._q_d, np.zeros(4), np.zeros(4)
            else:
                # the swivel's path leaves the joint limits here: minimum norm for this tick,
                # and the swivel's path restarts from where that leaves joint 3
                mn = cartesian_to_joint_desired(self._q_d, self._p_d, self._v_d, self._a_d, seed)
                q, qd, qdd = mn.q, mn.qd, mn.qdd
                sw = self._swivel
                if t < sw.t2 - 1e-3:
                    self._swivel = SwivelPath.build(t, float(q[2]), float(qd[2]), sw.t2, sw.sample(sw.t2)[0])
                else:
                    self._swivel = SwivelPath.build(t, float(q[2]), 0.0, t + 1e-3, float(q[2]))
        self._qd_d, self._qdd_d = np.asarray(qd, float), np.asarray(qdd, float)
        return np.asarray(q, float), self._qd_d, self._qdd_d

    def _post_catch_path(self, t_catch: float) -> PostCatchPath:
        """4.7 from the catch time: the hand takes the ball's acceleration for the matching time
        ("the WAM achieves the same -9.81 m/s^2 acceleration as the object") from its own
        desired state at the catch, then brakes. With alpha = 1 that is the ball's own path;
        with alpha < 1 the desired velocity does not jump to the ball's, which no arm follows."""
        if self._path is not None and self.policy.path == "cubic":
            p, v, _ = self._planned(t_catch)
            p = p + v * max(0.0, t_catch - self._path.t2)
        else:
            p, v = self._p_d, self._v_d
        # the fit as it stands at the catch: samples taken before the catch time still arrive for a
        # latency after it, and a path that read the live fit would jump with them while matching,
        # then jump back where braking starts from the state the path was built with
        return PostCatchPath(_PredictedPath(copy.deepcopy(self.fit)), t_catch, self.policy.post_catch,
                             hand_state=(p, v))

    def _initial_motion(self, t: float) -> None:
        """4.3: with little data, start toward the peak of the toss (gravity assumed). Both ways of
        catching take it: Fig. 4-1 starts it at the trigger, and 5.1's snatching attempt has its
        largest tracking error "during the initial motion"."""
        if self.fit.n_points < 2:
            return
        p0, v0 = self.fit.predict(t)
        t_peak = t + max(0.0, v0[2] / GRAVITY)
        p_peak, _ = self.fit.predict(t_peak)
        target = self._into_workspace(p_peak)
        self._set_path(CubicPath.build(t, *self._state_now(t), t + self.policy.initial_motion_time, target,
                                       np.zeros(3)))

    def _into_workspace(self, p: np.ndarray) -> np.ndarray:
        lim = self.policy.planner.limits
        p = np.asarray(p, float).copy()
        r_xy = math.hypot(p[0], p[1])
        if r_xy < lim.inner_radius + 0.05:
            s = (lim.inner_radius + 0.05) / max(r_xy, 1e-6)
            p[:2] *= s
        p[2] = float(np.clip(p[2], lim.z_min + 0.1, lim.z_max - 0.1))
        n = np.linalg.norm(p)
        if n > 0.85 * lim.outer_radius:
            p *= 0.85 * lim.outer_radius / n
        return p

    # ------------------------------------------------------------ the blocks
    def arm_update(self, t: float) -> None:
        """The 200 Hz arm block: estimation, planning, path, inverse kinematics, control."""
        pol = self.policy
        changed = self._take_samples(t)

        if self.phase == "tracking":
            if changed and self.fit.n_points >= pol.min_fit_points:
                self._plan_catch(t)
            elif changed:  # snatching too: its algorithms are catching's but for the path to the catch point (4.1.1)
                self._initial_motion(t)
        elif self.phase in ("catching", "closing"):
            if changed:
                self._plan_catch(t)
            plan = self._plan
            if self.phase == "catching" and plan is not None and t >= plan.t_catch - self._close_lead(t, plan):
                self.planner.freeze(plan.t_catch)
                self.log.t_close, self.log.t_catch = t, plan.t_catch
                self.talon.close(t)
                self._set_phase(t, "closing")
            if self.phase == "closing" and plan is not None and t >= plan.t_catch:
                self.log.p_catch, self.log.v_catch = plan.p_catch, plan.v_catch
                self._post = self._post_catch_path(plan.t_catch)
                self._set_phase(t, "matching")
                if pol.adaptation_gain_after_catch is not None:
                    self._set_arm_adaptation(pol.adaptation_gain_after_catch)
        elif self.phase == "matching" and t >= self.log.t_catch + pol.post_catch.match_duration:
            self._set_phase(t, "decelerating")

        # feed the fitted path back into the eyes' trackers (4.2.2)
        if not self._eye_feed and self.fit.n_points >= pol.eye_path_after_points and pol.eye_path_weight > 0:
            R, tv = self.cal.R, self.cal.t
            self.eyes.set_path_prediction(aim_path_in_joint_space(self.fit.predict, R, tv), pol.eye_path_weight)
            self._eye_feed = True

        # the desired Cartesian state now
        if self.phase in ("matching", "decelerating") and self._post is not None:
            p_d, v_d, a_d = self._post.sample(t)
        elif self.phase in ("catching", "closing") and pol.path == "filter" and self._filter is not None \
                and self._plan is not None:
            hand_ball = float(np.linalg.norm(self._p_d - self.fit.predict(t)[0]))
            target = np.asarray(self._plan.p_catch) + np.asarray(pol.catch_offset_wam)  # as the cubic's end (_path_to)
            p_d, v_d, a_d = self._filter.update(t, target, self._plan.v_catch, hand_ball)
        elif self._path is not None:
            p_d, v_d, a_d = self._planned(t)
            if t > self._path.t2:
                v_d, a_d = v_d * 0.0, a_d * 0.0
        else:
            p_d, v_d, a_d = self._p_d, np.zeros(3), np.zeros(3)
        a_d = clamp_acceleration(a_d, pol.accel_limit)
        self._p_d, self._v_d, self._a_d = np.asarray(p_d, float), np.asarray(v_d, float), a_d

        q_d, qd_d, qdd_d = self._joint_desired(t)
        self._q_d = q_d
        s = self.arm.read()
        self.arm.command(self.controller.step(t, s.q, s.qd, q_d, qd_d, qdd_d))

        # the Talon: fingers across the ball's path (4.6), from the catch velocity
        turning = ("catching", "closing") if pol.forearm_until_catch else ("catching",)
        if self.phase in turning and self._plan is not None and self._plan.v_catch is not None:
            if self._q_catch is None and pol.forearm_posture == "catch" and self._path is not None \
                    and pol.path == "cubic" and (changed or self._q_forearm is None):
                self._q_forearm = self._posture_at(t, self._plan.t_catch)
            self._forearm = forearm_angle(self._hand_posture(), self._plan.v_catch, fallback=self._forearm)
            self.talon.set_forearm(self._forearm)
        self.log.arm.append((t, self._p_d.copy(), wam_kin.endpoint(s.q), self._v_d.copy(), self._a_d.copy()))
        self._t_arm = t

    def _hand_posture(self) -> np.ndarray:
        """The arm posture the Talon's angles are worked out for (4.6): the swivel's planned posture at
        the catch (``palm_swivel``), else the one the forearm was last turned for (``forearm_posture``
        "catch"), else the present desired posture (B.2)."""
        if self._q_catch is not None:
            return self._q_catch
        return self._q_forearm if self._q_forearm is not None else self._q_d

    def _close_lead(self, t: float, plan: CatchPlan) -> float:
        """How long before the catch time the close command is due at this arm tick (4.6): the policy's
        lead; ``steep_close_delay`` less when the ball is to come down the fingers (``steep_close_angle``);
        else, with ``early_close_speed``, one arm tick more when the ball is to meet the hand that fast."""
        pol = self.policy
        if self._t_arm is None or (pol.early_close_speed is None and pol.steep_close_angle is None):
            return pol.close_lead
        v_rel = self._relative_velocity(plan)
        if pol.steep_close_angle is not None:
            if approach_angle(self._hand_posture(), v_rel) < pol.steep_close_angle:
                return pol.close_lead - pol.steep_close_delay
        if pol.early_close_speed is not None and float(np.linalg.norm(v_rel)) >= pol.early_close_speed:
            return pol.close_lead + (t - self._t_arm)
        return pol.close_lead

    def hand_update(self, t: float) -> None:
        """The 400 Hz Talon set-point block."""
        self.talon.update(t)

