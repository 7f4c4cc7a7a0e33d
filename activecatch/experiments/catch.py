"""One toss, caught or not: the twin, its noise, the stack, and the physical outcome.

``simulate_catch(seed, policy)`` builds the world of one toss from one seed:
the thrower's toss, the eyes' joint errors (homing, gear ratio, focal-point
mounting: ``sim.feg_errors``), the vision boards' latency and overruns, and
the stack's calibration, made by the thesis's 13-point planar fit (3.3.2) on
measurements with those errors. It runs the catcher of
``behaviours.catching`` until the verdict, 0.5 s after the close command, and
judges the outcome from the contact physics of the 0.1 s before it
(``GraspJudge``): a toss is caught when the ball is squeezed between the
fingers (in contact with both at once) over most of that window and of its
last 20 ms, moves with the hand, and stays off the floor. Every miss gets a mode
(``MISS_MODES``, decided in this order):

* **judged uncatchable**: the planner gave the toss up (4.4), before or after the close;
* **lost by the eyes**: no close command and no verdict: the fit never had its points (no
  trigger, or too few stereo samples), or it had them and the catcher still never closed;
* **out of reach**: the hand was more than 5 cm from the planned point at the catch time;
* **hit the hand**: the ball first touched the hand or arm more than 20 ms before the
  catch time, so the hand stood in its way;
* **passed through the fingers**: anything else: the ball met the closing fingers
  around the catch time, or never touched them, and was not held.

Whatever the mode, the ball's first contact with the hand or arm after the release is
kept (``HandContact``: when, on which part, how fast relative to it, and whether the
ball was then in the hand's mouth, between the fingers, or struck it from outside).
It is sampled at 200 Hz until the close command and at every physics step from the end of
the run's 50 ms stretch in which the close went out, so that a bounce off a finger shorter
than 5 ms near the catch is not missed. The
thesis's misses "impacted the end effector or occasionally passed through the closing
fingers" (5.2); the contact says which of its words a miss of the twin fits.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from activecatch.behaviours.catching import CALIBRATIONS, Calibration, Catcher, CatchLog, policy as get_policy
from activecatch.behaviours.eyes import EyeSystem
from activecatch.calibration.fit import fit_planar
from activecatch.calibration.joints import fit_planar_with_joints
from activecatch.config import DEFAULT, CableDrive, Config
from activecatch.control.feg_dynamics import FegParams
from activecatch.control.talon_servo import TalonServo
from activecatch.experiments.arm_tracking import arm_tracking_error
from activecatch.experiments.record import write_summary
from activecatch.geometry import stereo
from activecatch.kinematics import wam as wam_kin
from activecatch.sim.feg_errors import FegErrors, apply_feg_errors
from activecatch.sim.thrower import ThrowerParams, sample_toss
from activecatch.sim.twin import TALON_OPEN, WAM_HOME, Twin
from activecatch.sim.vision_link import TwinVisionLink, train_ball_colour, volume_training_poses
from activecatch.vision.colour import ColourTable

MISS_MODES = ("hit the hand", "passed through the fingers", "out of reach", "judged uncatchable", "lost by the eyes")
HELD_AFTER_CLOSE = 0.5  # s (issue: held 0.5 s after closing)


def toss_streams(seed: int) -> dict[str, np.random.Generator]:
    """Independent random streams of one toss, all from its seed."""
    names = ("errors", "vision", "calibration", "cable")
    kids = np.random.SeedSequence([int(seed), 7919]).spawn(len(names))
    return {n: np.random.default_rng(k) for n, k in zip(names, kids)}


def calibration_points_wam(n: int = 13) -> np.ndarray:
    """13 points across the arm's catching workspace (3.3.2), WAM frame."""
    pts = []
    for i in range(n):
        az = math.radians(-60 + 120 * (i % 5) / 4) + math.pi  # toward the thrower (-x)
        r = 0.45 + 0.15 * ((i // 5) % 3)
        z = -0.2 + 0.5 * ((i * 7) % 13) / 12
        pts.append([r * math.cos(az), r * math.sin(az), z])
    return np.array(pts)


def policy_colour_table(twin: Twin, pol) -> ColourTable:
    """The boards' trained colour (2.3) for the fast camera path, as ``pol.colour_training`` says."""
    if pol.colour_training == "volume":
        return train_ball_colour(twin, rendered=False, pose=volume_training_poses(twin.config.room), cameras=(0, 1))
    return train_ball_colour(twin, rendered=False)


def stack_calibration(twin: Twin, errors: FegErrors, rng: np.random.Generator,
                      centroid_noise_px: float = 0.5, wam_noise: float = 0.003,
                      triangulation: str = "closed_form", method: str = "planar") -> tuple[Calibration, dict]:
    """The thesis's cross calibration as the stack would have measured it (3.3.2):
    the eyes, with their joint errors, centre the ball held at 13 WAM points
    (aim through the real, offset cameras plus centroid noise), triangulate
    with eqs. 3.20-3.22 (or, ``triangulation="rays"``, with the two rays through
    the known focal-point offsets, as the catcher will), and fit eqs. 3.29-3.31
    against the WAM's own positions (resolver noise); ``method="planar_joints"``
    fits the eyes' joint errors too (``calibration.joints``). Geometric: no physics
    is stepped."""
    if method not in CALIBRATIONS:
        raise ValueError(f"calibration method must be one of {CALIBRATIONS}, got {method!r}")
    room, cam = twin.config.room, twin.config.camera
    offsets = errors.mount_offsets_pair()

    def to_feg(q: np.ndarray) -> np.ndarray | None:
        r = stereo.triangulate_by(triangulation, q, room.half_baseline, offsets)
        return r.p if r.valid else None

    q_meas, feg_meas, wam_meas = [], [], []
    for p in calibration_points_wam():
        p_feg = room.world_to_feg(room.wam_to_world(p))
        q_true = stereo.aim_general(p_feg, room.half_baseline, offsets)
        if not q_true.valid:
            continue
        noise = rng.normal(0.0, centroid_noise_px, 4) * np.array([1 / cam.fy, 1 / cam.fx, 1 / cam.fy, 1 / cam.fx])
        q_rep = errors.reported_from_true(q_true.q + noise)
        p_seen = to_feg(q_rep)
        if p_seen is not None:
            q_meas.append(q_rep)
            feg_meas.append(p_seen)
            wam_meas.append(p + rng.normal(0.0, wam_noise, 3))
    q_meas, wam_meas = np.array(q_meas), np.array(wam_meas)
    if method == "planar":
        R, t = fit_planar(np.array(feg_meas), wam_meas)
        cal = Calibration(R, t, offsets)
    else:
        R, t, joints = fit_planar_with_joints(q_meas, wam_meas, to_feg)
        cal = Calibration(R, t, offsets, joints)
    fitted = np.array([cal.to_wam(q, triangulation, room.half_baseline) for q in q_meas])
    resid = wam_meas - fitted
    info = {"points": len(q_meas), "method": method, "sum_sq_error_m2": float((resid**2).sum()),
            "mean_error_m": float(np.linalg.norm(resid, axis=1).mean())}
    if cal.joints is not None:
        info["joint_zero_rad"] = cal.joints.zero.tolist()
        info["joint_gain"] = cal.joints.gain.tolist()
    return cal, info


#: the priors the arm's controller can start from (``wam_prior``)
ARM_PRIORS = ("model", "cad")
_WAM_PRIORS: dict[tuple, np.ndarray] = {}


def wam_prior(kind: str = "model", cable: CableDrive = DEFAULT.wam_cable) -> np.ndarray:
    """The stack's prior for the arm's parameters, with the hand open and no payload.

    "model": the twin's arm as identified, every parameter of wam.xml (link masses
    and inertias, rotor armature, viscous and Coulomb joint friction); the arm
    then has little to adapt to but the ball. For an arm with cables (``cable``,
    ``sim.wam_cable``) the armature identified is its rotors' inertia: a rigid-body
    identification finds the rotors, not the cables' stretch, which stays
    unmodelled. "cad": what a CAD model gives, the links' masses and inertias
    only, no armature and no friction, which the adaptation must learn (4.1.2:
    "adapting to mass, friction, and inertial parameters")."""
    if kind not in ARM_PRIORS:
        raise ValueError(f"arm prior must be one of {', '.join(ARM_PRIORS)}, got {kind!r}")
    key = (kind, None if cable.rigid or kind == "cad" else cable.drive_inertia)
    if key not in _WAM_PRIORS:
        from activecatch.control import wam_controllers as wc
        from activecatch.control import wam_dynamics as wd

        model = wd.load_wam_model()
        if kind == "cad":
            model.dof_armature[:] = 0.0
        elif not cable.rigid:
            dofs = [model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in wd.WAM_JOINTS]
            model.dof_armature[dofs] = cable.rotor_inertia(DEFAULT.wam)
        _WAM_PRIORS[key] = wc.parameters_of(wd.WamParams.from_mjcf(model, with_friction=kind == "model"))
    return _WAM_PRIORS[key].copy()


#: the WAM controllers a catch can run (``make_arm_controller``)
ARM_CONTROLLERS = ("adaptive", "feedforward", "pd")


def make_arm_controller(name: str = "adaptive", prior: str = "model", cable: CableDrive = DEFAULT.wam_cable,
                        arm_hz: float = DEFAULT.rates.arm_control_hz):
    """The WAM's controller (2.1.1) for a loop at ``arm_hz``: Slotine-Li adaptive
    from ``prior`` (``wam_prior``, for an arm with ``cable``; "adaptive"); the same
    law with the prior held fixed, no adaptation (the feed-forward controller of
    3.1.2, "feedforward"); or PD with the prior's gravity ("pd", which the two
    priors share). The two laws with the model in the loop take the gains of
    ``wam_controllers.gains_at(arm_hz)``; PD keeps the 200 Hz K_P and K_D at every
    rate, so all three have the same K_P and K_D at 200 Hz and faster. PD has no
    lambda and no adaptation, and its law stays stable at 100 Hz with those gains:
    on 80 tosses (``toss_seed(12, i)``, improved policy) it caught 69 with them
    against 34 with ``gains_at(100)``'s. At 50 Hz it fails with either (3 and 2)."""
    from activecatch.control import wam_controllers as wc
    from activecatch.control import wam_dynamics as wd

    if name not in ARM_CONTROLLERS:
        raise ValueError(f"arm controller must be one of {', '.join(ARM_CONTROLLERS)}, got {name!r}")
    gains = wc.gains_at(arm_hz)  # a bad rate fails here, for PD too
    a0 = wam_prior(prior, cable)
    if name == "pd":
        return wc.WamPDController(wd.WamModel(wd.WamParams.from_mjcf(wd.load_wam_model())))
    frozen = np.zeros(wc.N_PARAMS, dtype=bool) if name == "feedforward" else None
    return wc.WamAdaptiveController(a0, kp=gains.kp, kd=gains.kd, lam=gains.lam, gamma=gains.gamma(), adapt=frozen)


@dataclass(frozen=True)
class HandContact:
    """The ball's first contact with the hand or arm after the release."""

    t: float  # s, twin time
    part: str  # the MJCF geom touched (e.g. "talon_finger1_proximal")
    relative_speed: float  # m/s, the ball's speed relative to that geom's frame then
    between_fingers: bool  # the ball's centre on the fingers' inner side (or above the palm plate)


#: which way is in, toward the other finger, along each finger geom's own x axis (models/talon.xml)
_FINGER_INWARD_X = {"talon_finger1": -1.0, "talon_finger2": 1.0}


def _between_fingers(twin: Twin, g: int, name: str) -> bool:
    """Whether the ball's centre lies on the inner side of finger geom ``g`` (or above the palm
    plate): in the hand's mouth, not striking it from outside (housing, arm, a finger's back)."""
    d = twin.data
    p_geom = d.geom_xmat[g].reshape(3, 3).T @ (twin.ball_position() - d.geom_xpos[g])  # ball in the geom's frame
    if name == "talon_palm_plate":
        return bool(p_geom[2] > 0.0)  # the plate's top faces the fingers
    for finger, inward in _FINGER_INWARD_X.items():
        if name.startswith(finger):
            return bool(inward * p_geom[0] > 0.0)
    return False


def _first_contact(twin: Twin, geoms: set[int], t: float) -> HandContact | None:
    """The ball's contact with ``geoms`` now, if any (the lowest geom id where it touches several)."""
    touched = _ball_contacts(twin, geoms)
    if not touched:
        return None
    g = min(touched)
    v_geom = np.zeros(6)
    mujoco.mj_objectVelocity(twin.model, twin.data, mujoco.mjtObj.mjOBJ_GEOM, g, v_geom, 0)
    name = mujoco.mj_id2name(twin.model, mujoco.mjtObj.mjOBJ_GEOM, g) or str(g)
    return HandContact(t, name, float(np.linalg.norm(twin.ball_velocity() - v_geom[3:])),
                       _between_fingers(twin, g, name))


@dataclass
class CatchRecord:
    seed: int
    policy: str
    caught: bool
    mode: str | None
    log: CatchLog
    truth: dict  # ground-truth series for plots
    calibration: dict
    sim_seconds: float
    toss: object
    first_hand_contact: HandContact | None = None
    arm_controller: str = "adaptive"
    arm_prior: str = "model"
    cable_hz: float | None = None  # the arm's cable transmissions (sim.wam_cable), None: rigid
    arm_hz: float = DEFAULT.rates.arm_control_hz  # the arm block's rate
    # the WAM end point's true position (WAM frame) at the arm block's ticks: (t (N,), p (N, 3))
    true_endpoint: tuple[np.ndarray, np.ndarray] | None = None


def _geom_ids(model, prefix: str) -> set[int]:
    return {i for i in range(model.ngeom)
            if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "").startswith(prefix)}


def _ball_contacts(twin: Twin, geoms: set[int]) -> set[int]:
    ball = twin.ix.ball_geom
    out = set()
    d = twin.data
    for k in range(d.ncon):
        c = d.contact[k]
        if c.geom1 == ball and c.geom2 in geoms:
            out.add(int(c.geom2))
        elif c.geom2 == ball and c.geom1 in geoms:
            out.add(int(c.geom1))
    return out


class TrueFlightPath:
    """The ball's real flight from its release (MuJoCo: drag, spin, gravity),
    simulated apart with contacts off, for oracle catches (OracleFit)."""

    def __init__(self, model: mujoco.MjModel, twin: Twin, toss, duration: float = 1.5, hz: float = 2000.0):
        m = copy.deepcopy(model)
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        d = mujoco.MjData(m)
        ix = twin.ix
        d.qpos[ix.ball_qpos : ix.ball_qpos + 3] = toss.p_release
        d.qpos[ix.ball_qpos + 3 : ix.ball_qpos + 7] = (1, 0, 0, 0)
        d.qvel[ix.ball_qvel : ix.ball_qvel + 3] = toss.v_release
        d.qvel[ix.ball_qvel + 3 : ix.ball_qvel + 6] = toss.omega_release
        n = int(duration * hz)
        steps = max(1, int(round(1.0 / (hz * m.opt.timestep))))
        self.t = toss.t_release + np.arange(n + 1) / hz
        room = twin.config.room
        P, V = [room.world_to_wam(d.qpos[ix.ball_qpos : ix.ball_qpos + 3])], [d.qvel[ix.ball_qvel : ix.ball_qvel + 3] @ room.R_world_wam]
        for _ in range(n):
            mujoco.mj_step(m, d, steps)
            P.append(room.world_to_wam(d.qpos[ix.ball_qpos : ix.ball_qpos + 3]))
            V.append(d.qvel[ix.ball_qvel : ix.ball_qvel + 3] @ room.R_world_wam)
        self.p, self.v = np.array(P), np.array(V)

    def predict(self, t: float):
        i = int(np.clip(np.searchsorted(self.t, t) - 1, 0, len(self.t) - 2))
        w = (t - self.t[i]) / (self.t[i + 1] - self.t[i])
        return (1 - w) * self.p[i] + w * self.p[i + 1], (1 - w) * self.v[i] + w * self.v[i + 1]


def twin_config(cable_hz: float | None = None, arm_hz: float | None = None) -> Config:
    """The twin's configuration for a catch: ``DEFAULT`` with the arm's cables as springs of
    ``cable_hz`` (``sim.wam_cable``; None: rigid) and its loop at ``arm_hz`` (None: the thesis's
    200 Hz, 2.2). Bad values raise ``ValueError``, so a run can check them before any work."""
    config = DEFAULT if cable_hz is None else dataclasses.replace(DEFAULT, wam_cable=CableDrive.uniform(cable_hz))
    if arm_hz is not None:
        if not (math.isfinite(arm_hz) and 0.0 < arm_hz <= config.rates.servo_hz):
            raise ValueError(f"the arm's rate must be in (0, {config.rates.servo_hz:g}] Hz, got {arm_hz!r}")
        config = dataclasses.replace(config, rates=dataclasses.replace(config.rates, arm_control_hz=float(arm_hz)))
    return config


def simulate_catch(seed: int, policy: str = "thesis", record: bool = True, video_path=None,
                   eye_errors: bool = True, oracle: bool = False, policy_obj=None,
                   true_positions: bool = False, arm_controller: str = "adaptive",
                   arm_prior: str = "model", thrower: ThrowerParams | None = None,
                   cable_hz: float | None = None, arm_hz: float | None = None) -> CatchRecord:
    """One toss (see the module docstring). ``oracle``: the catcher is told the
    ball's true path at the release instead of measuring it (the eyes still
    run), to measure what the arm and hand alone can do. ``true_positions``: the
    fit gets the ball's true position at each of the eyes' sample times instead
    of the triangulated one (``Catcher.use_true_positions``), to measure what the
    measurement errors cost. ``arm_controller``, ``arm_prior``: the WAM's controller
    ("adaptive", the thesis's, 2.1.1; "feedforward" or "pd" for comparison) and the
    parameters it starts from (``make_arm_controller``). ``cable_hz``: the arm's cable
    transmissions as springs whose locked-rotor modes ring at this frequency
    (``sim.wam_cable``; None, the default: a rigid arm). ``arm_hz``: the arm block's
    rate (trajectory, adaptation, control; None: the thesis's 200 Hz, 2.2)."""
    if oracle and true_positions:
        raise ValueError("oracle and true_positions are two different budgets: choose one")
    pol = policy_obj if policy_obj is not None else get_policy(policy)
    config = twin_config(cable_hz, arm_hz)
    # a bad name fails before any work
    controller = make_arm_controller(arm_controller, arm_prior, config.wam_cable, config.rates.arm_control_hz)
    streams = toss_streams(seed)
    toss = sample_toss(seed, ThrowerParams() if thrower is None else thrower)
    twin = Twin(config)
    twin.set_toss(toss)
    q_home = np.array(pol.home_q) if pol.home_q is not None else WAM_HOME
    twin.reset(q_home, TALON_OPEN)
    errors = FegErrors.sample(streams["errors"]) if eye_errors else FegErrors.none()
    gimbals = apply_feg_errors(twin, errors)
    cal, cal_info = stack_calibration(twin, errors, streams["calibration"], triangulation=pol.triangulation,
                                      method=pol.calibration)

    # the eyes start on the ball in the thrower's hand (the game's search finds it there, 4.8)
    start = stereo.aim_general(twin.world_to_feg(twin.ball_position()), twin.config.room.half_baseline,
                               errors.mount_offsets_pair())
    if not start.valid:
        raise ValueError(f"toss {seed}: the eyes cannot aim at the ball in the thrower's hand "
                         f"({start.reason}); the thrower stands outside what the FEGs can see")
    q_true = start.q
    for i, g in enumerate(gimbals):
        g.set_q(q_true[2 * i : 2 * i + 2])
    link = TwinVisionLink(twin, "fast", colour_table=policy_colour_table(twin, pol),
                          seed=int(streams["vision"].integers(2**31)))
    eyes = EyeSystem(gimbals, link, pol.eyes, FegParams.from_mjcf(twin.model, "feg1_"))
    eyes.track()
    talon = TalonServo(twin.hand, device_servo=True)
    talon.open()
    catcher = Catcher(twin.arm, twin.hand, eyes, cal, controller, talon, pol, q_home)
    if oracle:
        catcher.use_oracle(TrueFlightPath(twin.model, twin, toss), toss.t_release)
    if true_positions:
        catcher.use_true_positions(TrueFlightPath(twin.model, twin, toss))

    rates = twin.config.rates
    link.attach(twin.loop)
    twin.loop.add_block("eyes", rates.eye_control_hz, eyes.update)
    twin.loop.add_block("hand", rates.eye_control_hz, catcher.hand_update)
    twin.loop.add_block("arm", rates.arm_control_hz, catcher.arm_update)

    f1, f2 = _geom_ids(twin.model, "talon_finger1"), _geom_ids(twin.model, "talon_finger2")
    hand_geoms = _geom_ids(twin.model, "talon_") | _geom_ids(twin.model, "wam_link")
    truth = {"t": [], "ball": [], "hand": [], "ball_in_hand": [], "fingers": []}
    palm = mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_BODY, "talon_palm")
    finger_q = [twin.model.jnt_qposadr[mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_JOINT, n)]
                for n in ("talon_finger1", "talon_finger2")]
    first_hand_contact: list[HandContact | None] = [None]
    centre = mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_SITE, "talon_grasp_centre")
    # the arm's true end point at its ticks (both blocks run at the arm's rate), from the links' true angles:
    # the site positions MuJoCo leaves after a step are those of the state before it (Twin.poses_now)
    endpoint_t, endpoint_p = [], []

    def observe(t: float) -> None:
        endpoint_t.append(t)
        endpoint_p.append(wam_kin.endpoint(twin.arm.true_q()))
        if record:
            poses = twin.poses_now()  # the hand where the ball is: both at the present state
            p_hand = poses.site_xpos[centre]
            truth["t"].append(t)
            truth["ball"].append(twin.world_to_wam(twin.ball_position()))
            truth["hand"].append(twin.world_to_wam(p_hand))
            # the ball's centre in the palm's frame, relative to the grasp centre (x: across the fingers)
            R_world_palm = poses.xmat[palm].reshape(3, 3)
            truth["ball_in_hand"].append(R_world_palm.T @ (twin.ball_position() - p_hand))
            truth["fingers"].append(twin.data.qpos[finger_q].copy())
        watch_contact(t)

    def watch_contact(t: float) -> None:
        if first_hand_contact[0] is None and t > toss.t_release:
            first_hand_contact[0] = _first_contact(twin, hand_geoms, t)

    twin.loop.add_block("observe", rates.arm_control_hz, observe)  # at the arm log's ticks (true_endpoint)
    t_end_max = toss.t_release + 2.5

    def finished() -> bool:
        """The run's end without a close command (with one, the verdict ends it, below)."""
        log = catcher.log
        if log.t_close is not None:
            return False
        if catcher.phase == "home":
            return twin.time >= (log.t_uncatchable or 0) + 0.3
        return twin.time >= t_end_max

    recorder = None
    if video_path is not None:
        from activecatch.sim.render import FegCameras, VideoRecorder

        cams = FegCameras(twin.model, twin.ix.feg_cameras)
        recorder = VideoRecorder(twin.model, video_path, twin.ix.overview_camera)
        twin.loop.add_block("eye_frames", 30.0, lambda t: recorder.set_eye_images([f.image for f in cams.capture(twin.data)]))
        twin.loop.add_block("video", 30.0, lambda t: recorder.write(
            twin.data, f"seed {seed}  {pol.name}  t = {t - toss.t_release:+.2f} s  {catcher.phase}"))
    judge = GraspJudge(twin, f1, f2, centre)
    watching_every_step = False
    try:
        loop = twin.loop  # its time counts ticks: exact where MuJoCo's sum of steps drifts
        while not finished():
            log = catcher.log
            t_next = loop.time + 0.05
            if log.t_close is not None:
                t_next = min(t_next, log.t_close + HELD_AFTER_CLOSE - judge.window)  # the judge's window begins
            loop.run_until(t_next)
            log = catcher.log
            if watching_every_step and first_hand_contact[0] is not None:
                loop.remove("contact")
                watching_every_step = False
            elif log.t_close is not None and first_hand_contact[0] is None and not watching_every_step:
                # the catch is near (the Talon needs ~0.33 s to close, 4.6): watch at every step
                loop.add_block("contact", 1.0 / twin.dt, watch_contact)
                watching_every_step = True
            t_verdict = None if log.t_close is None else log.t_close + HELD_AFTER_CLOSE
            if t_verdict is not None and loop.time >= t_verdict - judge.window - 0.5 * twin.dt:
                # watch the judge's window, up to the verdict, at every physics step
                while loop.time < t_verdict - 0.5 * twin.dt:
                    loop.step()
                    judge.sample(loop.time)
                break
    finally:
        if recorder is not None:
            recorder.close()
            cams.close()
    log = catcher.log
    held = log.t_close is not None and judge.held(log.t_close + HELD_AFTER_CLOSE)
    contact = first_hand_contact[0]
    mode = None if held else _miss_mode(catcher, contact.t if contact else None)
    sim_seconds = twin.time
    truth = {k: np.array(v) for k, v in truth.items()}
    return CatchRecord(seed, pol.name, held, mode, log, truth, cal_info, sim_seconds, toss, contact, arm_controller,
                       arm_prior, cable_hz, rates.arm_control_hz,
                       (np.array(endpoint_t), np.array(endpoint_p).reshape(-1, 3)))


class GraspJudge:
    """Whether the hand holds the ball at a verdict time, decided from the contact physics
    over the ``window`` before it (the ball rattles between closed fingers, so one instant
    is not enough): the ball was squeezed between the fingers (in contact with both at once
    in at least ``squeezed_fraction`` of the samples) over the window and again over its
    last ``end_window``, did not touch the floor in the window, and on average moved with the
    hand (within ``with_hand_speed`` over the window).

    The squeeze is asked of the window's end too: without it a ball squeezed for most of
    the window that then leaves the hand before the verdict is held (thesis toss 327196092
    of campaign seed 1: squeezed in 124 of the window's 200 steps, in none of the last 40,
    and leaving at 1.1-1.6 m/s at the verdict). The speed is not: a ball still settling in
    the fingers slides at up to ~0.7 m/s over 20 ms and is held for good (thesis toss
    2272943424 of campaign seed 5, held 0.7 and 1.0 s after the close).

    Touching each finger at some time is not enough: a ball carried against one
    finger's side, with both fingers closed past it, touches the other in passing
    (once in 64 samples, seen in a game; a held ball is squeezed in 99-100 % of
    them, measured over 150 campaign tosses).

    Feed it ``sample(t)`` at a steady rate over at least the window (``simulate_catch``: at
    every physics step, 200 samples; the game: at its 400 Hz watch block, 40); ``held(t)``
    looks only at the samples of the window that ends at ``t``."""

    window = 0.1  # s
    end_window = 0.02  # s
    squeezed_fraction = 0.5
    with_hand_speed = 0.3  # m/s, the mean of the ball's velocity relative to the grasp centre

    def __init__(self, twin: Twin, f1: set[int], f2: set[int], centre: int):
        self.twin, self.f1, self.f2, self.centre = twin, f1, f2, centre
        self.floor = {mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_GEOM, "floor")}
        self.t: list[float] = []
        self.squeezed: list[bool] = []
        self.on_floor: list[bool] = []
        self.v_rel: list[np.ndarray] = []

    def sample(self, t: float) -> None:
        """The contacts and the ball's velocity relative to the hand now, stamped ``t`` (s). The
        contacts and the hand's velocity are those MuJoCo computed for the last step, the ball's
        velocity its present one: a step's lag, immaterial against a 0.1 s window."""
        tw = self.twin
        c = _ball_contacts(tw, self.f1 | self.f2)
        self.t.append(float(t))
        self.squeezed.append(bool(c & self.f1) and bool(c & self.f2))
        self.on_floor.append(bool(_ball_contacts(tw, self.floor)))
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(tw.model, tw.data, mujoco.mjtObj.mjOBJ_SITE, self.centre, vel, 0)
        self.v_rel.append(tw.ball_velocity() - vel[3:])

    def _squeezed(self, first: int, last: int) -> bool:
        """Squeezed in at least ``squeezed_fraction`` of samples first..last-1 (and there are some)."""
        n = last - first
        return n > 0 and sum(self.squeezed[first:last]) >= self.squeezed_fraction * n

    def held(self, t_verdict: float) -> bool:
        """Held over the window that ends at ``t_verdict`` (s), squeezed at that window's end too."""
        eps = 1e-9  # sample times are sums of physics steps
        t = np.asarray(self.t)
        last = int(np.searchsorted(t, t_verdict + eps, side="right"))
        first = int(np.searchsorted(t, t_verdict - self.window + eps, side="right"))
        end = int(np.searchsorted(t, t_verdict - self.end_window + eps, side="right"))
        if not (self._squeezed(first, last) and self._squeezed(end, last)) or any(self.on_floor[first:last]):
            return False
        return float(np.linalg.norm(np.mean(self.v_rel[first:last], axis=0))) < self.with_hand_speed


def _miss_mode(catcher: Catcher, first_contact: float | None) -> str:
    """The mode of a miss (module docstring); ``first_contact``: twin time of the ball's first hand contact."""
    log = catcher.log
    if log.uncatchable_reason and (log.t_close is not None or log.fit_points >= catcher.policy.min_fit_points):
        return "judged uncatchable"  # also after the close command: the frozen point left the workspace (4.4.2)
    if log.t_close is None:  # the eyes never gave the catcher a toss it could close on
        return "lost by the eyes"
    # did the hand get to the catch point at the catch time?
    arm = log.arm
    if log.t_catch is not None and arm:
        ts = np.array([a[0] for a in arm])
        i = int(np.argmin(np.abs(ts - log.t_catch)))
        if np.linalg.norm(arm[i][2] - log.p_catch) > 0.05 if log.p_catch is not None else False:
            return "out of reach"
    if first_contact is not None and log.t_catch is not None and first_contact < log.t_catch - 0.02:
        return "hit the hand"
    return "passed through the fingers"


def _contact_summary(contact: HandContact | None, t_catch: float | None, t_release: float) -> dict | None:
    if contact is None:
        return None
    return {"after_release_s": contact.t - t_release,
            "after_catch_time_s": None if t_catch is None else contact.t - t_catch,
            "part": contact.part, "relative_speed_m_s": contact.relative_speed,
            "between_fingers": contact.between_fingers}


def summarise(rec: CatchRecord) -> dict:
    log = rec.log
    C = log.constants[-1][2].tolist() if log.constants else None
    return {
        "seed": rec.seed,
        "policy": rec.policy,
        "caught": rec.caught,
        "failure_mode": rec.mode,
        "t_release": rec.toss.t_release,
        # the thrower's toss (m/s, WAM frame): how fast it was thrown (5.2: "faster" tosses are harder)
        "release_velocity_wam": (np.asarray(rec.toss.v_release, float) @ DEFAULT.room.R_world_wam).tolist(),
        "t_trigger": log.t_trigger,
        "trigger_by": log.trigger_by,  # which test saw the release (4.2.1's offsets, or free fall)
        "t_close": log.t_close,
        "catch_time": log.t_catch,
        "catch_time_after_release": None if log.t_catch is None else log.t_catch - rec.toss.t_release,
        "catch_point_wam": None if log.p_catch is None else log.p_catch.tolist(),
        # the last catch path planned (4.5.2): its shape and velocity-matching alpha
        "catch_path": None if not log.paths else {"shape": log.paths[-1][1], "alpha": log.paths[-1][2]},
        "fit_points": log.fit_points,
        "fit_constants": C,
        "uncatchable_reason": log.uncatchable_reason or None,
        "first_hand_contact": _contact_summary(rec.first_hand_contact, log.t_catch, rec.toss.t_release),
        "arm_controller": rec.arm_controller,
        "arm_prior": rec.arm_prior,
        "cable_hz": rec.cable_hz,
        "arm_hz": rec.arm_hz,
        # the arm's Cartesian tracking error in the last 0.2 s before the catch (5.1: within 1 cm),
        # as the resolvers see it, and of the end point's true position
        "arm_tracking_error": arm_tracking_error(rec),
        "arm_tracking_error_true": None if rec.true_endpoint is None else arm_tracking_error(rec, true_endpoint=True),
        "calibration": rec.calibration,
        "sim_seconds": rec.sim_seconds,
    }


def run(seed: int, policy: str, out_dir, video: bool = True) -> dict:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rec = simulate_catch(seed, policy, record=True, video_path=(out / "catch.mp4") if video else None)
    summary = summarise(rec)
    write_summary(out, summary)
    return summary
