"""Experiment ``tracking-limit``: the fastest ball the eyes keep in view at 1 m (3.4.3, 6.1).

Thesis 3.4.3: the generalized tracker follows objects moving at up to 4 m/s at
1 m (8 m/s at 2 m) and fails above 4-5 m/s; the hardware's own limit (focal
length, 60 Hz) is about 7 m/s at 1 m. The project's goal for the better
tracker (issue item 9): 6.5 m/s.

The pass (choose; the thesis does not describe its test): a ball moving on a
straight vertical line 1 m in front of the eyes' baseline (FEG x = 0, y = 1 m),
perpendicular to the line of sight at the eyes' height, upward from
z = -1.2 m to z = +0.3 m (just below the ceiling), its state set kinematically
at every physics step (position and velocity; gravity plays no part). The ball
rests at the start for ``REST_S`` while the eyes, already tracking, settle on
it; it then speeds up to v over ``RAMP_M`` with a raised-cosine acceleration
(no jerk impulse; peak acceleration pi v^2 / (4 RAMP_M)) and keeps v to the
end, so it crosses the point nearest the eyes (z = 0, 1 m from the
mid-baseline, 1.08 m from each camera) at v, where the tilt rate is v / 1 m.
An object that appears already fast would be lost by any tracker for want of
initialisation (3.4.3, "problems ... for fast moving objects entering the
field of view"), which is not the limit asked for here.

The eyes (``behaviours.eyes.EyeSystem``, adaptive feed-forward, the twin's
ideal gimbals) start aimed at the ball and track from the first packet.
A pass is *kept in view* when every packet of both boards captured from the
start of the motion to the end of the line holds a blob (fields the boards
skip by overrun send no packet and do not count against it). For each tracker
preset the speeds ``SPEEDS`` are run in turn; ``max_speed_mps`` is the fastest
speed below the first lost pass.

Presets: ``thesis`` = ``THESIS_EYES`` (Table 3.1 tracker, eq. 3.32 small-angle
offsets); ``improved`` = ``IMPROVED_EYES`` (Kalman tracker, exact offsets) with
the jerk spectral density raised to :data:`FAST_JERK_PSD` (only that changed,
through ``EyeParams.kalman_tracker``); ``improved_default`` = ``IMPROVED_EYES``
as it is, for comparison.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from activecatch.behaviours.eyes import IMPROVED_EYES, THESIS_EYES, EyeParams, EyeSystem
from activecatch.config import DEFAULT
from activecatch.control.feg_dynamics import FegParams
from activecatch.estimation.kalman_tracker import KalmanTrackerParams
from activecatch.experiments.delay import build_eye_rig
from activecatch.experiments.record import write_summary
from activecatch.geometry.stereo import aim

#: The line of the pass in the FEG frame (m): x, y fixed, z from START_Z to END_Z.
LINE_X, LINE_Y = 0.0, 1.0
START_Z, END_Z = -1.2, 0.3
#: Rest before the motion (s), and the distance over which the ball reaches its speed (m).
REST_S = 0.4
RAMP_M = 0.8
#: Speeds tried (m/s).
SPEEDS = tuple(np.round(np.arange(1.0, 10.01, 0.5), 2))
THESIS_LIMIT_MPS = 4.0
HARDWARE_LIMIT_MPS = 7.0
GOAL_MPS = 6.5

#: The Kalman tracker's jerk spectral density for fast passes (rad^2/s^5, choose): the
#: speed-up's peak jerk is pi^2 v^3 / (8 RAMP_M^2) ~ 530 m/s^3 at 6.5 m/s, ~400 rad/s^3 at
#: 1.3 m, and q ~ j^2 / 60 Hz ~ 3e3; 1e4 leaves margin. The default (100, sized for a
#: thrown ball's joint accelerations) lags the speed-up and loses the ball above 5.5 m/s.
FAST_JERK_PSD = 1.0e4
IMPROVED_FAST_EYES = replace(IMPROVED_EYES, kalman_tracker=KalmanTrackerParams(jerk_psd=FAST_JERK_PSD))

#: ``improved`` is IMPROVED_EYES with FAST_JERK_PSD; ``improved_default`` the preset as it is.
PRESETS = {"thesis": THESIS_EYES, "improved": IMPROVED_FAST_EYES, "improved_default": IMPROVED_EYES}


class StraightPass:
    """The ball's kinematic path (FEG frame): rest, raised-cosine speed-up, constant speed.

    ``state(tau)`` gives position (3,), velocity (3,) at ``tau`` s after the start of the rest.
    """

    def __init__(self, speed: float, start_z: float = START_Z, end_z: float = END_Z, rest_s: float = REST_S,
                 ramp_m: float = RAMP_M, x: float = LINE_X, y: float = LINE_Y):
        if not (speed > 0 and math.isfinite(speed)):
            raise ValueError(f"speed must be > 0, got {speed!r}")
        if not (end_z - start_z > ramp_m > 0):
            raise ValueError("the ramp must be shorter than the line")
        self.v, self.z0, self.z1, self.rest, self.ramp_m = float(speed), start_z, end_z, rest_s, ramp_m
        self.x, self.y = x, y
        self.T_ramp = 2.0 * ramp_m / self.v
        self.t_end = rest_s + self.T_ramp + (end_z - start_z - ramp_m) / self.v

    def state(self, tau: float) -> tuple[np.ndarray, np.ndarray]:
        s = tau - self.rest
        v, T = self.v, self.T_ramp
        if s <= 0:
            z, vz = self.z0, 0.0
        elif s < T:
            # v(s) = v/2 (1 - cos(pi s / T)); z = z0 + v/2 (s - T/pi sin(pi s / T))
            z = self.z0 + 0.5 * v * (s - T / math.pi * math.sin(math.pi * s / T))
            vz = 0.5 * v * (1.0 - math.cos(math.pi * s / T))
        else:
            z = self.z0 + self.ramp_m + v * (s - T)
            vz = v
            if z >= self.z1:  # the pass is over: the ball stops at the end of the line
                z, vz = self.z1, 0.0
        return np.array([self.x, self.y, z]), np.array([0.0, 0.0, vz])


class _Tap:
    """The vision link seen through a tap that keeps every packet received (ground truth log)."""

    def __init__(self, link):
        self._link = link
        self.packets = []

    def receive(self, t: float):
        out = self._link.receive(t)
        self.packets.extend(out)
        return out


def run_pass(speed: float, eyes: EyeParams, seed: int = 0, keep_trace: bool = False) -> dict:
    """One pass at ``speed`` m/s with the given eye parameters; returns what was seen."""
    rig = build_eye_rig(seed, pin=False)
    twin, loop = rig.twin, rig.twin.loop
    room = twin.config.room
    path = StraightPass(speed)
    qa, va = twin.ix.ball_qpos, twin.ix.ball_qvel
    t0 = loop.time

    def place(t: float) -> None:
        p_feg, v_feg = path.state(t - t0)
        twin.data.qpos[qa : qa + 3] = room.p_world_feg + room.R_world_feg @ p_feg
        twin.data.qpos[qa + 3 : qa + 7] = (1.0, 0.0, 0.0, 0.0)
        twin.data.qvel[va : va + 3] = room.R_world_feg @ v_feg
        twin.data.qvel[va + 3 : va + 6] = 0.0

    place(t0)
    loop.add_block("ball_path", twin.config.rates.servo_hz, place)
    q0 = aim(path.state(0.0)[0]).q
    for k, g in enumerate(rig.gimbals):
        g.set_q(q0[2 * k : 2 * k + 2])
    tap = _Tap(rig.link)
    system = EyeSystem(rig.gimbals, tap, eyes, FegParams.from_mjcf(twin.model, "feg1_"))
    system.hold(q0)
    system.track()
    trace = {"t": [], "q_true": [], "q_eye": []}

    def eyes_block(t: float) -> None:
        system.update(t)
        if keep_trace:
            p_feg, _ = path.state(t - t0)
            trace["t"].append(t - t0)
            trace["q_true"].append(aim(p_feg, limits=None).q)
            trace["q_eye"].append(np.concatenate([g.true_q() for g in rig.gimbals]))

    loop.add_block("eyes", twin.config.rates.eye_control_hz, eyes_block)
    loop.run_until(t0 + path.t_end + 0.1)
    t_move, t_stop = t0 + path.rest, t0 + path.t_end
    seen = {1: [], 2: []}
    for p in tap.packets:
        if t_move <= p.t_capture <= t_stop:
            seen[p.camera].append((p.t_capture - t0, p.largest is not None))
    lost_at = None
    for cam in (1, 2):
        for tc, ok in seen[cam]:
            if not ok and (lost_at is None or tc < lost_at):
                lost_at = tc
    kept = lost_at is None and all(len(seen[c]) > 0 for c in (1, 2))
    out = {
        "speed_mps": float(speed),
        "kept_in_view": bool(kept),
        "lost_at_s": lost_at,
        "lost_at_z_m": None if lost_at is None else float(path.state(lost_at)[0][2]),
        "packets": {str(c): len(seen[c]) for c in (1, 2)},
        "packets_without_blob": {str(c): int(sum(not ok for _, ok in seen[c])) for c in (1, 2)},
        "pass_duration_s": path.t_end - path.rest,
        "t_end_s": path.t_end,
        "peak_tilt_rate_rad_s": speed / LINE_Y,
    }
    if keep_trace:
        out["trace"] = {k: np.asarray(v) for k, v in trace.items()}
    return out


def max_kept_speed(results: list[dict]) -> float | None:
    """Fastest speed below the first lost pass (speeds in increasing order)."""
    best = None
    for r in sorted(results, key=lambda r: r["speed_mps"]):
        if not r["kept_in_view"]:
            break
        best = r["speed_mps"]
    return best


def sweep(eyes: EyeParams, speeds=SPEEDS, seed: int = 0, stop_after_losses: int = 2) -> list[dict]:
    """Passes at rising speeds; stops after ``stop_after_losses`` lost passes in a row."""
    out, losses = [], 0
    for v in speeds:
        r = run_pass(float(v), eyes, seed)
        out.append(r)
        losses = 0 if r["kept_in_view"] else losses + 1
        if losses >= stop_after_losses:
            break
    return out


def plot(summary: dict, traces: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
    ax = axes[0]
    for k, (name, tr) in enumerate(summary["trackers"].items()):
        sp = [r["speed_mps"] for r in tr["passes"]]
        ok = [1.0 if r["kept_in_view"] else 0.0 for r in tr["passes"]]
        ax.plot(sp, np.array(ok) + 0.04 * k, "o-", label=f"{name}: max {tr['max_speed_mps']} m/s")
    for x, lab, c in ((THESIS_LIMIT_MPS, "thesis 4 m/s", "0.5"), (GOAL_MPS, "goal 6.5 m/s", "tab:green"),
                      (HARDWARE_LIMIT_MPS, "hardware ~7 m/s", "tab:red")):
        ax.axvline(x, color=c, ls="--", lw=1, label=lab)
    ax.set_yticks([0, 1], ["lost", "kept in view"])
    ax.set_xlabel("ball speed at 1 m (m/s)")
    ax.set_title("ball kept in both cameras' view for the whole pass")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax = axes[1]
    for name, tr in traces.items():
        if tr is None:
            continue
        on = tr["trace"]["t"] <= tr["t_end_s"]  # the pass only: the ball stops at its end
        err = (tr["trace"]["q_eye"][on, 0] - tr["trace"]["q_true"][on, 0]) * DEFAULT.camera.fy
        ax.plot(tr["trace"]["t"][on], err, label=f"{name}, {tr['speed_mps']} m/s")
    lim = (DEFAULT.camera.height / 2 - 5)
    ax.axhline(lim, color="k", lw=0.6)
    ax.axhline(-lim, color="k", lw=0.6)
    ax.set_xlabel("time from the start of the rest (s)")
    ax.set_ylabel("camera 1 tilt error x fy (px)")
    ax.set_title("tilt tracking error at the fastest kept speed (lines: window edge)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(out_dir, seed: int = 0, speeds=SPEEDS, presets: dict | None = None, plots: bool = True) -> dict:
    """``activecatch experiment tracking-limit``: writes summary.json and tracking_limit.png."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    presets = dict(PRESETS if presets is None else presets)
    summary = {
        "experiment": "tracking-limit",
        "thesis": "3.4.3: tracks up to 4 m/s at 1 m, fails above 4-5 m/s; hardware limit ~7 m/s at 1 m (6.1)",
        "goal_improved_mps": GOAL_MPS,
        "seed": seed,
        "pass": {"line_feg_m": {"x": LINE_X, "y": LINE_Y, "z_from": START_Z, "z_to": END_Z},
                 "rest_s": REST_S, "ramp_m": RAMP_M,
                 "criterion": "every packet of both boards captured during the motion holds a blob"},
        "trackers": {},
    }
    traces = {}
    for name, eyes in presets.items():
        res = sweep(eyes, speeds, seed)
        best = max_kept_speed(res)
        summary["trackers"][name] = {
            "max_speed_mps": best,
            "tracker": eyes.tracker,
            "offsets": eyes.offsets,
            "kalman_jerk_psd": eyes.kalman_tracker.jerk_psd if eyes.tracker == "kalman" else None,
            "passes": res,
        }
        traces[name] = run_pass(best, eyes, seed, keep_trace=True) if best is not None else None
    if plots:
        plot(summary, traces, out / "tracking_limit.png")
        summary["files"] = {"plot": "tracking_limit.png"}
    write_summary(out, summary, default=float)
    return summary


__all__ = ["FAST_JERK_PSD", "IMPROVED_FAST_EYES", "PRESETS", "StraightPass", "max_kept_speed", "run", "run_pass", "sweep"]
