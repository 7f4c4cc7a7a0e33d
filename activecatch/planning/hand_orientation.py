"""Turning the hand with the WAM's redundant degree of freedom (thesis 4.1.1,
6.2.3, 6.2.4).

The 4-joint WAM places its end point (3 coordinates) with one joint to spare:
the elbow can swivel about the shoulder-to-hand line. The thesis resolves
the arm minimum-norm and names a palm as what would make the hand more
forgiving (4.1.1, 6.2.4). The twin's Talon has a palm plate at the base of
its fingers, across the forearm axis z of WAM frame 4, and a mouth that opens
along +z4 (talon.xml): a ball moving relative to the hand along -z4 goes into
the palm between the closing fingers, whereas one moving along the hand's
open side passes through. This module chooses the spare degree of freedom so
that the forearm axis points against the ball's motion relative to the hand.

Choices where the thesis is silent (choose)
-------------------------------------------
* The spare degree of freedom is parameterised by joint 3 (the upper arm's
  rotation, "swivel"); for a given q3 joints 1, 2 and 4 are solved for the
  end point by Newton's method on the 3x3 reduced Jacobian.
* The posture at the catch point maximises the cosine between -z4 and the
  expected relative velocity, over a q3 grid inside the joint limits, with a
  small penalty on the swivel's distance from the arm's present one (the
  arm has little time: 0.35-0.6 s from the trigger).
* The swivel's path to its target is a cubic in time from the present
  (q3, q3') to the target with zero rate at the catch time; the other three
  joints follow the Cartesian path exactly, so the end point's path is the
  same as with the minimum-norm mapping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from activecatch.checks import finite_vector
from activecatch.config import DEFAULT
from activecatch.control import wam_dynamics as wd

_LO = np.asarray(DEFAULT.wam.lower, dtype=float)
_HI = np.asarray(DEFAULT.wam.upper, dtype=float)
_FREE = (0, 1, 3)  # joints solved for the end point; joint 3 (index 2) is the swivel
SWIVEL = 2


def forearm_axis(q) -> np.ndarray:
    """Unit z axis of WAM frame 4 (the forearm, elbow to hand) in the WAM frame."""
    T = wd.frames(finite_vector(q, 4, "q"))
    return T[4][:3, 2].copy()


@dataclass(frozen=True)
class SwivelSolution:
    """Joints reaching a point with joint 3 fixed. ``success`` False: q is the
    last iterate (within the limits), never NaN."""

    q: np.ndarray
    success: bool
    error: float  # |p - FK(q)|, m


def solve_with_swivel(p_wam, q3: float, q_seed, *, tol: float = 1e-7, max_iter: int = 20) -> SwivelSolution:
    """Joints 1, 2, 4 that put the end point at ``p_wam`` with joint 3 held at
    ``q3`` (Newton on the reduced 3x3 Jacobian from ``q_seed``)."""
    p = finite_vector(p_wam, 3, "p_wam")
    q = finite_vector(q_seed, 4, "q_seed").copy()
    if not math.isfinite(q3):
        raise ValueError("q3 must be finite")
    q[SWIVEL] = float(q3)
    err = math.inf
    for _ in range(max_iter):
        pe, J, _ = wd.endpoint_jacobian_from_frames(wd.frames(q))
        e = p - pe
        err = math.sqrt(float(e @ e))
        if err < tol:
            break
        Jr = J[:, _FREE]
        try:
            dq = np.linalg.solve(Jr, e)
        except np.linalg.LinAlgError:
            break
        n = float(np.max(np.abs(dq)))
        if n > 0.3:  # a damped step keeps Newton in the basin of the seed
            dq *= 0.3 / n
        q[list(_FREE)] += dq
        if not np.isfinite(q).all():
            q = finite_vector(q_seed, 4, "q_seed").copy()
            q[SWIVEL] = float(q3)
            err = math.inf
            break
    ok = err < max(tol, 1e-6) and bool(((q >= _LO) & (q <= _HI)).all())
    return SwivelSolution(np.clip(q, _LO, _HI) if not ok else q, ok, err)


@dataclass(frozen=True)
class PalmPosture:
    """Posture at the catch point chosen by ``palm_posture``. ``cosine``: the
    cosine between -z4 and the relative-velocity direction it achieves
    (1: straight into the palm); ``valid`` False: no posture found (q is the
    seed)."""

    q: np.ndarray
    cosine: float
    valid: bool


def palm_posture(p_wam, v_rel_wam, q_seed, *, n_grid: int = 29, swivel_cost: float = 0.05,
                 max_swivel_change: float = math.inf, limit_margin: float = 0.0) -> PalmPosture:
    """The posture at ``p_wam`` whose forearm axis points against ``v_rel_wam``
    (the ball's velocity relative to the hand), so the ball goes into the palm
    (module docstring). Searches q3 over ``n_grid`` values in its joint range
    (within ``max_swivel_change`` of the seed's), then refines around the
 the score is cos(-z4, v_rel) - swivel_cost |q3 - q3_seed|."""
    p = finite_vector(p_wam, 3, "p_wam")
    v = finite_vector(v_rel_wam, 3, "v_rel_wam")
    q0 = finite_vector(q_seed, 4, "q_seed")
    if n_grid < 2:
        raise ValueError("n_grid must be at least 2")
    speed = float(np.linalg.norm(v))
    if speed < 1e-6:
        sol = solve_with_swivel(p, q0[SWIVEL], q0)
        return PalmPosture(sol.q if sol.success else q0.copy(), float("nan") if not sol.success else 0.0,
                           False)
    d = -v / speed  # wanted direction of z4
    lo = max(_LO[SWIVEL], q0[SWIVEL] - max_swivel_change)
    hi = min(_HI[SWIVEL], q0[SWIVEL] + max_swivel_change)

    def usable(q):
        return bool(np.all(q >= _LO + limit_margin) and np.all(q <= _HI - limit_margin))

    def score(q):
        if not usable(q):
            return -math.inf
        return float(forearm_axis(q) @ d) - swivel_cost * abs(q[SWIVEL] - q0[SWIVEL])

    best, best_s = None, -math.inf
    seed = solve_with_swivel(p, q0[SWIVEL], q0)
    seed_q = seed.q if seed.success else q0
    # walk outwards from the present swivel so each solve is seeded by its neighbour
    grid = np.linspace(lo, hi, n_grid)
    for side in (grid[grid >= q0[SWIVEL]], grid[grid < q0[SWIVEL]][::-1]):
        s_q = seed_q
        for q3 in side:
            sol = solve_with_swivel(p, float(q3), s_q)
            if not sol.success:
                continue
            s_q = sol.q
            sc = score(sol.q)
            if sc > best_s and sc > -math.inf:
                best, best_s = sol.q, sc
    if best is None:
        return PalmPosture(q0.copy(), float("nan"), False)
    step = (hi - lo) / (n_grid - 1)
    for _ in range(2):  # refine on a finer grid about the best
        q_ref = best
        for q3 in np.linspace(max(lo, q_ref[SWIVEL] - step), min(hi, q_ref[SWIVEL] + step), 7):
            sol = solve_with_swivel(p, float(q3), q_ref)
            if sol.success and score(sol.q) > best_s:
                best, best_s = sol.q, score(sol.q)
        step /= 3.0
    return PalmPosture(best, float(forearm_axis(best) @ d), True)


@dataclass(frozen=True)
class SwivelPath:
    """Cubic q3(t) from (q3_1, q3'_1) at t1 to (q3_2, 0) at t2, held after t2."""

    t1: float
    t2: float
    c: tuple[float, float, float, float]  # q3 = c0 + c1 tau + c2 tau^2 + c3 tau^3, tau = t - t1

    @classmethod
    def build(cls, t1: float, q1: float, qd1: float, t2: float, q2: float) -> "SwivelPath":
        T = float(t2) - float(t1)
        if not (math.isfinite(T) and T > 0.0) or not all(map(math.isfinite, (q1, qd1, q2))):
            raise ValueError("swivel path needs finite values and t2 > t1")
        dq = q2 - q1
        c2 = (3.0 * dq - 2.0 * qd1 * T) / T**2
        c3 = (-2.0 * dq + qd1 * T) / T**3
        return cls(float(t1), float(t2), (float(q1), float(qd1), c2, c3))

    def sample(self, t: float) -> tuple[float, float, float]:
        """(q3, q3', q3'') at t."""
        c0, c1, c2, c3 = self.c
        tau = min(max(float(t) - self.t1, 0.0), self.t2 - self.t1)
        q = c0 + c1 * tau + c2 * tau**2 + c3 * tau**3
        if float(t) >= self.t2:
            return q, 0.0, 0.0
        return q, c1 + 2 * c2 * tau + 3 * c3 * tau**2, 2 * c2 + 6 * c3 * tau


@dataclass(frozen=True)
class SwivelJointDesired:
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    success: bool
    error: float


def joint_desired_with_swivel(p_d, v_d, a_d, swivel: tuple[float, float, float], q_seed) -> SwivelJointDesired:
    """Joint-space desired motion for an end-point sample (p_d, v_d, a_d) with
    joint 3 following ``swivel`` = (q3, q3', q3''): joints 1, 2, 4 from the
    reduced Jacobian Jr, q_r' = Jr^-1 (v - J3 q3'), q_r'' = Jr^-1 (a - J' q'
    - J3 q3''), so J q' = v and J q'' + J' q' = a exactly."""
    p_d, v_d, a_d = (finite_vector(x, 3, n) for x, n in ((p_d, "p_d"), (v_d, "v_d"), (a_d, "a_d")))
    q3, qd3, qdd3 = (float(x) for x in swivel)
    sol = solve_with_swivel(p_d, q3, q_seed)
    q = sol.q
    p, J, S = wd.endpoint_jacobian_from_frames(wd.frames(q))
    Jr = J[:, _FREE]
    if not sol.success or abs(np.linalg.det(Jr)) < 1e-6:
        return SwivelJointDesired(q, np.zeros(4), np.zeros(4), False, sol.error)
    qd = np.zeros(4)
    qd[SWIVEL] = qd3
    qd[list(_FREE)] = np.linalg.solve(Jr, v_d - J[:, SWIVEL] * qd3)
    Jd = wd.endpoint_jacobian_rate(S, p, J, qd)
    qdd = np.zeros(4)
    qdd[SWIVEL] = qdd3
    qdd[list(_FREE)] = np.linalg.solve(Jr, a_d - Jd @ qd - J[:, SWIVEL] * qdd3)
    return SwivelJointDesired(q, qd, qdd, True, sol.error)
