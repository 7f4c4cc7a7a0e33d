"""Faster tosses: the catch rate as the thrower throws from farther and flatter (5.2, 6.2.2; not in the thesis).

The thesis's tosses came from 1.5-2.5 m, under-hand, in about 0.5 s (5). It reports that
"performance decreases for more difficult tosses (faster or farther from the base of the
WAM)" (5.2) and that "the range of speed of tosses which the system can catch is limited
by the vision system and the visual tracking" (6.2.2), without figures. This experiment
measures both claims in the twin.

``run(out_dir, seed, tosses, workers, policy)`` throws the same toss seeds
(``campaign.toss_seed``) from each of ``BANDS``, each a change of the thrower's
distribution (``sim.thrower.ThrowerParams``), and each twice:

``eyes``
    the stack as it is;
``true_flight``
    the catcher given the ball's true flight at the release (``simulate_catch(oracle=True)``):
    what the arm and hand alone can do with such a toss.

The bands:

* by distance, the thesis's style of toss (the arm let go 30-36 deg ahead of the low point of
  its swing): 1.5-2.0 and 2.0-2.5 m (the thesis's range, split), then 2.5-3.0 and 3.0-3.5 m
  (the room's front wall is 4 m from the base, ``models/scene.xml``). Farther tosses leave
  faster and fly longer;
* by release angle, from the thesis's 1.5-2.5 m: 20-26 and 12-18 deg, flatter tosses that leave
  faster and arrive sooner. The toss trigger of 4.2.1 assumes the ball rises well above the
  low point of the swing (``CatchPolicy.trigger_dz``); a flat toss need not.

Every band opens the thrower's flight-time window to ``FLIGHT_TIME_RANGE`` (the default
thrower redraws aim points outside 0.40-0.70 s, which would rule out the tosses this
experiment is for). The seeds' other draws (the eyes' errors, the vision noise) are the same
in every band and mode, so the bands differ only in the toss.

Per band and mode: the rate with its interval, misses by mode, the tosses the trigger never
fired on, and the median release speed and flight time; per band, ``paired`` counts the
tosses only one of the two modes caught. Writes ``{band}/{mode}/results.jsonl``,
``summary.json`` and ``toss_speed.png``. A toss is replayed alone by
``activecatch catch --seed S --policy P --toss-band BAND`` (add ``--true-flight`` for the
true-flight mode). The tosses run on local processes or, with ``backend="ray"``, as Ray
tasks (``campaign.run_tosses``); both give the same lines.
"""

from __future__ import annotations

import os
from functools import partial
from pathlib import Path
from typing import NamedTuple

import numpy as np
from matplotlib.figure import Figure

from activecatch.experiments.campaign import (ERROR_MODE, TOSS_SEED_RULE, backend_session, paired, rate_bars,
                                              resume_counts, run_tosses, summarise_results, toss_seeds)
from activecatch.experiments.record import write_summary
from activecatch.sim.thrower import ThrowerParams

#: the thrower's flight-time window in every band (s): wide enough not to shape the bands
FLIGHT_TIME_RANGE = (0.20, 1.00)
MODES = ("eyes", "true_flight")


class TossBand(NamedTuple):
    """One change of the thrower's distribution (``sim.thrower.ThrowerParams``)."""

    distance_range: tuple[float, float]  # m from the WAM base axis
    release_angle_range_deg: tuple[float, float]  # the arm's angle ahead of the low point at release

    def thrower(self) -> ThrowerParams:
        return ThrowerParams(distance_range=self.distance_range, release_angle_range_deg=self.release_angle_range_deg,
                             flight_time_range=FLIGHT_TIME_RANGE)


_THESIS = ThrowerParams()
BANDS: dict[str, TossBand] = {
    "1.5-2.0m": TossBand((1.5, 2.0), _THESIS.release_angle_range_deg),
    "2.0-2.5m": TossBand((2.0, 2.5), _THESIS.release_angle_range_deg),
    "2.5-3.0m": TossBand((2.5, 3.0), _THESIS.release_angle_range_deg),
    "3.0-3.5m": TossBand((3.0, 3.5), _THESIS.release_angle_range_deg),
    "flat-20-26deg": TossBand(_THESIS.distance_range, (20.0, 26.0)),
    "flat-12-18deg": TossBand(_THESIS.distance_range, (12.0, 18.0)),
}


def band_thrower(name: str) -> ThrowerParams:
    """The thrower of band ``name``; ValueError naming the bands for an unknown one."""
    try:
        return BANDS[name].thrower()
    except KeyError:
        raise ValueError(f"unknown toss band {name!r}; choose from {', '.join(BANDS)}") from None


def toss_speed_worker(seed: int, policy: str, band: str, mode: str) -> dict:
    """One toss of one band in one of ``MODES`` (module level: the "spawn" processes and Ray pickle it by name)."""
    from activecatch.experiments.catch import simulate_catch, summarise

    rec = simulate_catch(seed, policy, record=False, oracle=mode == "true_flight", thrower=band_thrower(band))
    return {**summarise(rec), "toss_band": band, "toss_mode": mode, "flight_time_to_aim": rec.toss.t_aim}


def _median(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def band_block(results: list[dict]) -> dict:
    """``summarise_results`` of one band and mode, with what the toss was like: the median
    release speed (m/s) and flight time to the aim point (s), and the tosses the trigger
    (4.2.1) never fired on and those its free-fall test fired on (``estimation.trigger.FlightTrigger``;
    the true-flight mode sets the trigger at the release)."""
    return {
        **summarise_results(results),
        "release_speed_median": _median([float(np.linalg.norm(r["release_velocity_wam"]))
                                         for r in results if r.get("release_velocity_wam") is not None]),
        "flight_time_median": _median([r.get("flight_time_to_aim") for r in results]),
        "no_trigger": sum(r.get("t_trigger") is None and r.get("failure_mode") != ERROR_MODE for r in results),
        "triggered_by_free_fall": sum(r.get("trigger_by") == "free fall" for r in results),
    }


def _figure(summary: dict, out: Path) -> Path:
    fig = Figure(figsize=(10.0, 4.0))
    ax = fig.subplots()
    names = list(summary["bands"])
    speeds = [summary["bands"][b]["eyes"]["release_speed_median"] for b in names]
    ticks = [f"{b}\n{v:.1f} m/s" if v is not None else b for b, v in zip(names, speeds)]
    width = 0.38
    for j, (mode, label, color) in enumerate((("eyes", "the eyes", "tab:orange"),
                                              ("true_flight", "true flight", "tab:green"))):
        rate_bars(ax, [summary["bands"][b][mode] for b in names], ticks, color=color, offset=(j - 0.5) * width,
                  width=width, label=label)
    ax.set_title(f"{summary['policy']} policy, {summary['tosses']} tosses a band (seed {summary['seed']}); "
                 "band and median release speed", fontsize=9)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    path = out / "toss_speed.png"
    fig.savefig(path, dpi=110)
    return path


def run(out_dir, seed: int = 0, tosses: int = 40, workers: int | None = None, policy: str = "improved",
        progress: bool = True, backend: str = "processes", ray_address: str | None = None,
        resume: bool = False,
        bands: tuple[str, ...] | None = None) -> dict:
    """Every band of ``bands`` (all of ``BANDS`` by default) in both ``MODES`` on the same
    ``tosses`` toss seeds (module docstring), on ``backend`` (``campaign.run_tosses``;
    ``ray_address``: the Ray cluster).
    ``resume``: keep the lines a stopped run of the same settings left, and run only
    the tosses they lack (``campaign.run_tosses``)."""
    from activecatch.behaviours.catching import policy as get_policy

    get_policy(policy)  # an unknown policy fails before any work
    names = tuple(BANDS) if bands is None else tuple(bands)
    for b in names:
        band_thrower(b)
    seeds = toss_seeds(seed, tosses)
    workers = min(2, os.cpu_count() or 1) if workers is None else int(workers)
    out = Path(out_dir)
    lines: dict[str, dict[str, list[dict]]] = {}
    # one Ray session for every run, joined before anything is written
    with backend_session(backend, workers, ray_address):
        out.mkdir(parents=True, exist_ok=True)
        for b in names:
            lines[b] = {m: run_tosses(seeds, policy, workers, out / b / m / "results.jsonl",
                                      fn=partial(toss_speed_worker, band=b, mode=m), progress=progress,
                                      desc=f"{b} {m}", backend=backend, ray_address=ray_address,
                                      resume=resume)
                        for m in MODES}
    blocks = {b: {m: band_block(lines[b][m]) for m in MODES} for b in names}
    summary = {
        "experiment": "toss-speed",
        "policy": policy,
        "seed": int(seed),
        "tosses": int(tosses),
        "backend": backend,
        "caught_with_eyes": {b: blocks[b]["eyes"]["success_rate"] for b in names},
        "caught_with_true_flight": {b: blocks[b]["true_flight"]["success_rate"] for b in names},
        # per band, the true flight against the eyes, toss by toss
        "paired": {b: paired(lines[b]["true_flight"], lines[b]["eyes"]) for b in names},
        "bands": {b: {"thrower": {"distance_range_m": list(BANDS[b].distance_range),
                                  "release_angle_range_deg": list(BANDS[b].release_angle_range_deg),
                                  "flight_time_range_s": list(FLIGHT_TIME_RANGE)},
                      **blocks[b]} for b in names},
        "errors": sum(blocks[b][m]["errors"] for b in names for m in MODES),  # tosses whose simulation raised
        "thesis_reference": {"tosses": "1.5-2.5 m, under-hand, ~0.5 s to the hand (5)",
                             "claim": "performance decreases for faster or farther tosses (5.2); the speed range "
                                      "is limited by the vision system and the visual tracking (6.2.2)"},
        "toss_seeds": TOSS_SEED_RULE,
    }
    summary["figure"] = str(_figure(summary, out))
    summary.update(resume_counts(run for by_mode in lines.values() for run in by_mode.values()))
    write_summary(out, summary)
    return summary
