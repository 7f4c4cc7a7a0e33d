"""Joint-space controllers of the WAM for catching (thesis 2.1.1, 2.2, 4.1.2,
4.5, 5.1-5.2, A.2; Niemeyer & Slotine 1988/1991; Slotine & Li 1991).

Both run at the arm's 200 Hz control rate (2.2), take explicit time stamps and
the joint-space desired motion (q_d, q_d', q_d''), and return joint torques
(N m) saturated to the motors' limits (wam.xml ctrlrange, 45/45/37.5/30 N m):

* :class:`WamPDController`: joint PD plus gravity compensation from the
  stack's model, tau = G^(q) - K_D q~' - K_P q~ (for comparison).
* :class:`WamAdaptiveController`: Slotine-Li / Niemeyer-Slotine with separate
  K_P, K_D (eq. 3.16 as corrected in ERRATA, A.2.1):

      s = q~' + lambda q~,  qr' = q_d' - lambda q~,  qr'' = q_d'' - lambda q~'
      tau  = Y(q, q', qr', qr'') a^ - K_D q~' - K_P q~
      a^'  = -Gamma Y^T s     (projected onto bounds, see below)

  with q~ = q - q_d. The parameters a are the arm's base parameters
  (``wam_dynamics.BASE``, 36: inertial combinations, armature, viscous and
  Coulomb friction) plus the mass of a payload held at the grasp centre
  (the ball; its column is exact, from the hand's geometry). During a catch
  the adaptation gains are raised (``set_adaptation_gain``, 4.1.2: "large
  adaptation gains for the short duration of the catching attempt").

The Cartesian catching paths of 4.5 are mapped to joint space by
:func:`cartesian_to_joint_desired` / :class:`CartesianJointMapper` (resolved
rate with a Newton correction; the thesis's "path dependent inverse
kinematic methods", 6.2.3).

Choices where the thesis is silent (choose)
-------------------------------------------
* lambda = 25 1/s: below the sampling bound of A.20, nu_s / 5 = 40 1/s at
  200 Hz. K_D = (25, 25, 5, 5) N m s/rad, about 50-70 1/s on the twin's joint
  inertias (0.08-0.7 kg m^2 at home), K_P = lambda K_D (eq. 3.8's form).
  The same gains serve the PD controller so the comparison is fair.
* Slower arm loops (``gains_at``, for the adaptive law and its feed-forward
  form): below 200 Hz, lambda, K_D and Gamma scale with the rate and K_P with
  its square, so that each gain per tick is the one chosen at 200 Hz and
  lambda stays under A.20's sampling bound. Kept at 200 Hz, the gains shake
  the arm off its path at 100 Hz (see there). PD keeps its gains
  (``experiments.catch.make_arm_controller``).
* Gamma: A.21, Gamma_k proportional to 1 / mean(Y_k^T K_D^-1 Y_k) over a
  reference motion (``gamma_a21``), which makes each parameter's estimate
  converge at roughly one rate ``rate`` (1/s); the default rate is
  ``DEFAULT_RATE`` = 2 1/s and ``set_adaptation_gain(scale)`` multiplies it.
  Measured in the twin (200 Hz torque mode, quantised sensors, a^(0) = 0,
  repeated 0.5 m / 0.4 s catching moves, tests/test_wam_controllers.py):
  scale 1 tracks to 0.11-0.14 cm in the last 0.2 s of a move after one
  cycle; scales 5-7 to 0.08 cm; 14 degrades (0.2 cm, the motors saturate)
  and 20 diverges in the second cycle. ``CATCH_GAIN_SCALE`` = 5 keeps a
  factor ~3-4 from that edge.
* Projection: each estimate is kept in a box [lo, hi] (``default_bounds``:
  the prior +/- a fraction of its size, friction, armature and payload
  non-negative). With a diagonal Gamma, clipping the Euler step is the
  projection that keeps V' <= 0 whenever the true parameters lie in the box.
* Coulomb friction uses tanh(qr' / coulomb_eps) (monotone, so the friction
  mismatch stays dissipative in A.2.1's argument) to avoid chatter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from activecatch.checks import clip, finite_vector
from activecatch.config import DEFAULT
from activecatch.control import checks
from activecatch.control import wam_dynamics as wd
from activecatch.kinematics import wam_ik

#: Joint torque limits (N m): motor peak x reduction (2.1.1, config.WamLimits).
TAU_MAX = tuple(DEFAULT.wam.peak_joint_torque)
#: Arm control and adaptation rate (2.2), Hz.
CONTROL_HZ = DEFAULT.rates.arm_control_hz
#: Controller bandwidth lambda, 1/s (choose, A.20).
DEFAULT_LAMBDA = 25.0
#: Velocity gain, N m s/rad per joint (choose).
DEFAULT_KD = (25.0, 25.0, 5.0, 5.0)
#: Position gain, N m/rad per joint: lambda K_D (choose).
DEFAULT_KP = tuple(DEFAULT_LAMBDA * k for k in DEFAULT_KD)
#: Per-parameter convergence rate of the default Gamma (A.21), 1/s (choose).
DEFAULT_RATE = 2.0
#: Adaptation-gain scale during a catch (4.1.2; choose, see module docstring).
CATCH_GAIN_SCALE = 5.0
#: Smoothing speed of the Coulomb term, rad/s (choose).
DEFAULT_COULOMB_EPS = 0.05
#: Names of the adaptive controller's parameters: the base parameters, then
#: the payload mass.
PARAM_NAMES = wd.BASE.names + ("m_payload",)
N_PARAMS = len(PARAM_NAMES)
PAYLOAD = N_PARAMS - 1


def _gain(x, name: str, allow_zero: bool = False) -> np.ndarray:
    return checks.gain_vector(x, 4, name, allow_zero)


def _limit(tau_max) -> np.ndarray:
    return checks.torque_limit(tau_max, 4)


_time = checks.time_stamp


def _state(q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
    """(5, 4) array of the state and desired motion; one check (hot path)."""
    try:
        x = np.array((q, qd, q_d, qd_d, qdd_d), dtype=float)
    except (ValueError, TypeError):
        x = None
    if x is None or x.shape != (5, 4):
        raise ValueError("q, qd, q_d, qd_d, qdd_d must each hold the 4 WAM joints")
    if not all(map(math.isfinite, x.ravel().tolist())):  # (np.isfinite's dispatch: 3x the cost)
        raise ValueError("non-finite state or desired motion")
    return x


class WamPDController:
    """Joint PD with gravity compensation from the stack's model:

        tau = G^(q) - K_D (q' - q_d') - K_P (q - q_d),

    saturated to ``tau_max``. ``model`` is a ``wam_dynamics.WamModel`` (its
    gravity torque is the compensation; ``None``: plain PD). ``qdd_d`` is
    accepted for the common signature and ignored.
    """

    def __init__(self, model: wd.WamModel | None, kp=DEFAULT_KP, kd=DEFAULT_KD, tau_max=TAU_MAX):
        if model is not None and not isinstance(model, wd.WamModel):
            raise ValueError("model must be a WamModel or None")
        self.model = model
        self.kp = _gain(kp, "kp")
        self.kd = _gain(kd, "kd", allow_zero=True)
        self.tau_max = _limit(tau_max)

    def reset(self) -> None:
        """Nothing to forget (stateless); for a common interface."""

    def unsaturated_torque(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        _time(t)
        x = _state(q, qd, q_d, qd_d, qdd_d)
        tau = -self.kd * (x[1] - x[3]) - self.kp * (x[0] - x[2])
        if self.model is not None:
            z = np.zeros(4)
            tau += self.model.rigid_body_torque(wd.link_motion(x[0], z, z, z, self.model.gravity))
        return tau

    def torque(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        return np.clip(self.unsaturated_torque(t, q, qd, q_d, qd_d, qdd_d), -self.tau_max, self.tau_max)

    def step(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """One 200 Hz tick (same as ``torque``; for a common interface)."""
        return self.torque(t, q, qd, q_d, qd_d, qdd_d)


def controller_regressor(q, qd, qd_r, qdd_r, gravity=wd.GRAVITY_WAM, coulomb_eps: float = 0.0,
                         out: np.ndarray | None = None) -> np.ndarray:
    """Y (4 x N_PARAMS): the base-parameter regressor (``wd.BASE``) and the
    payload column, Y a = H qr'' + C qr' + G + friction (eq. 3.13)."""
    mo = wd.link_motion(q, qd, qd_r, qdd_r, gravity)
    return _controller_regressor(mo, np.asarray(qd_r, float), np.asarray(qdd_r, float), coulomb_eps, out)


# Where the base columns come from (``wd.BASE.columns`` is sorted): the full regressor's
# inertial column 10 i + k is Yl[i, :, k] of ``wd.regressor_from_motion``, and its joint
# column 40 + 4 b + j holds (qr'', qr', sgn qr')[b] of joint j in row j, zeros elsewhere.
_COLS = wd.BASE.columns
_N_LINK_BASE = int(np.count_nonzero(_COLS < wd.ARMATURE0))
_LINK_I, _LINK_K = np.divmod(_COLS[:_N_LINK_BASE], wd.N_LINK)
_JOINT_SRC = _COLS[_N_LINK_BASE:] - wd.ARMATURE0
_JOINT_ROW = _JOINT_SRC % wd.N_JOINTS
_JOINT_DST = np.arange(len(_JOINT_SRC))


def _controller_regressor(mo, qd_r, qdd_r, coulomb_eps, out) -> np.ndarray:
    """Y = (Y_full[:, BASE.columns], payload column), gathered straight from the pass: the
    values of ``wd.regressor_from_motion``'s columns without building all 52."""
    Y = np.empty((4, N_PARAMS)) if out is None else out
    Yl = mo.Jb @ wd.link_regressor(mo)  # (link, joint, 10)
    Y[:, :_N_LINK_BASE] = Yl[_LINK_I, :, _LINK_K].T
    Yj = Y[:, _N_LINK_BASE:PAYLOAD]
    Yj[...] = 0.0
    Yj[_JOINT_ROW, _JOINT_DST] = np.concatenate((qdd_r, qd_r, wd._signum(qd_r, coulomb_eps)))[_JOINT_SRC]
    Y[:, PAYLOAD] = wd.payload_column(mo)
    return Y


def parameters_of(params: wd.WamParams, payload_mass: float = 0.0) -> np.ndarray:
    """The adaptive controller's parameter vector (base parameters, payload
    mass) of an arm described by ``params``."""
    return np.append(wd.BASE.of(params), float(payload_mass))


def default_bounds(a_prior=None, rel: float = 1.0, span: float = 2.0, friction_max: float = 5.0,
                   payload_max: float = 2.0):
    """Projection box [lo, hi] for the estimates (choose): inertial base
    parameters within a_prior +/- (rel |a_prior| + span) (SI units; the
    twin's base parameters are all below ~1.1); armature, viscous and Coulomb
    friction in [0, max(2 a_prior, friction_max)]; the payload mass in
    [0, payload_max] kg. ``a_prior`` None: no prior knowledge (zeros)."""
    a = np.zeros(N_PARAMS) if a_prior is None else np.asarray(a_prior, dtype=float)
    if a.shape != (N_PARAMS,) or not np.all(np.isfinite(a)):
        raise ValueError(f"a_prior must be {N_PARAMS} finite values")
    if not (rel >= 0.0 and span >= 0.0 and friction_max > 0.0 and payload_max > 0.0):
        raise ValueError("rel, span must be >= 0 and friction_max, payload_max > 0")
    nonneg = np.array([n.startswith(("armature", "viscous", "coulomb")) for n in PARAM_NAMES])
    width = rel * np.abs(a) + span
    lo, hi = a - width, a + width
    lo[nonneg] = 0.0
    hi[nonneg] = np.maximum(2.0 * a[nonneg], friction_max)
    lo[PAYLOAD], hi[PAYLOAD] = 0.0, payload_max
    return lo, hi


def gamma_a21(Ys: np.ndarray, kd=DEFAULT_KD, rate: float = DEFAULT_RATE, floor: float = 1e-9) -> np.ndarray:
    """Diagonal adaptation gains from A.21, Gamma ~ diag(int Y^T Y dt)^-1,
    weighted by K_D^-1 so that each estimate converges at about ``rate`` 1/s:
    Gamma_k = rate / mean_t(Y_k^T K_D^-1 Y_k). ``Ys`` (n, 4, N_PARAMS) are
    regressors sampled along a reference motion. Columns that never act get
    the gain of the weakest acting column times ``floor`` relative size."""
    Ys = np.asarray(Ys, dtype=float)
    if Ys.ndim != 3 or Ys.shape[1] != 4:
        raise ValueError("Ys must have shape (n, 4, n_params)")
    kd = _gain(kd, "kd")
    power = np.mean(np.sum(Ys * Ys / kd[None, :, None], axis=1), axis=0)
    acting = power > floor * max(float(power.max()), 1e-300)
    g = np.empty_like(power)
    g[acting] = rate / power[acting]
    g[~acting] = rate / max(float(power[acting].min()), 1e-300) if acting.any() else rate
    return g


def reference_motion(n: int = 200, duration: float = 2.0, q0=(0.0, 0.4, 0.0, 1.6), amp=(0.5, 0.4, 0.5, 0.5)):
    """A joint-space motion about ``q0`` (sums of two sines per joint, 0.6-2 Hz)
    sampled at n times: (q, q', q'') arrays (n, 4). Used to size Gamma (A.21)."""
    t = np.linspace(0.0, duration, n)[:, None]
    q0, amp = np.asarray(q0, float), np.asarray(amp, float)
    w1 = 2 * np.pi * np.array([0.7, 1.1, 1.3, 1.7])
    w2 = 2 * np.pi * np.array([1.9, 0.6, 2.0, 1.0])
    q = q0 + amp * (0.6 * np.sin(w1 * t) + 0.4 * np.sin(w2 * t + 1.0))
    qd = amp * (0.6 * w1 * np.cos(w1 * t) + 0.4 * w2 * np.cos(w2 * t + 1.0))
    qdd = -amp * (0.6 * w1**2 * np.sin(w1 * t) + 0.4 * w2**2 * np.sin(w2 * t + 1.0))
    return q, qd, qdd


def default_gamma(kd=DEFAULT_KD, rate: float = DEFAULT_RATE, coulomb_eps: float = DEFAULT_COULOMB_EPS) -> np.ndarray:
    """Gamma of A.21 on ``reference_motion`` (the regressor at the desired
    motion: q = q_d, qr = q_d). A pure function of its arguments: computed once
    per (kd, rate, coulomb_eps) and copied out (every toss builds a controller)."""
    key = (tuple(_gain(kd, "kd").tolist()), float(rate), float(coulomb_eps))
    g = _DEFAULT_GAMMA.get(key)
    if g is None:
        q, qd, qdd = reference_motion()
        Ys = np.array([controller_regressor(q[k], qd[k], qd[k], qdd[k], coulomb_eps=coulomb_eps)
                       for k in range(len(q))])
        g = _DEFAULT_GAMMA[key] = gamma_a21(Ys, kd, rate)
    return g.copy()


_DEFAULT_GAMMA: dict[tuple, np.ndarray] = {}


@dataclass(frozen=True)
class ArmGains:
    """The arm controllers' gains for one loop rate (``gains_at``): lambda (1/s), K_D
    (N m s/rad), K_P (N m/rad) per joint, and the factor on Gamma of A.21
    (``default_gamma``)."""

    lam: float
    kd: tuple[float, ...]
    kp: tuple[float, ...]
    gamma_scale: float

    def gamma(self) -> np.ndarray:
        """The diagonal of Gamma at this rate."""
        return default_gamma() * self.gamma_scale


def gains_at(hz: float) -> ArmGains:
    """The gains of an arm loop running at ``hz`` (A.2.2, A.20).

    At the thesis's 200 Hz (2.2) and faster: the defaults (``DEFAULT_LAMBDA``,
    ``DEFAULT_KD``, K_P = lambda K_D, ``default_gamma``); a faster loop only
    loosens A.20's sampling bound. Slower, with r = hz / 200: lambda, K_D and
    Gamma times r and K_P times r^2. Each gain per tick (lambda dt, K_D dt,
    K_P dt^2, Gamma dt) is then the one chosen and verified at 200 Hz, and
    lambda stays under A.20's lambda_S = nu_s / 5 (12.5 against 20 1/s at
    100 Hz). The price is a loop half as fast in continuous time at 100 Hz.

    Why: with the 200 Hz gains, a 100 Hz loop has K_D dt / H of 0.5-0.7 on the
    joints' inertias H, and the adaptation then drives the error up. On 80
    tosses (``experiment arm-control --seed 12 --policy improved``), the
    improved policy at 100 Hz caught 39 with the 200 Hz gains and 80 with these
    (80 at 200 Hz); at 50 Hz, 0 and 67 (docs/results.md).
    """
    hz = float(hz)
    if not (math.isfinite(hz) and hz > 0.0):
        raise ValueError(f"the arm loop's rate must be a positive number of Hz, got {hz!r}")
    r = min(1.0, hz / CONTROL_HZ)  # exactly 1 from 200 Hz up: the defaults to the bit
    kd = tuple(r * k for k in DEFAULT_KD)
    lam = r * DEFAULT_LAMBDA
    return ArmGains(lam, kd, tuple(lam * k for k in kd), r)


class WamAdaptiveController:
    """Slotine-Li adaptive controller of the WAM (module docstring; eq. 3.16
    with ERRATA, A.2.1, 4.1.2).

    ``a0`` is the initial estimate (``parameters_of(prior)`` for a prior
    model; ``N_PARAMS`` values). ``gamma`` the diagonal of Gamma (default
    ``default_gamma(kd)``); ``adapt`` selects the entries that adapt (bool
    mask or indices; the others stay at a0); ``bounds`` (lo, hi) the
    projection box (default ``default_bounds(a0)``). ``gravity`` is the
    stack's gravity vector in the WAM frame.
    """

    def __init__(self, a0, kp=DEFAULT_KP, kd=DEFAULT_KD, lam: float = DEFAULT_LAMBDA, gamma=None,
                 adapt=None, bounds=None, tau_max=TAU_MAX, coulomb_eps: float = DEFAULT_COULOMB_EPS,
                 gravity=wd.GRAVITY_WAM):
        a0 = np.array(a0, dtype=float)
        if a0.shape != (N_PARAMS,) or not np.all(np.isfinite(a0)):
            raise ValueError(f"a0 must be {N_PARAMS} finite values (parameters_of(prior))")
        self.a0 = a0
        self.kp = _gain(kp, "kp")
        self.kd = _gain(kd, "kd")
        self.lam = float(lam)
        if not (math.isfinite(self.lam) and self.lam > 0.0):
            raise ValueError(f"lam must be positive, got {lam!r}")
        self.tau_max = _limit(tau_max)
        self.coulomb_eps = float(coulomb_eps)
        if not (math.isfinite(self.coulomb_eps) and self.coulomb_eps >= 0.0):
            raise ValueError(f"coulomb_eps must be >= 0, got {coulomb_eps!r}")
        self.gravity = finite_vector(gravity, 3, "gravity").copy()
        g = default_gamma(self.kd, coulomb_eps=self.coulomb_eps) if gamma is None else np.asarray(gamma, float)
        if g.shape != (N_PARAMS,) or not np.all(np.isfinite(g)) or np.any(g <= 0.0):
            raise ValueError(f"gamma must be {N_PARAMS} positive values (the diagonal of Gamma)")
        self.gamma_base = g.copy()
        mask = np.ones(N_PARAMS, dtype=bool)
        if adapt is not None:
            sel = np.asarray(adapt)
            if sel.dtype == bool:
                if sel.shape != (N_PARAMS,):
                    raise ValueError(f"adapt mask must have {N_PARAMS} entries")
                mask = sel.copy()
            else:
                mask = np.zeros(N_PARAMS, dtype=bool)
                mask[sel.astype(int)] = True
        self.adapt_mask = mask
        lo, hi = default_bounds(a0) if bounds is None else (np.asarray(b, float) for b in bounds)
        if lo.shape != (N_PARAMS,) or hi.shape != (N_PARAMS,) or np.any(lo > hi) or np.any(np.isnan(lo)) \
                or np.any(np.isnan(hi)):
            raise ValueError(f"bounds must be two arrays of {N_PARAMS} values with lo <= hi")
        if np.any(a0 < lo) or np.any(a0 > hi):
            raise ValueError("a0 must lie within the bounds")
        self.lo, self.hi = lo, hi
        self._Y = np.empty((4, N_PARAMS))
        self.reset()

    # -- adaptation gain and state ------------------------------------------------------------

    def reset(self) -> None:
        """Back to a0 and gain scale 1; forget the adaptation clock."""
        self.a_hat = self.a0.copy()
        self._scale = 1.0
        self._t_adapt: float | None = None

    @property
    def gamma(self) -> np.ndarray:
        """The diagonal of Gamma now (zero for frozen entries)."""
        return self._scale * self.gamma_base * self.adapt_mask

    @property
    def adaptation_gain(self) -> float:
        return self._scale

    def set_adaptation_gain(self, scale: float) -> None:
        """Scale Gamma (1: normal; ``CATCH_GAIN_SCALE`` during a catch, 4.1.2;
        0: adaptation off, the feed-forward controller of 3.1.2)."""
        s = float(scale)
        if not (math.isfinite(s) and s >= 0.0):
            raise ValueError(f"adaptation gain scale must be finite and >= 0, got {scale!r}")
        self._scale = s

    @property
    def payload_mass(self) -> float:
        """Estimated mass held at the grasp centre (kg)."""
        return float(self.a_hat[PAYLOAD])

    # -- the law ------------------------------------------------------------------------------

    def reference(self, x: np.ndarray):
        """(q~, q~', s, qr', qr'') of eqs. 3.9-3.10 from a (5, 4) state array."""
        d = x[0:2] - x[2:4]  # q~, q~'
        ld = self.lam * d
        r = x[3:5] - ld  # qr' = q_d' - lambda q~, qr'' = q_d'' - lambda q~'
        return d[0], d[1], d[1] + ld[0], r[0], r[1]

    def regressor(self, x: np.ndarray) -> tuple[np.ndarray, tuple]:
        """(Y, reference) at a (5, 4) state array: Y of ``controller_regressor``
        at (q, q', qr', qr'') and the tuple of ``reference``."""
        ref = self.reference(x)
        mo = wd.link_motion(x[0], x[1], ref[3], ref[4], self.gravity)
        return _controller_regressor(mo, ref[3], ref[4], self.coulomb_eps, self._Y), ref

    def _torque(self, Y, ref) -> np.ndarray:
        return Y @ self.a_hat - self.kd * ref[1] - self.kp * ref[0]

    def unsaturated_torque(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """Eq. 3.16 (ERRATA) before the motor limit."""
        _time(t)
        Y, ref = self.regressor(_state(q, qd, q_d, qd_d, qdd_d))
        return self._torque(Y, ref)

    def torque(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """Eq. 3.16 (ERRATA), saturated to the motor limits."""
        return np.clip(self.unsaturated_torque(t, q, qd, q_d, qd_d, qdd_d), -self.tau_max, self.tau_max)

    def adaptation_rate(self, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """a^' = -Gamma Y^T s (ERRATA on eq. 3.12), without the projection."""
        Y, ref = self.regressor(_state(q, qd, q_d, qd_d, qdd_d))
        return -self.gamma * (Y.T @ ref[2])

    def _integrate(self, t: float, Y, s) -> None:
        dt = 0.0 if self._t_adapt is None else t - self._t_adapt
        if dt < 0.0:
            raise ValueError(f"time went backwards: {t} < {self._t_adapt}")
        if dt > 0.0 and self._scale > 0.0:
            a = self.a_hat - dt * self.gamma * (Y.T @ s)
            np.minimum(np.maximum(a, self.lo, out=a), self.hi, out=a)  # projection onto the box (= np.clip)
            self.a_hat = a
        self._t_adapt = t

    def adapt(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """Integrate a^' = -Gamma Y^T s over the time since the last call with
        the rate at this call's state (backward rectangle rule, as the FEG's
        controller), clip to the bounds, and return a^. The first call only
        starts the clock."""
        t = _time(t)
        Y, ref = self.regressor(_state(q, qd, q_d, qd_d, qdd_d))
        self._integrate(t, Y, ref[2])
        return self.a_hat.copy()

    def step(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """One 200 Hz tick (2.2): ``adapt`` then ``torque`` with one regressor."""
        t = _time(t)
        Y, ref = self.regressor(_state(q, qd, q_d, qd_d, qdd_d))
        self._integrate(t, Y, ref[2])
        return clip(self._torque(Y, ref), -self.tau_max, self.tau_max)

    def lyapunov(self, q, qd, q_d, qd_d, a_true, H) -> float:
        """V of A.14 for the true parameters ``a_true`` and mass matrix ``H``,
        V = 1/2 s^T H s + 1/2 a~^T Gamma^-1 a~ + 1/2 q~^T (K_P + lambda K_D) q~,
        over the adapting entries (a diagnostic for tests)."""
        x = _state(q, qd, q_d, qd_d, np.zeros(4))
        e, ed = x[0] - x[2], x[1] - x[3]
        s = ed + self.lam * e
        m = self.adapt_mask
        at = (self.a_hat - np.asarray(a_true, dtype=float))[m]
        return float(0.5 * s @ np.asarray(H) @ s + 0.5 * at @ (at / (self._scale * self.gamma_base[m]))
                     + 0.5 * e @ ((self.kp + self.lam * self.kd) * e))


# --------------------------------------------------------------------------
# Cartesian paths to joint space
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class JointDesired:
    """Desired joint motion for a Cartesian set point. ``success`` False:
    ``q`` is the best joint vector found (within the joint limits) and
    ``qd``, ``qdd`` are zero (hold), never NaN."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    success: bool
    error: float  # |p_d - FK(q)|, m


_LIMITS = DEFAULT.wam
_LO = np.asarray(_LIMITS.lower, dtype=float)
_HI = np.asarray(_LIMITS.upper, dtype=float)


def _damped_jjt(J: np.ndarray, singular_threshold: float) -> np.ndarray:
    """J J^T + mu^2 1, mu = 0 unless the smallest singular value of J is
    below the threshold (damped least squares near a singularity, as wam_ik)."""
    JJ = J @ J.T
    t2 = singular_threshold * singular_threshold
    # the smallest eigenvalue of the SPD 3 x 3 J J^T is at least 4 det / trace^2
    # (l1 = det / (l2 l3) and l2 l3 <= (trace / 2)^2): far from a singularity that
    # settles it without the eigen-solver (with a margin for rounding)
    (a, b, c), (_, d, e), (_, _, f) = JJ.tolist()
    det = a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d)
    tr = a + d + f
    if 4.0 * det >= 1.01 * t2 * tr * tr:
        return JJ
    s2 = float(np.linalg.eigvalsh(JJ)[0])
    if s2 < t2:
        JJ[np.diag_indices(3)] += t2 - max(s2, 0.0)
    return JJ


#: (q's bytes, (p, J, S) at q) of the last position ``_endpoint_at`` evaluated
_LAST_ENDPOINT: tuple = (None, None)


def _endpoint_at(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """End point, Jacobian and joint axes at q (``wd.endpoint_jacobian_from_frames``), read-only.
    The last q is kept: a Newton solve seeded where the previous one converged (the posture
    search along a path, 4.6; the forearm's posture from the tick's q_d) starts where the
    previous solve last evaluated."""
    global _LAST_ENDPOINT
    key = q.tobytes()
    last = _LAST_ENDPOINT
    if last[0] == key:
        return last[1]
    pJS = wd.endpoint_jacobian_from_frames(wd.frames(q))
    for x in pJS:
        x.flags.writeable = False
    _LAST_ENDPOINT = (key, pJS)
    return pJS


def _position_solve(q_now, p_d: np.ndarray, q: np.ndarray, tol: float, max_iter: int):
    """q with FK(q) = p_d: Newton's method on the position from ``q`` (minimum-norm steps),
    ``wam_ik.position_ik`` from the seed where it does not converge or leaves the joint
    limits. Returns (q, error m, success, (p, J, S) at q for the rates, or None if failed)."""
    ok = False
    err = math.inf
    for _ in range(max_iter + 1):
        p, J, S = _endpoint_at(q)
        e = p_d - p
        err = math.sqrt(float(e @ e))
        if err < tol:
            ok = bool(((q >= _LO) & (q <= _HI)).all())
            break
        try:
            q = q + J.T @ np.linalg.solve(J @ J.T, e)
        except np.linalg.LinAlgError:
            break
        if not all(map(math.isfinite, q.tolist())):
            break
    if ok:
        return q, err, True, (p, J, S)
    seed = q if np.isfinite(q).all() else finite_vector(q_now, 4, "q_now")
    res = wam_ik.position_ik(p_d, np.clip(seed, _LO, _HI), tol=tol)
    if not res.success:
        return res.q, res.error, False, None
    return res.q, res.error, True, _endpoint_at(np.asarray(res.q, dtype=float))


def joint_position_for(q_now, p_d, q_seed=None, *, tol: float = 1e-7, max_iter: int = 8) -> tuple[np.ndarray, bool]:
    """The position part of ``cartesian_to_joint_desired`` alone (its q and success, the
    same bits), for callers that need no rates: (q, success)."""
    p = finite_vector(p_d, 3, "p_d")
    q = finite_vector(q_now if q_seed is None else q_seed, 4, "q_seed").copy()
    q, _, ok, _ = _position_solve(q_now, p, q, tol, max_iter)
    return q, ok


def cartesian_to_joint_desired(q_now, p_d, v_d, a_d, q_seed=None, *, tol: float = 1e-7, max_iter: int = 8,
                               singular_threshold: float = 1e-2) -> JointDesired:
    """Joint-space desired motion for an end-point path sample (p_d, v_d, a_d)
    (WAM frame; 4.5): q_d by Newton's method on the position from ``q_seed``
    (default ``q_now``; pass the previous q_d advanced by q_d' dt + q_d'' dt^2/2
    for a continuous path, as ``CartesianJointMapper`` does); q_d' = J^+ v_d,
    minimum-norm (no null-space velocity, as ``wam_ik``), and q_d'' its exact
    time derivative, which adds a null-space term to J^+ (a_d - J' q_d'), so
    the three are one consistent joint path. When Newton does not converge or
    leaves the joint limits, ``wam_ik.position_ik`` solves from the seed; if
    that fails, the result is marked unsuccessful (q within the limits, zero
    rates)."""
    try:
        x = np.array((p_d, v_d, a_d), dtype=float)
    except (ValueError, TypeError):
        x = None
    if x is None or x.shape != (3, 3) or not np.isfinite(x).all():
        raise ValueError("p_d, v_d, a_d must be finite 3-vectors")
    p_d, v_d, a_d = x
    q = finite_vector(q_now if q_seed is None else q_seed, 4, "q_seed").copy()
    q, err, ok, at_q = _position_solve(q_now, p_d, q, tol, max_iter)
    if not ok:
        return JointDesired(q, np.zeros(4), np.zeros(4), False, err)
    p, J, S = at_q
    # q' = J^T y with J J^T y = v; differentiating J q' = v gives
    # q'' = J^+ (a - J' q') + (1 - J^+ J) J'^T y
    JJi = np.linalg.inv(_damped_jjt(J, singular_threshold))
    y = JJi @ v_d
    qd = J.T @ y
    Jd = wd.endpoint_jacobian_rate(S, p, J, qd)
    n = Jd.T @ y
    qdd = J.T @ (JJi @ (a_d - Jd @ qd - J @ n)) + n
    return JointDesired(q, qd, qdd, True, err)


class CartesianJointMapper:
    """Maps a Cartesian path to joint space tick by tick: each call seeds
    Newton's method with the previous desired joints advanced by a Taylor
    step, so q_d is continuous and consistent with q_d', q_d'' (resolved
    rate with a position correction)."""

    def __init__(self, q_start, **options):
        self._q = finite_vector(q_start, 4, "q_start").copy()
        self._qd = np.zeros(4)
        self._qdd = np.zeros(4)
        self._t: float | None = None
        self._options = options
        self._last: tuple[bytes, JointDesired] | None = None

    def update(self, t, p_d, v_d, a_d, q_now=None) -> JointDesired:
        t = _time(t)
        dt = 0.0 if self._t is None else t - self._t
        if dt < 0.0:
            raise ValueError(f"time went backwards: {t} < {self._t}")
        seed = self._q + dt * self._qd + 0.5 * dt * dt * self._qdd
        q_ref = self._q if q_now is None else q_now
        # cartesian_to_joint_desired is a pure function of its inputs: a set point held
        # still (the arm waiting at home, most of a toss) gives the same inputs every
        # tick, so the last answer is reused (copied) when they are bit for bit the same
        key = b"".join(np.asarray(x, dtype=float).tobytes() for x in (q_ref, seed, p_d, v_d, a_d))
        if self._last is not None and self._last[0] == key:
            o = self._last[1]
            out = JointDesired(o.q.copy(), o.qd.copy(), o.qdd.copy(), o.success, o.error)
        else:
            out = cartesian_to_joint_desired(q_ref, p_d, v_d, a_d, seed, **self._options)
            self._last = (key, JointDesired(out.q.copy(), out.qd.copy(), out.qdd.copy(), out.success, out.error))
        self._q, self._qd, self._qdd, self._t = out.q, out.qd, out.qdd, t
        return out
