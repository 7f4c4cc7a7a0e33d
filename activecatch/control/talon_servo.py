"""The Talon's low-level servo (2.1.3, 2.2): slewed set points under PD at 2 kHz.

The hardware closes a finger from fully open (~70 deg) in about 0.33 s and
turns the forearm 180 deg in under 0.3 s (2.1.3). The servo reproduces that by
moving each joint's set point toward its target at the joint's speed and
holding the joint on the set point with PD. A close command cannot be stopped
once given (4.4.2): ``close()`` latches until ``open()``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from activecatch.config import DEFAULT, TalonLimits
from activecatch.control.hold import TALON_HOLD_GAINS
from activecatch.hw.interfaces import Hand

#: Finger target when closing: past the closed position so that the fingers
#: squeeze what they hold with the PD's torque (limited by the motors).
FINGER_SQUEEZE = -0.3


def _clip(x: float, lo: float, hi: float) -> float:
    """np.clip of one float as np.minimum(np.maximum(x, lo), hi) picks (x unless past
    a limit); comparisons cost a tenth of builtin min/max."""
    x = lo if x < lo else x
    return hi if x > hi else x


@dataclass
class TalonServo:
    """Forearm angle and finger open/close for the Talon, run at the servo rate."""

    hand: Hand
    limits: TalonLimits = field(default_factory=lambda: DEFAULT.talon)
    #: True: hand the slewed set points to the device's 2 kHz servo (call
    #: ``update`` at 400 Hz); False: run the PD here (call ``update`` at 2 kHz)
    device_servo: bool = False
    kp: np.ndarray = field(default_factory=lambda: np.array(TALON_HOLD_GAINS["kp"]))
    kd: np.ndarray = field(default_factory=lambda: np.array(TALON_HOLD_GAINS["kd"]))
    t_close: float | None = None  # time the close command was given

    def __post_init__(self) -> None:
        q = self.hand.read().q
        self._set = q.astype(float).copy()
        self._target = q.astype(float).copy()
        self._t_last: float | None = None

    @property
    def closing(self) -> bool:
        return self.t_close is not None

    def set_forearm(self, angle: float) -> None:
        lim = self.limits.forearm_range
        self._target[0] = float(np.clip(angle, -lim, lim))

    def open(self, fraction: float = 1.0) -> None:
        self.t_close = None
        self._target[1:] = self.limits.finger_open * float(np.clip(fraction, 0.0, 1.0))

    def close(self, t: float) -> None:
        if self.t_close is None:
            self.t_close = t
        self._target[1:] = FINGER_SQUEEZE

    def update(self, t: float) -> np.ndarray:
        dt = 0.0 if self._t_last is None else t - self._t_last
        self._t_last = t
        lim = self.limits
        speeds = (lim.forearm_speed, lim.finger_speed, lim.finger_speed)
        # the slew per joint in plain floats (numpy's per-call overhead dominates for
        # three joints), in numpy's order: set += clip(target - set, -speed dt, speed dt)
        target = self._target.tolist()
        sp = [s + _clip(g - s, -v * dt, v * dt) for s, g, v in zip(self._set.tolist(), target, speeds)]
        self._set[:] = sp
        if self.device_servo:
            # the set point keeps slewing until the next update: give the servo that
            # rate and the set point of the coming period's middle
            period = dt if dt > 0 else 1.0 / DEFAULT.rates.eye_control_hz
            rate = [_clip((g - s) / period, -v, v) for s, g, v in zip(sp, target, speeds)]
            half = 0.5 * period
            self.hand.command_servo(np.array([s + half * r for s, r in zip(sp, rate)]), np.array(rate),
                                    self.kp, self.kd)
            return np.zeros(3)
        s = self.hand.read()
        tau = -self.kp * (s.q - self._set) - self.kd * s.qd
        self.hand.command(tau)
        return tau
