"""Snatching against catching on the same seeded tosses (5.1 against 5.2).

The thesis found snatching (a second-order filter to the catch point, the
hand waiting there, 4.5.1) to succeed in under 10 % of tosses, "too sensitive
to timing and noise", against 70-80 % for catching (cubic paths that match
the ball's velocity, 4.5.2). The tolerance of a catch is about 1/2 in of
position and under 5 ms of timing: at ~3 m/s the ball covers 1/2 in in 5 ms
(5.3.1).

``run(out_dir, seed, tosses)`` simulates the same toss seeds (``campaign.
toss_seed``) with the ``snatch`` and the ``thesis`` policies and measures,
besides the success rates, the timing sensitivity from the ground truth: the
hand-ball distance |ball(t_c + dt) - hand(t_c + dt)| (ball centre to the
grasp centre) at the frozen catch time t_c shifted by dt in {-10, -5, 0, 5,
10} ms, i.e. where the ball would be when the fingers close dt late. With a
waiting hand the distance grows at the ball's full speed; with matched
velocities only at the relative speed. After t_c the ball may already touch
the hand, so positive offsets read the contact-perturbed ball.

The tosses run on local processes or, with ``backend="ray"``, as Ray tasks
(``campaign.run_tosses``); both give the same lines.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from activecatch.experiments.campaign import backend_session, resume_counts, run_tosses, summarise_results, toss_seeds
from activecatch.experiments.record import write_summary
from activecatch.experiments.repeatability import repeatability

POLICIES = ("snatch", "thesis")
OFFSETS_MS = (-10, -5, 0, 5, 10)
TOLERANCE = 0.0127  # m, ~1/2 in (5.3.1)


def timing_sensitivity(truth: dict, t_catch: float | None, offsets_ms=OFFSETS_MS) -> dict:
    """Hand-ball distance (m) at t_catch + dt for each offset (ms), and the
    hand-ball relative speed (m/s) at t_catch, from the 200 Hz ground truth.
    None where there is no catch time or the time is outside the record."""
    out = {"hand_ball_distance_m": {str(o): None for o in offsets_ms}, "relative_speed_mps": None}
    t = np.asarray(truth.get("t", ()), float)
    if t_catch is None or len(t) < 3:
        return out
    rel = np.asarray(truth["ball"], float) - np.asarray(truth["hand"], float)
    for o in offsets_ms:
        tq = t_catch + 1e-3 * o
        if t[0] <= tq <= t[-1]:
            d = [np.interp(tq, t, rel[:, k]) for k in range(3)]
            out["hand_ball_distance_m"][str(o)] = float(np.linalg.norm(d))
    if t[0] <= t_catch <= t[-1]:
        v_rel = np.gradient(rel, t, axis=0)
        out["relative_speed_mps"] = float(np.linalg.norm([np.interp(t_catch, t, v_rel[:, k]) for k in range(3)]))
    return out


def compare_worker(seed: int, policy: str) -> dict:
    """One recorded toss: ``summarise`` plus the timing sensitivity (module level: the
    "spawn" processes and Ray pickle it by name)."""
    from activecatch.experiments.catch import simulate_catch, summarise

    rec = simulate_catch(seed, policy, record=True)
    return {**summarise(rec), **timing_sensitivity(rec.truth, rec.log.t_catch)}


def _policy_summary(results: list[dict]) -> dict:
    s = summarise_results(results)
    sens = {}
    for o in OFFSETS_MS:
        d = np.array([r["hand_ball_distance_m"][str(o)] for r in results
                      if r.get("hand_ball_distance_m", {}).get(str(o)) is not None])
        sens[str(o)] = {"n": int(len(d)),
                        "median_m": float(np.median(d)) if len(d) else None,
                        "within_tolerance": float(np.mean(d <= TOLERANCE)) if len(d) else None}
    speeds = [r["relative_speed_mps"] for r in results if r.get("relative_speed_mps") is not None]
    s["timing_sensitivity"] = sens
    s["median_relative_speed_mps"] = float(np.median(speeds)) if speeds else None
    # how far the ball moves against the hand in a 5 ms timing error (5.3.1: must stay under ~1/2 in)
    s["relative_travel_in_5ms_m"] = 0.005 * s["median_relative_speed_mps"] if speeds else None
    # the catching figure of 5.2 counted attempts in one 2-ft cube: the same lines counted so
    s["repeatability"] = repeatability(results)
    return s


def _figure(by_policy: dict[str, list[dict]], out: Path) -> Path:
    fig = Figure(figsize=(10.0, 4.2))
    ax0, ax1 = fig.subplots(1, 2)
    rng = np.random.default_rng(0)  # horizontal jitter of the strip plot only
    for k, pol in enumerate(POLICIES):
        rs = by_policy[pol]
        for caught, marker in ((True, "o"), (False, "x")):
            d = [100 * r["hand_ball_distance_m"]["0"] for r in rs
                 if r.get("hand_ball_distance_m", {}).get("0") is not None and bool(r["caught"]) == caught]
            ax0.scatter(k + 0.08 * rng.standard_normal(len(d)), d, marker=marker, s=22,
                        color="tab:green" if caught else "tab:red",
                        label=("caught" if caught else "missed") if k == 0 else None)
        med = [_policy_summary(rs)["timing_sensitivity"][str(o)]["median_m"] for o in OFFSETS_MS]
        ax1.plot(OFFSETS_MS, [np.nan if m is None else 100 * m for m in med], "o-", label=pol)
    for ax in (ax0, ax1):
        ax.axhline(100 * TOLERANCE, color="grey", ls="--", lw=0.8, label="1/2 in tolerance")
    ax0.set_xticks(range(len(POLICIES)), POLICIES)
    ax0.set_ylabel("hand-ball distance at the catch time (cm)")
    ax0.set_title("At the catch time, per toss", fontsize=9)
    ax0.legend(fontsize=7)
    ax1.set_xlabel("closing-time offset (ms)")
    ax1.set_ylabel("median hand-ball distance (cm)")
    ax1.set_title("Timing sensitivity (5.1, 5.3.1)", fontsize=9)
    ax1.legend(fontsize=7)
    fig.tight_layout()
    path = out / "snatch_vs_catch.png"
    fig.savefig(path, dpi=110)
    return path


def run(out_dir, seed: int = 0, tosses: int = 20, workers: int = 1, progress: bool = True,
        backend: str = "processes", ray_address: str | None = None, resume: bool = False) -> dict:
    """Both policies on the same ``tosses`` seeded tosses, on ``backend``
    (``campaign.run_tosses``; ``ray_address``: the Ray cluster); writes
    ``{snatch,thesis}/results.jsonl``, ``summary.json`` and ``snatch_vs_catch.png``.
    ``resume``: keep the lines a stopped run of the same settings left, and run only
    the tosses they lack (``campaign.run_tosses``)."""
    seeds = toss_seeds(seed, tosses)
    out = Path(out_dir)
    # one Ray session for both policies, joined before anything is written
    with backend_session(backend, workers, ray_address):
        out.mkdir(parents=True, exist_ok=True)
        by_policy = {pol: run_tosses(seeds, pol, workers, out / pol / "results.jsonl", fn=compare_worker,
                                     progress=progress, desc=pol, backend=backend, ray_address=ray_address,
                                     resume=resume)
                     for pol in POLICIES}
    policies = {pol: _policy_summary(by_policy[pol]) for pol in POLICIES}
    summary = {
        "experiment": "snatch-vs-catch",
        "seed": int(seed),
        "tosses": int(tosses),
        "backend": backend,
        "tolerance_m": TOLERANCE,
        "offsets_ms": list(OFFSETS_MS),
        **{f"{pol}_success_rate": policies[pol]["success_rate"] for pol in POLICIES},
        **{f"{pol}_ci95": policies[pol]["ci95"] for pol in POLICIES},
        **{f"{pol}_errors": policies[pol]["errors"] for pol in POLICIES},
        "policies": policies,
        "errors": sum(policies[pol]["errors"] for pol in POLICIES),  # tosses that raised
        "thesis_reference": {"snatch_success": "< 10 % (5.1)", "catch_success": "70-80 % (5.2)",
                             "tolerance": "~1/2 in, < 5 ms (5.3.1)"},
    }
    summary["figure"] = str(_figure(by_policy, out))
    summary.update(resume_counts(by_policy.values()))
    write_summary(out, summary)
    return summary
