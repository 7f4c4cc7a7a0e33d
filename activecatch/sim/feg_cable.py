"""The camera's video cable on each Fast Eye Gimbal: an unmodelled load (3.1.2, 3.1.4).

The thesis blames the video signal cable for PD's large errors (3.1.2: "the
video signal cable from the camera creating large errors", the reason for the
PID's integral) and, with the cable transmission, for the adaptive
controller's negative inertia estimates (3.1.4: "an accurate model for the
cable needs to be included"). It gives no numbers. This module adds such a
cable to the twin as joint torques outside the model of
``activecatch.control.feg_dynamics`` (eqs. 3.1-3.5, 3.13), per joint j of each
gimbal, with x = q_j - q_rest,j:

    tau_cable = -k x - k3 x^3          spring about the cable's relaxed angle,
                                       stiffening as the cable wraps
              + h                      hysteresis (Dahl): the cable's bending
                                       and rubbing at the cable guide
              - c_s tanh(q'/v_c)       extra Coulomb friction
              - c_v q'                 extra viscous friction

The hysteresis torque h follows Dahl's model with exponent 1, written in the
joint's displacement so that it is rate independent and exact per step:
dh/dq = -(sign(dq) H + h) / w, i.e. for a displacement dq

    h <- -sign(dq) H + (h + sign(dq) H) exp(-|dq| / w),

so |h| <= H always, h opposes the motion once the joint has moved a few w, and
a closed loop in q dissipates energy (the loop's area). The spring is
conservative (potential 1/2 k x^2 + 1/4 k3 x^4); the friction part dissipates
at every instant (tau q' <= 0).

Of these, the adaptive controller can absorb the extra Coulomb and viscous
friction (columns 8-11 of Y, eq. 3.14) but not the spring and the hysteresis,
which depend on position in a way no column of Y has; they are what is left
for it to track against, as in the thesis.

Magnitudes (choose; ``DEFAULT_CABLE``). The FEG motors give +/-0.5 N m
(feg.xml); the camera's gravity torque, already in the model through its
offset centre of mass, is m2 g d = 0.088 N m. A thin coaxial video cable
looping from the yoke to the base is taken to be a load of the same order as
the camera's gravity over the joints' travel: k = 0.06 N m/rad and k3 =
0.25 N m/rad^3 give 0.06 N m at x = 0.5 rad (0.14 N m at 0.7 rad), a
hysteresis of H = 0.015 N m reached within w = 0.03 rad, and friction that
doubles the model's (0.004 N m Coulomb, 0.002 N m s/rad viscous). The relaxed
angles sit a little off the home pose (the cable is routed to one side).
Measured by ``activecatch.experiments.eye_control`` (seed 0, K_P = 4 N m/rad,
K_D = 0.08 N m s/rad, trajectories 3.17/3.18 at w = 5 and 7 rad/s, after the
first second): PD 0.8-1.0 deg rms (1.7-1.8 deg max), adaptive 0.14-0.23 deg rms
(0.5-0.7 deg max), 4-6 times better; without the cable the adaptive
controller reaches 0.05 deg. The thesis reports ~0.5 deg and ~4x (3.1.4).

Seeded variation between the two eyes: every magnitude of each eye is the
nominal one times (1 + spread u), u uniform on [-1, 1], and each relaxed
angle is shifted by rest_spread u (rad), drawn from one
``numpy.random.Generator``.

The torques are written to ``data.qfrc_applied`` of the gimbals' dofs before
every physics step (:meth:`FegCable.install` wraps the twin's stepping on the
instance; ``twin.py`` is untouched). They act on the true joint state, not the
encoders'.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

#: Joint order within a gimbal.
JOINTS = ("tilt", "pan")


def _pair(x, name: str, nonneg: bool = True) -> tuple[float, float]:
    v = np.asarray(x, dtype=float)
    if v.shape == ():
        v = np.full(2, float(v))
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a finite scalar or a (tilt, pan) pair, got {x!r}")
    if nonneg and np.any(v < 0.0):
        raise ValueError(f"{name} must be non-negative, got {v}")
    return float(v[0]), float(v[1])


@dataclass(frozen=True)
class CableParams:
    """The cable load of one gimbal (or the nominal one of both), per joint
    (tilt, pan), SI units; see the module docstring for the law.

    ``stiffness`` k (N m/rad), ``stiffening`` k3 (N m/rad^3), ``rest_angle``
    (rad), ``hysteresis_torque`` H (N m), ``hysteresis_width`` w (rad, > 0),
    ``coulomb`` c_s (N m), ``viscous`` c_v (N m s/rad); ``coulomb_velocity``
    v_c (rad/s) smooths the Coulomb sign; ``spread`` (fraction) and
    ``rest_spread`` (rad) set the seeded variation between the eyes.
    """

    stiffness: tuple[float, float] = (0.06, 0.06)
    stiffening: tuple[float, float] = (0.25, 0.25)
    rest_angle: tuple[float, float] = (0.10, -0.10)
    hysteresis_torque: tuple[float, float] = (0.015, 0.015)
    hysteresis_width: tuple[float, float] = (0.03, 0.03)
    coulomb: tuple[float, float] = (0.004, 0.004)
    viscous: tuple[float, float] = (0.002, 0.002)
    coulomb_velocity: float = 0.01
    spread: float = 0.2
    rest_spread: float = 0.05

    def __post_init__(self) -> None:
        for name in ("stiffness", "stiffening", "hysteresis_torque", "coulomb", "viscous"):
            object.__setattr__(self, name, _pair(getattr(self, name), name))
        object.__setattr__(self, "rest_angle", _pair(self.rest_angle, "rest_angle", nonneg=False))
        w = _pair(self.hysteresis_width, "hysteresis_width")
        if min(w) <= 0.0:
            raise ValueError(f"hysteresis_width must be positive, got {w}")
        object.__setattr__(self, "hysteresis_width", w)
        for name in ("coulomb_velocity", "spread", "rest_spread"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and non-negative, got {v}")
            object.__setattr__(self, name, v)
        if self.coulomb_velocity <= 0.0:
            raise ValueError("coulomb_velocity must be positive")
        if self.spread >= 1.0:
            raise ValueError(f"spread must be below 1 (magnitudes stay non-negative), got {self.spread}")

    @classmethod
    def zero(cls) -> "CableParams":
        """No cable: every torque is zero."""
        return cls(stiffness=0.0, stiffening=0.0, hysteresis_torque=0.0, coulomb=0.0, viscous=0.0,
                   spread=0.0, rest_spread=0.0)

    def scaled(self, factor: float) -> "CableParams":
        """All torque magnitudes times ``factor`` (angles and spreads kept)."""
        f = float(factor)
        if not (math.isfinite(f) and f >= 0.0):
            raise ValueError(f"factor must be finite and non-negative, got {factor!r}")
        return replace(self, **{n: tuple(f * v for v in getattr(self, n))
                                for n in ("stiffness", "stiffening", "hysteresis_torque", "coulomb", "viscous")})

    def as_dict(self) -> dict:
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v) for f in fields(self)}


#: The nominal cable (choose; see the module docstring).
DEFAULT_CABLE = CableParams()


def spring_torque(q, p: CableParams) -> np.ndarray:
    """-k x - k3 x^3 with x = q - q_rest, per joint (N m)."""
    x = np.asarray(q, dtype=float) - np.array(p.rest_angle)
    return -np.array(p.stiffness) * x - np.array(p.stiffening) * x**3


def spring_energy(q, p: CableParams) -> float:
    """Potential of the spring, 1/2 k x^2 + 1/4 k3 x^4 summed over the joints (J)."""
    x = np.asarray(q, dtype=float) - np.array(p.rest_angle)
    return float(np.sum(0.5 * np.array(p.stiffness) * x**2 + 0.25 * np.array(p.stiffening) * x**4))


def friction_torque(qd, p: CableParams) -> np.ndarray:
    """-c_s tanh(q'/v_c) - c_v q', per joint (N m); tau q' <= 0 always."""
    v = np.asarray(qd, dtype=float)
    return -np.array(p.coulomb) * np.tanh(v / p.coulomb_velocity) - np.array(p.viscous) * v


def hysteresis_update(h, dq, p: CableParams) -> np.ndarray:
    """Dahl's hysteresis torque after a joint displacement ``dq`` (exact for
    dh/dq = -(sign(dq) H + h)/w over the step); |h| stays within H."""
    h = np.asarray(h, dtype=float)
    dq = np.asarray(dq, dtype=float)
    H = np.array(p.hysteresis_torque)
    target = -np.sign(dq) * H
    return target + (h - target) * np.exp(-np.abs(dq) / np.array(p.hysteresis_width))


def draw_eye_params(params: CableParams, rng: np.random.Generator, n_eyes: int = 2) -> tuple[CableParams, ...]:
    """Each eye's cable: magnitudes times (1 + spread u), relaxed angles plus
    rest_spread u, u ~ U[-1, 1] (one draw per entry, in a fixed order)."""
    out = []
    for _ in range(n_eyes):
        kw = {}
        for name in ("stiffness", "stiffening", "hysteresis_torque", "hysteresis_width", "coulomb", "viscous"):
            u = rng.uniform(-1.0, 1.0, 2)
            kw[name] = tuple(np.array(getattr(params, name)) * (1.0 + params.spread * u))
        u = rng.uniform(-1.0, 1.0, 2)
        kw["rest_angle"] = tuple(np.array(params.rest_angle) + params.rest_spread * u)
        out.append(replace(params, spread=0.0, rest_spread=0.0, **kw))
    return tuple(out)


class FegCable:
    """The video cables of the twin's two gimbals.

    ``FegCable(params, seed)`` draws each eye's cable from ``params`` (see
    :func:`draw_eye_params`; ``seed`` is an int or a ``numpy.random.Generator``).
    :meth:`install` makes the twin apply it before every physics step;
    :meth:`apply` does one step's worth by hand. The hysteresis state is
    carried between steps from the true joint displacements.
    """

    def __init__(self, params: CableParams = DEFAULT_CABLE, seed: int | np.random.Generator = 0):
        if not isinstance(params, CableParams):
            raise ValueError(f"params must be a CableParams, got {type(params).__name__}")
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.nominal = params
        self.eyes = draw_eye_params(params, rng)
        self.h = np.zeros((2, 2))  # hysteresis torque per eye and joint, N m
        self._q_prev: np.ndarray | None = None
        self._dofs: list[np.ndarray] | None = None
        self._qpos: list[np.ndarray] | None = None
        self.last_torque = np.zeros((2, 2))

    def _index(self, twin) -> None:
        self._qpos = [np.asarray(i) for i in twin.ix.feg_qpos]
        self._dofs = [np.asarray(i) for i in twin.ix.feg_qvel]

    def reset(self, twin) -> None:
        """Forget the hysteresis (cable relaxed) and take the current joint
        angles as the reference; call after placing the joints (``set_q``)."""
        self._index(twin)
        self.h[:] = 0.0
        self._q_prev = np.array([twin.data.qpos[i] for i in self._qpos])
        for dofs in self._dofs:
            twin.data.qfrc_applied[dofs] = 0.0

    def torque(self, eye: int, q, qd, h) -> np.ndarray:
        """The cable's torque on gimbal ``eye`` (0 or 1) at joint angles ``q``,
        velocities ``qd`` and hysteresis torque ``h`` (N m, per joint)."""
        p = self.eyes[eye]
        return spring_torque(q, p) + np.asarray(h, dtype=float) + friction_torque(qd, p)

    def apply(self, twin) -> np.ndarray:
        """Update the hysteresis from the joints' motion since the last call
        and write the cables' torques to ``twin.data.qfrc_applied``; returns
        them, shape (2 eyes, 2 joints)."""
        if self._q_prev is None:
            self.reset(twin)
        d = twin.data
        q = np.array([d.qpos[i] for i in self._qpos])
        qd = np.array([d.qvel[i] for i in self._dofs])
        for e in range(2):
            self.h[e] = hysteresis_update(self.h[e], q[e] - self._q_prev[e], self.eyes[e])
            tau = self.torque(e, q[e], qd[e], self.h[e])
            d.qfrc_applied[self._dofs[e]] = tau
            self.last_torque[e] = tau
        self._q_prev = q
        return self.last_torque.copy()

    def install(self, twin) -> "FegCable":
        """Apply the cable before every physics step of ``twin`` from now on.

        The twin advances its physics through ``twin.advance(n)`` (also behind
        ``twin.step_physics()`` and ``twin.loop``), several steps per MuJoCo
        call when no block is due; the wrapper, set on the instance (twin.py
        is not edited), makes that one step at a time with the cable's torques
        refreshed before each."""
        if getattr(twin, "_feg_cable", None) is not None:
            raise ValueError("this twin already has a cable installed")
        self.reset(twin)
        if hasattr(twin, "advance"):
            inner = twin.advance

            def advance_with_cable(n: int) -> None:
                for _ in range(int(n)):
                    self.apply(twin)
                    inner(1)

            twin.advance = advance_with_cable
            if getattr(twin.loop, "advance", None) is not None:
                twin.loop.advance = advance_with_cable
        else:  # a twin that steps one physics step at a time only
            inner_step = twin.step_physics

            def step_with_cable() -> None:
                self.apply(twin)
                inner_step()

            twin.step_physics = step_with_cable
            twin.loop.physics_step = step_with_cable
        twin._feg_cable = self
        return self
