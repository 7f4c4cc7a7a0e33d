"""Where a policy's misses come from: the same tosses given three ways (not in the thesis).

The thesis reports its catching rate (5.2) and the hand's tolerance (5.3.1); it does not
split the misses between what the eyes measure and what the arm and hand do with it.
``run(out_dir, seed, tosses, workers, policy)`` simulates the same seeded tosses
(``campaign.toss_seed``) three times with one policy:

``oracle``
    the catcher is given the ball's true flight at the release (``simulate_catch(oracle=True)``):
    what the arm and hand alone can do;
``true_positions``
    the fit (and the trigger) get the ball's true position at each of the eyes' sample
    times after the release, at the eyes' own timing and rates
    (``simulate_catch(true_positions=True)``): what the fit can do with perfect measurements;
``eyes``
    the stack as it is: the triangulated positions.

The differences between the three rates are the budget: ``oracle - true_positions`` is
the fit's own share (its model, how much of the flight it has seen when the path is
held), ``true_positions - eyes`` the measurements' share (blob centroids, calibration,
joint errors). Writes ``{mode}/results.jsonl``, ``summary.json`` and
``estimation_budget.png``. The tosses run on local processes or, with
``backend="ray"``, as Ray tasks (``campaign.run_tosses``); both give the same lines.
"""

from __future__ import annotations

import os
from functools import partial
from pathlib import Path

from matplotlib.figure import Figure

from activecatch.experiments.campaign import (TOSS_SEED_RULE, backend_session, rate_bars, resume_counts, run_tosses,
                                              summarise_results, toss_seeds)
from activecatch.experiments.record import write_summary

MODES = ("oracle", "true_positions", "eyes")


def budget_worker(seed: int, policy: str, mode: str) -> dict:
    """One toss in one of ``MODES`` (module level: the "spawn" processes and Ray pickle it by name)."""
    from activecatch.experiments.catch import simulate_catch, summarise

    rec = simulate_catch(seed, policy, record=False, oracle=mode == "oracle", true_positions=mode == "true_positions")
    return {**summarise(rec), "budget_mode": mode}


def _figure(summary: dict, out: Path) -> Path:
    fig = Figure(figsize=(6.0, 3.6))
    ax = fig.subplots()
    rate_bars(ax, [summary["modes"][m] for m in MODES], ["true flight", "true positions", "the eyes"],
              color=["tab:green", "tab:blue", "tab:orange"])
    ax.set_title(f"{summary['policy']} policy, {summary['tosses']} tosses (seed {summary['seed']})", fontsize=9)
    fig.tight_layout()
    path = out / "estimation_budget.png"
    fig.savefig(path, dpi=110)
    return path


def run(out_dir, seed: int = 0, tosses: int = 40, workers: int | None = None, policy: str = "improved",
        progress: bool = True, backend: str = "processes", ray_address: str | None = None,
        resume: bool = False) -> dict:
    """The three budgets on the same ``tosses`` seeded tosses (module docstring), on
    ``backend`` (``campaign.run_tosses``; ``ray_address``: the Ray cluster).
    ``resume``: keep the lines a stopped run of the same settings left, and run only
    the tosses they lack (``campaign.run_tosses``)."""
    from activecatch.behaviours.catching import policy as get_policy

    get_policy(policy)  # an unknown policy fails before any work
    seeds = toss_seeds(seed, tosses)
    workers = min(2, os.cpu_count() or 1) if workers is None else int(workers)
    out = Path(out_dir)
    modes, runs = {}, []
    # one Ray session for the three runs, joined before anything is written
    with backend_session(backend, workers, ray_address):
        out.mkdir(parents=True, exist_ok=True)
        for mode in MODES:
            results = run_tosses(seeds, policy, workers, out / mode / "results.jsonl",
                                 fn=partial(budget_worker, mode=mode), progress=progress, desc=mode,
                                 backend=backend, ray_address=ray_address,
                                 resume=resume)
            modes[mode] = summarise_results(results)
            runs.append(results)
    rate = {m: modes[m]["success_rate"] for m in MODES}
    summary = {
        "experiment": "estimation-budget",
        "policy": policy,
        "seed": int(seed),
        "tosses": int(tosses),
        "backend": backend,
        "success_rate": rate,
        "fit_share": rate["oracle"] - rate["true_positions"],
        "measurement_share": rate["true_positions"] - rate["eyes"],
        "modes": modes,
        "errors": sum(modes[m]["errors"] for m in MODES),  # tosses whose simulation raised
        "toss_seeds": TOSS_SEED_RULE,
    }
    summary["figure"] = str(_figure(summary, out))
    summary.update(resume_counts(runs))
    write_summary(out, summary)
    return summary
