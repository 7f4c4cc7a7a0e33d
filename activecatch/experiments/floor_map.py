"""Experiment ``floor-map``: the accuracy of the eyes over a floor lattice (3.2.4, A.4).

The thesis mapped the floor about the WAM with a lattice of points in one-foot
squares and found variations in x, y and z of less than 0.5 in (12.7 mm) over a
six-foot square, which it puts down to about 0.003 rad of joint error (gear
ratios, zero positions) and to the focal points lying off the centres of
rotation, partly compensated by Appendix A.4.

Here, in the twin with the eyes' errors of :mod:`activecatch.sim.feg_errors`:

* lattice: n x n points (7 x 7 by default), 0.3048 m apart, so 6 ft across,
  on the floor (ball centre one radius up). Centre (choose): world (1.4, 0),
  in front of the WAM base along the eyes' line of sight. The near row is
  then 0.49 m in front of the base, so the sight lines from the ceiling pass
  above the pedestal, and the far row is 3.2 m in front of the eyes (ranges
  2.5-3.9 m). The arm is held folded back under the eyes (``FLOOR_MAP_WAM_Q``),
  out of every line of sight: held straight up it hides part of the ball from
  one eye at a dozen lattice points (the fast path models occlusion).
* the boards' colour is trained on the ball at the lattice centre, on the floor
  (:func:`default_link`).
* per point: the ball is held still on the floor there (pinned each physics
  step); the eyes start from the ideal aim at the lattice point's nominal
  position, as their encoders read it, plus a seeded pointing error of up to
  ``start_error`` per joint (what a search leaves, 3.4.1); both servo on the
  ball through the vision link (fast path by default, rendered optional)
  until centred (:class:`activecatch.behaviours.servo.ServoSession`).
* from the reported joint angles: the point by eqs. 3.20-3.22 (ideal
  geometry, :func:`~activecatch.geometry.stereo.triangulate`) and again with
  the A.4 compensation using the known mounting offsets
  (:func:`~activecatch.geometry.stereo.compensate_focal_points`), compared
  with the true ball centre, all in the FEG frame (x along the baseline toward
  camera 1, y forward, z up).

The "variation" of an axis is the range (max - min) of its error over the
lattice: a constant offset is not a variation. ``summary.json`` also has the
standard deviation and the largest absolute error per axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from activecatch.behaviours.servo import ServoSession, gravity_models
from activecatch.config import DEFAULT
from activecatch.control.hold import TALON_HOLD_GAINS, WAM_HOLD_GAINS, JointHold
from activecatch.experiments.record import write_summary
from activecatch.geometry.stereo import aim, compensate_focal_points, triangulate, triangulate_general
from activecatch.sim.feg_errors import FegErrors, apply_feg_errors
from activecatch.sim.twin import TALON_OPEN, WAM_ZERO, Twin

FOOT = 0.3048  # m
#: WAM pose during the floor map (choose): upper arm and forearm in line, pointing back
#: (world -x, under the eyes) and down, 0.1 rad inside the J2 limit.
FLOOR_MAP_WAM_Q = np.array([0.0, -1.9, 0.0, 0.0])
#: Lattice centre in the world frame (choose; see the module docstring), m.
LATTICE_CENTRE_WORLD = (1.4, 0.0)
#: Where the thrower stands aside during the eye experiments (world, m): out of the eyes' view.
THROWER_ASIDE = np.array([-2.0, 3.5, 0.0])
#: Largest start pointing error per joint (rad, choose): about 1 deg, inside the +/-5 deg view.
START_ERROR = math.radians(1.0)
#: The thesis's figure for the floor lattice (3.2.4): 0.5 in.
THESIS_VARIATION = 0.0127


def lattice_points(n: int = 7, spacing: float = FOOT, centre=LATTICE_CENTRE_WORLD) -> np.ndarray:
    """(n*n, 2) world x-y of an n x n lattice with the given spacing (m) and centre, row by row."""
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if not (spacing > 0 and math.isfinite(spacing)):
        raise ValueError(f"spacing must be positive, got {spacing!r}")
    cx, cy = (float(c) for c in centre)
    k = (np.arange(int(n)) - (n - 1) / 2.0) * spacing
    X, Y = np.meshgrid(cx + k, cy + k, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel()])


def default_link(twin: Twin, seed: int, rendered: bool = False, train_at_world=None):
    """The twin's vision link (``activecatch.sim.vision_link.TwinVisionLink``).

    With ``train_at_world`` the boards' colour is trained on the ball shown
    there (2.3: the histogram is trained on the colour shown to the camera),
    i.e. under the lighting where the experiment looks: trained up in the air
    (the link's default pose) the ball on the floor keys only on its lit side
    and its centre of area moves ~9 px down the image (3.2.4's "some pixels
    being detected while others are not").
    """
    from activecatch.sim.vision_link import TrainingPose, TwinVisionLink, train_ball_colour

    table = None
    if train_at_world is not None:
        p = np.asarray(train_at_world, float)
        pose = TrainingPose.at(twin.config.room, p)
        table = train_ball_colour(twin, rendered=rendered, pose=pose)
    return TwinVisionLink(twin, path="rendered" if rendered else "fast", colour_table=table, seed=seed)


class BallPin:
    """Holds the ball still at a world point, or at a site, before every physics step.

    A block at the physics rate (it runs just before each step): the free
    joint's position is set and its velocity zeroed, so the ball stays put
    while everything else moves.
    """

    def __init__(self, twin: Twin, site: int | None = None):
        self._twin = twin
        self.site = site
        self.p_world = twin.ball_position()

    def __call__(self, t: float) -> None:
        tw = self._twin
        if self.site is not None:
            self.p_world = tw.data.site_xpos[self.site].copy()
        qa, va = tw.ix.ball_qpos, tw.ix.ball_qvel
        tw.data.qpos[qa : qa + 3] = self.p_world
        tw.data.qpos[qa + 3 : qa + 7] = (1.0, 0.0, 0.0, 0.0)
        tw.data.qvel[va : va + 6] = 0.0

    def place(self, p_world) -> None:
        self.p_world = np.asarray(p_world, float).copy()
        self(self._twin.time)
        mujoco.mj_forward(self._twin.model, self._twin.data)


@dataclass
class EyeRig:
    """A twin set up for the eye experiments: errors applied, arm and hand held, servo session.

    ``arm_hold`` may be replaced (the arm block calls whatever hold is there).
    """

    twin: Twin
    errors: FegErrors
    gimbals: tuple
    session: ServoSession
    pin: BallPin
    arm_hold: JointHold


def build_rig(errors: FegErrors, link_factory, link_seed: int, wam_q=WAM_ZERO, pin_site: int | None = None,
              servo_options: dict | None = None, twin: Twin | None = None) -> EyeRig:
    """Twin + errors + vision link + servo session + arm/hand holds + ball pin, in the loop's order."""
    twin = twin if twin is not None else Twin()
    twin.reset(wam_q, TALON_OPEN)
    d = twin.data
    d.mocap_pos[twin.ix.thrower_mocap] = THROWER_ASIDE
    d.mocap_pos[twin.ix.thrower_arm_mocap] = THROWER_ASIDE + np.array([0.0, 0.2, 1.42])
    gravity = gravity_models(twin)  # the controller's (nominal) model, before any misalignment
    gimbals = apply_feg_errors(twin, errors)
    loop, rates = twin.loop, twin.config.rates
    pin = BallPin(twin, pin_site)
    loop.add_block("ball_pin", rates.servo_hz, pin)
    link = link_factory(twin, link_seed)
    link.attach(loop)
    session = ServoSession(loop, link, {1: gimbals[0], 2: gimbals[1]}, rates, gravity=gravity,
                           **(servo_options or {}))
    hand_hold = JointHold(twin.hand, TALON_OPEN, **TALON_HOLD_GAINS)
    rig = EyeRig(twin, errors, gimbals, session, pin, JointHold(twin.arm, np.asarray(wam_q, float), **WAM_HOLD_GAINS))
    # through the rig, so an experiment can swap in a fresh hold for a new arm pose
    loop.add_block("arm_control", rates.arm_control_hz, lambda t: rig.arm_hold.update(t))
    loop.add_block("hand_servo", rates.servo_hz, hand_hold.update)
    return rig


def start_pointing(rig: EyeRig, p_feg_nominal, rng: np.random.Generator, start_error: float) -> dict:
    """Reported (tilt, pan) to start from: the ideal aim at the nominal point plus a seeded error.

    The eyes are placed there (their encoders read these angles) and at rest.
    """
    ja = aim(p_feg_nominal)
    if not ja.valid:
        raise ValueError(f"the eyes cannot aim at {np.round(p_feg_nominal, 3).tolist()}: {ja.reason}")
    q = ja.q + rng.uniform(-start_error, start_error, 4)
    for k in range(2):
        rig.gimbals[k].set_reported_q(q[2 * k : 2 * k + 2])
    return {1: q[:2], 2: q[2:]}


def _axis_stats(err: np.ndarray) -> dict:
    """Per-axis range (max - min), std and max |.| of an (N, 3) error array (m), over finite rows."""
    ok = np.all(np.isfinite(err), axis=1)
    e = err[ok]
    out = {"n": int(ok.sum())}
    if len(e) == 0:
        return out | {k: None for k in ("range", "std", "max_abs", "mean", "rms_norm")}
    return out | {
        "range": dict(zip("xyz", np.ptp(e, axis=0).tolist())),
        "std": dict(zip("xyz", e.std(axis=0).tolist())),
        "max_abs": dict(zip("xyz", np.abs(e).max(axis=0).tolist())),
        "mean": dict(zip("xyz", e.mean(axis=0).tolist())),
        "rms_norm": float(np.sqrt(np.mean(np.sum(e * e, axis=1)))),
        "max_range": float(np.ptp(e, axis=0).max()),
    }


def map_floor(
    errors: FegErrors,
    seed: int = 0,
    n: int = 7,
    spacing: float = FOOT,
    centre=LATTICE_CENTRE_WORLD,
    rendered: bool = False,
    link_factory=None,
    start_error: float = START_ERROR,
    timeout: float = 3.0,
    servo_options: dict | None = None,
) -> dict:
    """Map the lattice with the given eye errors; returns per-point arrays (FEG frame, m, rad).

    Seeds: ``seed`` -> SeedSequence -> (start pointing, vision link).
    """
    ss = np.random.SeedSequence(seed)
    rng_start, link_ss = ss.spawn(2)
    rng_start = np.random.default_rng(rng_start)
    link_seed = int(link_ss.generate_state(1)[0])
    r = DEFAULT.ball.radius
    if link_factory is None:
        train_at = (float(centre[0]), float(centre[1]), r)
        link_factory = lambda tw, s: default_link(tw, s, rendered, train_at)  # noqa: E731
    rig = build_rig(errors, link_factory, link_seed, wam_q=FLOOR_MAP_WAM_Q, servo_options=servo_options)
    twin = rig.twin
    xy = lattice_points(n, spacing, centre)
    N = len(xy)
    p_true = np.full((N, 3), np.nan)
    p_ideal, p_comp, p_gen = (np.full((N, 3), np.nan) for _ in range(3))
    q_meas, q_aim_true = np.full((N, 4), np.nan), np.full((N, 4), np.nan)
    status, t_centre = [], np.full(N, np.nan)
    offsets = errors.mount_offsets_pair()
    for i, (x, y) in enumerate(xy):
        p_world = np.array([x, y, r])
        rig.pin.place(p_world)
        p_feg = twin.world_to_feg(p_world)
        q0 = start_pointing(rig, p_feg, rng_start, start_error)
        res = rig.session.centre(q0, timeout)
        status.append(res.status)
        p_true[i] = twin.world_to_feg(rig.pin.p_world)
        q_aim_true[i] = aim(p_true[i], limits=None).q
        q = res.q_feg()
        if q is None:
            continue
        t_centre[i] = res.t_end - res.t_start
        q_meas[i] = q
        for arr, pt in ((p_ideal, triangulate(q)), (p_comp, compensate_focal_points(q, mount_offsets=offsets)),
                        (p_gen, triangulate_general(q, mount_offsets=offsets))):
            if pt.valid:
                arr[i] = pt.p
    return {
        "lattice_world_xy": xy,
        "p_true_feg": p_true,
        "p_ideal_feg": p_ideal,
        "p_compensated_feg": p_comp,
        "p_general_feg": p_gen,
        "q_measured": q_meas,
        "q_aim_true": q_aim_true,
        "status": status,
        "time_to_centre": t_centre,
    }


def summarise(record: dict, errors: FegErrors, seed: int, options: dict) -> dict:
    p_true = record["p_true_feg"]
    e_ideal = record["p_ideal_feg"] - p_true
    e_comp = record["p_compensated_feg"] - p_true
    # joint error equivalent to what the eyes measured: reported angles vs the ideal aim at the true point
    dq = record["q_measured"] - record["q_aim_true"]
    ok = np.all(np.isfinite(dq), axis=1)
    tc = record["time_to_centre"]
    return {
        "experiment": "floor-map",
        "thesis": "3.2.4: variations in x, y, z < 0.5 in (0.0127 m) over a 6 ft square, ~0.003 rad joint error",
        "seed": seed,
        "options": options,
        "frame": "FEG: origin mid-baseline, x along the baseline toward camera 1, y forward, z up; SI units",
        "feg_errors": errors.to_dict(),  # the eyes' joint and mounting errors the map was made with
        "n_points": len(p_true),
        "n_centred": int(sum(s == "centred" for s in record["status"])),
        "time_to_centre_s": {"mean": float(np.nanmean(tc)) if np.any(np.isfinite(tc)) else None,
                             "max": float(np.nanmax(tc)) if np.any(np.isfinite(tc)) else None},
        "ideal_geometry": _axis_stats(e_ideal),
        "compensated_A4": _axis_stats(e_comp),
        "joint_error_equivalent_rad": {
            "rms": float(np.sqrt(np.mean(dq[ok] ** 2))) if ok.any() else None,
            "max_abs": float(np.abs(dq[ok]).max()) if ok.any() else None,
            "per_joint_mean": np.mean(dq[ok], axis=0).tolist() if ok.any() else None,
        },
        "thesis_variation_m": THESIS_VARIATION,
        "points": [
            {
                "world_xy": record["lattice_world_xy"][i].tolist(),
                "status": record["status"][i],
                "p_true_feg": record["p_true_feg"][i].tolist(),
                "p_ideal_feg": _list_or_none(record["p_ideal_feg"][i]),
                "p_compensated_feg": _list_or_none(record["p_compensated_feg"][i]),
                "q_measured": _list_or_none(record["q_measured"][i]),
            }
            for i in range(len(p_true))
        ],
    }


def _list_or_none(a: np.ndarray):
    return a.tolist() if np.all(np.isfinite(a)) else None


def plot(record: dict, summary: dict, path: str | Path, arrow_scale: float = 20.0) -> None:
    """Lattice true vs measured (top view, FEG x-y) with error arrows, and the z errors, per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p_true = record["p_true_feg"]
    fig, axes = plt.subplots(2, 2, figsize=(12, 10))
    for col, (key, name) in enumerate((("p_ideal_feg", "eqs. 3.20-3.22 (ideal geometry)"),
                                       ("p_compensated_feg", "with A.4 compensation"))):
        e = record[key] - p_true
        ok = np.all(np.isfinite(e), axis=1)
        ax = axes[0, col]
        ax.scatter(p_true[:, 0], p_true[:, 1], s=18, color="k", label="true")
        ax.scatter(p_true[ok, 0] + arrow_scale * e[ok, 0], p_true[ok, 1] + arrow_scale * e[ok, 1], s=14,
                   color="tab:red", marker="x", label=f"measured (error x{arrow_scale:g})")
        ax.quiver(p_true[ok, 0], p_true[ok, 1], e[ok, 0], e[ok, 1], angles="xy", scale_units="xy",
                  scale=1.0 / arrow_scale, color="tab:red", width=0.003)
        if (~ok).any():
            ax.scatter(p_true[~ok, 0], p_true[~ok, 1], s=40, facecolors="none", edgecolors="tab:blue",
                       label="not centred")
        st = summary["compensated_A4" if col else "ideal_geometry"]
        if st.get("range"):
            rg = st["range"]
            ax.set_title(f"{name}\nvariation x {1e3 * rg['x']:.1f}, y {1e3 * rg['y']:.1f}, "
                         f"z {1e3 * rg['z']:.1f} mm")
        ax.set_xlabel("FEG x, along the baseline (m)")
        ax.set_ylabel("FEG y, forward (m)")
        ax.set_aspect("equal")
        ax.legend(fontsize=8, loc="lower right")
        ax.grid(alpha=0.3)
        ax2 = axes[1, col]
        sc = ax2.scatter(p_true[ok, 0], p_true[ok, 1], c=1e3 * e[ok, 2], cmap="coolwarm", s=120,
                         vmin=-max(1.0, 1e3 * np.abs(e[ok, 2]).max()) if ok.any() else -1,
                         vmax=max(1.0, 1e3 * np.abs(e[ok, 2]).max()) if ok.any() else 1)
        fig.colorbar(sc, ax=ax2, label="z error (mm)")
        ax2.set_xlabel("FEG x (m)")
        ax2.set_ylabel("FEG y (m)")
        ax2.set_aspect("equal")
        ax2.set_title(f"height error, {name}")
        ax2.grid(alpha=0.3)
    fig.suptitle(f"floor map, seed {summary['seed']}: {summary['n_centred']}/{summary['n_points']} points "
                 f"centred; thesis < {1e3 * THESIS_VARIATION:.1f} mm")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(out_dir, seed: int = 0, n: int = 7, rendered: bool = False, errors: FegErrors | None = None,
        link_factory=None, plots: bool = True, calibration_squares: bool = True, **options) -> dict:
    """``activecatch experiment floor-map``: map the lattice, write summary.json and floor_map.png.

    ``errors`` default: drawn from ``seed`` (:meth:`FegErrors.sample`: zero
    errors 0.001-0.003 rad, the homing repeatability of 3.2.1). With
    ``calibration_squares`` the map is made again with the zero errors scaled
    to a third (the ~0.001 rad after the calibration squares, 3.2.1), the
    other errors unchanged; that case is ``summary["after_calibration_squares"]``.
    Extra ``options`` go to :func:`map_floor` (spacing, centre, start_error,
    timeout, servo_options).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if errors is None:
        errors = FegErrors.sample(np.random.default_rng(np.random.SeedSequence([seed, 1])))
    record = map_floor(errors, seed=seed, n=n, rendered=rendered, link_factory=link_factory, **options)
    opts = {"n": n, "rendered": rendered, "spacing_m": options.get("spacing", FOOT),
            "centre_world_xy": list(options.get("centre", LATTICE_CENTRE_WORLD))}
    summary = summarise(record, errors, seed, opts)
    if calibration_squares:
        err2 = errors.with_(zero_error=errors.zero_error / 3.0)
        rec2 = map_floor(err2, seed=seed, n=n, rendered=rendered, link_factory=link_factory, **options)
        s2 = summarise(rec2, err2, seed, opts)
        summary["after_calibration_squares"] = {k: s2[k] for k in (
            "feg_errors", "n_centred", "ideal_geometry", "compensated_A4", "joint_error_equivalent_rad")}
    if plots:
        plot(record, summary, out / "floor_map.png")
        summary["files"] = {"plot": "floor_map.png"}
    write_summary(out, summary)
    return summary
