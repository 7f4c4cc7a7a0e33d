"""The arm's Cartesian tracking error before a catch (5.1, 5.2, Figs. 5-4 and 5-11).

The thesis: "the error remains within 1 cm during the later half of the
'snatching' attempt after time was given for the adaptation to determine good
parameters and where positioning accuracy is vital" (5.1), with up to ~2.5 cm
on one axis during the initial motion; and "the Adaptive Controllers, which
yielded small tracking error, were vital to the success of the catching
algorithms" (6.1).

``arm_tracking_error(rec)`` measures one toss: |p_desired - p_actual| over the
last ``VITAL_WINDOW`` s before the catch time, where ``p_actual`` is the forward
kinematics of the resolvers, as the stack sees it (the Catcher's 200 Hz log), as
the thesis measured it; ``true_endpoint=True`` takes the end point's true position
instead (the twin's ground truth at the same ticks), which differs from the first
where the arm's cables stretch (``sim.wam_cable``): the resolvers sit on the motors.
``tracking_block(lines)`` sums it up over a campaign's result lines.
"""

from __future__ import annotations

import math

import numpy as np

#: window before the catch time where the arm must track well (5.2: "within ~1 cm for the vital portion")
VITAL_WINDOW = 0.2  # s
#: the thesis's tracking error over that window (5.1)
THESIS_ERROR = 0.01  # m


def arm_series(rec, true_endpoint: bool = False) -> dict[str, np.ndarray]:
    """The arm log as arrays: t (N,), p_desired, p_actual, v_desired, a_desired (N, 3); WAM frame.
    ``true_endpoint``: p_actual is the end point's true position at each log tick
    (``CatchRecord.true_endpoint``), not the resolvers' forward kinematics."""
    arm = rec.log.arm
    if not arm:
        empty = np.zeros((0, 3))
        return {"t": np.zeros(0), "p_desired": empty, "p_actual": empty, "v_desired": empty, "a_desired": empty}
    t = np.array([a[0] for a in arm], float)
    if true_endpoint:
        t_true, p_true = rec.true_endpoint
        i = np.clip(np.searchsorted(t_true, t - 1e-9), 0, len(t_true) - 1)  # the same ticks (sums of float steps)
        if len(t_true) == 0 or np.abs(t_true[i] - t).max() > 1e-6:
            raise ValueError("the true end point was not recorded at the arm log's ticks")
        p_actual = p_true[i]
    else:
        p_actual = np.array([a[2] for a in arm], float)
    return {
        "t": t,
        "p_desired": np.array([a[1] for a in arm], float),
        "p_actual": p_actual,
        "v_desired": np.array([a[3] for a in arm], float),
        "a_desired": np.array([a[4] for a in arm], float),
    }


def arm_tracking_error(rec, window: float = VITAL_WINDOW, true_endpoint: bool = False) -> dict:
    """The arm's Cartesian tracking error |p_desired - p_actual| of one toss (m).

    Over the last ``window`` s before the catch time (``max_m``, ``rms_m``, per
    axis ``max_axis_m``, ``within_1cm``) and over the whole log (``overall_*``).
    Without a catch time, or without log samples in the window, the window
    values are None. ``true_endpoint``: against the end point's true position
    (``arm_series``)."""
    s = arm_series(rec, true_endpoint)
    out: dict = {"window_s": window, "samples_in_window": 0, "max_m": None, "rms_m": None, "max_axis_m": None,
                 "within_1cm": None, "overall_max_m": None, "overall_max_axis_m": None}
    if len(s["t"]) == 0:
        return out
    e = s["p_desired"] - s["p_actual"]
    n = np.linalg.norm(e, axis=1)
    out["overall_max_m"] = float(n.max())
    out["overall_max_axis_m"] = float(np.abs(e).max())
    if rec.log.t_catch is None:
        return out
    tc = float(rec.log.t_catch)
    eps = 1e-9  # time stamps are sums of float steps
    w = (s["t"] >= tc - window - eps) & (s["t"] <= tc + eps)
    if not w.any():
        return out
    out.update(samples_in_window=int(w.sum()), max_m=float(n[w].max()),
               rms_m=float(math.sqrt(float(np.mean(n[w] ** 2)))),
               max_axis_m=[float(x) for x in np.abs(e[w]).max(axis=0)],
               within_1cm=bool(n[w].max() <= THESIS_ERROR))
    return out


def _spread(values: list[float]) -> dict:
    if not values:
        return {"n": 0, "median_m": None, "p90_m": None}
    v = np.asarray(values, float)
    return {"n": int(len(v)), "median_m": float(np.median(v)), "p90_m": float(np.percentile(v, 90))}


def tracking_block(lines) -> dict:
    """The tracking error of a campaign's result lines: over the tosses with a window
    (a catch time and log samples before it), the median and 90th percentile of each
    toss's worst error in the window (``max``) and of its RMS (``rms``), and the
    fraction of tosses whose worst error stayed within the thesis's 1 cm; the worst
    error also for the caught and the missed tosses apart. Lines without the field
    (written before it existed, or raised) are left out."""
    worst, rms, worst_caught, worst_missed, true_worst = [], [], [], [], []
    for r in lines:  # one pass, keeping only the figures: the lines may be read from disk
        err = r.get("arm_tracking_error") or {}
        if err.get("max_m") is not None:
            worst.append(err["max_m"])
            rms.append(err["rms_m"])
            (worst_caught if r["caught"] else worst_missed).append(err["max_m"])
        if (r.get("arm_tracking_error_true") or {}).get("max_m") is not None:
            true_worst.append(r["arm_tracking_error_true"]["max_m"])
    return {
        "window_s": VITAL_WINDOW,
        "tosses": len(worst),
        "max": _spread(worst),
        "rms": _spread(rms),
        "within_1cm": float(np.mean([w <= THESIS_ERROR for w in worst])) if worst else None,
        "max_caught": _spread(worst_caught),
        "max_missed": _spread(worst_missed),
        # the same worst error against the end point's true position (lines that have it)
        "true_max": _spread(true_worst),
        "true_within_1cm": float(np.mean([w <= THESIS_ERROR for w in true_worst])) if true_worst else None,
    }
