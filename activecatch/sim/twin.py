"""The digital twin: the MuJoCo lab behind the hardware interfaces.

``Twin`` owns the model and data, steps the physics one servo period at a
time, carries the ball in the thrower's hand until release, and exposes the
arm, hand, gimbals and cameras as the devices of ``activecatch.hw``: joint
sensors that quantise like the hardware (12-bit resolvers on the WAM's motors
seen through the cable reductions, 2.1.1, which read the rotors when the arm's
cables stretch, ``sim.wam_cable``; optical encoders on the FEGs and Talon) and
velocity estimates made from those quantised positions, torque commands
saturated at the motors' limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from activecatch.checks import clip
from activecatch.config import DEFAULT, WAM_HOME_Q, Config
from activecatch.hw.interfaces import JointState
from activecatch.sim.runtime import MultiRateLoop
from activecatch.sim.scene import NAMES, SceneIndex, load_model
from activecatch.sim.thrower import ThrowerActor, Toss

#: WAM joint angles of the ready pose between catches (``config.WAM_HOME_Q``)
WAM_HOME = np.array(WAM_HOME_Q)
#: The "vertical zero position" of 4.8: the arm straight up.
WAM_ZERO = np.zeros(4)
TALON_OPEN = np.array([0.0, math.radians(70.0), math.radians(70.0)])


@dataclass(frozen=True)
class SensorModel:
    """How one group of joints is sensed."""

    resolution: np.ndarray  # rad per count at the joint
    velocity_cutoff_hz: float = 100.0  # choose: first-order filter on differenced positions


def _as_slice(idx):
    """A slice for contiguous indices (cheaper array access), else the array."""
    a = np.atleast_1d(np.asarray(idx))
    if len(a) and np.all(np.diff(a) == 1):
        return slice(int(a[0]), int(a[-1]) + 1)
    return a


def _rint(v: float) -> float:
    """np.rint of one float, bit for bit: half to even (``round``), the sign
    kept on a zero result (rint(-0.4) is -0.0), NaN and inf left as they are."""
    try:
        return math.copysign(round(v), v)
    except (ValueError, OverflowError):  # nan, inf
        return v


class TwinJointDevice:
    """A group of the twin's joints seen through its sensors and motors.

    Sensing is done when the stack reads, as an I/O board would sample: the
    positions are quantised to the sensor's count and the velocity is the
    difference of successive readings, low-passed (first order). Two
    command modes: ``command(tau)`` sets motor torques (the stack's own
    control law, held until the next command); ``command_servo`` hands set
    points to the low-level PD servo that runs at every physics step (2 kHz,
    2.2), with an optional feed-forward torque. The joint's total torque is
    capped at the motor's limit either way.
    """

    def __init__(self, twin: "Twin", joint_names, qpos_idx, qvel_idx, ctrl_idx, sensor: SensorModel,
                 servo_p_idx=None, servo_d_idx=None, sensor_qpos_idx=None, settle=None):
        self._twin = twin
        self.joint_names = tuple(joint_names)
        self._qpos = _as_slice(qpos_idx)
        self._qvel = _as_slice(qvel_idx)
        # where the sensors sit: the joints themselves, or (a cable-driven arm) the motors' rotors
        self._sensed = self._qpos if sensor_qpos_idx is None else _as_slice(sensor_qpos_idx)
        # what makes a placed state consistent (the arm's cables: Twin.settle_cables); else mj_forward
        self._settle = settle if settle is not None else (lambda: mujoco.mj_forward(twin.model, twin.data))
        self._ctrl = _as_slice(ctrl_idx)
        self._n = len(np.atleast_1d(qpos_idx))
        self._servo_p = None if servo_p_idx is None else _as_slice(servo_p_idx)
        self._servo_d = None if servo_d_idx is None else _as_slice(servo_d_idx)
        self._servo_gains: tuple | None = None
        m = twin.model
        self.torque_limit = np.abs(m.actuator_ctrlrange[self._ctrl, 1]).copy()
        self._neg_limit = -self.torque_limit
        self._sensor = sensor
        self._wc = 2 * math.pi * sensor.velocity_cutoff_hz
        # the hot paths (400 Hz reads and servo commands) in plain floats per
        # joint: numpy's per-call overhead dominates for 2-4 joints
        self._res = np.broadcast_to(np.asarray(sensor.resolution, dtype=float), (self._n,)).tolist()
        self._lim = self.torque_limit.tolist()
        # MjData's arrays are views of buffers fixed for the data's life: look them up once
        self._qpos_all = twin.data.qpos
        self._ctrl_all = twin.data.ctrl
        # the servo's ctrl entries one by one: two item writes cost half a slice write from a list
        self._ctrl_i = tuple(np.atleast_1d(np.asarray(ctrl_idx)).tolist())
        self._servo_i = None if servo_p_idx is None else tuple(
            zip(np.atleast_1d(np.asarray(servo_p_idx)).tolist(), np.atleast_1d(np.asarray(servo_d_idx)).tolist()))
        self.reset_sensors()

    def _quantise(self, q: np.ndarray) -> np.ndarray:
        res = self._sensor.resolution
        return np.rint(q / res) * res  # np.round(x) without its dispatch (it calls rint)

    def _quantised(self) -> list[float]:
        """``_quantise`` of the joints' positions in plain floats, bit for bit."""
        return [_rint(x / r) * r for x, r in zip(self._qpos_all[self._sensed].tolist(), self._res)]

    def reset_sensors(self) -> None:
        self._q_meas = self._quantised()
        self._qd_est = [0.0] * self._n
        self._t = self._twin.time

    def read_lists(self) -> tuple[float, list[float], list[float]]:
        """``read()`` as (t, q, qd) in plain floats (for wrappers such as
        ``ErroneousGimbal``, which would otherwise unpack the arrays again)."""
        t = self._twin.data.time
        if t > self._t:
            q_new = self._quantised()
            dt = t - self._t
            c = 1.0 - math.exp(-self._wc * dt)  # first-order filter on the differenced positions
            self._qd_est = [v + c * ((q1 - q0) / dt - v) for v, q1, q0 in zip(self._qd_est, q_new, self._q_meas)]
            self._q_meas = q_new
            self._t = t
        return self._t, self._q_meas, self._qd_est

    def read(self) -> JointState:
        t, q, qd = self.read_lists()
        return JointState(t, np.array(q), np.array(qd))

    def _check(self, x, what: str) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self._n,):
            raise ValueError(f"expected {self._n} {what} for {self.joint_names}, got shape {x.shape}")
        # math.isfinite over a few floats is cheaper than np.isfinite(x).all()
        if not all(map(math.isfinite, x.tolist())):
            raise ValueError(f"non-finite {what} for {self.joint_names}")
        return x

    def _gain_key(self, k) -> tuple:
        if type(k) is np.ndarray and k.shape == (self._n,):
            return tuple(k.tolist())
        return tuple(np.broadcast_to(k, (self._n,)).tolist())

    def _set_servo_gains(self, kp, kd) -> None:
        key = (self._gain_key(kp), self._gain_key(kd))
        if key != self._servo_gains:
            self._apply_servo_gains(key)

    def _apply_servo_gains(self, key: tuple) -> None:
        m = self._twin.model
        m.actuator_gainprm[self._servo_p, 0] = key[0]
        m.actuator_biasprm[self._servo_p, 1] = [-k for k in key[0]]
        m.actuator_gainprm[self._servo_d, 0] = key[1]
        m.actuator_biasprm[self._servo_d, 2] = [-k for k in key[1]]
        self._servo_gains = key

    def command(self, tau) -> None:
        tau = self._check(tau, "torques")
        self._ctrl_all[self._ctrl] = clip(tau, self._neg_limit, self.torque_limit)
        if self._servo_p is not None:
            self._set_servo_gains(0.0, 0.0)

    def command_servo(self, q_d, qd_d, kp, kd, tau_ff=None) -> None:
        """Low-level PD at every physics step: tau = tau_ff - kp (q - q_d) - kd (qd - qd_d)."""
        if self._servo_p is None:
            raise ValueError(f"{self.joint_names} have no low-level servo; use command()")
        q_d, qd_d = self._check(q_d, "set points"), self._check(qd_d, "set-point rates")
        ff = None if tau_ff is None else self._check(tau_ff, "torques").tolist()
        self.servo_lists(q_d.tolist(), qd_d.tolist(), (self._gain_key(kp), self._gain_key(kd)), ff)

    def servo_lists(self, q_d: list, qd_d: list, gains: tuple, tau_ff: list | None) -> None:
        """``command_servo`` for set points already checked, as lists of floats,
        with the gains as their key ``(kp per joint, kd per joint)``, tuples of
        floats (wrappers such as ``ErroneousGimbal`` keep theirs converted)."""
        if self._servo_p is None:
            raise ValueError(f"{self.joint_names} have no low-level servo; use command()")
        n = self._n
        if len(q_d) != n or len(qd_d) != n or (tau_ff is not None and len(tau_ff) != n):
            raise ValueError(f"expected {n} set points, rates and torques for {self.joint_names}")
        if not all(map(math.isfinite, q_d + qd_d)):  # e.g. a wrapper's scaling overflowed
            raise ValueError(f"non-finite set points for {self.joint_names}")
        if tau_ff is not None and not all(map(math.isfinite, tau_ff)):
            raise ValueError(f"non-finite torques for {self.joint_names}")
        if gains != self._servo_gains:
            self._apply_servo_gains(gains)
        ctrl = self._ctrl_all
        for (ip, iv), x, xd in zip(self._servo_i, q_d, qd_d):
            ctrl[ip] = x
            ctrl[iv] = xd
        if tau_ff is None:
            ctrl[self._ctrl] = 0.0
        else:
            # clip(tau, -limit, limit) per joint as np.minimum(np.maximum(...)) picks
            # (x unless past a limit); comparisons: a tenth of builtin min/max's cost
            for i, x, m in zip(self._ctrl_i, tau_ff, self._lim):
                x = -m if x < -m else x
                ctrl[i] = m if x > m else x

    # ground truth for experiments and tests (not for the control stack)
    def true_q(self) -> np.ndarray:
        return self._twin.data.qpos[self._qpos].copy()

    def true_qd(self) -> np.ndarray:
        return self._twin.data.qvel[self._qvel].copy()

    def set_q(self, q) -> None:
        """Place the joints (initial conditions), at rest (the arm's cables stretched by
        what holds the links there: ``Twin.settle_cables``)."""
        self._twin.data.qpos[self._qpos] = q
        self._twin.data.qvel[self._qvel] = 0.0
        self._settle()
        self.reset_sensors()


class SimulationUnstable(RuntimeError):
    """MuJoCo found a non-finite or huge position, velocity or acceleration (its ``mjWARN_BADQPOS``,
    ``BADQVEL``, ``BADQACC``), as where the model is stiffer than its step can integrate. MuJoCo then
    resets the state and steps on from time 0, so a run that went on would restart its toss for ever."""


#: MuJoCo's warnings for a diverging state, with what each found
_DIVERGED = tuple((int(getattr(mujoco.mjtWarning, f"mjWARN_BAD{k}")), what) for k, what in
                  (("QPOS", "position"), ("QVEL", "velocity"), ("QACC", "acceleration")))


class Twin:
    """The lab in MuJoCo, one physics step per low-level servo period (2.2)."""

    def __init__(self, config: Config = DEFAULT, model: mujoco.MjModel | None = None):
        self.config = config
        self.model = model if model is not None else load_model(cable=config.wam_cable)
        expected_dt = config.rates.physics_dt
        if abs(self.model.opt.timestep - expected_dt) > 1e-12:
            raise ValueError(f"scene timestep {self.model.opt.timestep} s differs from the servo period {expected_dt} s")
        self.data = mujoco.MjData(self.model)
        self._diverged = tuple((self.data.warning[k], what) for k, what in _DIVERGED)  # live views of the counters
        self._poses: mujoco.MjData | None = None  # poses_now's scratch copy
        self.ix = SceneIndex(self.model)
        self.thrower: ThrowerActor | None = None
        self.loop = MultiRateLoop(self.step_physics, config.rates, advance=self.advance)
        ix = self.ix
        wam_res = np.array(config.wam.joint_resolution)
        enc = np.full(2, config.feg.encoder_resolution)
        self.arm = TwinJointDevice(self, NAMES.wam_joints, ix.wam_qpos, ix.wam_qvel, ix.wam_ctrl, SensorModel(wam_res),
                                   sensor_qpos_idx=ix.wam_sensor_qpos, settle=self.settle_cables)
        self.hand = TwinJointDevice(
            self, NAMES.talon_joints, ix.talon_qpos, ix.talon_qvel, ix.talon_ctrl,
            SensorModel(np.full(3, config.feg.encoder_resolution)), ix.talon_servo_p, ix.talon_servo_d,
        )
        self.gimbals = tuple(
            TwinJointDevice(self, NAMES.feg_joints[i], ix.feg_qpos[i], ix.feg_qvel[i], ix.feg_ctrl[i],
                            SensorModel(enc), ix.feg_servo_p[i], ix.feg_servo_d[i])
            for i in range(2)
        )
        self._devices = (self.arm, self.hand, *self.gimbals)
        self.reset()

    @property
    def dt(self) -> float:
        return self.model.opt.timestep

    @property
    def time(self) -> float:
        return self.data.time

    def reset(self, wam_q=WAM_HOME, talon_q=TALON_OPEN) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.ix.wam_qpos] = wam_q
        self.data.qpos[self.ix.talon_qpos] = talon_q
        if self.thrower is not None:
            self.thrower.released = False
            self.thrower.apply(self.data, 0.0)
        self.settle_cables()
        for dev in self._devices:
            dev.reset_sensors()
        self.loop.tick = 0

    def settle_cables(self) -> None:
        """Set each WAM rotor (a cable-driven arm, ``sim.wam_cable``) where its cable, stretched,
        holds its link still against gravity as the links are now, at rest: rotor = link +
        tau/k, tau the joint torque that holds the arm (``qfrc_bias`` at rest), so that the twin
        starts in equilibrium. Then ``mj_forward``. A rigid arm only gets the ``mj_forward``."""
        m, d, ix = self.model, self.data, self.ix
        if ix.wam_cable:
            d.qvel[ix.wam_qvel] = 0.0
            d.qvel[ix.wam_sensor_qvel] = 0.0
            d.qpos[ix.wam_rotor_qpos] = d.qpos[ix.wam_qpos]
            mujoco.mj_forward(m, d)
            k = m.tendon_stiffness[ix.wam_cable_tendons]
            d.qpos[ix.wam_rotor_qpos] = d.qpos[ix.wam_qpos] + d.qfrc_bias[ix.wam_qvel] / k
        mujoco.mj_forward(m, d)

    def set_toss(self, toss: Toss) -> None:
        """Put the ball in the thrower's hand for this toss (time restarts at 0)."""
        self.thrower = ThrowerActor(toss, self.ix)
        self.thrower.apply(self.data, self.time)
        mujoco.mj_forward(self.model, self.data)

    def step_physics(self) -> None:
        """Advance one physics step (one 2 kHz servo period)."""
        self.advance(1)

    def advance(self, n: int) -> None:
        """Advance ``n`` physics steps; in one call to MuJoCo when nothing in
        the world needs a hand between steps (the thrower's swing does)."""
        if self.thrower is not None and self.thrower.active(self.data.time):
            for _ in range(n):
                self.thrower.apply(self.data, self.data.time)
                mujoco.mj_step(self.model, self.data)
        else:
            mujoco.mj_step(self.model, self.data, n)
        for warning, what in self._diverged:
            if warning.number:
                raise SimulationUnstable(f"the physics went unstable (a non-finite or huge {what} at degree of "
                                         f"freedom {warning.lastinfo}; MuJoCo reset the state)")

    # ground truth, for experiments, logging and tests
    def ball_position(self) -> np.ndarray:
        qa = self.ix.ball_qpos
        return self.data.qpos[qa : qa + 3].copy()

    def ball_velocity(self) -> np.ndarray:
        va = self.ix.ball_qvel
        return self.data.qvel[va : va + 3].copy()

    def world_to_wam(self, p_world) -> np.ndarray:
        return self.config.room.world_to_wam(p_world)

    def world_to_feg(self, p_world) -> np.ndarray:
        return self.config.room.world_to_feg(p_world)

    def poses_now(self) -> mujoco.MjData:
        """A scratch copy of the state whose body, geom and site poses are those of the present
        joint angles. After ``mj_step`` the poses in ``data`` are still those of the state before
        the step (MuJoCo computes them before it integrates), one step (0.5 ms) behind ``qpos``:
        a hand moving at 3 m/s is then 1.5 mm from where its site says. Only the positions are
        brought up to date (``mj_kinematics``); the scratch copy is reused by the next call."""
        if self._poses is None:
            self._poses = mujoco.MjData(self.model)
        s, d = self._poses, self.data
        s.qpos[:] = d.qpos
        s.mocap_pos[:] = d.mocap_pos
        s.mocap_quat[:] = d.mocap_quat
        mujoco.mj_kinematics(self.model, s)
        return s

    def endpoint_world(self) -> np.ndarray:
        """The arm's end point (world frame) at the present joint angles (``poses_now``)."""
        return self.poses_now().site_xpos[self.ix.wam_endpoint_site].copy()
