"""Cost of the WAM dynamics and control laws per call (thesis 2.2: trajectory,
adaptation, control and kinematics at 200 Hz, i.e. a 5000 us period; campaigns
must run >= 20x real time, so the whole arm cycle should stay well below 250 us).

Run: ``.venv/bin/python benchmarks/bench_wam_control.py``. Prints microseconds
per call (best of 5 repeats, one core).
"""

from __future__ import annotations

import time

import numpy as np

from activecatch.control import wam_controllers as wc
from activecatch.control import wam_dynamics as wd
from activecatch.kinematics import wam
from activecatch.sim.twin import WAM_HOME


def per_call_us(fn, n: int = 5000, repeats: int = 5, reset=None) -> float:
    runs = []
    for _ in range(repeats):
        if reset is not None:
            reset()
        t0 = time.perf_counter()
        for k in range(n):
            fn(k)
        runs.append((time.perf_counter() - t0) / n * 1e6)
    return float(np.min(runs))  # the least-disturbed repeat (other jobs share the cores)


def main() -> None:
    rng = np.random.default_rng(0)
    states = [tuple(WAM_HOME + rng.uniform(-0.3, 0.3, 4) if i in (0, 2) else rng.uniform(-1, 1, 4) for i in range(5))
              for _ in range(64)]
    dt = 1.0 / wc.CONTROL_HZ
    true = wd.WamParams.from_mjcf(wd.load_wam_model())
    arm = wd.WamModel(true)
    pd = wc.WamPDController(arm)
    ad = wc.WamAdaptiveController(wc.parameters_of(true))
    ad_step = wc.WamAdaptiveController(wc.parameters_of(true))
    Y = np.zeros((4, wd.N_PARAMS))
    # a smooth closed end-point path about the ready pose (0.15 m, 1.6 Hz;
    # ~15 m/s^2 peak), so the mapper's warm start never jumps
    p0 = wam.endpoint(WAM_HOME)
    w, r = 2 * np.pi * 1.6, 0.15

    def sample(t):
        c, s_ = np.cos(w * t), np.sin(w * t)
        return (p0 + r * np.array([0.0, s_, c - 1.0]), r * w * np.array([0.0, c, -s_]),
                -r * w * w * np.array([0.0, s_, c]))

    samples = [sample(k * dt) for k in range(125)]  # one period at 200 Hz
    mapper = wc.CartesianJointMapper(WAM_HOME)
    mapper_c = wc.CartesianJointMapper(WAM_HOME)
    ad_c = wc.WamAdaptiveController(wc.parameters_of(true))

    def cycle(k):
        # one 200 Hz arm tick: Cartesian sample -> joint desired -> adapt + torque
        i = k % 125
        jd = mapper_c.update(k * dt, *samples[i])
        s = states[k % 64]
        return ad_c.step(k * dt, s[0], s[1], jd.q, jd.qd, jd.qdd)

    def restart_mapper(m):
        def reset():
            m.__init__(WAM_HOME)
        return reset

    rows = [
        ("wam_dynamics.frames", lambda k: wd.frames(states[k % 64][0]), None),
        ("wam_dynamics.link_motion", lambda k: wd.link_motion(*states[k % 64][:4]), None),
        ("wam_dynamics.regressor (4x52)", lambda k: wd.regressor(*states[k % 64][:4], out=Y), None),
        ("WamModel.inverse_dynamics", lambda k: arm.inverse_dynamics(*states[k % 64][:3]), None),
        ("WamModel.mass_matrix", lambda k: arm.mass_matrix(states[k % 64][0]), None),
        ("WamPDController.torque", lambda k: pd.torque(k * dt, *states[k % 64]), None),
        ("WamAdaptiveController.torque", lambda k: ad.torque(k * dt, *states[k % 64]), None),
        ("WamAdaptiveController.adapt", lambda k: ad.adapt(k * dt, *states[k % 64]), ad.reset),
        ("WamAdaptiveController.step (adapt+torque)", lambda k: ad_step.step(k * dt, *states[k % 64]), ad_step.reset),
        ("CartesianJointMapper.update (IK map)", lambda k: mapper.update(k * dt, *samples[k % 125]),
         restart_mapper(mapper)),
        ("200 Hz cycle: IK map + adaptive step", cycle, lambda: (restart_mapper(mapper_c)(), ad_c.reset())),
    ]
    print(f"{'call':45s} {'us/call':>9s}")
    for name, fn, reset in rows:
        n = 125 * 40 if "Mapper" in name or "cycle" in name else 5000
        print(f"{name:45s} {per_call_us(fn, n=n, reset=reset):9.1f}")


if __name__ == "__main__":
    main()
