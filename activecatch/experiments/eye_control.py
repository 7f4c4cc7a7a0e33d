"""``eye-control``: PD, PID, feed-forward and adaptive control of one FEG in the
twin, with the camera's video cable (thesis 3.1.2-3.1.4, Figs. 3-2 to 3-6).

Set-up
------
Gimbal 1 of the twin (tilt, pan) tracks the test trajectories of 3.1.4,

    eq. 3.17:  q_d1 = 0.5 cos(w t),              q_d2 = 0.5 cos(1.7 w t)
    eq. 3.18:  q_d1 = 0.7 sin(sin(cos(w t))),    q_d2 = 0.7 sin(sin(cos(1.7 w t)))

for w = 5, 7, 10 rad/s, starting at rest on q_d(0) (both trajectories start
with zero velocity), with the cable of :mod:`activecatch.sim.feg_cable`
installed on both gimbals (the other gimbal, the arm and the hand are held by
:class:`activecatch.control.hold.JointHold`). The controllers see the joints
only through the twin's gimbal device: quantised encoder angles and the
twin's filtered velocity estimate; torques are saturated at +/-0.5 N m.

Rates (2.2), as ``twin.loop`` blocks in this order:

* ``trajectory`` at 400 Hz: samples (q_d, q_d', q_d'') of the trajectory;
* ``adapt`` at 400 Hz (adaptive only): a^' = -Gamma Y^T s (ERRATA on 3.12);
* ``servo`` at 2 kHz: the torque law. Between trajectory samples the servo
  extends the latest sample as a quadratic in time (q_d + q_d' dt +
  q_d'' dt^2/2); the thesis does not say how its 2 kHz servo used the 400 Hz
  set points, and holding them would add up to 2.5 ms of lag (21 mrad at
  w = 10 on eq. 3.17), an artefact not a controller property.

Controllers: PD (eq. 3.6), PID (eq. 3.7, K_I = 5 K_P per joint, the ratio of
``feg_controllers``' defaults), adaptive (eq. 3.16 with ERRATA, lambda = 50,
Gamma = eq. 3.19 times ``feg_controllers.GAMMA_SCALE``, a^(0) = 0: "no
initial knowledge"), and feed-forward (the same law with the estimates frozen
at the end of the adaptive run on the same trajectory and w). All use the PD
gains found by :func:`tune_pd` ("the PD components remain the same", 3.1.4).

Errors are q - q_d of the true joint angle against the exact trajectory,
measured (rms and max over both joints' samples, and per joint) after the
first second (``settle``).

PD tuning ("tuned as high as possible while minimizing oscillations", 3.1.4)
--------------------------------------------------------------------------
K_P is raised in steps of sqrt(2) with K_D = 2 zeta sqrt(K_P H) for a fixed
damping ratio zeta = 0.7 at the twin's inertia (H = diag of eq. 3.2 at home
from the model's true parameters, camera level and centred). Each candidate
runs (a) a 0.1 rad set-point step on both joints from a held pose and
(b) trajectory 3.17 at the fastest w, both with the cable. A candidate
oscillates when, over the last 0.3 s of the held step, the joints still swing
by more than ``OSC_BAND`` peak to peak or the torque buzzes (its rms
sample-to-sample change exceeds ``HOLD_CHATTER``: the limit cycle that the
2 kHz sampling, the encoder quantum and the differenced, filtered velocity
estimate set up once K_D is large), or when the tracking run's torque chatters
(``TRACK_CHATTER``) or loses the trajectory (``TRACK_LOST``). The scan stops
at the first oscillating K_P and takes the one before. Every step of the scan
is recorded in the summary.

In the twin this limit lies far higher than the thesis's hardware allowed:
nothing in the twin's gimbal is compliant (the real FEG's cable transmission
and the camera cable's own dynamics are the "high frequency unmodelled
dynamics" of 3.1.3) and its encoders are fine (``config.FegLimits``), so the
buzz of the velocity estimate is what stops the scan, near K_P ~ 100 N m/rad.
The experiment therefore also runs every controller at the controller module's
default gains (K_P = 4 N m/rad, K_D = 0.08 N m s/rad, K_P = lambda K_D), the
regime of the thesis's PD errors of a degree or more (``THESIS_REGIME``).

What the twin shows (seed 0; numbers in the lead's report and summary.json):
with the thesis-regime gains the adaptive controller is 4-6 times better than
PD at w = 5, 7 (0.14-0.23 deg rms after 1 s; 2.7-5.5 times during the first
second), as in 3.1.4; at w = 10 it degrades (3.17: 2.4x; 3.18: the 400 Hz
estimate loop with Gamma scaled 0.02 saturates the motors). With the tuned
gains (K_P ~ 90) PD reaches 0.04 deg and the adaptive controller with
lambda = 50 does no better (0.04-0.17 deg): s = q~' + lambda q~ is built on the
twin's velocity estimate, which lags ~1.6 ms (its 100 Hz filter), and the
adaptation drives s, not q~, to zero, so the lag turns into a position error
weighted 1/lambda, while PD weights position by K_P/K_D ~ 210. With lambda
= 200 the adaptive controller is back ahead of PD (0.037 deg on 3.17 at
w = 10). The frozen end estimates (feed-forward) are poor: the estimates
absorb the cable and drift (the pan inertia a6 ends negative, as the thesis's
Fig. 3-6 shows for the primary inertias).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from activecatch.config import DEFAULT
from activecatch.control import feg_controllers as fc
from activecatch.control import feg_dynamics as fd
from activecatch.control.hold import FEG_HOLD_GAINS, TALON_HOLD_GAINS, WAM_HOLD_GAINS, JointHold
from activecatch.experiments.record import write_summary
from activecatch.sim.feg_cable import DEFAULT_CABLE, CableParams, FegCable
from activecatch.sim.scene import load_model
from activecatch.sim.twin import TALON_OPEN, WAM_HOME, Twin

TRAJECTORIES = ("3.17", "3.18")
OMEGAS = (5.0, 7.0, 10.0)
CONTROLLERS = ("PD", "PID", "feed-forward", "adaptive")
#: Simulated time per run (s) and the transient excluded from the errors (s).
DURATION = 3.0
SETTLE = 1.0
#: Damping ratio kept while K_P is raised (choose).
ZETA = 0.7
#: PD scan: first K_P (N m/rad), growth factor per step, last K_P.
KP_START, KP_FACTOR, KP_MAX = 1.0, math.sqrt(2.0), 256.0
#: Oscillation criteria of the scan (choose; see the module docstring).
OSC_BAND = 2e-3  # rad peak to peak over the held step's last 0.3 s: a sustained swing
HOLD_CHATTER = 0.01  # N m rms change per 2 kHz sample while holding: a limit-cycle buzz
TRACK_CHATTER = 0.02  # N m rms change per 2 kHz sample on the tracking run
TRACK_LOST = 0.2  # rad rms: the tracking run lost the trajectory
STEP_SIZE = 0.1  # rad
#: K_I / K_P for the PID (1/s), the ratio of feg_controllers' defaults (20 / 4).
KI_OVER_KP = 5.0
#: Which of the twin's gimbals runs the experiment.
EYE = 0


def trajectory(kind: str, omega: float):
    """(q_d, q_d', q_d'') at time t for eq. 3.17 or eq. 3.18 at ``omega``
    (rad/s); the second joint runs at 1.7 omega."""
    if kind not in TRAJECTORIES:
        raise ValueError(f"trajectory must be one of {TRAJECTORIES}, got {kind!r}")
    omega = float(omega)
    if not (math.isfinite(omega) and omega > 0.0):
        raise ValueError(f"omega must be positive, got {omega!r}")
    w = np.array([omega, 1.7 * omega])

    if kind == "3.17":
        def f(t: float):
            c, s = np.cos(w * t), np.sin(w * t)
            return 0.5 * c, -0.5 * w * s, -0.5 * w * w * c
    else:
        def f(t: float):
            u, du, ddu = np.cos(w * t), -w * np.sin(w * t), -w * w * np.cos(w * t)
            v = np.sin(u)
            dv = np.cos(u) * du
            ddv = -np.sin(u) * du * du + np.cos(u) * ddu
            return 0.7 * np.sin(v), 0.7 * np.cos(v) * dv, 0.7 * (-np.sin(v) * dv * dv + np.cos(v) * ddv)
    return f


def home_inertia(model=None) -> np.ndarray:
    """Diagonal of H (eq. 3.2) at q = 0 for the twin's gimbal, kg m^2."""
    model = load_model() if model is None else model
    a = fd.parameter_vector(fd.FegParams.from_mjcf(model, "feg1_"))
    return np.diag(fd.mass_matrix(np.zeros(2), a)).copy()


def pd_gains(kp: float, inertia, zeta: float = ZETA) -> tuple[np.ndarray, np.ndarray]:
    """K_P on both joints and K_D = 2 zeta sqrt(K_P H_jj)."""
    kp_v = np.full(2, float(kp))
    return kp_v, 2.0 * zeta * np.sqrt(kp_v * np.asarray(inertia, dtype=float))


@dataclass
class RunRecord:
    """2 kHz samples of one run on gimbal ``EYE``."""

    t: np.ndarray  # s
    q: np.ndarray  # true joint angles, (N, 2)
    q_d: np.ndarray  # exact desired angles, (N, 2)
    q_meas: np.ndarray  # encoder angles, (N, 2)
    qd_est: np.ndarray  # velocity estimates, (N, 2)
    tau: np.ndarray  # commanded (saturated) torque, (N, 2)
    cable_tau: np.ndarray  # cable torque on this gimbal, (N, 2)
    t_adapt: np.ndarray = field(default_factory=lambda: np.zeros(0))
    a_hat: np.ndarray = field(default_factory=lambda: np.zeros((0, fd.N_PARAMS)))
    a_final: np.ndarray | None = None

    @property
    def error(self) -> np.ndarray:
        return self.q - self.q_d


def make_controller(name: str, kp, kd, gamma=fc.DEFAULT_GAMMA, lam=fc.DEFAULT_LAMBDA, a_ff=None):
    if name == "PD":
        return fc.PDController(kp, kd)
    if name == "PID":
        return fc.PIDController(kp, kd, KI_OVER_KP * np.asarray(kp))
    if name == "adaptive":
        return fc.SlotineLiAdaptiveController(kp, kd, lam, gamma)
    if name == "feed-forward":
        if a_ff is None:
            raise ValueError("feed-forward needs the frozen estimates a_ff")
        return fc.FeedForwardController(a_ff, kp, kd, lam)
    raise ValueError(f"controller must be one of {CONTROLLERS}, got {name!r}")


def simulate(controller, desired, duration: float, cable: CableParams | None = DEFAULT_CABLE,
             seed: int = 0, q0=None, model=None) -> RunRecord:
    """Run ``controller`` on gimbal ``EYE`` of a fresh twin for ``duration``
    seconds against ``desired(t) -> (q_d, q_d', q_d'')``; the gimbal starts at
    rest on ``q0`` (default q_d(0)). ``cable=None`` runs without the cable;
    ``seed`` draws the two eyes' cables."""
    duration = float(duration)
    if not (math.isfinite(duration) and duration > 0.0):
        raise ValueError(f"duration must be positive, got {duration!r}")
    twin = Twin(model=load_model() if model is None else model)
    twin.reset(WAM_HOME, TALON_OPEN)
    cab = FegCable(cable, seed).install(twin) if cable is not None else None
    gimbal, other = twin.gimbals[EYE], twin.gimbals[1 - EYE]
    q0 = np.array(desired(0.0)[0] if q0 is None else q0, dtype=float)
    gimbal.set_q(q0)
    other.set_q(np.zeros(2))
    if cab is not None:
        cab.reset(twin)
    rates = twin.config.rates
    holds = [JointHold(other, np.zeros(2), **FEG_HOLD_GAINS), JointHold(twin.hand, TALON_OPEN, **TALON_HOLD_GAINS)]
    arm_hold = JointHold(twin.arm, WAM_HOME, **WAM_HOLD_GAINS)

    n = int(math.ceil(duration / twin.dt - 1e-9))
    rec = RunRecord(*(np.zeros((n, 2)) if k else np.zeros(n) for k in range(7)))
    adaptive = isinstance(controller, fc.SlotineLiAdaptiveController)
    t_ad, a_log = [], []
    sample = {"t": 0.0, "x": desired(0.0)}
    k_log = [0]

    def traj_block(t: float) -> None:
        sample["t"], sample["x"] = t, desired(t)

    def adapt_block(t: float) -> None:
        s = gimbal.read()
        q_d, qd_d, qdd_d = sample["x"]
        t_ad.append(t)
        a_log.append(controller.adapt(t, s.q, s.qd, q_d, qd_d, qdd_d))

    def servo_block(t: float) -> None:
        s = gimbal.read()
        h = t - sample["t"]
        q_d, qd_d, qdd_d = sample["x"]
        q_set = q_d + qd_d * h + 0.5 * qdd_d * h * h
        qd_set = qd_d + qdd_d * h
        tau = controller.torque(t, s.q, s.qd, q_set, qd_set, qdd_d)
        gimbal.command(tau)
        for hold in holds:
            hold.update(t)
        k = k_log[0]
        if k < n:
            rec.t[k] = t
            rec.q[k] = gimbal.true_q()
            rec.q_d[k] = desired(t)[0]
            rec.q_meas[k] = s.q
            rec.qd_est[k] = s.qd
            rec.tau[k] = twin.data.ctrl[twin.ix.feg_ctrl[EYE]]
            rec.cable_tau[k] = cab.last_torque[EYE] if cab is not None else 0.0
            k_log[0] = k + 1

    loop = twin.loop
    loop.add_block("trajectory", rates.eye_control_hz, traj_block)
    if adaptive:
        loop.add_block("adapt", rates.eye_control_hz, adapt_block)
    loop.add_block("servo", rates.servo_hz, servo_block)
    loop.add_block("arm_control", rates.arm_control_hz, arm_hold.update)
    loop.run_until(n * twin.dt)
    if cab is not None:
        # the cable torque acting during sample k's step was computed at the step's start: realign
        rec.cable_tau[:-1] = rec.cable_tau[1:]
    if adaptive:
        rec.t_adapt, rec.a_hat = np.array(t_ad), np.array(a_log)
        rec.a_final = controller.a_hat.copy()
    return rec


def errors(rec: RunRecord, settle: float = SETTLE) -> dict:
    """rms and max |q - q_d| after ``settle`` s, over both joints and per joint (rad)."""
    late = rec.t >= settle - 1e-12
    if not np.any(late):
        raise ValueError(f"no samples after settle = {settle} s")
    e = rec.error[late]
    early = rec.error[~late] if np.any(~late) else e
    return {
        "rms_error_rad": float(np.sqrt(np.mean(e**2))),
        "max_error_rad": float(np.max(np.abs(e))),
        "rms_error_per_joint_rad": np.sqrt(np.mean(e**2, axis=0)).tolist(),
        "max_error_per_joint_rad": np.max(np.abs(e), axis=0).tolist(),
        "transient_rms_error_rad": float(np.sqrt(np.mean(early**2))),
        "max_abs_torque_nm": np.max(np.abs(rec.tau), axis=0).tolist(),
    }


# --- PD tuning -------------------------------------------------------------------------------------


def oscillation_metrics(step: RunRecord, track: RunRecord | None, window: float = 0.3) -> dict:
    """The scan's measures (module docstring) for one candidate: over the
    held step's last ``window`` s, the joints' peak-to-peak swing and the
    torque's rms sample-to-sample change (a limit cycle "buzz"); the step's
    overshoot (recorded, not a criterion); on the tracking run, the torque's
    rms sample-to-sample change and the rms error after the first second."""
    tail = step.t >= step.t[-1] - window
    after = step.t >= 0.1
    overshoot = np.max(step.error[after], axis=0) / STEP_SIZE  # the step is +STEP_SIZE on both joints
    out = {
        "step_tail_p2p_rad": float(np.max(np.ptp(step.q[tail], axis=0))),
        "step_tail_chatter_nm": float(np.sqrt(np.mean(np.diff(step.tau[tail], axis=0) ** 2))),
        "step_overshoot": [float(max(0.0, x)) for x in overshoot],
    }
    if track is not None:
        out["track_chatter_nm"] = float(np.sqrt(np.mean(np.diff(track.tau, axis=0) ** 2)))
        out["track_rms_error_rad"] = errors(track, min(SETTLE, 0.5 * track.t[-1]))["rms_error_rad"]
    return out


def oscillates(m: dict) -> bool:
    """Sustained oscillation or limit cycling by the scan's thresholds."""
    return (
        m["step_tail_p2p_rad"] > OSC_BAND
        or m["step_tail_chatter_nm"] > HOLD_CHATTER
        or m.get("track_chatter_nm", 0.0) > TRACK_CHATTER
        or m.get("track_rms_error_rad", 0.0) > TRACK_LOST
    )


def step_test(kp, kd, cable=DEFAULT_CABLE, seed: int = 0, duration: float = 0.8, model=None) -> RunRecord:
    """A STEP_SIZE step on both joints at t = 0.1 s from (0.2, -0.1) rad, held."""
    q_a = np.array([0.2, -0.1])
    z = np.zeros(2)

    def desired(t: float):
        return (q_a + (STEP_SIZE if t >= 0.1 else 0.0), z, z)

    return simulate(fc.PDController(kp, kd), desired, duration, cable, seed, q0=q_a, model=model)


def tune_pd(cable=DEFAULT_CABLE, seed: int = 0, omega_track: float = max(OMEGAS), track_duration: float = 1.5,
            kp_start: float = KP_START, kp_factor: float = KP_FACTOR, kp_max: float = KP_MAX,
            zeta: float = ZETA, model=None) -> dict:
    """Raise K_P (K_D for damping ratio ``zeta``) until a candidate oscillates
    (:func:`oscillates`), then back off one step. ``track_duration = 0`` skips
    the tracking check. Returns the chosen gains and the scan."""
    model = load_model() if model is None else model
    inertia = home_inertia(model)
    scan, chosen, stopped = [], None, None
    kp = float(kp_start)
    while kp <= kp_max * (1 + 1e-9):
        kp_v, kd_v = pd_gains(kp, inertia, zeta)
        step = step_test(kp_v, kd_v, cable, seed, model=model)
        track = None
        if track_duration > 0:
            track = simulate(fc.PDController(kp_v, kd_v), trajectory("3.17", omega_track), track_duration,
                             cable, seed, model=model)
        m = oscillation_metrics(step, track)
        osc = oscillates(m)
        scan.append({"kp": kp_v.tolist(), "kd": kd_v.tolist(), "oscillates": osc, **m})
        if osc:
            stopped = kp
            break
        chosen = (kp_v, kd_v)
        kp *= kp_factor
    if chosen is None:
        raise ValueError(f"even K_P = {kp_start} oscillates; lower kp_start")
    return {"kp": chosen[0].tolist(), "kd": chosen[1].tolist(), "zeta": zeta, "inertia_kg_m2": inertia.tolist(),
            "first_oscillating_kp": stopped, "scan": scan}


# --- the experiment ---------------------------------------------------------------------------------

#: The second gain set: the controller module's defaults (module docstring).
THESIS_REGIME = (fc.DEFAULT_KP, fc.DEFAULT_KD)


def run_controllers(kp, kd, trajectories=TRAJECTORIES, omegas=OMEGAS, duration: float = DURATION,
                    settle: float = SETTLE, cable: CableParams | None = DEFAULT_CABLE, seed: int = 0,
                    gamma=fc.DEFAULT_GAMMA, lam: float = fc.DEFAULT_LAMBDA, model=None):
    """Every controller on every trajectory and w with one set of PD gains.
    Returns (results, ratios, records); records[(kind, w)][controller] is a
    :class:`RunRecord`."""
    model = load_model() if model is None else model
    results, records = [], {}
    for kind in trajectories:
        for w in omegas:
            desired = trajectory(kind, w)

            def sim(name, a_ff=None):
                return simulate(make_controller(name, kp, kd, gamma, lam, a_ff), desired, duration, cable, seed,
                                model=model)

            runs = {"PD": sim("PD"), "PID": sim("PID"), "adaptive": sim("adaptive")}
            runs["feed-forward"] = sim("feed-forward", runs["adaptive"].a_final)
            for name in CONTROLLERS:
                results.append({"trajectory": kind, "omega": float(w), "controller": name,
                                **errors(runs[name], settle)})
            records[(kind, float(w))] = runs

    def pick(kind, w, name, key):
        return next(r[key] for r in results
                    if r["trajectory"] == kind and r["omega"] == float(w) and r["controller"] == name)

    ratios = []
    for kind in trajectories:
        for w in omegas:
            row = {"trajectory": kind, "omega": float(w)}
            for key, label in (("rms_error_rad", "rms"), ("max_error_rad", "max"),
                               ("transient_rms_error_rad", "transient_rms")):
                row[f"pd_over_adaptive_{label}"] = pick(kind, w, "PD", key) / pick(kind, w, "adaptive", key)
            ratios.append(row)
    return results, ratios, records


def run(out_dir, seed: int = 0, trajectories=TRAJECTORIES, omegas=OMEGAS, duration: float = DURATION,
        settle: float = SETTLE, cable: CableParams | None = DEFAULT_CABLE, gamma=fc.DEFAULT_GAMMA,
        lam: float = fc.DEFAULT_LAMBDA, gains: tuple | None = None, thesis_regime: bool = True,
        figures: bool = True, tune_track_duration: float = 1.5) -> dict:
    """``activecatch experiment eye-control``: tune PD (:func:`tune_pd`), run
    every controller on every trajectory and w with the tuned gains
    (``results``, ``ratios``) and, with ``thesis_regime``, with the
    controller module's default gains (``thesis_regime_results``,
    ``thesis_regime_ratios``); write ``summary.json`` and the figures to
    ``out_dir`` and return the summary. ``gains = (kp, kd)`` replaces the
    tuning."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    trajectories = tuple(trajectories)
    omegas = tuple(float(w) for w in omegas)
    for kind in trajectories:
        if kind not in TRAJECTORIES:
            raise ValueError(f"trajectory must be one of {TRAJECTORIES}, got {kind!r}")
    if not trajectories or not omegas:
        raise ValueError("need at least one trajectory and one omega")
    if not (0.0 <= settle < duration):
        raise ValueError(f"settle ({settle} s) must lie in [0, duration = {duration} s)")
    model = load_model()
    if gains is None:
        tuning = tune_pd(cable, seed, omega_track=max(omegas), track_duration=tune_track_duration, model=model)
        kp, kd = np.array(tuning["kp"]), np.array(tuning["kd"])
    else:
        kp, kd = (np.broadcast_to(np.asarray(g, float), (2,)).copy() for g in gains)
        tuning = {"kp": kp.tolist(), "kd": kd.tolist(), "scan": None, "note": "gains given, not tuned"}
    common = dict(trajectories=trajectories, omegas=omegas, duration=duration, settle=settle, cable=cable,
                  seed=seed, gamma=gamma, lam=lam, model=model)
    results, ratios, records = run_controllers(kp, kd, **common)
    sets = {"tuned": records}
    summary = {
        "experiment": "eye-control",
        "seed": seed,
        "duration_s": duration,
        "settle_s": settle,
        "eye": EYE,
        "rates_hz": {"servo": DEFAULT.rates.servo_hz, "trajectory_and_adaptation": DEFAULT.rates.eye_control_hz},
        "gains": {"kp": kp.tolist(), "kd": kd.tolist(), "ki": (KI_OVER_KP * kp).tolist(), "lambda": lam},
        "pd_tuning": tuning,
        "gamma": [float(g) for g in np.asarray(gamma, float).ravel()],
        "gamma_thesis": list(fc.THESIS_GAMMA),
        "gamma_scale": fc.GAMMA_SCALE,
        "parameter_names": list(fd.PARAM_NAMES),
        "true_parameters_model": fd.parameter_vector(fd.FegParams.from_mjcf(model, "feg1_")).tolist(),
        "final_estimates": {f"{k}@{w:g}": runs["adaptive"].a_final.tolist() for (k, w), runs in records.items()},
        "cable": None if cable is None else {"nominal": cable.as_dict(),
                                             "eyes": [p.as_dict() for p in FegCable(cable, seed).eyes]},
        "results": results,
        "ratios": ratios,
        "error_measure": ("true joint angle minus the exact q_d, both joints pooled (per joint also given), "
                          "samples at or after settle_s; transient = before settle_s"),
    }
    if thesis_regime:
        kp_t, kd_t = (np.broadcast_to(np.asarray(g, float), (2,)).copy() for g in THESIS_REGIME)
        res_t, rat_t, rec_t = run_controllers(kp_t, kd_t, **common)
        summary["thesis_regime_gains"] = {"kp": kp_t.tolist(), "kd": kd_t.tolist(),
                                          "ki": (KI_OVER_KP * kp_t).tolist(), "lambda": lam}
        summary["thesis_regime_results"] = res_t
        summary["thesis_regime_ratios"] = rat_t
        summary["thesis_regime_final_estimates"] = {f"{k}@{w:g}": runs["adaptive"].a_final.tolist()
                                                    for (k, w), runs in rec_t.items()}
        sets["thesis_regime"] = rec_t
    summary["files"] = {}
    if figures:
        for label, recs in sets.items():
            summary["files"].update(write_figures(recs, out, seed, label))
    write_summary(out, summary)
    return summary


# --- figures ----------------------------------------------------------------------------------------


def write_figures(records: dict, out: Path, seed: int, label: str = "tuned") -> dict:
    """Figs. 3-2 to 3-6 style plots for every trajectory at its lowest w
    (and the error plots for every w)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = {}
    lowest = {}
    for kind, w in records:
        lowest[kind] = min(w, lowest.get(kind, w))
    for (kind, w), runs in records.items():
        tag = f"{label}_traj{kind.replace('.', '_')}_w{w:g}"
        # tracking error (Figs. 3-2, 3-4)
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for j, ax in enumerate(axes):
            for name, style in (("PD", dict(color="tab:red", lw=0.8)), ("adaptive", dict(color="tab:blue", lw=0.8))):
                r = runs[name]
                ax.plot(r.t, np.degrees(r.error[:, j]), label=name, **style)
            ax.axhline(0.5, color="0.5", ls=":", lw=0.6)
            ax.axhline(-0.5, color="0.5", ls=":", lw=0.6)
            ax.set_ylabel(f"axis {j + 1} error (deg)")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper right")
        axes[0].set_title(f"tracking error, trajectory {kind}, w = {w:g} rad/s, {label} gains (cable, seed {seed})")
        axes[-1].set_xlabel("time (s)")
        fig.tight_layout()
        files[f"error_{tag}"] = f"error_{tag}.png"
        fig.savefig(out / files[f"error_{tag}"], dpi=110)
        plt.close(fig)
        if w != lowest[kind]:
            continue
        # control torques (Figs. 3-3, 3-5)
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        for j, ax in enumerate(axes):
            for name, color in (("PD", "tab:red"), ("adaptive", "tab:blue")):
                ax.plot(runs[name].t, runs[name].tau[:, j], color=color, lw=0.8, label=name)
            ax.plot(runs["adaptive"].t, runs["adaptive"].cable_tau[:, j], color="0.4", lw=0.8, ls="--",
                    label="cable (adaptive run)")
            ax.set_ylabel(f"axis {j + 1} torque (N m)")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper right", fontsize=8)
        axes[0].set_title(f"control torque, trajectory {kind}, w = {w:g} rad/s, {label} gains")
        axes[-1].set_xlabel("time (s)")
        fig.tight_layout()
        files[f"torque_{tag}"] = f"torque_{tag}.png"
        fig.savefig(out / files[f"torque_{tag}"], dpi=110)
        plt.close(fig)
        # parameter estimates (Fig. 3-6)
        r = runs["adaptive"]
        order = np.argsort(r.a_final)
        fig, axes = plt.subplots(fd.N_PARAMS, 1, figsize=(8, 14), sharex=True)
        for ax, i in zip(axes, order):
            ax.plot(r.t_adapt, r.a_hat[:, i], lw=0.9)
            ax.set_ylabel(f"a{i + 1}", rotation=0, labelpad=14, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
        axes[0].set_title(f"adaptive estimates, trajectory {kind}, w = {w:g}, {label} gains "
                          "(in order of final value)", fontsize=9)
        axes[-1].set_xlabel("time (s)")
        fig.tight_layout()
        files[f"estimates_{tag}"] = f"estimates_{tag}.png"
        fig.savefig(out / files[f"estimates_{tag}"], dpi=110)
        plt.close(fig)
    return files
