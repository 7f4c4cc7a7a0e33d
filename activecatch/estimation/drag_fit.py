"""Ball-path predictor with quadratic air drag (the team's "improved" policy).

Not in the thesis, which fits a parabola (4.2.2, B.1). Here the ball obeys

    p'' = g - k |v| v + b x v,    k = rho C_d A / (2 m)      (BallModel in activecatch.config)

with g = (0, 0, -9.81) m/s^2 in the WAM frame (z up) and b the spinning ball's lift
vector (1/s; zero unless estimated, see ``estimate_lift``). The unknowns are the
ball's state at the first sample, x0 = (p0, v0), and optionally k and b. They are
fitted to all samples by nonlinear least squares: with equal weights, like the
parabolic fit, or each sample weighted by its information matrix (the inverse of
its covariance, e.g. from the stereo geometry: ``geometry.stereo.point_covariance``),
given to ``update``.

How it stays under a millisecond per 60 Hz update:

* Gauss-Newton about a reference x0_ref. The reference trajectory is
  integrated with a fixed-step RK4 of at most ``step`` s (2 ms), its
  sensitivities dp/dv0 (3x3), dp/dk (3) and dp/db (3x3) with the variational equations
  (one RK4 step per sample interval, see ``_advance``), and only forward by
  one sample interval per update. Positions are exactly linear in p0
  (dp/dp0 = I).
* The normal equations sum_i Phi_i^T W_i Phi_i, sum_i Phi_i^T W_i r_i are
  running sums, O(1) per update (W_i = I without weights).
* The fit is re-linearised (reference reset to the estimate, whole span
  re-integrated, one more Gauss-Newton pass) only when the estimate moves
  from the reference by more than ``relinearize_dv`` (0.1 m/s) in v0,
  ``relinearize_dk`` (0.01 1/m) in k or ``relinearize_db`` (0.02 1/s) in b
  (p is linear in b but for the b-v coupling, ~ (|b| t)^2).
  Drag is weak (k |v| t ~ 0.03 over a toss), so the curvature of p in v0 is
  ~ k t^2 ~ 0.006 m per (m/s)^2: a 0.1 m/s departure costs ~1e-4 m at
  most. Early re-linearisations (large steps) come while the span is short
  and cheap to re-integrate. p is nearly linear in k (the k^2 term is
  ~ (k |v| t) times the k term), so 0.01 1/m costs ~1e-4 m at most.

Warm start: the first reference is the ParabolicFit's state at the first
sample once ``min_points`` (3) points exist; with fewer points the
predictions are the ParabolicFit's (B.1's 1- and 2-point rules).

Predictions integrate the 6-state ball ODE with the same fixed-step RK4 from
the estimated state at the latest sample (that state is the reference state
plus the first-order sensitivity correction), forward or backward in time.
Everything is deterministic; nothing reads a clock.
"""

from __future__ import annotations

import math

import numpy as np

from activecatch.config import GRAVITY, BallModel
from activecatch.estimation.parabolic import ParabolicFit, check_sample

__all__ = ["DragFit", "drag_constant", "lift_per_spin", "simulate_drag"]


def drag_constant(ball: BallModel | None = None) -> float:
    """k = rho C_d A / (2 m) (1/m) of a sphere, from ``BallModel``."""
    ball = BallModel() if ball is None else ball
    area = math.pi * ball.radius**2
    return 0.5 * ball.air_density * ball.drag_coefficient * area / ball.mass


def _n_steps(span: float, step: float) -> int:
    return max(1, math.ceil(abs(span) / step - 1e-9))


def _rk4_ball(p, v, duration: float, step: float, k: float, g: float, b: tuple = (0.0, 0.0, 0.0)):
    """Fixed-step RK4 of p'' = (0,0,-g) - k|v|v + b x v over ``duration`` (s, may be negative),
    in the fewest equal steps of at most ``step``. Returns (p, v) as tuples."""
    n = _n_steps(duration, step)
    return _rk4_steps(p, v, duration / n, n, k, g, b)


def _rk4_steps(p, v, h: float, n: int, k: float, g: float, b: tuple, nodes: list | None = None):
    """n RK4 steps of h (s) of ``_rk4_ball``'s ODE; ``nodes``: a list the (p, v) after each step
    is appended to. Plain floats: for a 6-state ODE this beats numpy's per-call overhead.
    Returns (p, v) as tuples."""
    h2, h6 = 0.5 * h, h / 6.0
    px, py, pz = p
    vx, vy, vz = v
    bx, by, bz = b
    nk, ng = -k, -g  # -k s v_x is (-k s) v_x, and -g - k s v_z is -g + (-k s) v_z, to the bit
    sqrt = math.sqrt
    for _ in range(n):
        ks = nk * sqrt(vx * vx + vy * vy + vz * vz)
        a1x = ks * vx + by * vz - bz * vy
        a1y = ks * vy + bz * vx - bx * vz
        a1z = ng + ks * vz + bx * vy - by * vx
        ux, uy, uz = vx + h2 * a1x, vy + h2 * a1y, vz + h2 * a1z
        ks = nk * sqrt(ux * ux + uy * uy + uz * uz)
        a2x = ks * ux + by * uz - bz * uy
        a2y = ks * uy + bz * ux - bx * uz
        a2z = ng + ks * uz + bx * uy - by * ux
        wx, wy, wz = vx + h2 * a2x, vy + h2 * a2y, vz + h2 * a2z
        ks = nk * sqrt(wx * wx + wy * wy + wz * wz)
        a3x = ks * wx + by * wz - bz * wy
        a3y = ks * wy + bz * wx - bx * wz
        a3z = ng + ks * wz + bx * wy - by * wx
        qx, qy, qz = vx + h * a3x, vy + h * a3y, vz + h * a3z
        ks = nk * sqrt(qx * qx + qy * qy + qz * qz)
        a4x = ks * qx + by * qz - bz * qy
        a4y = ks * qy + bz * qx - bx * qz
        a4z = ng + ks * qz + bx * qy - by * qx
        # position stages: k1 = v, k2 = u, k3 = w, k4 = q
        px += h6 * (vx + 2.0 * (ux + wx) + qx)
        py += h6 * (vy + 2.0 * (uy + wy) + qy)
        pz += h6 * (vz + 2.0 * (uz + wz) + qz)
        vx += h6 * (a1x + 2.0 * (a2x + a3x) + a4x)
        vy += h6 * (a1y + 2.0 * (a2y + a3y) + a4y)
        vz += h6 * (a1z + 2.0 * (a2z + a3z) + a4z)
        if nodes is not None:
            nodes.append(((px, py, pz), (vx, vy, vz)))
    return (px, py, pz), (vx, vy, vz)


def simulate_drag(
    p0: np.ndarray,
    v0: np.ndarray,
    times: np.ndarray,
    k: float,
    *,
    lift: np.ndarray | None = None,
    step: float = 0.002,
    gravity: float = GRAVITY,
) -> tuple[np.ndarray, np.ndarray]:
    """Positions and velocities (n, 3) at increasing ``times`` (s, time origin at the state
    (p0, v0)) of a ball with drag constant ``k`` (1/m) and lift vector ``lift`` (1/s, the
    acceleration b x v; None: no lift); fixed-step RK4."""
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or np.any(np.diff(times) < 0):
        raise ValueError("times must be a 1-D non-decreasing array")
    b = (0.0, 0.0, 0.0) if lift is None else tuple(np.asarray(lift, float).reshape(3))
    p, v = tuple(np.asarray(p0, float)), tuple(np.asarray(v0, float))
    t_now = 0.0
    P = np.empty((times.size, 3))
    V = np.empty((times.size, 3))
    for i, t in enumerate(times):
        if t != t_now:
            p, v = _rk4_ball(p, v, t - t_now, step, k, gravity, b)
            t_now = t
        P[i], V[i] = p, v
    return P, V


def lift_per_spin(ball: BallModel | None = None) -> float:
    """|b| per rad/s of spin (1/(s rad/s)): b = C rho V omega / m with C = 3/8.

    A spinning sphere's lift coefficient is C_L ~ r omega / v at the spins of a toss (spin
    parameter below ~0.2; A. M. Nathan, "The effect of spin on the flight of a baseball",
    Am. J. Phys. 76, 119 (2008)); F = 0.5 rho (pi r^2) C_L v^2 = (3/8) rho V omega v.
    """
    ball = BallModel() if ball is None else ball
    volume = 4.0 / 3.0 * math.pi * ball.radius**3
    return 0.375 * ball.air_density * volume / ball.mass


def _cross_matrix(a) -> np.ndarray:
    """[a]x, with [a]x c = a x c."""
    ax, ay, az = a
    return np.array([[0.0, -az, ay], [az, 0.0, -ax], [-ay, ax, 0.0]])


# the fitted parameters x: p0 (0:3), v0 (3:6), k (6), lift b (7:10); positions are linear in p0,
# so the sensitivities kept are those to the rest, s = x[3:10]
_K = 6
_LIFT = slice(7, 10)
_NX = 10
_NS = 7


class DragFit:
    """Least-squares fit of a drag-affected ball path; ``update``/``predict`` like ParabolicFit.

    Parameters
    ----------
    k:
        Drag constant (1/m); default from ``activecatch.config.BallModel``.
    estimate_k:
        Also estimate k once ``min_points_k`` points exist (k kept in ``k_bounds``,
        default [0, max(10 k, 0.1 1/m)]). k is weakly observable over a toss (its effect is
        centimetres against millimetres of noise), so it is noisy, and the
        linearised answer can sit ~1 mm (at 0.5 s ahead) from the fully converged
        one; ``relinearize_dv = relinearize_dk = 0`` gives the converged answer at
        a few ms per update. With k fixed the difference is ~2e-5 m.
    estimate_lift:
        Also estimate a spinning ball's lift, the acceleration b x v with a constant lift
        vector b (1/s; b = C rho V omega / m, along the spin axis: ``lift_per_spin``), once
        ``min_points_lift`` points exist. b is weakly observable (a 15 rad/s back-spin moves
        a 0.5 s toss by ~1 cm) and its part along the velocity not at all, so it has a
        zero-mean Gaussian prior of standard deviation ``lift_prior_sd`` per axis (default:
        a 20 rad/s spin, ``20 * lift_per_spin()``). With equal weights the prior is scaled
        by ``point_sd`` (m), the points' standard deviation per axis; with information
        matrices it is used as it is. Spin decay over a toss (~1 %) is not modelled.
    step:
        Largest RK4 step (s).
    """

    def __init__(
        self,
        *,
        k: float | None = None,
        gravity: float = GRAVITY,
        estimate_k: bool = False,
        min_points_k: int = 15,
        k_bounds: tuple[float, float] | None = None,
        estimate_lift: bool = False,
        min_points_lift: int = 15,
        lift_prior_sd: float | None = None,
        point_sd: float = 0.005,
        step: float = 0.002,
        min_points: int = 3,
        relinearize_dv: float = 0.1,
        relinearize_dk: float = 0.01,
        relinearize_db: float = 0.02,
        max_iterations: int = 3,
    ) -> None:
        k = drag_constant() if k is None else float(k)
        if not (math.isfinite(k) and k >= 0.0):
            raise ValueError(f"drag constant k must be >= 0 (1/m), got {k}")
        if not (math.isfinite(step) and step > 0.0):
            raise ValueError(f"step must be a positive time in s, got {step}")
        if not (relinearize_dv >= 0.0 and relinearize_dk >= 0.0 and relinearize_db >= 0.0):
            raise ValueError("re-linearisation thresholds must be >= 0")
        if int(min_points) < 2:
            raise ValueError(f"min_points must be >= 2, got {min_points}")
        if int(min_points_k) < int(min_points) or int(min_points_lift) < int(min_points):
            raise ValueError("min_points_k and min_points_lift must be >= min_points")
        kb = (0.0, max(10.0 * k, 0.1)) if k_bounds is None else (float(k_bounds[0]), float(k_bounds[1]))
        if not (0.0 <= kb[0] <= kb[1] and math.isfinite(kb[1])):
            raise ValueError(f"k_bounds must satisfy 0 <= lower <= upper, got {k_bounds}")
        lift_sd = 20.0 * lift_per_spin() if lift_prior_sd is None else float(lift_prior_sd)
        if not (math.isfinite(lift_sd) and lift_sd > 0.0):
            raise ValueError(f"lift_prior_sd must be a positive rate in 1/s, got {lift_prior_sd}")
        if not (math.isfinite(point_sd) and point_sd > 0.0):
            raise ValueError(f"point_sd must be a positive length in m, got {point_sd}")
        self.k_nominal = k
        self.gravity = float(gravity)
        self.estimate_k = bool(estimate_k)
        self.min_points_k = int(min_points_k)
        self.k_bounds = kb
        self.estimate_lift = bool(estimate_lift)
        self.min_points_lift = int(min_points_lift)
        self.lift_prior_sd = lift_sd
        self.point_sd = float(point_sd)
        self.step = float(step)
        self.min_points = int(min_points)
        self.relinearize_dv = float(relinearize_dv)
        self.relinearize_dk = float(relinearize_dk)
        self.relinearize_db = float(relinearize_db)
        self.max_iterations = int(max_iterations)
        self.parabolic = ParabolicFit(gravity=gravity)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        self.parabolic.reset()
        self._tau: list[float] = []
        self._z: list[np.ndarray] = []
        self._w: list[np.ndarray | None] = []  # each sample's information matrix (None: I)
        self._t0: float | None = None
        self._t_last: float | None = None
        self._ref: np.ndarray | None = None  # x of the reference, (10,)
        # reference state at the last sample and its sensitivities d(p, v)/d(v0, k, b), (3, 7)
        self._ps: tuple = (0.0, 0.0, 0.0)
        self._vs: tuple = (0.0, 0.0, 0.0)
        self._Pw = np.zeros((3, _NS))
        self._W = np.zeros((3, _NS))
        self._A = np.zeros((_NX, _NX))
        self._rhs = np.zeros(_NX)
        self._delta = np.zeros(_NX)
        self.relinearizations = 0
        self._ahead: list[tuple[tuple, tuple]] = []  # the estimate's flight at t_last + i*step
        # ``_predict_one``'s answers for this estimate, by time: the planner asks some times twice
        # (a catch candidate's stop height and the path search's matching, ~20 % of its calls)
        self._said: dict[float, tuple[tuple, tuple]] = {}

    @property
    def n_points(self) -> int:
        return len(self._tau)

    @property
    def t_first(self) -> float | None:
        return self._t0

    @property
    def t_last(self) -> float | None:
        return self._t_last if self.n_points else None

    @property
    def k(self) -> float:
        """Current drag constant (1/m): the nominal one unless estimated."""
        if self._ref is None:
            return self.k_nominal
        return float(self._ref[_K] + self._delta[_K])

    @property
    def lift(self) -> np.ndarray:
        """Current lift vector b (1/s, WAM frame; the lift acceleration is b x v): zero unless estimated."""
        if self._ref is None:
            return np.zeros(3)
        return self._ref[_LIFT] + self._delta[_LIFT]

    @property
    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Estimated (position, velocity) at the first sample's time (WAM frame)."""
        if self.n_points == 0:
            raise ValueError("DragFit has no points yet; call update() first")
        if self._ref is None:
            return self.parabolic.predict(self._t0)
        x = self._ref + self._delta
        return x[0:3].copy(), x[3:6].copy()

    # ------------------------------------------------------- reference model
    @staticmethod
    def _jac(v: tuple, k: float, b: tuple) -> tuple[np.ndarray, np.ndarray]:
        """The acceleration's derivatives: d/dv = -k (|v| I + v v^T/|v|) + [b]x;
        d/dk = -|v| v and d/db = -[v]x, as the (3, 4) forcing."""
        v = np.asarray(v)
        s = math.sqrt(v @ v)
        J = -k * s * np.eye(3) + _cross_matrix(b)
        if s > 0.0:
            J -= (k / s) * np.outer(v, v)
        F = np.empty((3, 4))
        F[:, 0] = -s * v
        F[:, 1:4] = -_cross_matrix(v)
        return J, F

    def _advance(self, duration: float, x_ref: np.ndarray) -> None:
        """Move the reference (state and sensitivities) forward by ``duration`` s.

        The state takes fixed RK4 steps of at most ``step``. The sensitivities obey the
        linear variational equations S' = A(t) S + F(t), whose coefficients vary slowly
        (|A| ~ k|v| ~ 0.06 1/s): one RK4 step over the interval, with A and F taken
        from the finely integrated state at its start, middle and end, is exact to
        ~(|A| dt)^5.
        """
        k, b = float(x_ref[_K]), tuple(x_ref[_LIFT])
        p0, v0 = self._ps, self._vs
        half = 0.5 * duration
        p_mid, v_mid = _rk4_ball(p0, v0, half, self.step, k, self.gravity, b)
        p1, v1 = _rk4_ball(p_mid, v_mid, duration - half, self.step, k, self.gravity, b)
        J1, F1 = self._jac(v0, k, b)
        J2, F2 = self._jac(v_mid, k, b)
        J4, F4 = self._jac(v1, k, b)
        Pw, W = self._Pw, self._W  # (3, 7): d(p, v)/d(v0, k, b)
        h = duration
        forcing = np.zeros((3, _NS))

        def f(J, F, W_):
            forcing[:, 3:7] = F
            return J @ W_ + forcing

        kp1, kw1 = W, f(J1, F1, W)
        W2 = W + (0.5 * h) * kw1
        kp2, kw2 = W2, f(J2, F2, W2)
        W3 = W + (0.5 * h) * kw2
        kp3, kw3 = W3, f(J2, F2, W3)
        W4 = W + h * kw3
        kp4, kw4 = W4, f(J4, F4, W4)
        self._Pw = Pw + (h / 6.0) * (kp1 + 2.0 * (kp2 + kp3) + kp4)
        self._W = W + (h / 6.0) * (kw1 + 2.0 * (kw2 + kw3) + kw4)
        self._ps, self._vs = p1, v1

    def _add_reference_point(self, i: int) -> None:
        Phi = np.empty((3, _NX))
        Phi[:, 0:3] = np.eye(3)
        Phi[:, 3:_NX] = self._Pw
        r = self._z[i] - np.array(self._ps)
        W = self._w[i]
        PhiW = Phi.T if W is None else Phi.T @ W
        self._A += PhiW @ Phi
        self._rhs += PhiW @ r

    def _build_reference(self, x_ref: np.ndarray) -> None:
        """Integrate the reference from tau = 0 through all samples; rebuild the sums."""
        self._ref = x_ref.copy()
        self._delta = np.zeros(_NX)
        self._ps, self._vs = tuple(x_ref[0:3]), tuple(x_ref[3:6])
        self._Pw = np.zeros((3, _NS))
        self._W = np.zeros((3, _NS))
        self._W[:, 0:3] = np.eye(3)  # dv/dv0 at tau = 0
        self._A = np.zeros((_NX, _NX))
        self._rhs = np.zeros(_NX)
        tau_prev = 0.0
        for i, tau in enumerate(self._tau):
            if tau != tau_prev:
                self._advance(tau - tau_prev, x_ref)
                tau_prev = tau
            self._add_reference_point(i)

    def _solve_delta(self) -> np.ndarray:
        """Gauss-Newton step about the reference.

        The state is always free; k once estimated and enough points (clamped to
        ``k_bounds`` by fixing it at the bound it crosses), the lift likewise, with its
        prior added to the normal equations.
        """
        A, rhs = self._A, self._rhs
        n = self.n_points
        free = list(range(6))
        if self.estimate_lift and n >= self.min_points_lift:
            A = A.copy()
            rhs = rhs.copy()
            scale = 1.0 if self._w[0] is not None else self.point_sd**2
            prior = scale / self.lift_prior_sd**2
            A[_LIFT, _LIFT] += prior * np.eye(3)
            rhs[_LIFT] -= prior * self._ref[_LIFT]  # the prior's mean is b = 0
            free += [7, 8, 9]
        d = np.zeros(_NX)

        def solve(idx: list[int]) -> np.ndarray | None:
            try:
                return np.linalg.solve(A[np.ix_(idx, idx)], rhs[idx] - A[idx] @ d)
            except np.linalg.LinAlgError:  # a parameter unobservable from these points
                return None

        if self.estimate_k and n >= self.min_points_k:
            with_k = free + [_K]
            d_free = solve(with_k)
            if d_free is not None:
                k_new = self._ref[_K] + d_free[-1]
                lo, hi = self.k_bounds
                if lo <= k_new <= hi:
                    d[with_k] = d_free
                    return d
                d[_K] = min(max(k_new, lo), hi) - self._ref[_K]
        d_free = solve(free)
        if d_free is None:  # keep the lift at its reference too
            free = list(range(6))
            d[_LIFT] = 0.0
            d_free = np.linalg.solve(A[np.ix_(free, free)], rhs[free] - A[free] @ d)
        d[free] = d_free
        return d

    # ----------------------------------------------------------------- update
    def _flight_ahead(self, i: int) -> tuple[tuple, tuple]:
        """The estimate's (p, v) at t_last + i * step, integrated once per estimate and kept:
        the catch planner and the eyes ask for hundreds of future times per fit."""
        nodes = self._ahead
        if not nodes:
            nodes.append(self._state_last())
        if len(nodes) <= i:  # one step of ``step`` per node (as _rk4_ball(..., step, step, ...))
            _rk4_steps(*nodes[-1], self.step, i + 1 - len(nodes), self.k, self.gravity, tuple(self.lift), nodes)
        return nodes[i]

    def update(self, t: float, p_wam: np.ndarray, information: np.ndarray | None = None) -> None:
        """Add a ball position ``p_wam`` (m, WAM frame) seen at time ``t`` (s).

        ``information``: the point's 3x3 information matrix (inverse covariance, 1/m^2, WAM
        frame; symmetric positive definite); None weights it as the identity. Only the
        weights' ratios matter (but for the lift's prior, see the class), so give every
        point one or none.
        """
        t, p = check_sample(t, p_wam, self._t_last)
        if self._w and (self._w[0] is None) != (information is None):
            raise ValueError("information must be given for every point or none")
        if information is not None:
            information = np.asarray(information, dtype=float)
            if information.shape != (3, 3) or not np.all(np.isfinite(information)):
                raise ValueError("information must be a finite 3x3 matrix")
            if not np.allclose(information, information.T) or np.linalg.eigvalsh(information)[0] <= 0.0:
                raise ValueError("information must be symmetric positive definite")
        self._ahead = []
        self._said = {}
        self.parabolic.update(t, p)
        if self._t0 is None:
            self._t0 = t
        self._t_last = t
        self._tau.append(t - self._t0)
        self._z.append(p)
        self._w.append(information)
        n = self.n_points
        if n < self.min_points:
            return
        if self._ref is None:
            # Warm start from the parabolic fit's state at the first sample, without lift.
            C = self.parabolic.constants_about(self._t0)
            self._build_reference(np.concatenate([C[:, 2], C[:, 1], [self.k_nominal], np.zeros(3)]))
        else:
            self._advance(self._tau[-1] - self._tau[-2], self._ref)
            self._add_reference_point(n - 1)
        for _ in range(self.max_iterations):
            d = self._solve_delta()
            self._delta = d
            dv = float(np.max(np.abs(d[3:6])))
            dk = abs(float(d[_K]))
            db = float(np.max(np.abs(d[_LIFT])))
            if dv <= self.relinearize_dv and dk <= self.relinearize_dk and db <= self.relinearize_db:
                break
            self._build_reference(self._ref + d)
            self.relinearizations += 1
            self._delta = self._solve_delta()

    # ---------------------------------------------------------------- queries
    def _state_last(self) -> tuple[tuple, tuple]:
        """Estimated (p, v) at the last sample: reference plus first-order correction."""
        d = self._delta
        p = np.array(self._ps) + d[0:3] + self._Pw @ d[3:_NX]
        v = np.array(self._vs) + self._W @ d[3:_NX]
        return tuple(p), tuple(v)

    def _predict_one(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``predict`` at one time (float), by the same steps as its loops; a time asked
        before for this estimate gives the kept answer (the same floats, new arrays)."""
        said = self._said.get(t)
        if said is None:
            said = self._said[t] = self._predict_floats(t)
        return np.array(said[0]), np.array(said[1])

    def _predict_floats(self, t: float) -> tuple[tuple, tuple]:
        k, b, h, t_last = self.k, tuple(self.lift), self.step, self._t_last
        if t >= t_last:
            dt = t - t_last
            n = int(dt / h)
            p, v = self._flight_ahead(n)
            rest = dt - n * h
            if rest > 0.0:
                p, v = _rk4_ball(p, v, rest, h, k, self.gravity, b)
        else:
            p, v = _rk4_ball(*self._state_last(), t - t_last, h, k, self.gravity, b)
        return p, v

    def predict(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted (position, velocity) at time(s) ``t`` (s), WAM frame.

        A scalar gives two (3,) arrays, a 1-D array of n times two (n, 3) arrays.
        """
        if self.n_points == 0:
            raise ValueError("DragFit has no points yet; call update() first")
        if self._ref is None:
            return self.parabolic.predict(t)
        if isinstance(t, float):  # the planners ask one time at a time: the loops below for one element
            if not math.isfinite(t):
                raise ValueError("prediction times must be finite")
            return self._predict_one(float(t))
        t_arr = np.asarray(t, dtype=float)
        if t_arr.ndim > 1:
            raise ValueError(f"t must be a scalar or a 1-D array, got shape {t_arr.shape}")
        if not np.all(np.isfinite(t_arr)):
            raise ValueError("prediction times must be finite")
        flat = np.atleast_1d(t_arr)
        P = np.empty((flat.size, 3))
        V = np.empty((flat.size, 3))
        k, b = self.k, tuple(self.lift)
        order = np.argsort(flat, kind="stable")
        t_last = self._t_last
        # ahead of the last sample: from the kept flight's node at or before t (one RK4 step
        # of less than ``step`` to t); before it, backward in decreasing time
        h = self.step
        for i in order[flat[order] >= t_last]:
            dt = float(flat[i]) - t_last
            n = int(dt / h)
            p, v = self._flight_ahead(n)
            rest = dt - n * h
            if rest > 0.0:
                p, v = _rk4_ball(p, v, rest, h, k, self.gravity, b)
            P[i], V[i] = p, v
        before = order[flat[order] < t_last][::-1]
        if len(before):  # backward from the estimate at the last sample
            p, v = self._state_last()
        t_now = t_last
        for i in before:
            ti = float(flat[i])
            p, v = _rk4_ball(p, v, ti - t_now, h, k, self.gravity, b)
            t_now = ti
            P[i], V[i] = p, v
        if t_arr.ndim == 0:
            return P[0], V[0]
        return P, V
