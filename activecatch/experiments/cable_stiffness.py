"""The arm's cables: catches and tracking against the transmissions' stiffness (2.1.1, 4.1.2, 5.1).

The WAM is "cable driven, therefore there is no backlash" (2.1.1), and its resolvers sit on the
motors. A cable stretches: the link lags and sags behind what the resolvers say, and the arm
gains a mode the rigid model of the adaptive controller (eq. 3.11) does not have. The thesis
gives no stiffness; ``sim.wam_cable`` models each transmission as a spring between rotor and link
whose locked-rotor mode is set in Hz (with the rotors' inertia from Barrett's drive figures).

``run(out_dir, seed, tosses, workers, policy)`` throws the same seeded tosses (``campaign.toss_seed``)
at one policy on the rigid arm and with cables at each of ``CABLE_HZ``, with the arm under each of
``SWEPT`` (``arm_control.SETTINGS``: the adaptive controller with the thesis's catch gains ×5 and
with its gains left alone, the same law with its prior fixed, and PD). Per frequency and setting
it writes the lines (``{label}/{setting}/results.jsonl``) and sums up the catches, the worst
tracking error in the last 0.2 s before the catch as the resolvers see it and of the end point's
true position (``arm_tracking``), and ``paired`` against the rigid arm toss by toss. Writes
``summary.json`` and ``cable_stiffness.png``. The tosses run on local processes or as Ray tasks
(``campaign.run_tosses``).
"""

from __future__ import annotations

import os
from functools import partial
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter, ScalarFormatter

from activecatch.experiments.arm_control import LABELS, arm_control_worker
from activecatch.experiments.arm_tracking import THESIS_ERROR, VITAL_WINDOW
from activecatch.experiments.campaign import (TOSS_SEED_RULE, backend_session, paired, resume_counts,
                                              run_tosses, summarise_results, toss_seeds)
from activecatch.experiments.record import write_summary

#: the cables' locked-rotor frequencies swept (Hz; None: the rigid arm, the twin's default)
CABLE_HZ: tuple[float | None, ...] = (None, 60.0, 40.0, 30.0, 20.0, 12.0, 8.0)
#: the arm settings (``arm_control.SETTINGS``) run at each frequency
SWEPT = ("adaptive_catch_gains", "adaptive_nominal_gains", "feedforward", "pd")
COLOURS = {"adaptive_catch_gains": "tab:red", "adaptive_nominal_gains": "tab:blue", "feedforward": "tab:green",
           "pd": "tab:grey"}


def cable_label(hz: float | None) -> str:
    """The folder and key of one frequency: "rigid" or e.g. "12Hz"."""
    return "rigid" if hz is None else f"{hz:g}Hz"


def _figure(summary: dict, out: Path) -> Path:
    fig = Figure(figsize=(12.0, 4.4))
    ax0, ax1 = fig.subplots(1, 2)
    labels = list(summary["cables"])
    x = np.arange(len(labels))
    for k in SWEPT:
        blocks = [summary["cables"][c]["settings"][k] for c in labels]
        rate = np.array([100 * b["success_rate"] for b in blocks])
        lo = rate - np.array([100 * b["ci95"][0] for b in blocks])
        hi = np.array([100 * b["ci95"][1] for b in blocks]) - rate
        name = LABELS[k].replace("-\n", "-").replace("\n", " ")
        ax0.errorbar(x, rate, yerr=[lo, hi], marker="o", capsize=3, color=COLOURS[k], label=name)
        true = [b["arm_tracking"]["true_max"]["median_m"] for b in blocks]
        sensed = [b["arm_tracking"]["max"]["median_m"] for b in blocks]
        ax1.plot(x, [np.nan if v is None else 1000 * v for v in true], marker="o", color=COLOURS[k], label=f"{name}: true")
        ax1.plot(x, [np.nan if v is None else 1000 * v for v in sensed], marker="x", ls="--", color=COLOURS[k],
                 label=f"{name}: resolvers")
    for ax in (ax0, ax1):
        ax.set_xticks(x, labels)
        ax.set_xlabel("cables' locked-rotor frequency (stiffer to the left)")
    ax0.set_ylabel("caught (%), 95 % interval")
    ax0.set_ylim(0, 105)
    ax0.set_title(f"{summary['policy']} policy, {summary['tosses']} tosses (seed {summary['seed']})", fontsize=9)
    ax0.legend(fontsize=7)
    ax1.axhline(1000 * THESIS_ERROR, color="grey", lw=0.8)
    ax1.set_yscale("log")
    ax1.set_yticks([1, 2, 5, 10, 20, 50, 100])
    ax1.yaxis.set_major_formatter(ScalarFormatter())
    ax1.yaxis.set_minor_formatter(NullFormatter())
    ax1.set_ylabel(f"median worst tracking error, last {VITAL_WINDOW:g} s (mm)")
    ax1.set_title("Against the end point's true position and as the resolvers see it", fontsize=9)
    ax1.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    path = out / "cable_stiffness.png"
    fig.savefig(path, dpi=110)
    return path


def run(out_dir, seed: int = 0, tosses: int = 30, workers: int | None = None, policy: str = "improved",
        progress: bool = True, backend: str = "processes", ray_address: str | None = None,
        resume: bool = False) -> dict:
    """Every one of ``SWEPT`` at every one of ``CABLE_HZ`` on the same ``tosses`` seeded tosses
    of ``policy`` (module docstring), on ``backend`` (``campaign.run_tosses``).
    ``resume``: keep the lines a stopped run of the same settings left, and run only
    the tosses they lack (``campaign.run_tosses``)."""
    from activecatch.behaviours.catching import policy as get_policy
    from activecatch.experiments.catch import twin_config

    get_policy(policy)  # an unknown policy fails before any work
    for hz in CABLE_HZ:
        twin_config(hz)
    seeds = toss_seeds(seed, tosses)
    workers = min(2, os.cpu_count() or 1) if workers is None else int(workers)
    out = Path(out_dir)
    lines: dict[str, dict[str, list[dict]]] = {}
    with backend_session(backend, workers, ray_address):  # joined before anything is written
        out.mkdir(parents=True, exist_ok=True)
        for hz in CABLE_HZ:
            c = cable_label(hz)
            lines[c] = {k: run_tosses(seeds, policy, workers, out / c / k / "results.jsonl",
                                      fn=partial(arm_control_worker, setting=k, cable_hz=hz), progress=progress,
                                      desc=f"{c} {k}", backend=backend, ray_address=ray_address,
                                      resume=resume)
                        for k in SWEPT}
    rigid = cable_label(None)
    cables = {c: {"cable_hz": hz,
                  "settings": {k: summarise_results(v) for k, v in lines[c].items()},
                  "paired_with_rigid": None if c == rigid else {k: paired(lines[rigid][k], v) for k, v in lines[c].items()}}
              for hz, c in zip(CABLE_HZ, lines)}
    summary = {
        "experiment": "cable-stiffness",
        "policy": policy,
        "seed": int(seed),
        "tosses": int(tosses),
        "backend": backend,
        "settings": list(SWEPT),
        # per setting, caught at each stiffness (flat, for the terminal's headline)
        **{f"caught_{k}": {c: b["settings"][k]["caught"] for c, b in cables.items()} for k in SWEPT},
        "cables": cables,
        "errors": sum(b["settings"][k]["errors"] for b in cables.values() for k in SWEPT),
        "thesis_reference": {"arm": "cable driven, no backlash; resolvers on the motors (2.1.1)",
                             "tracking": "within 1 cm over the vital last part of a catch (5.1)"},
        "toss_seeds": TOSS_SEED_RULE,
    }
    summary["figure"] = str(_figure(summary, out))
    summary.update(resume_counts(run for by_setting in lines.values() for run in by_setting.values()))
    write_summary(out, summary)
    return summary

