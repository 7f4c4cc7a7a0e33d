"""The hand's tolerance: how far off the catch point and the close time may be (5.3.1).

The thesis: "in the best case, the hand can afford approximately 1/2 inch
position error and less than 0.005 seconds timing error and still succeed in
grasping the object" (12.7 mm, 5 ms; at the ~3 m/s of an average toss the ball
covers 1/2 in in 5 ms).

Here the hand's tolerance comes out of the physics. Prediction is taken out of
the question: the catcher is given the ball's true flight (``simulate_catch(...,
oracle=True)``), and then deliberately misses by a known amount:

* position: the hand aims ``offset`` away from the predicted catch point along
  one WAM axis (``CatchPolicy.catch_offset_wam``; the offset stays on through
  4.7's matching), for each axis and each offset in ``POSITION_OFFSETS_MM``;
* timing: the close command goes out ``dt`` later than the policy's own lead
  (``close_lead - dt``), for each ``dt`` in ``TIME_OFFSETS_MS``.

Each setting is run on the same ``tosses`` toss seeds (``campaign.toss_seed``)
as the zero-offset baseline. The reach of one side of an axis (or of the timing)
is the largest offset out to which the success rate stays at or above half the
baseline's; the tolerance is the smaller of the two sides' reaches. A side whose
rate never falls below half within the offsets tried gives only a lower bound
(``at_least`` in the summary). A baseline that catches under half its tosses
(``base_too_low``) leaves too few catches for any tolerance. The offsets run to
40 mm and 30 ms, two to three times the thesis's figures, in steps of 5 mm and
5 ms out to 20 mm and 20 ms, so that the thesis's 12.7 mm lies between two of
them and its 5 ms is one. The result says how forgiving the twin's hand and arm
are; the thesis's figure is a best case of the real hand.

The tosses run on local processes or, with ``backend="ray"``, as Ray tasks
(``campaign.run_tosses``); both give the same lines.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from matplotlib.figure import Figure

from activecatch.experiments.campaign import ERROR_MODE, backend_session, resume_counts, run_tosses, toss_seeds
from activecatch.experiments.record import write_summary

POSITION_OFFSETS_MM = (-40, -30, -20, -15, -10, -5, 5, 10, 15, 20, 30, 40)
TIME_OFFSETS_MS = (-30, -20, -15, -10, -5, 5, 10, 15, 20, 30)
AXES = ("x", "y", "z")
THESIS_POSITION_MM = 12.7  # 5.3.1
THESIS_TIME_MS = 5.0  # 5.3.1
#: a baseline that catches less than this fraction leaves too few catches for a tolerance: half of it is a
#: catch or two of 20, within the toss-to-toss scatter (snatching with the true flight catches 3 of 20)
MIN_BASE_RATE = 0.5


def setting_name(kind: str, value: float) -> str:
    """'base', 'x+10' (mm along WAM x), 'dt-5' (ms)."""
    if kind == "base":
        return "base"
    return f"{kind}{value:+g}"


def _policy_for(setting: str, base_policy: str):
    from activecatch.behaviours.catching import policy as get_policy

    pol = get_policy(base_policy)
    if setting == "base":
        return pol
    kind = "dt" if setting.startswith("dt") else setting[0]
    value = float(setting[len(kind):])
    if kind == "dt":
        return dataclasses.replace(pol, close_lead=pol.close_lead - value / 1000.0)
    offset = [0.0, 0.0, 0.0]
    offset[AXES.index(kind)] = value / 1000.0
    return dataclasses.replace(pol, catch_offset_wam=tuple(offset))


def tolerance_worker(seed: int, spec: str) -> dict:
    """One oracle catch of ``spec`` = '<base policy>|<setting>' (module level, with the setting
    in a string: the "spawn" processes and Ray pickle it by name)."""
    from activecatch.experiments.catch import simulate_catch

    base_policy, setting = spec.split("|")
    rec = simulate_catch(seed, base_policy, record=False, oracle=True, policy_obj=_policy_for(setting, base_policy))
    return {"seed": seed, "policy": spec, "setting": setting, "caught": rec.caught, "failure_mode": rec.mode,
            "sim_seconds": rec.sim_seconds}  # "policy" as run_tosses is given it, which a resumed run checks


def side_reaches(rates: dict[float, float], base_rate: float) -> dict[str, tuple[float, bool]]:
    """Per side ("-", "+"): the largest |offset| out to which the rate stays >= base_rate / 2
    (0 when the smallest offset of that side falls below), and whether an offset beyond it
    was tried and fell below (False: the reach is only a lower bound)."""
    out = {}
    for name, sign in (("-", -1), ("+", 1)):
        reach, ended = 0.0, base_rate <= 0.0
        if not ended:
            for off in sorted((o for o in rates if o * sign > 0), key=abs):
                if rates[off] < 0.5 * base_rate:
                    ended = True
                    break
                reach = abs(off)
        out[name] = (float(reach), ended)
    return out


def tolerance_from_rates(rates: dict[float, float], base_rate: float) -> float:
    """The largest |offset| out to which, on both sides, the rate stays >= base_rate / 2
    (0 when even the smallest offset on one side falls below): the smaller side's reach."""
    return min(reach for reach, _ in side_reaches(rates, base_rate).values())


def tolerance_is_lower_bound(rates: dict[float, float], base_rate: float) -> bool:
    """Whether ``tolerance_from_rates`` is only a lower bound: the side (or sides) that set it
    never fell below half the base rate within the offsets tried."""
    sides = side_reaches(rates, base_rate).values()
    tol = min(reach for reach, _ in sides)
    return not any(ended for reach, ended in sides if reach == tol)


def run(out_dir, seed: int = 0, tosses: int = 20, policy: str = "improved", workers: int = 2,
        progress: bool = True, backend: str = "processes", ray_address: str | None = None,
        resume: bool = False) -> dict:
    """Every setting on the same ``tosses`` seeded oracle tosses (module docstring), on
    ``backend`` (``campaign.run_tosses``; ``ray_address``: the Ray cluster); writes
    ``results/{setting}.jsonl``, ``summary.json`` and ``hand_tolerance.png``.
    ``resume``: keep the lines a stopped run of the same settings left, and run only
    the tosses they lack (``campaign.run_tosses``)."""
    seeds = toss_seeds(seed, tosses)
    out = Path(out_dir)
    settings = ["base"] + [setting_name(a, v) for a in AXES for v in POSITION_OFFSETS_MM] \
        + [setting_name("dt", v) for v in TIME_OFFSETS_MS]
    rates: dict[str, float] = {}
    runs = []
    errors = 0
    # one Ray session for all the runs, joined before anything is written
    with backend_session(backend, workers, ray_address):
        out.mkdir(parents=True, exist_ok=True)
        for s in settings:
            res = run_tosses(seeds, f"{policy}|{s}", workers, out / "results" / f"{s}.jsonl", fn=tolerance_worker,
                             progress=progress, desc=s, backend=backend, ray_address=ray_address,
                             resume=resume)
            runs.append(res)
            rates[s] = sum(bool(r["caught"]) for r in res) / len(res)
            errors += sum(r.get("failure_mode") == ERROR_MODE for r in res)
    base = rates["base"]
    by_axis = {a: {v: rates[setting_name(a, v)] for v in POSITION_OFFSETS_MM} for a in AXES}
    timing = {v: rates[setting_name("dt", v)] for v in TIME_OFFSETS_MS}
    summary = {
        "policy": policy, "tosses": tosses, "seed": seed, "oracle": True, "backend": backend,
        "base_success_rate": base, "success_rate": rates,
        "position_tolerance_mm": {a: tolerance_from_rates(r, base) for a, r in by_axis.items()},
        "timing_tolerance_ms": tolerance_from_rates(timing, base),
        # each side's reach (for the timing "-": the close command early, "+": late)
        "position_reach_mm": {a: {k: reach for k, (reach, _) in side_reaches(r, base).items()}
                              for a, r in by_axis.items()},
        "timing_reach_ms": {k: reach for k, (reach, _) in side_reaches(timing, base).items()},
        # too few baseline catches for any tolerance to mean something (MIN_BASE_RATE)
        "base_too_low": base < MIN_BASE_RATE,
        # a tolerance that held out to the largest offsets tried: the true one is larger
        "at_least": {**{a: tolerance_is_lower_bound(r, base) for a, r in by_axis.items()},
                     "timing": tolerance_is_lower_bound(timing, base)},
        "thesis": {"position_mm": THESIS_POSITION_MM, "timing_ms": THESIS_TIME_MS},
        "errors": errors,  # tosses whose simulation raised (an "error" line in results/)
    }
    summary.update(resume_counts(runs))
    write_summary(out, summary)
    _plot(rates, out / "hand_tolerance.png")
    return summary


def _plot(rates: dict[str, float], path: Path) -> None:
    fig = Figure(figsize=(9, 3.6))
    ax1, ax2 = fig.subplots(1, 2)
    for a in AXES:
        xs = sorted(list(POSITION_OFFSETS_MM) + [0])
        ax1.plot(xs, [rates["base"] if v == 0 else rates[setting_name(a, v)] for v in xs], "o-", label=f"WAM {a}")
    ax1.axvspan(-THESIS_POSITION_MM, THESIS_POSITION_MM, color="0.9", label="thesis 1/2 in")
    ax1.set_xlabel("catch point offset (mm)")
    ax1.set_ylabel("caught (fraction)")
    ax1.legend(fontsize=8)
    xs = sorted(list(TIME_OFFSETS_MS) + [0])
    ax2.plot(xs, [rates["base"] if v == 0 else rates[setting_name("dt", v)] for v in xs], "o-", color="k")
    ax2.axvspan(-THESIS_TIME_MS, THESIS_TIME_MS, color="0.9", label="thesis 5 ms")
    ax2.set_xlabel("close command late by (ms)")
    ax2.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.axhline(0.5 * rates["base"], color="0.5", ls="--", lw=0.8)  # the reach's rule: half the baseline's rate
        ax.set_ylim(-0.05, 1.05)
        ax.grid(alpha=0.3)
    fig.suptitle("The hand's tolerance with a perfect prediction (5.3.1)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
