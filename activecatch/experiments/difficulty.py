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
``figure(block, path)`` draws both as bars with their intervals (a campaign's
``difficulty.png``).
"""

from __future__ import annotations

import bisect
import math
from pathlib import Path
from typing import Callable, Iterable, Sequence

from activecatch.experiments.repeatability import ATTEMPT_FIELDS, is_attempt, keep_fields

#: release-speed bin edges (m/s): the thrower's tosses span ~2.2-4.8 m/s (sim.thrower)
SPEED_EDGES = (0.0, 3.0, 3.5, 4.0, 4.5, math.inf)

#: catch-distance bin edges (m): the catchable shell runs from the 0.25 m cylinder to the ~1 m sphere (4.4.1)
DISTANCE_EDGES = (0.0, 0.4, 0.55, 0.7, 0.85, math.inf)


def release_speed(line: dict) -> float | None:
    """|v| at the release (m/s), None for a line without it."""
    v = line.get("release_velocity_wam")
    return None if v is None else math.hypot(*map(float, v))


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
        i = bisect.bisect_right(edges, x) - 1
        counts[i][0] += 1
        counts[i][1] += bool(line["caught"])
    return [{"from": lo, "to": None if math.isinf(hi) else hi, "tosses": n, "caught": k,
             "success_rate": k / n if n else None, "ci95": list(wilson_interval(k, n)) if n else None}
            for (lo, hi), (n, k) in zip(zip(edges, edges[1:]), counts)]


def difficulty(results: Iterable[dict]) -> dict:
    """A campaign's success rate by release speed (every toss) and by catch distance
    (the attempts), as the thesis's "faster or farther from the base" (5.2)."""
    lines = keep_fields(results, ("caught", "release_velocity_wam", *ATTEMPT_FIELDS))
    return {
        "by_release_speed_m_s": rate_by_bins(lines, release_speed, SPEED_EDGES),
        "by_catch_distance_m": rate_by_bins([r for r in lines if is_attempt(r)], catch_distance, DISTANCE_EDGES),
    }


def _bin_label(b: dict) -> str:
    if b["from"] == 0.0:
        return f"< {b['to']:g}"
    return f"≥ {b['from']:g}" if b["to"] is None else f"{b['from']:g}-{b['to']:g}"


def figure(block: dict, path, title: str = "") -> Path:
    """The ``difficulty`` block as two panels of success rate with 95 % intervals: by release
    speed and by catch distance (5.2). Empty bins are left blank. Returns the PNG's path."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 3.6))
    panels = (("by_release_speed_m_s", "release speed (m/s), every toss"),
              ("by_catch_distance_m", "catch distance from the base axis (m), attempts"))
    for ax, (key, xlabel) in zip(fig.subplots(1, 2, sharey=True), panels):
        bins = block[key]
        x = range(len(bins))
        for i, b in zip(x, bins):
            if b["tosses"]:
                lo, hi = b["ci95"]
                r = b["success_rate"]
                ax.bar(i, 100 * r, color="tab:blue", alpha=0.7)
                ax.errorbar(i, 100 * r, yerr=[[100 * (r - lo)], [100 * (hi - r)]], color="k", capsize=3, lw=1)
                ax.annotate(f"{b['caught']}/{b['tosses']}", (i, 2), ha="center", fontsize=7, color="white")
        ax.set_xticks(list(x), [_bin_label(b) for b in bins], fontsize=8)
        ax.set_xlabel(xlabel, fontsize=9)
        ax.set_ylim(0, 105)
    fig.axes[0].set_ylabel("caught (%), 95 % interval")
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
