"""Joint-space controllers of the Fast Eye Gimbals (thesis 3.1.2-3.1.4, A.2).

Every controller maps explicit time stamps and the state (q, q') with the
desired trajectory (q_d, q_d', q_d'') to joint torques (tilt, pan) in N m,
saturated to the motor limit (``feg.xml`` ctrlrange, +/-0.5 N m):

* :class:`PDController`: eq. 3.6, tau = -K_D q~' - K_P q~.
* :class:`PIDController`: eq. 3.7, adds -K_I int q~ dt (integrated from the
  time stamps, with anti-windup).
* :class:`FeedForwardController`: the adaptive law with frozen estimates
  (3.1.2): tau = Y(q, q', qr', qr'') a^ - K_D q~' - K_P q~.
* :class:`SlotineLiAdaptiveController`: eq. 3.16 as corrected by ERRATA,
  tau = Y a^ - K_D q~' - K_P q~, with s = q~' + lambda q~,
  qr' = q_d' - lambda q~, qr'' = q_d'' - lambda q~', and the adaptation law
  a^' = -Gamma Y^T s (ERRATA on eq. 3.12, A.17).

Errors are q~ = q - q_d (3.1.2). Rates (2.2): the torque law is meant to run at
the 2 kHz servo rate (``torque``) and the adaptation at the 400 Hz eye-control
rate (``adapt``, which integrates a^' over the time since its last call with
the rate at the current state). ``step`` runs both on one 2 kHz clock,
adapting on the ticks of its own 400 Hz period; the torques between ticks use
the latest estimate.

Gains
-----
The thesis gives lambda = 50 and Gamma (eq. 3.19) but no K_P, K_D, K_I
("tuned as high as possible while minimizing oscillations", 3.1.4). Ours
(choose) are set for the twin's gimbal, H ~ 1e-3 kg m^2:
K_P = 4 N m/rad and K_D = 0.08 N m s/rad per joint (about 60 rad/s natural
frequency, damping ratio ~0.6, K_P = lambda K_D), K_I = 20 N m/(rad s).

Gamma (eq. 3.19) is listed in the thesis's parameter order of eq. 3.15, and
``activecatch.control.feg_dynamics`` keeps that order (a1 product of inertia,
a2-a3 tilt inertias, a4-a5 cross inertias, a6 pan inertia, a7 m2 g d, a8-a9
Coulomb, a10-a11 viscous), so entry i of the thesis's Gamma goes with our a_i.
The units are taken as SI (kg m^2, N m, N m s).

The relative sizes of the thesis's gains are kept: they follow A.21
(Gamma ~ diag(int Y^T Y dt)^-1), which depends on the trajectory's regressor,
not on the plant. Their overall size is plant dependent (the stiffness of the
estimate loop is ~ Y Gamma Y^T / H), and the twin's gimbal is light
(H ~ 1e-3 kg m^2), and Y grows as omega^2 with the trajectory's speed. Measured
in the MuJoCo twin (2 kHz torque, 400 Hz adaptation, a^(0) = 0, rms error
after 1 s of 3 s): with eq. 3.19 as printed (scale 1) the 400 Hz estimate loop
saturates the motors and diverges on trajectory 3.18 at omega = 5 (rms 5-14
mrad) and on both trajectories at omega = 10 (56-140 mrad); scales 0.3 and 0.1
track best at omega = 5 (0.1-0.3 mrad) but diverge at omega = 10; scales
0.003-0.02 are stable on trajectories 3.17 and 3.18 at omega = 5, 7, 10 rad/s,
0.03 touches the motor limit on 3.18 at omega = 10. :data:`GAMMA_SCALE` = 0.02
(rms 0.35-0.9 mrad per joint, against 7-30 mrad for PD with the same gains).
"""

from __future__ import annotations

import math

import numpy as np

from activecatch.config import DEFAULT
from activecatch.control import checks
from activecatch.control import feg_dynamics as fd

#: Motor torque limit (feg.xml ctrlrange), N m.
TAU_MAX = 0.5
#: Controller bandwidth lambda, 1/s (3.1.4).
DEFAULT_LAMBDA = 50.0
#: Position gain, N m/rad per joint (choose).
DEFAULT_KP = (4.0, 4.0)
#: Velocity gain, N m s/rad per joint (choose).
DEFAULT_KD = (0.08, 0.08)
#: Integral gain, N m/(rad s) per joint (choose).
DEFAULT_KI = (20.0, 20.0)
#: Adaptation gains of eq. 3.19, thesis order = our order (eq. 3.15).
THESIS_GAMMA = (0.29, 0.72, 1.73, 0.04, 0.02, 0.10, 112.28, 32.12, 10.88, 10.26, 1.82)
#: Overall scale applied to eq. 3.19 for the twin (choose; see module docstring).
GAMMA_SCALE = 0.02
#: Adaptation gains used by default: eq. 3.19 times GAMMA_SCALE, SI units.
DEFAULT_GAMMA = tuple(GAMMA_SCALE * g for g in THESIS_GAMMA)
#: Low-level servo and adaptation rates, Hz (2.2).
SERVO_HZ = DEFAULT.rates.servo_hz
ADAPT_HZ = DEFAULT.rates.eye_control_hz


def _gain(x, name: str, allow_zero: bool = False) -> np.ndarray:
    return checks.gain_vector(x, 2, name, allow_zero)


def _limit(tau_max) -> np.ndarray:
    return checks.torque_limit(tau_max, 2)


_time = checks.time_stamp


def _state(q, qd, q_d, qd_d, qdd_d):
    # fast path: one array and one finiteness check (this runs at 2 kHz)
    try:
        x = np.array((q, qd, q_d, qd_d, qdd_d), dtype=float)
    except (ValueError, TypeError):
        x = None
    if x is not None and x.shape == (5, 2) and np.isfinite(x).all():
        return x
    out = []
    for v, name in ((q, "q"), (qd, "qd"), (q_d, "q_d"), (qd_d, "qd_d"), (qdd_d, "qdd_d")):
        a = np.asarray(v, dtype=float)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be a finite pair (tilt, pan), got {v!r}")
        out.append(a)
    return out


class PDController:
    """PD on each joint, eq. 3.6: tau = -K_D (q' - q_d') - K_P (q - q_d).

    ``q_d''`` is accepted for a common signature and ignored.
    """

    def __init__(self, kp=DEFAULT_KP, kd=DEFAULT_KD, tau_max=TAU_MAX):
        self.kp = _gain(kp, "kp")
        self.kd = _gain(kd, "kd", allow_zero=True)
        self.tau_max = _limit(tau_max)

    def reset(self) -> None:
        """Nothing to forget (stateless); for a common interface."""

    def _saturate(self, tau: np.ndarray) -> np.ndarray:
        return np.clip(tau, -self.tau_max, self.tau_max)

    def torque(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        _time(t)
        q, qd, q_d, qd_d, _ = _state(q, qd, q_d, qd_d, qdd_d)
        return self._saturate(-self.kd * (qd - qd_d) - self.kp * (q - q_d))


class PIDController(PDController):
    """PID on each joint, eq. 3.7: tau = -K_D q~' - K_P q~ - K_I int q~ dt.

    The integral is accumulated from the time stamps of successive ``torque``
    calls (rectangle rule on the previous error, so a call's own error acts
    through K_P at once and through K_I from the next call). It is clamped so
    that |K_I int q~| <= tau_max (anti-windup; the thesis is silent).
    """

    def __init__(self, kp=DEFAULT_KP, kd=DEFAULT_KD, ki=DEFAULT_KI, tau_max=TAU_MAX):
        super().__init__(kp, kd, tau_max)
        self.ki = _gain(ki, "ki", allow_zero=True)
        # anti-windup: |K_I int q~| <= tau_max (no cap on a joint with K_I = 0)
        ki_safe = np.where(self.ki > 0.0, self.ki, 1.0)
        self._cap = np.where(self.ki > 0.0, self.tau_max / ki_safe, np.inf)
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(2)  # rad s
        self._t_last: float | None = None
        self._e_last = np.zeros(2)

    def torque(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        t = _time(t)
        q, qd, q_d, qd_d, _ = _state(q, qd, q_d, qd_d, qdd_d)
        e = q - q_d
        if self._t_last is not None:
            dt = t - self._t_last
            if dt < 0.0:
                raise ValueError(f"time went backwards: {t} < {self._t_last}")
            self.integral = np.clip(self.integral + self._e_last * dt, -self._cap, self._cap)
        self._t_last, self._e_last = t, e
        return self._saturate(-self.kd * (qd - qd_d) - self.kp * e - self.ki * self.integral)


class FeedForwardController(PDController):
    """The adaptive controller's torque law with constant estimates (3.1.2):

        tau = Y(q, q', qr', qr'') a^ - K_D q~' - K_P q~,
        qr' = q_d' - lambda q~,  qr'' = q_d'' - lambda q~'  (eqs. 3.10, 3.16).

    ``a_hat`` is in the order of ``feg_dynamics.PARAM_NAMES``; with the true
    parameters this is the Slotine-Li feed-forward of a known model.
    """

    def __init__(self, a_hat, kp=DEFAULT_KP, kd=DEFAULT_KD, lam=DEFAULT_LAMBDA, tau_max=TAU_MAX, coulomb_eps=0.0):
        super().__init__(kp, kd, tau_max)
        self.a_hat = np.array(a_hat, dtype=float)
        if self.a_hat.shape != (fd.N_PARAMS,) or not np.all(np.isfinite(self.a_hat)):
            raise ValueError(f"a_hat must be {fd.N_PARAMS} finite values")
        self.lam = float(lam)
        if not (math.isfinite(self.lam) and self.lam > 0.0):
            raise ValueError(f"lam must be positive, got {lam!r}")
        self.coulomb_eps = float(coulomb_eps)
        if not (math.isfinite(self.coulomb_eps) and self.coulomb_eps >= 0.0):
            raise ValueError(f"coulomb_eps must be >= 0, got {coulomb_eps!r}")
        self._Y = np.zeros((2, fd.N_PARAMS))

    def reference(self, q, qd, q_d, qd_d, qdd_d):
        """(q~, q~', s, qr', qr'') of eqs. 3.9-3.10 for validated arrays."""
        e, ed = q - q_d, qd - qd_d
        return e, ed, ed + self.lam * e, qd_d - self.lam * e, qdd_d - self.lam * ed

    def unsaturated_torque(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """Eq. 3.16 before the motor limit."""
        _time(t)
        q, qd, q_d, qd_d, qdd_d = _state(q, qd, q_d, qd_d, qdd_d)
        e, ed, _, qd_r, qdd_r = self.reference(q, qd, q_d, qd_d, qdd_d)
        Y = fd.regressor(q, qd, qd_r, qdd_r, self.coulomb_eps, out=self._Y)
        return Y @ self.a_hat - self.kd * ed - self.kp * e

    def torque(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        return self._saturate(self.unsaturated_torque(t, q, qd, q_d, qd_d, qdd_d))


class SlotineLiAdaptiveController(FeedForwardController):
    """Slotine-Li adaptive controller with separate K_P, K_D (eq. 3.16 with
    ERRATA; A.2.1):

        tau  = Y a^ - K_D q~' - K_P q~           (``torque``, 2 kHz)
        a^'  = -Gamma Y^T s                      (``adapt``, 400 Hz)

    With H' - 2C skew, the Lyapunov function of A.14,
    V = 1/2 s^T H s + 1/2 a~^T Gamma^-1 a~ + 1/2 q~^T (K_P + lambda K_D) q~,
    has V' = -q~'^T K_D q~' - lambda q~^T K_P q~ <= 0 (A.18) on the nominal,
    unsaturated model; friction written with sgn(qr') only adds dissipation.

    ``gamma`` is the diagonal of Gamma (or an 11 x 11 SPD matrix); ``a0`` the
    initial estimates (zero: "no initial knowledge", 3.1.4).
    ``adapt_hz`` sets the period of ``step``'s adaptation ticks.
    """

    def __init__(
        self,
        kp=DEFAULT_KP,
        kd=DEFAULT_KD,
        lam=DEFAULT_LAMBDA,
        gamma=DEFAULT_GAMMA,
        a0=None,
        tau_max=TAU_MAX,
        coulomb_eps=0.0,
        adapt_hz=ADAPT_HZ,
    ):
        a0 = np.zeros(fd.N_PARAMS) if a0 is None else a0
        super().__init__(a0, kp, kd, lam, tau_max, coulomb_eps)
        self.a0 = self.a_hat.copy()
        G = np.asarray(gamma, dtype=float)
        if G.shape == (fd.N_PARAMS,):
            G = np.diag(G)
        if G.shape != (fd.N_PARAMS, fd.N_PARAMS) or not np.all(np.isfinite(G)):
            raise ValueError(f"gamma must be {fd.N_PARAMS} values or an {fd.N_PARAMS}x{fd.N_PARAMS} matrix")
        if not np.allclose(G, G.T) or np.any(np.linalg.eigvalsh(G) <= 0.0):
            raise ValueError("gamma must be symmetric positive definite")
        self.gamma = G
        self.adapt_hz = float(adapt_hz)
        if not (math.isfinite(self.adapt_hz) and self.adapt_hz > 0.0):
            raise ValueError(f"adapt_hz must be positive, got {adapt_hz!r}")
        self._Ya = np.zeros((2, fd.N_PARAMS))
        self._YaT = self._Ya.T  # a view of the buffer: Y^T without building it at every tick
        self.reset()

    def reset(self) -> None:
        """Back to the initial estimates; forget the adaptation clock."""
        self.a_hat = self.a0.copy()
        self._t_adapt: float | None = None
        self._next_tick: float | None = None

    def adapt(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """Integrate a^' = -Gamma Y^T s over the time since the last call and
        return a^. The rate is the one at this call's state (backward
        rectangle rule): the estimate used by the next torques already sees
        the latest error, which keeps the 400 Hz loop stable at larger Gamma
        than holding the previous call's rate would. The first call only
        starts the clock."""
        t = _time(t)
        dt = 0.0 if self._t_adapt is None else t - self._t_adapt
        if dt < 0.0:
            raise ValueError(f"time went backwards: {t} < {self._t_adapt}")
        if dt > 0.0:
            self.a_hat = self.a_hat + dt * self.adaptation_rate(q, qd, q_d, qd_d, qdd_d)
        self._t_adapt = t
        return self.a_hat.copy()

    def _adapt_at(self, t: float, q: np.ndarray, qd: np.ndarray, qd_r: np.ndarray, qdd_r: np.ndarray,
                  s: np.ndarray) -> np.ndarray:
        """``adapt`` for a validated state given by its reference (qr', qr'', s
        of eqs. 3.9-3.10) -- the 400 Hz eye block's path, same arithmetic.
        ``q``, ``qd``, ``qd_r``, ``qdd_r``: two floats each (arrays or tuples); ``s`` an array.
        Returns the regressor Y(q, q', qr', qr'') (this controller's buffer,
        overwritten by the next call) for the caller's feed-forward."""
        Y = fd.regressor(q, qd, qd_r, qdd_r, self.coulomb_eps, out=self._Ya)
        dt = 0.0 if self._t_adapt is None else t - self._t_adapt
        if dt < 0.0:
            raise ValueError(f"time went backwards: {t} < {self._t_adapt}")
        if dt > 0.0:
            # np.dot: the BLAS products of ``@`` (bit for bit) without matmul's ufunc
            # dispatch; a - dt g is a + dt (-g) exactly (IEEE subtraction adds the negation)
            self.a_hat = self.a_hat - dt * np.dot(self.gamma, np.dot(self._YaT, s))
        self._t_adapt = t
        return Y

    def adaptation_rate(self, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """a^' = -Gamma Y^T s (ERRATA on eq. 3.12), in the units of a per second."""
        q, qd, q_d, qd_d, qdd_d = _state(q, qd, q_d, qd_d, qdd_d)
        _, _, s, qd_r, qdd_r = self.reference(q, qd, q_d, qd_d, qdd_d)
        Y = fd.regressor(q, qd, qd_r, qdd_r, self.coulomb_eps, out=self._Ya)
        return -(self.gamma @ (Y.T @ s))

    def step(self, t, q, qd, q_d, qd_d, qdd_d) -> np.ndarray:
        """One servo tick: ``adapt`` when t reaches the next 1/adapt_hz tick,
        then ``torque``."""
        t = _time(t)
        if self._next_tick is None or t >= self._next_tick - 1e-9:
            self.adapt(t, q, qd, q_d, qd_d, qdd_d)
            period = 1.0 / self.adapt_hz
            # keep the tick grid through jitter; restart it after a gap
            nxt = t + period if self._next_tick is None else self._next_tick + period
            self._next_tick = nxt if nxt > t + 1e-9 else t + period
        return self.torque(t, q, qd, q_d, qd_d, qdd_d)

    def lyapunov(self, q, qd, q_d, qd_d, a_true, H=None) -> float:
        """V of A.14 for the true parameters ``a_true`` (a diagnostic)."""
        q, qd, q_d, qd_d, _ = _state(q, qd, q_d, qd_d, np.zeros(2))
        e, ed = q - q_d, qd - qd_d
        s = ed + self.lam * e
        H = fd.mass_matrix(q, a_true) if H is None else H
        at = self.a_hat - np.asarray(a_true, dtype=float)
        return float(
            0.5 * s @ H @ s
            + 0.5 * at @ np.linalg.solve(self.gamma, at)
            + 0.5 * e @ ((self.kp + self.lam * self.kd) * e)
        )
