"""Experiment ``calibrate``: the FEG/WAM cross calibration (3.3.2, 6.2.1).

The thesis stored 13 points of a ball held by the WAM around its workspace, as
the eyes saw them (triangulated, eqs. 3.20-3.22) and as the WAM measured them
(forward kinematics), and fitted a rotation about z and a translation
(eqs. 3.29-3.31): sum of squared error 1.0153 in^2 (655 mm^2), mean error
0.2795 in (7.1 mm). 6.2.1 recommends the full rotation instead (the one-DOF fit
relies on the eyes being mounted level and parallel) or a direct map from FEG
joint angles to WAM space.

Here, in the twin:

* 13 WAM-frame points (``CALIBRATION_POINTS``, choose): the corners of a box
  0.3-0.7 m in front of the shoulder (WAM -x, toward the eyes' view), +/-0.4 m to the sides, 0.25 m below to
  0.35 m above it, its centre, and four more at the sides, front and top;
  all within the safe workspace of 4.4.1 (outside the 0.25 m cylinder about
  the base axis, inside 1 m of the shoulder) and in view of both eyes.
* joint angles from a small IK of this module (``scipy.optimize.least_squares``
  on ``kinematics.wam.endpoint`` within ``config.WamLimits``, a light pull
  toward a comfortable posture to fix the redundant fourth joint).
* the twin's arm is placed there (``twin.arm.set_q``) and held (JointHold at
  the arm control rate). Simplification (stated): the ball is not grasped; it
  is pinned at the Talon's grasp-centre site ``talon_grasp_centre`` before every
  physics step, with its contacts switched off, so it moves with the hand and
  exerts no force on it. That site is the WAM end point of B.2 (h17 along the
  last link), so the WAM measures the ball at ``endpoint(q)`` of the arm's
  reported (resolver) joint angles.
* the boards' colour is trained on the ball at the middle of the points.
* after ``settle`` s the eyes, started from the nominal aim plus a seeded
  error, servo on the ball (:class:`~activecatch.behaviours.servo.ServoSession`)
  and report it; the FEG-frame point is triangulated from the reported angles.
* fits: planar (eqs. 3.29-3.31), planar with the eyes' joint zero and gear-ratio
  errors (``calibration.joints``, the improved stack's), rigid (6.2.1), and the direct per-camera
  calibration (6.2.1, ``calibration.direct``); for each the sum of squared
  error and the mean error over the 13 points, and how far the recovered
  FEG-to-WAM transform is from the twin's (the room layout, config).
* cases: the eye errors drawn from the seed (``sim.feg_errors``), then the
  same with camera 1's mount pitched 1 deg about the baseline ("one eye 1 deg
  off parallel"), where the planar fit degrades and the rigid one does not.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
from scipy.optimize import least_squares

from activecatch.calibration.direct import calibrate_direct, rotation_angle, triangulate_wam
from activecatch.calibration.fit import fit_planar, fit_rigid
from activecatch.calibration.joints import fit_planar_with_joints
from activecatch.config import DEFAULT, WamLimits
from activecatch.control.hold import WAM_HOLD_GAINS, JointHold
from activecatch.experiments.floor_map import START_ERROR, build_rig, default_link, start_pointing
from activecatch.experiments.record import write_summary
from activecatch.geometry.stereo import triangulate
from activecatch.kinematics.wam import endpoint, endpoint_pose
from activecatch.sim.feg_errors import FegErrors, pitch_misalignment
from activecatch.sim.twin import WAM_ZERO

INCH = 0.0254
#: The thesis's planar-fit figures (3.3.2), SI.
THESIS_SSE = 1.0153 * INCH**2  # m^2 (655 mm^2)
THESIS_MEAN = 0.2795 * INCH  # m (7.1 mm)
GRASP_SITE = "talon_grasp_centre"
MISALIGNMENT = math.radians(1.0)


def _calibration_points() -> np.ndarray:
    # WAM frame: the arm faces -x (toward the thrower and the eyes' view, config.RoomLayout.wam_yaw)
    corners = np.array([[x, y, z] for x in (-0.3, -0.7) for y in (-0.4, 0.4) for z in (-0.25, 0.35)])
    extra = np.array([[-0.5, 0.0, 0.05], [-0.5, -0.55, 0.05], [-0.5, 0.55, 0.05], [-0.85, 0.0, 0.05],
                      [-0.35, 0.0, 0.5]])
    return np.vstack([corners, extra])


#: The 13 ball positions in the WAM frame (m), see the module docstring.
CALIBRATION_POINTS = _calibration_points()


def wam_ik(p_wam, limits: WamLimits = DEFAULT.wam, tol: float = 1e-6, face=None) -> np.ndarray:
    """Joint angles whose end point is ``p_wam`` (m, WAM frame), within ``limits``.

    ``least_squares`` on [endpoint(q) - p; w (q - q_ref); w_f (z_ee - face)]
    with box bounds 0.05 rad inside the limits, from a few starts (the arm
    turned toward the point, elbow bent more or less). The redundant fourth
    joint is fixed by the posture pull (w = 1e-3) and, when ``face`` (a unit
    WAM-frame direction) is given, by turning the last link's axis toward it
    (w_f = 0.3): pointed at the eyes, the hand is behind the ball as they see
    it and does not hide it (6.2.1 notes the WAM obstructing the ball). The
    result is polished on the position alone; the posture with the smallest
    cost is kept. ValueError if none reaches the point within ``tol`` (m).
    """
    p = np.asarray(p_wam, float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError("p_wam must be a finite (3,) vector")
    u = None
    if face is not None:
        u = np.asarray(face, float)
        if u.shape != (3,) or not np.all(np.isfinite(u)) or np.linalg.norm(u) == 0:
            raise ValueError("face must be a finite non-zero (3,) vector")
        u = u / np.linalg.norm(u)
    lo = np.asarray(limits.lower, float) + 0.05
    hi = np.asarray(limits.upper, float) - 0.05
    # q = (0, +, 0, +) reaches toward -x of the WAM frame: J1 turns that side toward the point
    phi = math.atan2(-p[1], -p[0])
    w, w_f = 1e-3, 0.3
    best = None
    for q_ref in ([phi, 0.6, 0.0, 1.4], [phi, 1.2, 0.0, 1.9], [phi, 0.3, 0.0, 0.8], [phi, -0.4, 0.0, 2.4]):
        q_ref = np.clip(np.asarray(q_ref, float), lo, hi)

        def fun(q, q_ref=q_ref):
            parts = [endpoint(q) - p, w * (q - q_ref)]
            if u is not None:
                parts.append(w_f * (endpoint_pose(q)[1][:, 2] - u))
            return np.concatenate(parts)

        sol = least_squares(fun, q_ref, bounds=(lo, hi), xtol=1e-14, ftol=1e-14, gtol=1e-14)
        # polish on the position alone: the other terms only picked the posture
        q = least_squares(lambda q: endpoint(q) - p, sol.x, bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
        err = float(np.linalg.norm(endpoint(q) - p))
        if err <= tol and (best is None or sol.cost < best[0]):
            best = (sol.cost, q)
    if best is None:
        raise ValueError(f"the WAM cannot reach {np.round(p, 3).tolist()} within its joint limits")
    return best[1]


def _site_id(model: mujoco.MjModel, name: str) -> int:
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
    if i < 0:
        raise ValueError(f"the twin's model has no site {name!r}")
    return i


def collect(
    errors: FegErrors,
    points_wam=CALIBRATION_POINTS,
    seed: int = 0,
    rendered: bool = False,
    link_factory=None,
    settle: float = 0.4,
    start_error: float = START_ERROR,
    timeout: float = 3.0,
    servo_options: dict | None = None,
) -> dict:
    """Hold the ball at each point with the WAM, servo the eyes on it; per-point arrays (SI)."""
    pts = np.asarray(points_wam, float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_wam must be N x 3, got {pts.shape}")
    ss = np.random.SeedSequence(seed)
    rng_start, link_ss = ss.spawn(2)
    rng_start = np.random.default_rng(rng_start)
    link_seed = int(link_ss.generate_state(1)[0])
    from activecatch.sim.twin import Twin

    if link_factory is None:
        # the colour is trained on the ball at the middle of the points (floor_map.default_link)
        train_at = DEFAULT.room.wam_to_world(pts.mean(axis=0))
        link_factory = lambda tw, s: default_link(tw, s, rendered, train_at)  # noqa: E731

    twin = Twin()
    site = _site_id(twin.model, GRASP_SITE)
    g = twin.ix.ball_geom
    twin.model.geom_contype[g] = 0  # the pinned ball must not push the hand (see the module docstring)
    twin.model.geom_conaffinity[g] = 0
    rig = build_rig(errors, link_factory, link_seed, wam_q=WAM_ZERO, pin_site=site,
                    servo_options=servo_options, twin=twin)
    loop = twin.loop
    room = twin.config.room
    N = len(pts)
    p_wam_eyes = room.world_to_wam(room.p_world_feg)
    q_arm_cmd = np.array([wam_ik(p, face=p_wam_eyes - p) for p in pts])
    q_feg, p_feg = np.full((N, 4), np.nan), np.full((N, 3), np.nan)
    p_wam_meas, p_wam_true = np.full((N, 3), np.nan), np.full((N, 3), np.nan)
    arm_speed = np.full(N, np.nan)
    status = []
    for i in range(N):
        twin.arm.set_q(q_arm_cmd[i])
        rig.arm_hold = JointHold(twin.arm, q_arm_cmd[i], **WAM_HOLD_GAINS)  # a fresh hold at the new pose
        rig.pin(twin.time)
        mujoco.mj_forward(twin.model, twin.data)
        loop.run_until(loop.time + settle)
        # nominal aim: where the room layout says the commanded point is
        p_feg_nominal = room.world_to_feg(room.wam_to_world(endpoint(q_arm_cmd[i])))
        q0 = start_pointing(rig, p_feg_nominal, rng_start, start_error)
        res = rig.session.centre(q0, timeout)
        status.append(res.status)
        arm = twin.arm.read()
        arm_speed[i] = float(np.abs(arm.qd).max())
        p_wam_meas[i] = endpoint(arm.q)
        p_wam_true[i] = twin.world_to_wam(rig.pin.p_world)
        q = res.q_feg()
        if q is None:
            continue
        q_feg[i] = q
        pt = triangulate(q)
        if pt.valid:
            p_feg[i] = pt.p
    return {
        "points_wam_commanded": pts,
        "q_arm": q_arm_cmd,
        "q_feg": q_feg,
        "p_feg": p_feg,
        "p_wam": p_wam_meas,
        "p_wam_true": p_wam_true,
        "arm_speed_max": arm_speed,
        "status": status,
    }


def true_transform(layout=DEFAULT.room) -> tuple[np.ndarray, np.ndarray]:
    """The twin's FEG-to-WAM transform from the room layout: p_wam = R p_feg + t."""
    return layout.R_world_wam.T @ layout.R_world_feg, layout.world_to_wam(layout.p_world_feg)


def _point_errors(e: np.ndarray) -> dict:
    """A fit's errors at its points (m): the sum of squares and mean of 3.3.2, the largest, each."""
    return {"sse_m2": float(np.sum(e * e)), "mean_error_m": float(np.mean(e)), "max_error_m": float(e.max()),
            "point_errors_m": e.tolist()}


def _transform_errors(R, t, R_true, t_true) -> dict:
    """A fitted FEG-to-WAM transform and how far it is from the twin's (rad, m)."""
    return {"R_wam_feg": R.tolist(), "p_wam_feg": t.tolist(), "rotation_error_rad": rotation_angle(R, R_true),
            "translation_error_m": float(np.linalg.norm(t - t_true))}


def fit_all(record: dict) -> dict:
    """Planar (with and without the eyes' joint errors), rigid and direct calibrations of one data
    set, with their errors (m^2, m, rad)."""
    ok = np.all(np.isfinite(record["p_feg"]), axis=1) & np.all(np.isfinite(record["q_feg"]), axis=1)
    f, w, q = record["p_feg"][ok], record["p_wam"][ok], record["q_feg"][ok]
    R_true, t_true = true_transform()
    out = {"n_points": int(ok.sum())}
    for name, fitter in (("planar", fit_planar), ("rigid", fit_rigid)):
        R, t = fitter(f, w)
        e = np.linalg.norm(w - (f @ R.T + t), axis=1)
        out[name] = _point_errors(e) | _transform_errors(R, t, R_true, t_true)
    if len(q) >= 4:
        def to_feg(qi):
            r = triangulate(qi)
            return r.p if r.valid else None

        R, t, joints = fit_planar_with_joints(q, w, to_feg)
        e = np.linalg.norm(w - np.array([R @ to_feg(joints.true_from_reported(qi)) + t for qi in q]), axis=1)
        out["planar_joints"] = (_point_errors(e) | _transform_errors(R, t, R_true, t_true)
                                | {"joint_zero_rad": joints.zero.tolist(), "joint_gain": joints.gain.tolist()})
    if len(q) >= 9:
        cal1, cal2 = calibrate_direct(q, w)
        e = np.linalg.norm(w - np.array([triangulate_wam(cal1, cal2, qi).p for qi in q]), axis=1)
        out["direct"] = _point_errors(e) | {
            "rms_angle_rad": [cal1.rms_angle, cal2.rms_angle],
            "success": [cal1.success, cal2.success],
            "p_wam_center": [cal1.p_wam_center.tolist(), cal2.p_wam_center.tolist()],
        }
    return out


def run_case(errors: FegErrors, seed: int, **options) -> tuple[dict, dict]:
    record = collect(errors, seed=seed, **options)
    return record, fit_all(record)


def plot(cases: dict, path, thesis_mean: float = THESIS_MEAN) -> None:
    """Fig. 3-9 style: WAM points and FEG points mapped by the planar fit (top view, side view)
    for each case, and the per-point errors of the three calibrations."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(cases)
    fig, axes = plt.subplots(len(names), 3, figsize=(15, 4.6 * len(names)), squeeze=False)
    for r, name in enumerate(names):
        record, fits = cases[name]
        ok = np.all(np.isfinite(record["p_feg"]), axis=1)
        f, w = record["p_feg"][ok], record["p_wam"][ok]
        for c, (i, j, lab) in enumerate(((0, 1, "top view"), (0, 2, "side view"))):
            ax = axes[r, c]
            ax.scatter(w[:, i], w[:, j], s=40, facecolors="none", edgecolors="k", label="WAM (kinematics)")
            for key, col, mk in (("planar", "tab:red", "x"), ("rigid", "tab:blue", "+")):
                R, t = np.array(fits[key]["R_wam_feg"]), np.array(fits[key]["p_wam_feg"])
                m = f @ R.T + t
                ax.scatter(m[:, i], m[:, j], s=30, color=col, marker=mk, label=f"FEG, {key} fit")
            ax.set_xlabel("WAM " + "xyz"[i] + " (m)")
            ax.set_ylabel("WAM " + "xyz"[j] + " (m)")
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
            ax.set_title(f"{name}: {lab}")
            ax.legend(fontsize=7)
        ax = axes[r, 2]
        k = np.arange(int(ok.sum()))
        width = 0.2
        for s, (key, col) in enumerate((("planar", "tab:red"), ("planar_joints", "tab:orange"), ("rigid", "tab:blue"),
                                        ("direct", "tab:green"))):
            if key in fits:
                ax.bar(k + (s - 1.5) * width, 1e3 * np.array(fits[key]["point_errors_m"]), width, color=col,
                       label=f"{key}: SSE {1e6 * fits[key]['sse_m2']:.0f} mm^2, "
                             f"mean {1e3 * fits[key]['mean_error_m']:.1f} mm")
        ax.axhline(1e3 * thesis_mean, color="k", ls="--", lw=0.8, label="thesis mean (planar), 7.1 mm")
        ax.set_xlabel("calibration point")
        ax.set_ylabel("|error| (mm)")
        ax.set_title(f"{name}: per-point error")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _record_json(record: dict) -> dict:
    def conv(v):
        if isinstance(v, np.ndarray):
            return [[None if not np.isfinite(x) else float(x) for x in row] if np.ndim(row) else
                    (None if not np.isfinite(row) else float(row)) for row in v]
        return v

    return {k: conv(v) for k, v in record.items()}


def run(out_dir, seed: int = 0, rendered: bool = False, errors: FegErrors | None = None,
        misalignment: float = MISALIGNMENT, link_factory=None, plots: bool = True, **options) -> dict:
    """``activecatch experiment calibrate``: both cases, summary.json and calibration.png.

    ``errors`` default: drawn from ``seed``; the second case adds camera 1's
    mount pitched by ``misalignment`` rad about the baseline. Extra ``options``
    go to :func:`collect` (points_wam, settle, start_error, timeout, servo_options).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if errors is None:
        errors = FegErrors.sample(np.random.default_rng(np.random.SeedSequence([seed, 2])))
    cases = {
        "mounted parallel": errors,
        f"camera 1 {math.degrees(misalignment):g} deg off parallel": errors.with_(
            misalignment=pitch_misalignment(1, misalignment)),
    }
    results = {name: run_case(err, seed, rendered=rendered, link_factory=link_factory, **options)
               for name, err in cases.items()}
    R_true, t_true = true_transform()
    summary = {
        "experiment": "calibrate",
        "thesis": {"section": "3.3.2", "planar_sse_m2": THESIS_SSE, "planar_mean_error_m": THESIS_MEAN,
                   "n_points": 13},
        "seed": seed,
        "rendered": rendered,
        "frames": "p_wam = R_wam_feg p_feg + p_wam_feg; WAM = DH frame 0 of Table B.1; FEG as config; SI",
        "true_transform": {"R_wam_feg": R_true.tolist(), "p_wam_feg": t_true.tolist()},
        "simplification": "ball pinned at site talon_grasp_centre each physics step, contacts off (not grasped)",
        "cases": {},
    }
    for name, (record, fits) in results.items():
        summary["cases"][name] = {
            "errors": cases[name].to_dict(),
            "n_centred": int(sum(s == "centred" for s in record["status"])),
            "fits": fits,
            "wam_measurement_error_max_m": float(np.nanmax(np.linalg.norm(record["p_wam"] - record["p_wam_true"],
                                                                          axis=1))),
            "arm_speed_max_rad_s": float(np.nanmax(record["arm_speed_max"])),
            "data": _record_json(record),
        }
    if plots:
        plot(results, out / "calibration.png")
        summary["files"] = {"plot": "calibration.png"}
    write_summary(out, summary)
    return summary
