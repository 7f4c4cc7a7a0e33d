"""Success rate against how hard a toss was (5.2), over a campaign's lines.

The thesis closes its catching results with "Performance decreases for more difficult
tosses (faster or farther from the base of the WAM)" (5.2). A campaign's tosses spread
over both measures, so its lines can be binned by them:

* **release speed**: |v| of the ball as the thrower let go of it (m/s,
  ``release_velocity_wam`` of ``experiments.catch.summarise``), over every toss: a
  toss too fast to plan for counts against the rate, as the thesis's "faster" does;
* **catch distance**: the final catch point's distance from the WAM's base axis
  (m, the radial measure of the workspace limits, 4.4.1), over the attempts only
  (``repeatability.is_attempt``): a toss with no catch point has no distance.

Each bin gives its tosses, catches, the rate and its Wilson 95 % interval. Lines
written before ``release_velocity_wam`` was kept are left out of the speed bins.
"""

from __future__ import annotations

import math
from typing import Callable, Iterable, Sequence

from activecatch.experiments.repeatability import is_attempt

#: release-speed bin edges (m/s): the thrower's tosses span ~2.2-4.8 m/s (sim.thrower)
SPEED_EDGES = (0.0, 3.0, 3.5, 4.0, 4.5, math.inf)

#: catch-distance bin edges (m): the catchable shell runs from the 0.25 m cylinder to the ~1 m sphere (4.4.1)
DISTANCE_EDGES = (0.0, 0.4, 0.55, 0.7, 0.85, math.inf)


def release_speed(line: dict) -> float | None:
    """|v| at the release (m/s), None for a line without it."""
    v = line.get("release_velocity_wam")
    return None if v is None else math.sqrt(sum(float(c) * float(c) for c in v))


def catch_distance(line: dict) -> float | None:
    """The final catch point's distance from the WAM's base axis (m), None without one."""
    p = line.get("catch_point_wam")
    return None if p is None else math.hypot(float(p[0]), float(p[1]))


def rate_by_bins(lines: Iterable[dict], value: Callable[[dict], float | None], edges: Sequence[float]) -> list[dict]:
    """The lines binned by ``value(line)`` into [edges[i], edges[i+1]) (lines whose value is
    None are left out): per bin its bounds, tosses, catches, rate (None if empty) and Wilson
    95 % interval."""
    from activecatch.experiments.campaign import wilson_interval

    edges = [float(e) for e in edges]
    if len(edges) < 2 or any(b <= a for a, b in zip(edges, edges[1:])):
        raise ValueError(f"bin edges must be at least two, strictly increasing, got {edges}")
    counts = [[0, 0] for _ in edges[1:]]
    for line in lines:
        x = value(line)
        if x is None or not edges[0] <= x < edges[-1]:
            continue
        i = max(k for k in range(len(counts)) if edges[k] <= x)
        counts[i][0] += 1
        counts[i][1] += bool(line["caught"])
    return [{"from": lo, "to": None if math.isinf(hi) else hi, "tosses": n, "caught": k,
             "success_rate": k / n if n else None, "ci95": list(wilson_interval(k, n)) if n else None}
            for (lo, hi), (n, k) in zip(zip(edges, edges[1:]), counts)]


def difficulty(results: Iterable[dict]) -> dict:
    """A campaign's success rate by release speed (every toss) and by catch distance
    (the attempts), as the thesis's "faster or farther from the base" (5.2)."""
    lines = list(results)
    return {
        "by_release_speed_m_s": rate_by_bins(lines, release_speed, SPEED_EDGES),
        "by_catch_distance_m": rate_by_bins([r for r in lines if is_attempt(r)], catch_distance, DISTANCE_EDGES),
    }
