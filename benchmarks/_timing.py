"""Shared timing for the benchmark scripts (run as ``python benchmarks/<name>.py``)."""

from __future__ import annotations

import time


def time_per_call(label: str, fn, args_list, repeat: int = 3, width: int = 52, decimals: int = 1) -> float:
    """Best-of-``repeat`` wall time per call of ``fn(*args)`` over ``args_list``; prints it in µs."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for args in args_list:
            fn(*args)
        best = min(best, (time.perf_counter() - t0) / len(args_list))
    print(f"{label:<{width}s} {best * 1e6:{8 + decimals}.{decimals}f} us/call")
    return best
