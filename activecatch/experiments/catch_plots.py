"""The thesis's plots of one catch (5.2, Figs. 5-7 to 5-13, Table 5.1).

``write_catch_figures(rec, out_dir)`` draws, from one ``CatchRecord`` of
``experiments.catch.simulate_catch(..., record=True)``:

* ``catch_3d.png``: ball and hand paths in 3-D (Fig. 5-7);
* ``catch_xyz.png``: x, y, z against time of the ball (true and measured),
  the final fit, the arm desired and actual (Fig. 5-8, same line styles:
  solid ball, dash-dot fit, dashed desired, dotted actual);
* ``catch_plan.png``: prospective catch time and catch-point distance
  against toss time (Fig. 5-9);
* ``catch_eye_error.png``: the eyes' error (Fig. 5-10, see below);
* ``catch_arm_error.png``: the arm's Cartesian tracking error (Fig. 5-11);
* ``catch_velocity.png``, ``catch_acceleration.png``: the arm's desired
  velocity and acceleration (Figs. 5-12, 5-13);
* ``fit_constants.csv`` (every fit update) and ``fit_constants.md`` (the rows
  of Table 5.1: 2, 5, 10, 15, ... samples and the last).

Times on the axes are relative to the toss trigger, as in the thesis
("all times are relative to when the toss has been triggered", 5.1); the
release time is used when the trigger never fired.

The thesis's Fig. 5-10 is the eyes' joint error (desired minus actual
gimbal angles). The catch record does not keep the gimbal set points, so
this plot shows what that error costs instead: the triangulated ball
position the stack measured minus the true ball position, WAM frame.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from activecatch.experiments.arm_tracking import VITAL_WINDOW, arm_series, arm_tracking_error
from activecatch.planning.paths import ACCEL_LIMIT

#: sample counts of the rows of Table 5.1
TABLE_ROWS = (2, 5, 10, 15, 20, 25, 30, 35, 40)

_AXES = ("x", "y", "z")


# ----------------------------------------------------------------- helpers
def toss_time_origin(rec) -> float:
    """Time zero of the plots (s, sim time): the trigger, else the release (5.1)."""
    if rec.log.t_trigger is not None:
        return float(rec.log.t_trigger)
    return float(rec.toss.t_release)


def fit_time_origin(rec) -> float | None:
    """Time origin of the logged constants: the fit's first sample (the first
    sample after the trigger, ``Catcher._take_samples``)."""
    return float(rec.log.samples[0][0]) if rec.log.samples else None


def evaluate_constants(C: np.ndarray, t: np.ndarray, t_ref: float) -> np.ndarray:
    """Ball position from C_prb (columns a, v, p about ``t_ref``): eq. 4.1,
    p(t) = a tau^2 / 2 + v tau + p, tau = t - t_ref. Returns (N, 3)."""
    tau = np.asarray(t, float) - t_ref
    basis = np.stack([0.5 * tau**2, tau, np.ones_like(tau)])  # (3, N)
    return (np.asarray(C, float) @ basis).T


def _interp3(t_query: np.ndarray, t: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t_query, t, y[:, k]) for k in range(3)], axis=1)


def measurement_error(rec) -> dict[str, np.ndarray]:
    """Measured (triangulated, calibrated) ball position minus truth at the sample times, WAM frame (m)."""
    samples, truth = rec.log.samples, rec.truth
    if not samples or len(truth.get("t", ())) < 2:
        return {"t": np.zeros(0), "error": np.zeros((0, 3))}
    ts = np.array([s[0] for s in samples], float)
    p = np.array([s[1] for s in samples], float)
    inside = (ts >= truth["t"][0]) & (ts <= truth["t"][-1])
    ts, p = ts[inside], p[inside]
    return {"t": ts, "error": p - _interp3(ts, truth["t"], truth["ball"])}


def catch_point_history(rec) -> dict[str, np.ndarray]:
    """Fig. 5-9's series from the plan log: plan time, prospective catch time,
    catch-point distance from the base, and the distance of each plan's
    catch point from the final one. The plan log keeps only |p_catch|, so each
    catch point is rebuilt from the fit constants current at that plan
    (the planner's catch point is the fit's prediction at its catch time, 4.4.2)."""
    plans = [p for p in rec.log.plans if p[1] is not None and p[3]]
    out = {"t": np.array([p[0] for p in plans], float),
           "t_catch": np.array([p[1] for p in plans], float),
           "distance_from_base": np.array([np.nan if p[2] is None else p[2] for p in plans], float),
           "distance_from_final": np.full(len(plans), np.nan)}
    consts, t_ref = rec.log.constants, fit_time_origin(rec)
    if not plans or not consts or t_ref is None:
        return out
    tc = np.array([c[0] for c in consts], float)
    pts = []
    for t_plan, t_catch in zip(out["t"], out["t_catch"]):
        k = int(np.searchsorted(tc, t_plan, side="right")) - 1
        pts.append(evaluate_constants(consts[max(k, 0)][2], np.array([t_catch]), t_ref)[0])
    pts = np.array(pts)
    final = rec.log.p_catch if rec.log.p_catch is not None else pts[-1]
    out["distance_from_final"] = np.linalg.norm(pts - np.asarray(final, float), axis=1)
    return out


def constants_rows(rec) -> list[dict]:
    """Every logged fit update as a row: n_points, t (s from trigger), a, v, p (Table 5.1)."""
    t0 = toss_time_origin(rec)
    rows = []
    for t, n, C in rec.log.constants:
        C = np.asarray(C, float)
        row = {"n_points": int(n), "t_s": float(t - t0)}
        for j, name in enumerate(("a", "v", "p")):
            for i, ax in enumerate(_AXES):
                row[f"{name}_{ax}"] = float(C[i, j])
        rows.append(row)
    return rows


def table_5_1_rows(rec) -> list[dict]:
    """The rows of Table 5.1: the first update with at least 2, 5, 10, ... points, and the last."""
    rows = constants_rows(rec)
    picked = []
    for target in TABLE_ROWS:
        hit = next((r for r in rows if r["n_points"] >= target), None)
        if hit is not None and (not picked or hit is not picked[-1]):
            picked.append(hit)
    if rows and (not picked or rows[-1] is not picked[-1]):
        picked.append(rows[-1])
    return picked


def _markdown_table(rows: list[dict]) -> str:
    head = ("| samples | t (s) | a_x | a_y | a_z (m/s²) | v_x | v_y | v_z (m/s) | p_x | p_y | p_z (m) |\n"
            "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    body = "".join(
        f"| {r['n_points']} | {r['t_s']:.3f} | " + " | ".join(
            f"{r[f'{k}_{ax}']:.3f}" for k in ("a", "v", "p") for ax in _AXES) + " |\n" for r in rows)
    return ("Evolution of the fitted parabolic constants (Table 5.1): C_prb about the fit's first "
            "sample, WAM frame.\n\n" + head + body)


def _mark_events(ax, rec, t0: float) -> None:
    log = rec.log
    for t, style, label in ((log.t_close, ":", "close"), (log.t_catch, "--", "catch")):
        if t is not None:
            ax.axvline(t - t0, color="grey", ls=style, lw=0.8, label=label)


def _save(fig: Figure, path: Path, files: list[str]) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    files.append(str(path))


# ------------------------------------------------------------------- figures
def write_catch_figures(rec, out_dir) -> list[str]:
    """Write Figs. 5-7..5-13 and Table 5.1 for one recorded catch; returns the file paths."""
    if len(rec.truth.get("t", ())) == 0:
        raise ValueError("write_catch_figures needs a record from simulate_catch(..., record=True)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files: list[str] = []
    log, truth = rec.log, rec.truth
    t0 = toss_time_origin(rec)
    arm = arm_series(rec)
    title = f"seed {rec.seed}, {rec.policy}: " + ("caught" if rec.caught else f"missed ({rec.mode})")
    # the plotted span: from shortly before the trigger to shortly after the catch
    t_lo = t0 - 0.05
    t_hi = (log.t_catch + 0.15) if log.t_catch is not None else float(truth["t"][-1])
    in_span = (truth["t"] >= t_lo) & (truth["t"] <= t_hi)
    arm_span = (arm["t"] >= t_lo) & (arm["t"] <= t_hi)
    t_fit0 = fit_time_origin(rec)
    fit_t = truth["t"][in_span & (truth["t"] >= (t_fit0 if t_fit0 is not None else np.inf))]
    fit_p = evaluate_constants(log.constants[-1][2], fit_t, t_fit0) if log.constants and len(fit_t) else None

    # Fig. 5-7: 3-D view
    fig = Figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    b, h = truth["ball"][in_span], truth["hand"][in_span]
    ax.plot(b[:, 0], b[:, 1], b[:, 2], "-", color="tab:orange", label="ball (true)")
    ax.plot(h[:, 0], h[:, 1], h[:, 2], ":", color="tab:blue", label="hand (true grasp centre)")
    if arm_span.any():
        pd_ = arm["p_desired"][arm_span]
        ax.plot(pd_[:, 0], pd_[:, 1], pd_[:, 2], "--", color="tab:green", lw=0.9, label="arm desired")
    if log.p_catch is not None:
        ax.scatter(*np.asarray(log.p_catch)[:, None], color="k", marker="x", s=40, label="catch point")
    ax.scatter([0], [0], [0], color="grey", marker="^", s=30, label="WAM base")
    span = np.vstack([b, h, np.zeros((1, 3))])
    ax.set_box_aspect(np.maximum(np.ptp(span, axis=0), 0.05))  # metres look like metres
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"Ball and WAM paths (Fig. 5-7)\n{title}", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    _save(fig, out / "catch_3d.png", files)

    # Fig. 5-8: x, y, z against time
    fig = Figure(figsize=(7.0, 7.5))
    axes = fig.subplots(3, 1, sharex=True)
    ms = measurement_error(rec)
    samp_t = np.array([s[0] for s in log.samples]) if log.samples else np.zeros(0)
    samp_p = np.array([s[1] for s in log.samples]) if log.samples else np.zeros((0, 3))
    for i, ax in enumerate(axes):
        ax.plot(truth["t"][in_span] - t0, truth["ball"][in_span, i], "-", color="tab:orange", label="ball (true)")
        if len(samp_t):
            ax.plot(samp_t - t0, samp_p[:, i], ".", color="tab:red", ms=3, label="ball (measured)")
        if fit_p is not None:
            ax.plot(fit_t - t0, fit_p[:, i], "-.", color="k", lw=0.9, label="fit (final)")
        if arm_span.any():
            ax.plot(arm["t"][arm_span] - t0, arm["p_desired"][arm_span, i], "--", color="tab:green", label="WAM desired")
            ax.plot(arm["t"][arm_span] - t0, arm["p_actual"][arm_span, i], ":", color="tab:blue", label="WAM actual")
        _mark_events(ax, rec, t0)
        ax.set_ylabel(f"{_AXES[i]} (m)")
    axes[0].set_title(f"xyz against time (Fig. 5-8): {title}", fontsize=9)
    axes[0].legend(fontsize=7, ncol=3)
    axes[-1].set_xlabel("time from trigger (s)")
    _save(fig, out / "catch_xyz.png", files)

    # Fig. 5-9: prospective catch time and point
    hist = catch_point_history(rec)
    fig = Figure(figsize=(7.0, 6.5))
    axes = fig.subplots(3, 1, sharex=True)
    if len(hist["t"]):
        axes[0].plot(hist["t"] - t0, hist["t_catch"] - t0, ".-", ms=3)
        axes[1].plot(hist["t"] - t0, hist["distance_from_base"], ".-", ms=3)
        axes[2].plot(hist["t"] - t0, 100.0 * hist["distance_from_final"], ".-", ms=3)
        axes[2].axhline(2.54, color="grey", lw=0.8, ls="--", label="1 in")
        axes[2].axvline(0.25, color="grey", lw=0.8, ls=":", label="0.25 s")
        axes[2].legend(fontsize=7)
    else:
        axes[0].text(0.5, 0.5, "no catchable plan", transform=axes[0].transAxes, ha="center")
    for ax in axes:
        _mark_events(ax, rec, t0)
    axes[0].set_ylabel("catch time (s)")
    axes[1].set_ylabel("|p_catch| from base (m)")
    axes[2].set_ylabel("from final point (cm)")
    axes[-1].set_xlabel("toss time from trigger (s)")
    axes[0].set_title(f"Prospective catch time and point (Fig. 5-9): {title}", fontsize=9)
    _save(fig, out / "catch_plan.png", files)

    # Fig. 5-10: the eyes' error, as position-measurement error
    fig = Figure(figsize=(7.0, 4.0))
    ax = fig.add_subplot()
    if len(ms["t"]):
        for i in range(3):
            ax.plot(ms["t"] - t0, 100.0 * ms["error"][:, i], ".-", ms=2, lw=0.7, label=_AXES[i])
        ax.plot(ms["t"] - t0, 100.0 * np.linalg.norm(ms["error"], axis=1), "k-", lw=1.0, label="|e|")
        ax.legend(fontsize=7)
    _mark_events(ax, rec, t0)
    ax.set_xlabel("time from trigger (s)")
    ax.set_ylabel("measured - true ball (cm)")
    ax.set_title("Eyes: ball-position measurement error, WAM frame (stands in for Fig. 5-10)", fontsize=9)
    _save(fig, out / "catch_eye_error.png", files)

    # Fig. 5-11: the arm's Cartesian tracking error
    err = arm_tracking_error(rec)
    fig = Figure(figsize=(7.0, 4.0))
    ax = fig.add_subplot()
    if arm_span.any():
        e = arm["p_desired"][arm_span] - arm["p_actual"][arm_span]
        ta = arm["t"][arm_span] - t0
        for i in range(3):
            ax.plot(ta, 100.0 * e[:, i], lw=0.8, label=_AXES[i])
        ax.plot(ta, 100.0 * np.linalg.norm(e, axis=1), "k-", lw=1.0, label="|e|")
        ax.axhline(1.0, color="grey", ls="--", lw=0.8)
        ax.axhline(-1.0, color="grey", ls="--", lw=0.8, label="±1 cm")
    if log.t_catch is not None:
        ax.axvspan(log.t_catch - VITAL_WINDOW - t0, log.t_catch - t0, color="tab:green", alpha=0.12,
                   label=f"last {VITAL_WINDOW:.1f} s")
    _mark_events(ax, rec, t0)
    ax.set_xlabel("time from trigger (s)")
    ax.set_ylabel("desired - actual (cm)")
    note = "" if err["max_m"] is None else (
        f": last {VITAL_WINDOW:.1f} s max {100 * err['max_m']:.2f} cm, rms {100 * err['rms_m']:.2f} cm")
    ax.set_title(f"WAM Cartesian tracking error (Fig. 5-11){note}", fontsize=9)
    ax.legend(fontsize=7, ncol=3)
    _save(fig, out / "catch_arm_error.png", files)

    # Figs. 5-12 and 5-13: desired velocity and acceleration
    for key, name, unit, fname, fig_no in (("v_desired", "velocity", "m/s", "catch_velocity.png", "5-12"),
                                           ("a_desired", "acceleration", "m/s²", "catch_acceleration.png", "5-13")):
        fig = Figure(figsize=(7.0, 4.0))
        ax = fig.add_subplot()
        if arm_span.any():
            for i in range(3):
                ax.plot(arm["t"][arm_span] - t0, arm[key][arm_span, i], lw=0.9, label=_AXES[i])
        if key == "a_desired":
            ax.axhline(ACCEL_LIMIT, color="grey", ls="--", lw=0.8, label=f"±{ACCEL_LIMIT:g} m/s² limit")
            ax.axhline(-ACCEL_LIMIT, color="grey", ls="--", lw=0.8)
        _mark_events(ax, rec, t0)
        ax.set_xlabel("time from trigger (s)")
        ax.set_ylabel(f"desired {name} ({unit})")
        ax.set_title(f"WAM Cartesian desired {name} (Fig. {fig_no})", fontsize=9)
        ax.legend(fontsize=7, ncol=4)
        _save(fig, out / fname, files)

    # Table 5.1
    rows = constants_rows(rec)
    path = out / "fit_constants.csv"
    with path.open("w", newline="") as fh:
        fields = ["n_points", "t_s"] + [f"{k}_{ax}" for k in ("a", "v", "p") for ax in _AXES]
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    files.append(str(path))
    path = out / "fit_constants.md"
    path.write_text(_markdown_table(table_5_1_rows(rec)))
    files.append(str(path))
    return files
