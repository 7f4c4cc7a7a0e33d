"""Experiment ``delay``: the vision latency from a phase shift (3.4.3).

Thesis 3.4.3: "The delay time can be estimated using a sinusoidal trajectory
for the cameras while observing the center of area output from the vision
boards. By calculating the phase shift in the two sinusoidal signals, the
average time delay in the system is determined" (~0.035 s).

Here, in the twin: a ball is held still in front of the eyes; both cameras'
pan axes follow pan0 + A sin(w t) (A = 2 deg; 1, 2 and 3 Hz) on the 2 kHz
servo with gravity feed-forward, the tilt held. Logged: the commanded pan and
the encoder's pan at 400 Hz, and from every vision packet the blob's column
offset from the image centre, stamped with the packet's arrival time (what the
VME side sees; the capture stamp is *not* used). At each frequency a sinusoid
of the known w plus a constant is fitted to each signal by linear least
squares (after ``settle_s``), and

    latency = (phase_encoder - phase_pixel) / w     (wrapped to one period):

the blob's column offset is fx (pan - pan_ball) (a positive pan turns the
camera toward -x, so a still ball drifts to the image's right, toward higher
columns, servo_small_angle), in phase with the pan but late by the latency.
Averaged over frequencies and both cameras. The latency against the *commanded* angle (which
also holds the servo's lag) is reported beside it. For comparison, the boards'
true mean latency is the mean of t_arrival - t_capture over the same packets.

:func:`build_eye_rig` is the twin set-up the eye experiments of this package
share (delay, tracking-limit, and the tests of homing and search): arm folded
out of view, thrower aside, ball pinned, vision link attached, no servo
session (the caller owns the gimbals and the packets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activecatch.config import DEFAULT
from activecatch.control.hold import TALON_HOLD_GAINS, WAM_HOLD_GAINS, JointHold
from activecatch.experiments.record import write_summary
from activecatch.geometry.stereo import aim
from activecatch.sim.twin import TALON_OPEN, Twin

#: Pan amplitude of the drive (rad): 2 deg.
AMPLITUDE = math.radians(2.0)
#: Drive frequencies (Hz).
FREQUENCIES = (1.0, 2.0, 3.0)
#: Where the ball is held (FEG frame, m, choose): 2 m ahead, 0.6 m below the eyes.
BALL_FEG = (0.0, 2.0, -0.6)
#: The 2 kHz servo's gains while driving (N m/rad, N m s/rad): the eye system's.
DRIVE_KP, DRIVE_KD = 4.0, 0.08


@dataclass
class EyeRig:
    """A twin for the eye experiments: gimbals (as the stack sees them), link, ball pin."""

    twin: Twin
    gimbals: tuple
    link: object
    pin: object
    gravity: dict


def build_eye_rig(seed: int, errors=None, twin: Twin | None = None, link_factory=None,
                  wam_q=None, ball_world=None, board_params=None, pin: bool = True) -> EyeRig:
    """Twin + (optional) eye errors + fast vision link + arm/hand holds + ball pin.

    ``errors``: a ``sim.feg_errors.FegErrors`` (None: the ideal gimbals);
    ``wam_q``: the arm's held pose (default the floor map's, folded back and
    down out of the eyes' view); ``ball_world``: where the ball is pinned
    (default: on the floor behind the eyes, out of their view);
    ``link_factory(twin, seed)``: the vision link (default ``TwinVisionLink``, fast path).
    """
    from activecatch.behaviours.servo import gravity_models
    from activecatch.experiments.floor_map import FLOOR_MAP_WAM_Q, THROWER_ASIDE, BallPin
    from activecatch.sim.feg_errors import apply_feg_errors
    from activecatch.sim.vision_link import TwinVisionLink

    twin = twin if twin is not None else Twin()
    wam_q = FLOOR_MAP_WAM_Q if wam_q is None else np.asarray(wam_q, float)
    twin.reset(wam_q, TALON_OPEN)
    d = twin.data
    d.mocap_pos[twin.ix.thrower_mocap] = THROWER_ASIDE
    d.mocap_pos[twin.ix.thrower_arm_mocap] = THROWER_ASIDE + np.array([0.0, 0.2, 1.42])
    gravity = gravity_models(twin)
    gimbals = apply_feg_errors(twin, errors) if errors is not None else tuple(twin.gimbals)
    loop, rates = twin.loop, twin.config.rates
    ball_pin = None
    if pin:
        ball_pin = BallPin(twin)
        ball_pin.place(ball_world if ball_world is not None else (-2.3, -3.5, DEFAULT.ball.radius))
        loop.add_block("ball_pin", rates.servo_hz, ball_pin)
    if link_factory is None:
        link = TwinVisionLink(twin, "fast", seed=seed, board_params=board_params)
    else:
        link = link_factory(twin, seed)
    link.attach(loop)
    arm_hold = JointHold(twin.arm, wam_q, **WAM_HOLD_GAINS)
    hand_hold = JointHold(twin.hand, TALON_OPEN, **TALON_HOLD_GAINS)
    loop.add_block("arm_control", rates.arm_control_hz, arm_hold.update)
    loop.add_block("hand_servo", rates.servo_hz, hand_hold.update)
    return EyeRig(twin, gimbals, link, ball_pin, gravity)


def fit_sinusoid(t, y, omega: float) -> tuple[float, float, float]:
    """Least-squares y ~ a sin(w t + phi) + c at the known w; returns (a >= 0, phi, c).

    Raises ValueError with fewer than 4 samples or a non-positive w.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.shape != y.shape or t.ndim != 1 or len(t) < 4:
        raise ValueError("fit_sinusoid needs matching 1-D t and y with >= 4 samples")
    if not (omega > 0 and math.isfinite(omega)):
        raise ValueError(f"omega must be > 0, got {omega!r}")
    A = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    (s, c, k), *_ = np.linalg.lstsq(A, y, rcond=None)
    return float(math.hypot(s, c)), float(math.atan2(c, s)), float(k)


def _wrap_delay(dphi: float, omega: float) -> float:
    """Phase lag dphi (rad) as a delay in [0, 2 pi / w)."""
    return float(np.mod(dphi, 2.0 * math.pi) / omega)


def drive(rig: EyeRig, freq_hz: float, duration: float, amplitude: float = AMPLITUDE,
          ball_feg=BALL_FEG) -> dict:
    """Drive both pans sinusoidally about the aim at the ball; log commands, encoders, packets."""
    twin, loop = rig.twin, rig.twin.loop
    room = twin.config.room
    p_world = room.p_world_feg + room.R_world_feg @ np.asarray(ball_feg, float)
    rig.pin.place(p_world)
    q0 = aim(np.asarray(ball_feg, float)).q
    for k, g in enumerate(rig.gimbals):
        g.set_q(q0[2 * k : 2 * k + 2])
    w = 2.0 * math.pi * freq_hz
    t0 = loop.time
    log = {"t": [], "cmd": [], "enc": [], "pk_cam": [], "pk_ta": [], "pk_tc": [], "pk_col": [], "pk_row": [],
           "pk_none": 0}
    cm = twin.config.camera
    half = 0.5 / twin.config.rates.eye_control_hz

    def block(t: float) -> None:
        tau_t = t - t0
        # the set point is held for a 400 Hz period: aim it at the middle (as behaviours.eyes does)
        tm = tau_t + half
        pan_d = amplitude * math.sin(w * tm)
        pan_rate = amplitude * w * math.cos(w * tm)
        enc = []
        for k, g in enumerate(rig.gimbals):
            s = g.read()
            enc.append(s.q[1])
            q_d = np.array([q0[2 * k], q0[2 * k + 1] + pan_d])
            ff = rig.gravity[k + 1](s.q)
            g.command_servo(q_d, np.array([0.0, pan_rate]), DRIVE_KP, DRIVE_KD, ff)
        log["t"].append(t)
        log["cmd"].append([q0[1] + amplitude * math.sin(w * tau_t), q0[3] + amplitude * math.sin(w * tau_t)])
        log["enc"].append(enc)
        for p in rig.link.receive(t):
            if p.t_capture < t0:
                continue
            b = p.largest
            if b is None:
                log["pk_none"] += 1
                continue
            log["pk_cam"].append(p.camera)
            log["pk_ta"].append(p.t_arrival - t0)
            log["pk_tc"].append(p.t_capture - t0)
            log["pk_col"].append(b.col - cm.cx)
            log["pk_row"].append(b.row - cm.cy)

    loop.add_block("delay_drive", twin.config.rates.eye_control_hz, block)
    try:
        loop.run_until(t0 + duration)
    finally:
        loop.remove("delay_drive")
    out = {k: np.asarray(v, float) for k, v in log.items() if k != "pk_none"}
    out["t"] = out["t"] - t0
    out["pk_cam"] = out["pk_cam"].astype(int)
    out["pk_none"] = log["pk_none"]
    out["freq_hz"] = freq_hz
    return out


def analyse(log: dict, settle_s: float = 0.5) -> dict:
    """Latencies (s) per camera from the phase shifts of one drive's log (see the module docstring)."""
    w = 2.0 * math.pi * log["freq_hz"]
    res = {}
    for cam in (1, 2):
        sel = (log["pk_cam"] == cam) & (log["pk_tc"] >= settle_s)
        st = log["t"] >= settle_s
        if sel.sum() < 8:
            res[cam] = None
            continue
        a_e, ph_e, _ = fit_sinusoid(log["t"][st], log["enc"][st, cam - 1], w)
        a_c, ph_c, _ = fit_sinusoid(log["t"][st], log["cmd"][st, cam - 1], w)
        a_p, ph_p, _ = fit_sinusoid(log["pk_ta"][sel], log["pk_col"][sel], w)
        # column offset = fx (pan(t_capture) - pan_ball): in phase with the pan, late by the latency
        lat_e = _wrap_delay(ph_e - ph_p, w)
        lat_c = _wrap_delay(ph_c - ph_p, w)
        res[cam] = {
            "latency_vs_encoder_s": lat_e,
            "latency_vs_command_s": lat_c,
            "servo_lag_s": _wrap_delay(ph_c - ph_e, w) if _wrap_delay(ph_c - ph_e, w) < math.pi / w
            else _wrap_delay(ph_c - ph_e, w) - 2 * math.pi / w,
            "pixel_amplitude_px": a_p,
            "pixel_per_rad": a_p / a_e if a_e > 0 else None,
            "board_mean_latency_s": float(np.mean(log["pk_ta"][sel] - log["pk_tc"][sel])),
            "packets": int(sel.sum()),
        }
    return res


def measure_latency(seed: int = 0, frequencies=FREQUENCIES, duration: float = 3.0, amplitude: float = AMPLITUDE,
                    board_params=None, settle_s: float = 0.5) -> dict:
    """Run the drives and return per-frequency results and the averages (s)."""
    rig = build_eye_rig(seed, board_params=board_params)
    per = {}
    logs = {}
    for f in frequencies:
        log = drive(rig, f, duration, amplitude)
        logs[f] = log
        per[f] = analyse(log, settle_s)
    vals = [r[c]["latency_vs_encoder_s"] for r in per.values() for c in (1, 2) if r[c] is not None]
    vals_c = [r[c]["latency_vs_command_s"] for r in per.values() for c in (1, 2) if r[c] is not None]
    board = [r[c]["board_mean_latency_s"] for r in per.values() for c in (1, 2) if r[c] is not None]
    return {
        "per_frequency": per,
        "latency_s": float(np.mean(vals)) if vals else None,
        "latency_sd_s": float(np.std(vals)) if vals else None,
        "latency_vs_command_s": float(np.mean(vals_c)) if vals_c else None,
        "board_mean_latency_s": float(np.mean(board)) if board else None,
        "logs": logs,
    }


def plot(result: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    freqs = list(result["logs"])
    fig, axes = plt.subplots(len(freqs), 1, figsize=(10, 3.0 * len(freqs)), squeeze=False)
    fx = DEFAULT.camera.fx
    for ax, f in zip(axes[:, 0], freqs):
        log = result["logs"][f]
        sel = log["pk_cam"] == 1
        q0 = np.mean(log["enc"][:, 0])
        ax.plot(log["t"], 1e3 * (log["cmd"][:, 0] - q0), color="0.6", lw=1, label="commanded pan (mrad)")
        ax.plot(log["t"], 1e3 * (log["enc"][:, 0] - q0), color="tab:blue", lw=1, label="encoder pan (mrad)")
        ax.plot(log["pk_ta"][sel], 1e3 * log["pk_col"][sel] / fx, ".", color="tab:orange", ms=4,
                label="blob column offset / fx (mrad), at arrival")
        r = result["per_frequency"][f][1]
        if r is not None:
            ax.set_title(f"{f:g} Hz, camera 1: latency {1e3 * r['latency_vs_encoder_s']:.1f} ms "
                         f"(board mean {1e3 * r['board_mean_latency_s']:.1f} ms)")
        ax.set_xlim(0.5, min(log["t"][-1], 0.5 + 2.0 / f))
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"vision latency by phase shift: {1e3 * result['latency_s']:.1f} ms; "
                 f"boards' mean {1e3 * result['board_mean_latency_s']:.1f} ms (thesis ~35 ms)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(out_dir, seed: int = 0, frequencies=FREQUENCIES, duration: float = 3.0, plots: bool = True) -> dict:
    """``activecatch experiment delay``: writes summary.json and delay.png; returns the summary."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    res = measure_latency(seed, frequencies, duration)
    summary = {
        "experiment": "delay",
        "thesis": "3.4.3: phase shift of a sinusoidal camera motion against the blob's centre of area, ~0.035 s",
        "seed": seed,
        "options": {"frequencies_hz": list(frequencies), "duration_s": duration, "amplitude_rad": AMPLITUDE,
                    "ball_feg_m": list(BALL_FEG), "settle_s": 0.5},
        "latency_s": res["latency_s"],
        "latency_sd_s": res["latency_sd_s"],
        "latency_vs_command_s": res["latency_vs_command_s"],
        "board_mean_latency_s": res["board_mean_latency_s"],
        "error_s": (res["latency_s"] - res["board_mean_latency_s"]) if res["latency_s"] is not None else None,
        "thesis_latency_s": 0.035,
        "per_frequency": {f"{f:g}": {str(c): v for c, v in r.items()} for f, r in res["per_frequency"].items()},
        "method": "latency = (phase(encoder pan) - phase(blob column at arrival)) / omega, "
                  "least-squares sinusoids at the known omega after settle_s, mean over frequencies and cameras",
    }
    if plots:
        plot(res, out / "delay.png")
        summary["files"] = {"plot": "delay.png"}
    write_summary(out, summary)
    return summary
