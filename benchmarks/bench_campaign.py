"""Campaign throughput on one core: simulated seconds per wall second of whole catches, per policy,
and the ratio to bare MuJoCo stepping of the same scene; where a catch's time goes (cProfile).

Run: .venv/bin/python benchmarks/bench_campaign.py [tosses]
"""

from __future__ import annotations

import cProfile
import os
import pstats
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

from bench_twin import bare_physics  # noqa: E402

from activecatch.experiments.campaign import toss_seed  # noqa: E402
from activecatch.experiments.catch import simulate_catch  # noqa: E402

#: the blocks a catch spends its time in, by function (file:function) as cProfile names them
PARTS = {
    "physics (mj_step via twin.advance)": ("twin.py", "advance"),
    "400 Hz eye block": ("eyes.py", "update"),
    "200 Hz arm block": ("catching.py", "arm_update"),
    "fast camera path": ("vision_link.py", "capture"),
}


def throughput(policy: str, tosses: int) -> float:
    sim = 0.0
    t0 = time.perf_counter()
    for i in range(tosses):
        sim += simulate_catch(toss_seed(0, i), policy, record=False).sim_seconds
    return sim / (time.perf_counter() - t0)


def profile(policy: str) -> None:
    prof = cProfile.Profile()
    prof.enable()
    rec = simulate_catch(toss_seed(0, 0), policy, record=False)
    prof.disable()
    stats = pstats.Stats(prof).stats
    for label, (file, fn) in PARTS.items():
        cum = sum(v[3] for k, v in stats.items() if k[0].endswith(file) and k[2] == fn)
        print(f"  {label:<38s} {1000 * cum / rec.sim_seconds:7.0f} ms per simulated s (profiled)")


def main(tosses: int = 5) -> None:
    bare = max(bare_physics() for _ in range(2))
    print(f"bare MuJoCo stepping of the lab scene: {bare:6.1f} x real time")
    simulate_catch(toss_seed(0, 0), "thesis", record=False)  # imports, caches
    for policy in ("thesis", "improved", "snatch"):
        x = throughput(policy, tosses)
        print(f"{policy:>8s}: {x:5.2f} x real time on one core ({tosses} tosses), {x / bare:.3f} of bare stepping")
        profile(policy)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
