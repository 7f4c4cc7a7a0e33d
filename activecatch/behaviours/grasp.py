"""The grasp sequence of Fig. 3-12 (3.5) for one object on the floor.

Given the object's position (and, for an elongated object, its major axis)
from the eyes, the arm moves 0.2 m above it, the Talon turns its forearm so
that the fingers close across the major axis, the arm descends completely
onto the object, the fingers close while the arm rises slowly (so the finger
tips slide along the foam and under the object, 3.5), the arm lifts to two
feet (0.61 m) above the floor and the grasp is verified; a dynamic weighing
compares the joint torques of a fixed test motion with and without the
object (3.5: "relative measures of the weight"); the arm carries the object
above a bin and opens.

Project decisions where the thesis is silent:

* Poses: the 4-joint arm cannot set the tool's orientation, so ``tool_down_ik``
  spends the redundant degree of freedom making the forearm as vertical as it
  can (a weighted least-squares solve: position first, then the tilt of
  frame 4's z from straight down). Over the floor annulus used here the tilt
  is 3-30 deg.
* Paths: straight Cartesian lines sampled every 2 cm and solved by
  ``tool_down_ik`` (warm started), followed in time with a minimum-jerk
  profile; long transfers interpolate in joint space between two solutions.
* Control: joint PD with the CAD gravity model (``WamPDController``) at the
  arm rate (200 Hz, 2.2); the Talon's ``TalonServo`` at 400 Hz on the
  device's 2 kHz servo.
* Weighing: the same up-and-down test motion at a fixed pose is run once
  with the closed, empty hand (the baseline) and once per object. The
  torque difference is fitted as dtau = J^T m (a_d + g z) by least squares
  over the motion, J the end point's positional Jacobian: the mass comes in
  kilograms, but is only as good as the PD's tracking (a relative measure).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from activecatch.config import DEFAULT
from activecatch.control.talon_servo import TalonServo
from activecatch.kinematics.wam import endpoint_jacobian, endpoint_pose

G = 9.81
LOWER = np.array(DEFAULT.wam.lower, dtype=float)
UPPER = np.array(DEFAULT.wam.upper, dtype=float)
#: Heights of the sequence (3.5): above the object before descending, and the
#: lift "two feet above the foam".
APPROACH_HEIGHT = 0.20  # m above the grasp point
LIFT_HEIGHT = 0.61  # m above the floor (2 ft)
#: Grasp point below the object's centre, m (choose: the fingers' tips reach under it).
GRASP_DEPTH = 0.005
#: Rise while the fingers close, m and s (choose: the close takes 0.33 s, 2.1.3).
CLOSE_RISE = 0.03
CLOSE_TIME = 0.6
#: Height of the release above the floor over a bin, m (choose: inside the 0.14 m walls' reach).
DROP_HEIGHT = 0.32
#: Fixed pose of the weighing motion, WAM frame, m (choose: over the thrower's side, clear of the floor).
P_WEIGH_WAM = np.array([-0.45, 0.0, -0.05])
#: A grasp counts as lifted when the object's centre is this high, m (choose).
LIFTED_Z = 0.3


def tool_down_ik(p_wam, q_seed, tilt_weight: float = 0.01, seeds=()) -> tuple[np.ndarray, float, float]:
    """Joint angles putting the end point at ``p_wam`` with the forearm as near
    straight down as the 4 joints allow. Returns (q, position error m, tilt rad)."""
    p = np.asarray(p_wam, float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError("p_wam must be a finite 3-vector")
    down = np.array([0.0, 0.0, -1.0])

    def resid(q):
        pe, R = endpoint_pose(q)
        return np.concatenate([pe - p, tilt_weight * (R[:, 2] - down)])

    best = None
    for s in (np.asarray(q_seed, float), *seeds, np.array([math.atan2(p[1], p[0]) + math.pi, 1.0, 0.0, 1.4])):
        s = np.clip(np.asarray(s, float), LOWER + 1e-6, UPPER - 1e-6)
        s[0] = (s[0] + math.pi) % (2 * math.pi) - math.pi if abs(s[0]) > UPPER[0] else s[0]
        s = np.clip(s, LOWER + 1e-6, UPPER - 1e-6)
        r = least_squares(resid, s, bounds=(LOWER, UPPER), xtol=1e-10, ftol=1e-12)
        if best is None or r.cost < best.cost - 1e-12:
            best = r
    q = best.x
    pe, R = endpoint_pose(q)
    return q, float(np.linalg.norm(pe - p)), float(math.acos(np.clip(-R[2, 2], -1.0, 1.0)))


def forearm_angle(R_wam_ee, axis_wam) -> float:
    """Talon forearm angle (within +-90 deg) that makes the fingers close across
    the object's major axis (3.5): the fingers close along the palm's x axis,
    palm = frame 4 turned by the forearm angle about its z, so the closing
    direction cos(t) x4 + sin(t) y4 is made normal to the axis."""
    R = np.asarray(R_wam_ee, float)
    a = np.asarray(axis_wam, float)
    if R.shape != (3, 3) or a.shape != (3,) or not np.all(np.isfinite(a)) or np.linalg.norm(a) < 1e-9:
        raise ValueError("need a 3x3 rotation and a non-zero finite axis")
    xa, ya = float(R[:, 0] @ a), float(R[:, 1] @ a)
    if math.hypot(xa, ya) < 1e-9:  # the axis along the forearm: any angle closes across it
        return 0.0
    t = math.atan2(-xa, ya)
    if t > math.pi / 2:
        t -= math.pi
    elif t < -math.pi / 2:
        t += math.pi
    return t


def _min_jerk(s: float) -> tuple[float, float, float]:
    s = min(max(s, 0.0), 1.0)
    return (10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4, 60 * s - 180 * s**2 + 120 * s**3)


@dataclass
class JointPath:
    """Joint waypoints (K, 4) followed from ``t0`` for ``duration`` with a
    minimum-jerk time scaling of the path parameter (piecewise-linear in
    the waypoints); ``sample(t)`` gives (q_d, qd_d, qdd_d)."""

    q: np.ndarray
    t0: float
    duration: float

    def sample(self, t: float):
        s, sd, sdd = _min_jerk((t - self.t0) / self.duration)
        sd, sdd = sd / self.duration, sdd / self.duration**2
        k = len(self.q) - 1
        if k == 0:
            return self.q[0].copy(), np.zeros(4), np.zeros(4)
        u = s * k
        i = min(int(u), k - 1)
        w = u - i
        dq = (self.q[i + 1] - self.q[i]) * k
        return self.q[i] + w * (self.q[i + 1] - self.q[i]), dq * sd, dq * sdd

    def end(self) -> float:
        return self.t0 + self.duration


@dataclass
class GraspResult:
    """Outcome of one attempt: ``cause`` names the failed phase (None on success)."""

    lifted: bool = False
    placed: bool = False
    cause: str | None = None
    forearm: float = float("nan")
    mass_estimate: float = float("nan")
    phases: list = field(default_factory=list)  # (name, t_start, t_end, ok)


class GraspController:
    """The arm and hand blocks of the grasp sequence on a twin-like robot
    (``arm`` and ``hand`` devices, a ``loop`` with ``add_block``/``run_until``).

    ``object_height`` tells how high the object's centre lies; ``truth``
    (optional callable -> object centre in the world) is the check of the
    lift in the twin; without it the lift is judged by the caller."""

    def __init__(self, twin, arm_controller, config=DEFAULT):
        self.twin = twin
        self.room = config.room
        self.ctrl = arm_controller
        self.hand = TalonServo(twin.hand, device_servo=True)
        q0 = twin.arm.read().q
        self.path = JointPath(np.array([q0]), twin.time, 1e-3)
        self.record: list | None = None  # (t, q, tau, a_d_wam) while weighing
        twin.loop.add_block("grasp_arm", config.rates.arm_control_hz, self._arm_tick)
        twin.loop.add_block("grasp_hand", config.rates.eye_control_hz, self.hand.update)
        self.baseline: list | None = None

    # --- blocks -------------------------------------------------------------------------
    def _arm_tick(self, t: float) -> None:
        s = self.twin.arm.read()
        q_d, qd_d, qdd_d = self.path.sample(t)
        tau = self.ctrl.step(t, s.q, s.qd, q_d, qd_d, qdd_d)
        self.twin.arm.command(tau)
        if self.record is not None:
            self.record.append((t, s.q.copy(), np.asarray(tau, float).copy(), q_d, qd_d, qdd_d))

    # --- motions -------------------------------------------------------------------------
    def _q_now_desired(self) -> np.ndarray:
        return self.path.sample(self.twin.time)[0]

    def line_to(self, p_wam, speed: float = 0.25, min_time: float = 0.4, step: float = 0.02) -> np.ndarray:
        """Straight end-point line from the present set point to ``p_wam``."""
        q_start = self._q_now_desired()
        p_start = endpoint_pose(q_start)[0]
        p_end = np.asarray(p_wam, float)
        n = max(1, int(math.ceil(np.linalg.norm(p_end - p_start) / step)))
        qs, q = [q_start], q_start
        for k in range(1, n + 1):
            q, err, _ = tool_down_ik(p_start + (p_end - p_start) * k / n, q, seeds=())
            qs.append(q)
        self.path = JointPath(np.array(qs), self.twin.time, max(min_time, np.linalg.norm(p_end - p_start) / speed))
        return q

    def joint_to(self, q_goal, duration: float) -> None:
        self.path = JointPath(np.array([self._q_now_desired(), np.asarray(q_goal, float)]), self.twin.time, duration)

    def settle(self, tol: float, timeout: float) -> bool:
        """Run until the path ends and the end point is within ``tol`` of its set point."""
        t_end = self.path.end()
        p_goal = endpoint_pose(self.path.q[-1])[0]
        deadline = t_end + timeout

        def done():
            if self.twin.time < t_end:
                return False
            return np.linalg.norm(endpoint_pose(self.twin.arm.read().q)[0] - p_goal) < tol

        self.twin.loop.run_until(deadline, stop=done)
        return done()

    def wait(self, dt: float) -> None:
        self.twin.loop.run_until(self.twin.time + dt)

    # --- weighing ------------------------------------------------------------------------
    def weigh_motion(self, q_weigh, amplitude: float = 0.08, duration: float = 0.8) -> list:
        """Move to ``q_weigh``, then up ``amplitude`` and back, recording torques."""
        self.joint_to(q_weigh, 1.0)
        self.settle(0.01, 1.0)
        self.wait(0.3)
        p0 = endpoint_pose(q_weigh)[0]
        q_up, _, _ = tool_down_ik(p0 + [0.0, 0.0, amplitude], q_weigh)
        self.record = []
        self.path = JointPath(np.array([q_weigh, q_up]), self.twin.time, duration / 2)
        self.wait(duration / 2)
        self.path = JointPath(np.array([q_up, q_weigh]), self.twin.time, duration / 2)
        self.wait(duration / 2 + 0.1)
        rec, self.record = self.record, None
        return rec

    @staticmethod
    def mass_from(rec, baseline) -> float:
        """Least-squares payload mass from dtau = J^T m (a_d + g z) (module docstring)."""
        n = min(len(rec), len(baseline))
        num = den = 0.0
        for (t, q, tau, q_d, qd_d, qdd_d), (_, _, tau0, *_r) in zip(rec[:n], baseline[:n]):
            J = endpoint_jacobian(q_d)
            a = J @ qdd_d  # the path's end-point acceleration (the Jdot qd term is small here)
            f = J.T @ (a + np.array([0.0, 0.0, G]))
            num += float(f @ (tau - tau0))
            den += float(f @ f)
        return num / den if den > 0 else float("nan")

    # --- the sequence --------------------------------------------------------------------
    def grasp(self, p_obj_world, axis_world=None, object_height: float = 0.03, truth=None,
              verify=None, descend_tol: float = 0.02) -> GraspResult:
        """Fig. 3-12 from "move above" to "verify" for one object; the hand ends
        closed and lifted 0.61 m. Every phase has a timeout.

        ``verify`` (optional callable -> bool, e.g. the eyes' check of
        ``behaviours.grasp_eyes.FloorEyes.verify``) decides the lift when given;
        else ``truth`` (the twin's), else the caller judges (``lifted`` True).

        ``descend_tol`` (m): the descent "completely down on the object" (3.5) has
        arrived when the end point is this near the grasp point. Far out, the
        forearm tilts (30-40 deg at 0.75-0.8 m) and the lower finger's tip meets the
        foam before the end point is down: the hand stops 2-4 cm short at 0.74-0.8 m;
        a ball's caller may allow that (the fingers still close round it from there;
        ``behaviours.game.GameParams.ball_descend_tol``)."""
        res = GraspResult()
        p_obj = self.room.world_to_wam(np.asarray(p_obj_world, float))
        floor_z = -self.room.wam_base_height
        p_grasp = np.array([p_obj[0], p_obj[1], floor_z + max(object_height - GRASP_DEPTH, 0.012)])

        def phase(name, ok, t0):
            res.phases.append((name, t0, self.twin.time, bool(ok)))
            if not ok and res.cause is None:
                res.cause = f"timeout: {name}"
            return ok

        t0 = self.twin.time
        self.hand.open()
        q_above, err, _ = tool_down_ik(p_grasp + [0, 0, APPROACH_HEIGHT], self._q_now_desired())
        if err > 0.005:
            res.cause = "out of reach"
            return res
        self.joint_to(q_above, 1.5)
        if not phase("move above", self.settle(0.01, 1.0), t0):
            return res
        # orient the Talon across the major axis (3.5), as the hand will be on the object
        R = endpoint_pose(tool_down_ik(p_grasp, q_above)[0])[1]
        if axis_world is not None:
            a_wam = np.asarray(axis_world, float) @ self.room.R_world_wam
            res.forearm = forearm_angle(R, a_wam)
        else:
            res.forearm = 0.0
        self.hand.set_forearm(res.forearm)
        t0 = self.twin.time
        self.wait(0.4)
        phase("orient", abs(self.twin.hand.read().q[0] - res.forearm) < math.radians(5), t0)
        if res.cause:
            return res
        # descend completely onto the object
        t0 = self.twin.time
        self.line_to(p_grasp, speed=0.15)
        if not phase("descend", self.settle(descend_tol, 1.0), t0):  # down on the object: fingers may touch the foam
            return res
        # close while rising slowly: the tips slide along the foam under the object
        t0 = self.twin.time
        self.hand.close(self.twin.time)
        self.line_to(p_grasp + [0, 0, CLOSE_RISE], speed=CLOSE_RISE / CLOSE_TIME, min_time=CLOSE_TIME)
        self.settle(0.02, 0.5)
        phase("close", True, t0)
        # lift two feet above the foam and verify
        t0 = self.twin.time
        self.line_to(np.array([p_obj[0], p_obj[1], floor_z + LIFT_HEIGHT]), speed=0.35)
        if not phase("lift", self.settle(0.02, 1.5), t0):
            return res
        self.wait(0.3)
        if verify is not None:
            res.lifted = bool(verify())
            if not res.lifted:
                res.cause = "not grasped"
        elif truth is not None:
            res.lifted = bool(truth()[2] > LIFTED_Z)
            if not res.lifted:
                res.cause = "not grasped"
        else:
            res.lifted = True
        return res

    def place(self, p_bin_world, res: GraspResult, truth_in_bin=None) -> GraspResult:
        """Carry the held object above a bin, descend and open (3.5)."""
        p_bin = self.room.world_to_wam(np.asarray(p_bin_world, float))
        floor_z = -self.room.wam_base_height
        target = np.array([p_bin[0], p_bin[1], floor_z + DROP_HEIGHT])
        az = math.atan2(p_bin[1], p_bin[0])
        seeds = (np.array([np.clip(az + math.pi - 2 * math.pi * (az > 0), -2.55, 2.55), 1.2, 0.0, 1.5]),)
        q_drop, err, _ = tool_down_ik(target, self._q_now_desired(), tilt_weight=0.001, seeds=seeds)
        if err > 0.07:
            res.cause = res.cause or "bin out of reach"
            return res
        t0 = self.twin.time
        q_high = q_drop.copy()
        q_high[1] *= 0.6  # swing over with the arm raised (choose)
        self.joint_to(q_high, 1.5)
        self.settle(0.05, 1.0)
        self.joint_to(q_drop, 1.0)
        ok = self.settle(0.02, 1.0)
        res.phases.append(("carry", t0, self.twin.time, ok))
        if not ok:
            res.cause = res.cause or "timeout: carry"
            return res
        self.hand.open()
        self.wait(0.8)
        res.placed = truth_in_bin() if truth_in_bin is not None else True
        if not res.placed:
            res.cause = res.cause or "missed the bin"
        return res
