"""Cost of the FEG control laws per call (thesis 2.2: torque at 2 kHz, adaptation at 400 Hz).

Run: ``.venv/bin/python benchmarks/bench_feg_control.py``. Prints microseconds per call
(median of several repeats) against the budgets 500 us (2 kHz) and 2500 us (400 Hz).
"""

from __future__ import annotations

import time

import numpy as np

from activecatch.control import feg_controllers as fc
from activecatch.control import feg_dynamics as fd


def per_call_us(fn, n: int = 20000, repeats: int = 5, reset=None) -> float:
    best = []
    for _ in range(repeats):
        if reset is not None:
            reset()  # time stamps restart at zero
        t0 = time.perf_counter()
        for k in range(n):
            fn(k)
        best.append((time.perf_counter() - t0) / n * 1e6)
    return float(np.median(best))


def main() -> None:
    rng = np.random.default_rng(0)
    states = [tuple(rng.uniform(-0.5, 0.5, 2) for _ in range(5)) for _ in range(64)]
    dt = 1.0 / fc.SERVO_HZ
    pd, pid = fc.PDController(), fc.PIDController()
    ff = fc.FeedForwardController(np.full(fd.N_PARAMS, 1e-3))
    ad, ad_step = fc.SlotineLiAdaptiveController(), fc.SlotineLiAdaptiveController()
    Y = np.zeros((2, fd.N_PARAMS))
    rows = [
        ("regressor (Y, 2x11)", lambda k: fd.regressor(*states[k % 64][:4], out=Y)),
        ("PDController.torque", lambda k: pd.torque(k * dt, *states[k % 64])),
        ("PIDController.torque", lambda k: pid.torque(k * dt, *states[k % 64])),
        ("FeedForwardController.torque", lambda k: ff.torque(k * dt, *states[k % 64])),
        ("SlotineLiAdaptiveController.torque", lambda k: ad.torque(k * dt, *states[k % 64])),
        ("SlotineLiAdaptiveController.adapt", lambda k: ad.adapt(k * 5 * dt, *states[k % 64])),
        ("SlotineLiAdaptiveController.step", lambda k: ad_step.step(k * dt, *states[k % 64])),
    ]
    resets = {"PIDController.torque": pid.reset, "SlotineLiAdaptiveController.adapt": ad.reset,
              "SlotineLiAdaptiveController.step": ad_step.reset}
    print(f"{'call':40s} {'us/call':>9s}")
    for name, fn in rows:
        print(f"{name:40s} {per_call_us(fn, reset=resets.get(name)):9.2f}")


if __name__ == "__main__":
    main()
