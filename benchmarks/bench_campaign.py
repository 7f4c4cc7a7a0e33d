"""Campaign throughput on one core: simulated seconds per wall second of whole catches, per policy,
and the ratio to bare MuJoCo stepping of the same scene; where a catch's time goes, per simulated
second and per call of each block (the 200 Hz arm block's per call is the planning cycle's cost);
and the same by phase of the toss: the ball in the thrower's hand (the eyes track it there and
the trigger waits), in flight (release to the catch time), and after the catch (the hand brakes
and holds while the grasp is judged).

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

os.environ.setdefault("MUJOCO_GL", "egl")

from bench_twin import bare_physics  # noqa: E402

from activecatch.behaviours.catching import Catcher  # noqa: E402
from activecatch.behaviours.eyes import EyeSystem  # noqa: E402
from activecatch.experiments.campaign import toss_seed  # noqa: E402
from activecatch.experiments.catch import simulate_catch  # noqa: E402
from activecatch.sim.twin import Twin  # noqa: E402
from activecatch.sim.vision_link import TwinVisionLink  # noqa: E402

#: the blocks a catch spends its time in: (class, method) timed per call
BLOCKS = {
    "physics (Twin.advance)": (Twin, "advance"),
    "400 Hz eye block": (EyeSystem, "update"),
    "400 Hz hand block": (Catcher, "hand_update"),
    "200 Hz arm block": (Catcher, "arm_update"),
    "60 Hz fast camera path": (TwinVisionLink, "capture"),
}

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
        self._advance = Twin.advance
        marks, advance, clock = self.marks, self._advance, time.perf_counter

        def timed(twin, n):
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


def throughput(policy: str, tosses: int):
    """(x real time, simulated s, wall s per block, calls per block, (simulated s, wall s) per
    phase) of ``tosses`` catches."""
    timer = BlockTimer()
    phases = PhaseClock()  # outside the block timer: its marks then include the physics
    phase_sim, phase_wall = [0.0] * 3, [0.0] * 3
    try:
        sim = 0.0
        t0 = time.perf_counter()
        for i in range(tosses):
            rec = simulate_catch(toss_seed(0, i), policy, record=False)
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
    return sim / wall, sim, parts, dict(timer.calls), (phase_sim, phase_wall)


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
    simulate_catch(toss_seed(0, 0), "thesis", record=False)  # imports, caches
    for policy in ("thesis", "improved", "snatch"):
        x, sim, parts, calls, (phase_sim, phase_wall) = throughput(policy, tosses)
        print(f"{policy:>8s}: {x:5.2f} x real time on one core ({tosses} tosses, {sim:.1f} simulated s), "
              f"{x / bare:.3f} of bare stepping")
        for label, s in parts.items():
            per_call = f"{1e6 * s / calls[label]:7.0f} us per call" if calls.get(label) else ""
            print(f"    {label:<38s} {1000 * s / sim:7.0f} ms per simulated s  {per_call}")
        for label, s, w in zip(PHASES, phase_sim, phase_wall):
            if s > 0:
                print(f"    phase: {label:<31s} {s / w:7.2f} x real time ({s / tosses:.2f} simulated s a toss)")
        if with_cprofile:
            profile(policy)


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    main(int(args[0]) if args else 5, "--cprofile" in sys.argv)
