"""The arm's controller in catching: adaptive against feed-forward and PD on the same tosses (2.1.1, 4.1.2, 5.2, 6.1).

The thesis controls the WAM with Niemeyer and Slotine's adaptive controller and
raises its adaptation gains for the catch: "the adaptive controllers for the
WAM and the FEG are both activated with large adaptation gains for the short
duration of the catching attempt in order to improve dynamic tracking
performance" (4.1.2). It reports the arm's error within 1 cm over the vital
last part of a catch (5.1) and concludes that "the Adaptive Controllers, which
yielded small tracking error, were vital to the success of the catching
algorithms" (6.1); it shows no catches with another arm controller.

``run(out_dir, seed, tosses, workers, policy)`` throws the same seeded tosses
(``campaign.toss_seed``) at one policy with the arm under each of ``SETTINGS``:

``adaptive_catch_gains``
    the adaptive controller with its gains raised ``CATCH_GAIN_SCALE`` times
    from the trigger on (4.1.2, as the thesis policy does);
``adaptive_nominal_gains``
    the same controller with its gains left as they are (the improved policy's
    choice);
``feedforward``
    the same law with its prior held fixed, no adaptation (3.1.2's feed-forward
    controller, applied to the arm);
``adaptive_catch_gains_cad_prior``, ``feedforward_cad_prior``
    the first and the third, started from a CAD prior (``catch.wam_prior("cad")``:
    the links' masses and inertias, no rotor armature, no joint friction) instead
    of the arm as identified, which the others start from: what adaptation buys
    when the prior is wrong;
``adaptive_catch_gains_until_catch``
    the first, with the adaptation stopped at the catch time, while the hand
    matches the ball and brakes with it (4.7; ``CatchPolicy.adaptation_gain_after_catch``);
``pd``
    joint PD with the prior's gravity torque, the same K_P and K_D.

and measures the catch rate and the Cartesian tracking error in the last 0.2 s
before the catch (``arm_tracking``), as the resolvers see it and of the end point's
true position. ``cable_hz`` runs every setting with the arm's cable transmissions
as springs (``sim.wam_cable``: each joint's locked-rotor mode at that frequency;
None, the default, a rigid arm), where the two errors part. On the same tosses the settings can be
compared toss by toss: ``paired`` counts, against the policy as written
(``reference_setting``), the tosses only one of the two caught, with the exact
two-sided McNemar test on them.
Writes ``{setting}/results.jsonl``, ``summary.json`` and ``arm_control.png``.
The tosses run on local processes or, with ``backend="ray"``, as Ray tasks
(``campaign.run_tosses``); both give the same lines.
"""

from __future__ import annotations

import dataclasses
import os
from functools import partial
from pathlib import Path
from typing import NamedTuple

import numpy as np
from matplotlib.figure import Figure

from activecatch.control.wam_controllers import CATCH_GAIN_SCALE
from activecatch.experiments.arm_tracking import THESIS_ERROR, VITAL_WINDOW
from activecatch.experiments.campaign import (TOSS_SEED_RULE, backend_session, paired, rate_bars, resume_counts,
                                              run_tosses, summarise_results, toss_seeds)
from activecatch.experiments.record import write_summary
from activecatch.experiments.repeatability import repeatability


class ArmSetting(NamedTuple):
    """How the arm is controlled in one setting of the experiment."""

    controller: str  # catch.ARM_CONTROLLERS
    catch_gain: float | None  # the adaptation gain scale from the trigger on (None: a controller that does not adapt)
    prior: str  # catch.ARM_PRIORS
    gain_after_catch: float | None = None  # the scale from the catch time on (None: the catch gain stays)


SETTINGS: dict[str, ArmSetting] = {
    "adaptive_catch_gains": ArmSetting("adaptive", CATCH_GAIN_SCALE, "model"),
    "adaptive_nominal_gains": ArmSetting("adaptive", 1.0, "model"),
    "feedforward": ArmSetting("feedforward", None, "model"),
    "adaptive_catch_gains_cad_prior": ArmSetting("adaptive", CATCH_GAIN_SCALE, "cad"),
    "feedforward_cad_prior": ArmSetting("feedforward", None, "cad"),
    "adaptive_catch_gains_until_catch": ArmSetting("adaptive", CATCH_GAIN_SCALE, "model", gain_after_catch=0.0),
    "pd": ArmSetting("pd", None, "model"),
}
LABELS = {"adaptive_catch_gains": f"adaptive\ngains x{CATCH_GAIN_SCALE:g}", "adaptive_nominal_gains": "adaptive\ngains x1",
          "feedforward": "feed-\nforward", "adaptive_catch_gains_cad_prior": f"adaptive x{CATCH_GAIN_SCALE:g}\nCAD prior",
          "feedforward_cad_prior": "feed-forward\nCAD prior",
          "adaptive_catch_gains_until_catch": f"adaptive x{CATCH_GAIN_SCALE:g}\nuntil the catch", "pd": "PD"}


def reference_setting(policy: str) -> str:
    """The setting that is ``policy`` as written: the adaptive controller from the
    identified arm with the policy's own catch gain (the first setting if none is)."""
    from activecatch.behaviours.catching import policy as get_policy

    pol = get_policy(policy)
    for k, a in SETTINGS.items():
        if (a.controller, a.prior, a.catch_gain, a.gain_after_catch) == (
                "adaptive", "model", pol.catch_adaptation_gain, pol.adaptation_gain_after_catch):
            return k
    return next(iter(SETTINGS))


def arm_control_worker(seed: int, policy: str, setting: str, cable_hz: float | None = None,
                       arm_hz: float | None = None) -> dict:
    """One toss under one of ``SETTINGS`` (module level: the "spawn" processes and Ray pickle it by name)."""
    from activecatch.behaviours.catching import policy as get_policy
    from activecatch.experiments.catch import simulate_catch, summarise

    a = SETTINGS[setting]
    pol = get_policy(policy)
    if a.catch_gain is not None:
        pol = dataclasses.replace(pol, catch_adaptation_gain=a.catch_gain, adaptation_gain_after_catch=a.gain_after_catch)
    rec = simulate_catch(seed, policy, record=False, policy_obj=pol, arm_controller=a.controller, arm_prior=a.prior,
                         cable_hz=cable_hz, arm_hz=arm_hz)
    return {**summarise(rec), "arm_setting": setting}


def _figure(summary: dict, by_setting: dict[str, list[dict]], out: Path) -> Path:
    fig = Figure(figsize=(12.0, 4.4))
    ax0, ax1 = fig.subplots(1, 2)
    names = list(by_setting)
    rate_bars(ax0, [summary["settings"][k] for k in names], [LABELS[k] for k in names])
    arm = "rigid arm" if summary["cable_hz"] is None else f"cables at {summary['cable_hz']:g} Hz"
    if summary.get("arm_hz") is not None:
        arm += f", arm loop at {summary['arm_hz']:g} Hz"
    ax0.set_title(f"{summary['policy']} policy, {summary['tosses']} tosses (seed {summary['seed']}), {arm}", fontsize=9)
    worst = [[100 * r["arm_tracking_error"]["max_m"] for r in by_setting[k]
              if (r.get("arm_tracking_error") or {}).get("max_m") is not None] for k in names]
    ax1.boxplot([w if w else [np.nan] for w in worst], positions=range(len(names)), widths=0.5)
    ax1.axhline(100 * THESIS_ERROR, color="grey", ls="--", lw=0.8, label="1 cm (5.1)")
    ax1.set_xticks(range(len(names)), [LABELS[k] for k in names], fontsize=7)
    ax1.set_ylabel(f"worst tracking error, last {VITAL_WINDOW:g} s (cm)")
    ax1.set_title("The arm's Cartesian tracking error before the catch", fontsize=9)
    ax1.legend(fontsize=7)
    fig.tight_layout()
    path = out / "arm_control.png"
    fig.savefig(path, dpi=110)
    return path


def run(out_dir, seed: int = 0, tosses: int = 40, workers: int | None = None, policy: str = "thesis",
        progress: bool = True, backend: str = "processes", ray_address: str | None = None,
        resume: bool = False,
        cable_hz: float | None = None, arm_hz: float | None = None) -> dict:
    """Every one of ``SETTINGS`` on the same ``tosses`` seeded tosses of ``policy`` (module
    docstring), on ``backend`` (``campaign.run_tosses``; ``ray_address``: the Ray cluster),
    with the arm rigid or (``cable_hz``) with its cables as springs, and its loop at the
    thesis's 200 Hz or at ``arm_hz``.
    ``resume``: keep the lines a stopped run of the same settings left, and run only
    the tosses they lack (``campaign.run_tosses``)."""
    from activecatch.behaviours.catching import policy as get_policy
    from activecatch.experiments.catch import twin_config

    get_policy(policy)  # an unknown policy fails before any work
    twin_config(cable_hz, arm_hz)  # so do bad cables or a bad arm rate
    seeds = toss_seeds(seed, tosses)
    workers = min(2, os.cpu_count() or 1) if workers is None else int(workers)
    out = Path(out_dir)
    # one Ray session for every setting, joined before anything is written
    with backend_session(backend, workers, ray_address):
        out.mkdir(parents=True, exist_ok=True)
        by_setting = {k: run_tosses(seeds, policy, workers, out / k / "results.jsonl",
                                    fn=partial(arm_control_worker, setting=k, cable_hz=cable_hz, arm_hz=arm_hz),
                                    progress=progress, desc=k, backend=backend, ray_address=ray_address,
                                    resume=resume)
                      for k in SETTINGS}
    # each setting also counted as the thesis counted its 53 of 75 (5.2)
    settings = {k: {**summarise_results(v), "repeatability": repeatability(v)} for k, v in by_setting.items()}
    reference = reference_setting(policy)
    summary = {
        "experiment": "arm-control",
        "policy": policy,
        "seed": int(seed),
        "tosses": int(tosses),
        "backend": backend,
        "cable_hz": cable_hz,
        "arm_hz": arm_hz,
        "success_rate": {k: settings[k]["success_rate"] for k in SETTINGS},
        "within_1cm": {k: settings[k]["arm_tracking"]["within_1cm"] for k in SETTINGS},
        "median_worst_error_m": {k: settings[k]["arm_tracking"]["max"]["median_m"] for k in SETTINGS},
        "median_worst_true_error_m": {k: settings[k]["arm_tracking"]["true_max"]["median_m"] for k in SETTINGS},
        "paired_reference": reference,
        "paired": {k: paired(by_setting[reference], by_setting[k]) for k in SETTINGS if k != reference},
        "settings": settings,
        "errors": sum(settings[k]["errors"] for k in SETTINGS),  # tosses whose simulation raised
        "thesis_reference": {"tracking": "within 1 cm over the vital last part of a catch (5.1)",
                             "controller": "adaptive, large adaptation gains during the catch (4.1.2); "
                                           "'vital to the success of the catching algorithms' (6.1)"},
        "toss_seeds": TOSS_SEED_RULE,
    }
    summary["figure"] = str(_figure(summary, by_setting, out))
    summary.update(resume_counts(by_setting.values()))
    write_summary(out, summary)
    return summary
