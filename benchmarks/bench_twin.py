"""Twin speed: physics alone, physics with the multi-rate runtime, rendered FEG frames.

Prints simulated seconds per wall second on one core and frames per second.
Run: .venv/bin/python benchmarks/bench_twin.py
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from activecatch.config import CableDrive  # noqa: E402
from activecatch.control.hold import FEG_HOLD_GAINS, TALON_HOLD_GAINS, WAM_HOLD_GAINS, JointHold  # noqa: E402
from activecatch.sim.render import FegCameras  # noqa: E402
from activecatch.sim.scene import load_model  # noqa: E402
from activecatch.sim.thrower import sample_toss  # noqa: E402
from activecatch.sim.twin import TALON_OPEN, WAM_HOME, Twin  # noqa: E402

SIM_SECONDS = 2.0


def best_of(n, fn):
    return max(fn() for _ in range(n))


def bare_physics(fluid: bool = True, contacts: bool = True, cable_hz: float | None = None) -> float:
    """``mj_step`` alone; ``fluid=False`` turns off the air (the ball's drag, and the
    fluid forces MuJoCo then works out for every body), ``contacts=False`` collisions;
    ``cable_hz``: the arm's cable transmissions as springs (``sim.wam_cable``)."""
    model = load_model(cable=CableDrive.uniform(cable_hz))
    if not fluid:
        model.opt.density = model.opt.viscosity = 0.0
    if not contacts:
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    data = mujoco.MjData(model)
    steps = int(SIM_SECONDS / model.opt.timestep)
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return SIM_SECONDS / (time.perf_counter() - t0)


def runtime_with_servos() -> float:
    twin = Twin()
    twin.set_toss(sample_toss(1))
    twin.reset(WAM_HOME, TALON_OPEN)
    holds = [JointHold(g, g.read().q, **FEG_HOLD_GAINS) for g in twin.gimbals]
    holds.append(JointHold(twin.hand, TALON_OPEN, **TALON_HOLD_GAINS))
    arm = JointHold(twin.arm, WAM_HOME, **WAM_HOLD_GAINS)
    rates = twin.config.rates
    twin.loop.add_block("servo", rates.servo_hz, lambda t: [h.update(t) for h in holds])
    twin.loop.add_block("arm", rates.arm_control_hz, arm.update)
    t0 = time.perf_counter()
    twin.loop.run_until(SIM_SECONDS)
    return SIM_SECONDS / (time.perf_counter() - t0)


def runtime_with_device_servos() -> float:
    """Eyes and hand held by the devices' low-level servo (PD in MuJoCo at every
    step), the arm by a 200 Hz torque loop: the campaign configuration."""
    twin = Twin()
    twin.set_toss(sample_toss(1))
    twin.reset(WAM_HOME, TALON_OPEN)
    for g in twin.gimbals:
        g.command_servo(g.read().q, np.zeros(2), FEG_HOLD_GAINS["kp"], FEG_HOLD_GAINS["kd"])
    twin.hand.command_servo(TALON_OPEN, np.zeros(3), TALON_HOLD_GAINS["kp"], TALON_HOLD_GAINS["kd"])
    arm = JointHold(twin.arm, WAM_HOME, **WAM_HOLD_GAINS)
    twin.loop.add_block("arm", twin.config.rates.arm_control_hz, arm.update)
    t0 = time.perf_counter()
    twin.loop.run_until(SIM_SECONDS)
    return SIM_SECONDS / (time.perf_counter() - t0)


def runtime_bare_loop() -> float:
    """The twin's physics step with sensor sampling, no control blocks."""
    twin = Twin()
    t0 = time.perf_counter()
    twin.loop.run_until(SIM_SECONDS)
    return SIM_SECONDS / (time.perf_counter() - t0)


def render_fps(frames: int = 60) -> float:
    twin = Twin()
    cams = FegCameras(twin.model, twin.ix.feg_cameras)
    renderer = cams._renderer
    cam = int(twin.ix.feg_cameras[0])
    renderer.update_scene(twin.data, camera=cam)
    renderer.render()
    t0 = time.perf_counter()
    for _ in range(frames):
        renderer.update_scene(twin.data, camera=cam)
        renderer.render()
    fps = frames / (time.perf_counter() - t0)
    cams.close()
    return fps


if __name__ == "__main__":
    print(f"MUJOCO_GL={os.environ['MUJOCO_GL']}, mujoco {mujoco.__version__}, numpy {np.__version__}")
    print(f"bare MuJoCo stepping of the lab (0.5 ms step):        {best_of(3, bare_physics):6.1f} x real time")
    print(f"  the same without the air:                           "
          f"{best_of(3, lambda: bare_physics(fluid=False)):6.1f} x real time")
    print(f"  the same without the air and without contacts:      "
          f"{best_of(3, lambda: bare_physics(fluid=False, contacts=False)):6.1f} x real time")
    print(f"  the same with the arm's cables as springs (12 Hz):  "
          f"{best_of(3, lambda: bare_physics(cable_hz=12.0)):6.1f} x real time")
    print(f"twin step + sensor sampling, no blocks:               {best_of(3, runtime_bare_loop):6.1f} x real time")
    print(f"twin + runtime + Python servos (7 joints at 2 kHz):   {best_of(3, runtime_with_servos):6.1f} x real time")
    print(f"twin + device servos + 200 Hz arm loop (campaigns):   {best_of(3, runtime_with_device_servos):6.1f} x real time")
    print(f"rendered FEG frames, 256 x 240, one camera:           {best_of(3, render_fps):6.1f} frames/s")
