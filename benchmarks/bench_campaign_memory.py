"""The campaign runner's own memory: peak resident size of the driver process against the
number of tosses, for result lines of a real toss's size.

The tosses are not simulated: every toss returns a copy of one real improved line
(``catch_worker``'s result for toss seed 1, computed once at the start), so only the runner
(seeds, tosses in flight, the lines it keeps, the rewrite in index order, the summary
``run_campaign`` writes) is measured. Each
size runs in a fresh process, on one worker, writing to a temporary folder.

Run: .venv/bin/python benchmarks/bench_campaign_memory.py [tosses ...]
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
from functools import partial
from pathlib import Path


def _copy_of(line: str, seed: int, policy: str) -> dict:
    return {**json.loads(line), "seed": seed, "policy": policy}


def _one_size(tosses: int, line: str) -> None:
    from activecatch.experiments.campaign import run_tosses, summarise_results, toss_seeds
    from activecatch.experiments.difficulty import difficulty
    from activecatch.experiments.repeatability import repeatability

    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with tempfile.TemporaryDirectory() as tmp:
        res = run_tosses(toss_seeds(1, tosses), "improved", 1, Path(tmp) / "results.jsonl",
                         fn=partial(_copy_of, line), progress=False)
        summarise_results(res), repeatability(res), difficulty(res)  # run_campaign's summary
        size = (Path(tmp) / "results.jsonl").stat().st_size
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    print(f"{tosses:>8} tosses: results.jsonl {size / 2**20:7.1f} MiB, driver's peak resident size "
          f"{peak / 2**10:7.1f} MiB ({(peak - base) / 2**10:7.1f} MiB above its start)", flush=True)


def main(argv: list[str]) -> None:
    if argv[:1] == ["--one"]:
        _one_size(int(argv[1]), sys.stdin.read())
        return
    sizes = [int(a) for a in argv] or [1_000, 10_000, 100_000]
    from activecatch.experiments.campaign import catch_worker

    line = json.dumps(catch_worker(1, "improved"))
    print(f"one improved line: {len(line)} bytes of JSON")
    for n in sizes:
        subprocess.run([sys.executable, __file__, "--one", str(n)], input=line, text=True, check=True)


if __name__ == "__main__":
    main(sys.argv[1:])
