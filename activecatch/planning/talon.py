"""Talon forearm orientation and finger-closing time (thesis 4.6, B.2).

Conventions (the twin's Talon, activecatch/models/talon.xml):

* the forearm (supination/pronation) joint turns the palm about +z of WAM
  frame 4 (the forearm axis, pointing from the elbow to the hand), right-handed;
* at forearm angle 0 the fingers close along x of frame 4; at angle theta_f
  they close along c_ee = (cos theta_f, sin theta_f, 0) in frame 4, i.e.
  c_wam = R_wam_ee @ c_ee, R_wam_ee the rotation of frame 4 from Table B.1
  (ERRATA: B.12 is garbled, so it comes from the DH table, kinematics.wam).

The catch velocity is taken into frame 4, v_ee = R_wam_ee^T v_wam (B.13), and
projected on its x-y plane; B.14 gives its angle phi = atan2(v_y4, v_x4) from
x4. The thesis sets the forearm to phi for a hand whose fingers close across
its x axis; in the twin's convention the closing direction must be
perpendicular to the projection, so theta_f = phi + pi/2. The closing
direction is symmetric (two opposed fingers), so theta_f is folded by pi into
the forearm's range [-pi/2, pi/2] (2.1.3). Then c_wam . v_wam = 0 exactly: c
has no z4 part and is normal to the projected velocity.
"""

from __future__ import annotations

import math

import numpy as np

from activecatch.checks import finite_vector
from activecatch.config import DEFAULT
from activecatch.kinematics.wam import endpoint_pose


def fold_half_turn(theta: float) -> float:
    """Fold an angle by multiples of pi into [-pi/2, pi/2] (the closing
    direction of opposed fingers is unchanged by a half turn)."""
    return math.remainder(float(theta), math.pi)


def velocity_in_hand_frame(q_wam, v_wam) -> np.ndarray:
    """B.13: the catch velocity in WAM frame 4 (the end-effector frame),
    v_ee = R_wam_ee^T v_wam. The last answer is kept: the catcher asks at 200 Hz
    for a catch posture and velocity that change only with a new plan."""
    global _LAST_V_EE
    q = finite_vector(q_wam, 4, "q_wam")
    v = finite_vector(v_wam, 3, "v_wam")
    key = q.tobytes() + v.tobytes()
    last = _LAST_V_EE
    if last[0] == key:
        return last[1].copy()
    _, R_wam_ee = endpoint_pose(q)
    v_ee = R_wam_ee.T @ v
    _LAST_V_EE = (key, v_ee.copy())
    return v_ee


#: (q and v's bytes, v_ee) of the last ``velocity_in_hand_frame``
_LAST_V_EE: tuple = (None, None)


def approach_angle(q_wam, v_rel_wam) -> float:
    """The angle (rad, in [0, pi]) between the ball's motion relative to the hand, ``v_rel_wam``
    (WAM frame), and the way into the palm, -z of frame 4 (B.13): 0 for a ball coming down the
    fingers from their tips, pi/2 for one coming in from the side, across the finger plates'
    width. Not in the thesis."""
    v_ee = velocity_in_hand_frame(q_wam, v_rel_wam)
    return math.atan2(math.hypot(v_ee[0], v_ee[1]), -v_ee[2])


def forearm_angle(q_wam, v_wam, *, min_projected_speed: float = 1e-3, fallback: float = 0.0) -> float:
    """Desired Talon forearm angle (rad, in [-pi/2, pi/2]) so the fingers close
    perpendicular to the ball's velocity v_wam at arm posture q_wam (4.6, B.14,
    twin convention of the module docstring).

    When the velocity's projection on the hand's x-y plane is below
    ``min_projected_speed`` (ball arriving along the forearm axis) every angle
    closes perpendicular to it and ``fallback`` is returned (folded).
    """
    v_ee = velocity_in_hand_frame(q_wam, v_wam)
    if math.hypot(v_ee[0], v_ee[1]) < min_projected_speed:
        return fold_half_turn(fallback)
    phi = math.atan2(v_ee[1], v_ee[0])  # B.14, angle of the projection from x4
    return fold_half_turn(phi + 0.5 * math.pi)


def closing_direction_wam(q_wam, forearm: float) -> np.ndarray:
    """Unit direction along which the fingers close, in the WAM frame, for arm
    posture q_wam and forearm angle ``forearm`` (rad)."""
    q = finite_vector(q_wam, 4, "q_wam")
    if not math.isfinite(forearm):
        raise ValueError("forearm angle must be finite")
    _, R_wam_ee = endpoint_pose(q)
    return R_wam_ee @ np.array([math.cos(forearm), math.sin(forearm), 0.0])


def close_command_time(t_catch: float, close_lead: float = DEFAULT.talon.finger_close_time) -> float:
    """Time to issue the close command: t_catch - close_lead (0.33 s, the
    Talon's open-to-closed time, 4.6). The catch time is frozen from then on."""
    if not (math.isfinite(t_catch) and math.isfinite(close_lead) and close_lead >= 0.0):
        raise ValueError("t_catch must be finite and close_lead finite and non-negative")
    return float(t_catch) - float(close_lead)


def should_close(t_now: float, t_catch: float, close_lead: float = DEFAULT.talon.finger_close_time) -> bool:
    """Whether the close command is due at t_now for a catch at t_catch (4.6)."""
    return float(t_now) >= close_command_time(t_catch, close_lead)
