"""Campaign throughput on one core: simulated seconds per wall second of whole catches, per policy,
and the ratio to bare MuJoCo stepping of the same scene; where a catch's time goes, per simulated
second and per call of each block (the 200 Hz arm block's per call is the planning cycle's cost);
and the same by phase of the toss: the ball in the thrower's hand (the eyes track it there and
the trigger waits), in flight (release to the catch time), and after the catch (the hand brakes
and holds while the grasp is judged).

Last, a ceiling: the campaign configuration's loop with no stack
(``bench_twin.runtime_with_device_servos``: physics, device servos, a 200 Hz arm hold) plus
each toss's own set-up (wall time before its first physics step: thrower, eye errors,
calibration, colour training, controllers), per simulated second, give the most a catch
could run at if its stack cost nothing; and the same with every call of the stack's blocks
at a given cost (10 us is about one compiled call per block per tick). The catch's own
observers (ground truth, grasp judge) are left out, so these are upper bounds.

The per-block figures are wall time per simulated second, measured with perf_counter around
each block (about 1 us per call of overhead): cProfile's per-call overhead inflates the
Python-heavy blocks (eyes, arm) two to three times against the C-heavy ones (physics, rays), so
its breakdown (``--cprofile``) only ranks functions within a block. "setup and loop" is the rest:
building each toss (thrower, calibration, colour training, controllers), the catch loop, the
observers and the grasp judge.

Run: .venv/bin/python benchmarks/bench_campaign.py [tosses] [--cprofile]
"""

from __future__ import annotations

import cProfile
import math
import os
import pstats
import sys
import time
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

from bench_twin import bare_physics, best_of, runtime_with_device_servos  # noqa: E402

from activecatch.behaviours.catching import Catcher  # noqa: E402
from activecatch.behaviours.eyes import EyeSystem  # noqa: E402
from activecatch.experiments.campaign import toss_seed  # noqa: E402
from activecatch.experiments.catch import simulate_catch  # noqa: E402
from activecatch.sim.twin import Twin  # noqa: E402
from activecatch.sim.vision_link import TwinVisionLink  # noqa: E402

PHYSICS = "physics (Twin.advance)"
#: the blocks a catch spends its time in: (class, method) timed per call
BLOCKS = {
    PHYSICS: (Twin, "advance"),
    "400 Hz eye block": (EyeSystem, "update"),
    "400 Hz hand block": (Catcher, "hand_update"),
    "200 Hz arm block": (Catcher, "arm_update"),
    "60 Hz fast camera path": (TwinVisionLink, "capture"),
}
#: the stack's blocks: all of BLOCKS but the physics
STACK = tuple(label for label in BLOCKS if label != PHYSICS)

#: the same blocks by file:function, for the cProfile breakdown
PARTS = {
    "physics (mj_step via twin.advance)": ("twin.py", "advance"),
    "400 Hz eye block": ("eyes.py", "update"),
    "200 Hz arm block": ("catching.py", "arm_update"),
    "fast camera path": ("vision_link.py", "capture"),
}


#: a toss's phases, split by simulated time at the release and at the catch time (``PhaseClock.split``)
PHASES = ("before the release", "in flight", "after the catch")


class PhaseClock:
    """Wall time per phase of a toss: the wall clock at the end of every ``Twin.advance``
    against the simulated time it reached, so each stretch of wall time (physics and
    every block run between two advances) is charged to the simulated time it moved."""

    def __init__(self) -> None:
        self.marks: list[tuple[float, float]] = []
        self.first_start: float | None = None  # wall clock as the toss's first advance began
        self._advance = Twin.advance
        marks, advance, clock = self.marks, self._advance, time.perf_counter

        def timed(twin, n):
            if self.first_start is None:
                self.first_start = clock()
            advance(twin, n)
            marks.append((twin.data.time, clock()))

        Twin.advance = timed

    def split(self, t_release: float, t_catch: float | None) -> tuple[list[float], list[float]]:
        """(simulated s, wall s) per phase of the toss just run; then starts afresh. Wall time
        before the first advance (the toss's set-up) is not in any phase."""
        edges = (t_release, math.inf if t_catch is None else t_catch, math.inf)
        sim, wall = [0.0] * 3, [0.0] * 3
        for (t0, w0), (t1, w1) in zip(self.marks, self.marks[1:]):
            k = next(i for i, e in enumerate(edges) if t1 <= e + 1e-9)
            sim[k] += t1 - t0
            wall[k] += w1 - w0
        self.marks.clear()
        self.first_start = None
        return sim, wall

    def close(self) -> None:
        Twin.advance = self._advance


class BlockTimer:
    """Wall time per block, by wrapping the blocks' methods (undone by ``close``)."""

    def __init__(self) -> None:
        self.seconds = dict.fromkeys(BLOCKS, 0.0)
        self.calls = dict.fromkeys(BLOCKS, 0)
        self._saved = []
        for label, (cls, name) in BLOCKS.items():
            fn = getattr(cls, name)
            self._saved.append((cls, name, fn))
            setattr(cls, name, self._wrap(label, fn))

    def _wrap(self, label, fn):
        clock, seconds, calls = time.perf_counter, self.seconds, self.calls

        def timed(*args, **kwargs):
            t0 = clock()
            try:
                return fn(*args, **kwargs)
            finally:
                seconds[label] += clock() - t0
                calls[label] += 1

        return timed

    def close(self) -> None:
        for cls, name, fn in self._saved:
            setattr(cls, name, fn)


@dataclass
class Throughput:
    """What ``tosses`` catches of one policy cost on one core."""

    x_real_time: float  # simulated s per wall s
    sim_seconds: float
    block_seconds: dict[str, float]  # wall s per block of BLOCKS, and "setup and loop" (the rest)
    block_calls: dict[str, int]
    setup_seconds: float  # wall s of the tosses' set-ups (each up to its first physics step)
    phase_sim: list[float]  # simulated s per phase of PHASES
    phase_wall: list[float]  # wall s per phase

    def stack_calls_per_sim_second(self) -> float:
        """Calls of the stack's blocks (STACK) per simulated second."""
        return sum(self.block_calls[label] for label in STACK) / self.sim_seconds

    def stack_seconds_per_call(self) -> float:
        """Wall s per call of the stack's blocks, on average over them."""
        return sum(self.block_seconds[label] for label in STACK) / sum(self.block_calls[label] for label in STACK)


def throughput(policy: str, tosses: int) -> Throughput:
    """Times ``tosses`` catches of ``policy`` (toss seeds ``toss_seed(0, i)``)."""
    timer = BlockTimer()
    phases = PhaseClock()  # outside the block timer: its marks then include the physics
    phase_sim, phase_wall = [0.0] * 3, [0.0] * 3
    setup = 0.0
    try:
        sim = 0.0
        t0 = time.perf_counter()
        for i in range(tosses):
            t_toss = time.perf_counter()
            rec = simulate_catch(toss_seed(0, i), policy, record=False)
            setup += phases.first_start - t_toss
            sim += rec.sim_seconds
            s, w = phases.split(rec.toss.t_release, rec.log.t_catch)
            phase_sim = [a + b for a, b in zip(phase_sim, s)]
            phase_wall = [a + b for a, b in zip(phase_wall, w)]
        wall = time.perf_counter() - t0
    finally:
        phases.close()
        timer.close()
    parts = dict(timer.seconds)
    parts["setup and loop"] = wall - sum(timer.seconds.values())
    return Throughput(sim / wall, sim, parts, dict(timer.calls), setup, phase_sim, phase_wall)


def ceiling(loop_x: float, setup_per_sim_s: float, calls_per_sim_s: float, us_per_call: float) -> float:
    """x real time of a catch whose stack makes ``calls_per_sim_s`` block calls per simulated
    second at ``us_per_call`` each, on top of the no-stack loop (``loop_x`` x real time) and
    the tosses' set-up (``setup_per_sim_s`` wall s per simulated s)."""
    return 1.0 / (1.0 / loop_x + setup_per_sim_s + calls_per_sim_s * us_per_call * 1e-6)


def profile(policy: str) -> None:
    prof = cProfile.Profile()
    prof.enable()
    rec = simulate_catch(toss_seed(0, 0), policy, record=False)
    prof.disable()
    stats = pstats.Stats(prof).stats
    for label, (file, fn) in PARTS.items():
        cum = sum(v[3] for k, v in stats.items() if k[0].endswith(file) and k[2] == fn)
        print(f"    {label:<38s} {1000 * cum / rec.sim_seconds:7.0f} ms per simulated s (cProfile)")


def main(tosses: int = 5, with_cprofile: bool = False) -> None:
    bare = max(bare_physics() for _ in range(2))
    print(f"bare MuJoCo stepping of the lab scene: {bare:6.1f} x real time")
    loop_x = best_of(3, runtime_with_device_servos)
    print(f"the campaign configuration's loop with no stack (device servos, 200 Hz arm hold): "
          f"{loop_x:6.1f} x real time")
    simulate_catch(toss_seed(0, 0), "thesis", record=False)  # imports, caches
    for policy in ("thesis", "improved", "snatch"):
        r = throughput(policy, tosses)
        sim = r.sim_seconds
        print(f"{policy:>8s}: {r.x_real_time:5.2f} x real time on one core ({tosses} tosses, {sim:.1f} simulated s), "
              f"{r.x_real_time / bare:.3f} of bare stepping")
        for label, s in r.block_seconds.items():
            n = r.block_calls.get(label)
            per_call = f"{1e6 * s / n:7.0f} us per call" if n else ""
            print(f"    {label:<38s} {1000 * s / sim:7.0f} ms per simulated s  {per_call}")
        for label, s, w in zip(PHASES, r.phase_sim, r.phase_wall):
            if s > 0:
                print(f"    phase: {label:<31s} {s / w:7.2f} x real time ({s / tosses:.2f} simulated s a toss)")
        setup, calls = r.setup_seconds / sim, r.stack_calls_per_sim_second()
        print(f"    set-up {1000 * r.setup_seconds / tosses:.0f} ms a toss = {1000 * setup:.0f} ms per simulated s; "
              f"{calls:.0f} calls of the stack's blocks per simulated s, {1e6 * r.stack_seconds_per_call():.0f} us "
              f"each on average")
        print("    at most, with this set-up and loop: " + ", ".join(
            f"{ceiling(loop_x, setup, calls, us):.1f} x at {us} us a call" for us in (0, 10, 20)))
        if with_cprofile:
            profile(policy)


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    main(int(args[0]) if args else 5, "--cprofile" in sys.argv)
