"""Joint-space holding: a PID servo for keeping joints at a set point.

Used by the twin's experiments to hold the arm at home, the eyes still and the
Talon open while nothing else commands them (the thesis's low-level servos,
2.2). The catching controllers of later chapters replace it on the joints they
drive.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from activecatch.hw.interfaces import JointDevice


@dataclass
class JointHold:
    """tau = -Kp (q - q_d) - Kd qd - Ki * integral(q - q_d), run at the caller's rate.

    ``update(t)`` reads the device, integrates the error over the time since
    the last call and commands the torque (the device saturates it).
    """

    device: JointDevice
    q_d: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray | float = 0.0
    integral_limit: float = 0.2  # rad s, anti-windup
    _integral: np.ndarray = field(init=False)
    _t_last: float | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        self.q_d = np.asarray(self.q_d, dtype=float).copy()
        self.kp = np.broadcast_to(np.asarray(self.kp, float), self.q_d.shape).copy()
        self.kd = np.broadcast_to(np.asarray(self.kd, float), self.q_d.shape).copy()
        self.ki = np.broadcast_to(np.asarray(self.ki, float), self.q_d.shape).copy()
        self._integral = np.zeros_like(self.q_d)

    def update(self, t: float) -> np.ndarray:
        s = self.device.read()
        err = s.q - self.q_d
        if self._t_last is not None:
            self._integral = np.clip(
                self._integral + err * (t - self._t_last), -self.integral_limit, self.integral_limit
            )
        self._t_last = t
        tau = -self.kp * err - self.kd * s.qd - self.ki * self._integral
        self.device.command(tau)
        return tau


#: Holding gains (choose), sized from the twin's joint inertias for about
#: 40-50 rad/s closed-loop bandwidth on the big joints.
WAM_HOLD_GAINS = dict(kp=[400.0, 400.0, 100.0, 60.0], kd=[15.0, 15.0, 3.0, 2.0], ki=[800.0, 800.0, 200.0, 120.0])
FEG_HOLD_GAINS = dict(kp=[2.0, 2.0], kd=[0.06, 0.05], ki=[4.0, 4.0])
#: The fingers are geared down hard (2.1.3: "speed limited due to the large gear reduction"),
#: so their servo is stiff: 5 N*m/rad, a 1 N push at the tip (0.09 m) moves a finger ~1 deg,
#: damping ratio ~0.6 on the finger's reflected inertia (~4e-4 kg m^2). A softer finger
#: (0.8 N*m/rad, 6 deg per newton) lets a ball crossing the hand at 2-3 m/s push the fingers
#: apart before the squeeze builds (``benchmarks``/``experiments.hand_tolerance``).
TALON_HOLD_GAINS = dict(kp=[8.0, 5.0, 5.0], kd=[0.15, 0.05, 0.05], ki=0.0)
