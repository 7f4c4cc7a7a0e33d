"""The eyes' error model in the twin (3.2.1, 3.2.4, A.4).

The thesis names three sources of error in the eyes' coordinates (3.2.4):

* a homing (zero) error per joint: homing against the joint limits repeats to
  0.003 rad, 0.001 rad after the calibration squares (3.2.1);
* a gear-ratio error per joint: the software's ratio differs slightly from the
  real one (3.2.4: "small errors in gear ratio"). Not quantified in the thesis;
  chosen here as up to +/-0.2 % (``GEAR_ERROR_MAX``);
* the camera's focal point off the gimbal's centre of rotation (3.2.4, A.4).
  Not quantified either; chosen here as up to +/-5 mm on each cam-frame axis
  (``MOUNT_OFFSET_MAX``).

and, for the calibration experiment (3.3.1's mounting assumption broken), an
optional misalignment of each gimbal's mount: a small rotation of its base.

Encoder model (project decision, one form throughout): with ``z`` the zero
error and ``g`` the gear-ratio error of a joint,

    q_reported = (q_true - z) / (1 + g),      q_true = z + (1 + g) q_reported.

The same ratio error scales the torque: the software converts a joint torque
to motor current with its ratio, so a commanded ``tau`` reaches the joint as
``tau / (1 + g)``; and the velocity estimate is reported as ``qd / (1 + g)``.

``apply_feg_errors(twin, errors)`` moves the MuJoCo cameras off the centres of
rotation (``model.cam_pos`` of ``feg1_cam``/``feg2_cam``), turns the mounts
(``model.body_quat`` of ``feg1_mount``/``feg2_mount``), and returns the two
gimbals wrapped in :class:`ErroneousGimbal`, which the control stack then uses
instead of ``twin.gimbals``. ``twin.py`` is untouched; ``twin.gimbals`` stay the
error-free devices (ground truth).

Joint order everywhere: ``q_feg = (theta1, theta2, theta3, theta4)`` = camera 1
(tilt, pan), camera 2 (tilt, pan). Mount offsets are in the cam frame of
:mod:`activecatch.geometry.gimbal` (x right, y down, z forward), the form
``stereo.compensate_focal_points`` takes. Misalignments are rotation vectors
(rad) in the FEG frame about each gimbal's centre of rotation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from activecatch.geometry.gimbal import R_BODY_CAM
from activecatch.hw.interfaces import JointState

#: Homing repeatability to the joint limits, rad (3.2.1): the zero error range.
ZERO_ERROR_RANGE = (0.001, 0.003)
#: Largest gear-ratio error, fraction (choose; 3.2.4 gives none).
GEAR_ERROR_MAX = 0.002
#: Largest focal-point offset per cam-frame axis, m (choose; A.4 gives none).
MOUNT_OFFSET_MAX = 0.005

MOUNT_BODIES = ("feg1_mount", "feg2_mount")
CAMERA_NAMES = ("feg1_cam", "feg2_cam")


def _arr(v, shape, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite")
    return a.copy()


@dataclass(frozen=True)
class FegErrors:
    """Error parameters of both eyes (3.2.1, 3.2.4, A.4).

    zero_error: (4,) rad, per joint theta1..theta4 (q_reported = (q_true - z)/(1 + g)).
    gear_error: (4,) fraction g per joint, > -1.
    mount_offsets: (2, 3) m, each camera's focal point from its centre of rotation, cam frame.
    misalignment: (2, 3) rad, rotation vector of each gimbal's mount in the FEG frame.
    """

    zero_error: np.ndarray = field(default_factory=lambda: np.zeros(4))
    gear_error: np.ndarray = field(default_factory=lambda: np.zeros(4))
    mount_offsets: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))
    misalignment: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))

    def __post_init__(self) -> None:
        object.__setattr__(self, "zero_error", _arr(self.zero_error, (4,), "zero_error"))
        object.__setattr__(self, "gear_error", _arr(self.gear_error, (4,), "gear_error"))
        object.__setattr__(self, "mount_offsets", _arr(self.mount_offsets, (2, 3), "mount_offsets"))
        object.__setattr__(self, "misalignment", _arr(self.misalignment, (2, 3), "misalignment"))
        if np.any(self.gear_error <= -1.0):
            raise ValueError("gear_error must be > -1 (a ratio factor 1 + g > 0)")
        for a in (self.zero_error, self.gear_error, self.mount_offsets, self.misalignment):
            a.setflags(write=False)

    # ------------------------------------------------------------ construction

    @classmethod
    def none(cls) -> "FegErrors":
        """No errors: the ideal eyes (reported = true, focal points at the centres)."""
        return cls()

    @classmethod
    def sample(
        cls,
        rng: np.random.Generator,
        zero_range: tuple[float, float] = ZERO_ERROR_RANGE,
        gear_max: float = GEAR_ERROR_MAX,
        offset_max: float = MOUNT_OFFSET_MAX,
        misalignment=None,
    ) -> "FegErrors":
        """Draw errors: |zero| uniform in ``zero_range`` with a random sign, gear uniform in
        +/-``gear_max``, offsets uniform in +/-``offset_max`` per axis; ``misalignment``
        (2, 3) is given, not drawn (None: none)."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError("rng must be a numpy.random.Generator")
        lo, hi = zero_range
        if not (0.0 <= lo <= hi):
            raise ValueError(f"zero_range must satisfy 0 <= low <= high, got {zero_range}")
        if gear_max < 0 or offset_max < 0:
            raise ValueError("gear_max and offset_max must be >= 0")
        zero = rng.uniform(lo, hi, 4) * rng.choice([-1.0, 1.0], 4)
        gear = rng.uniform(-gear_max, gear_max, 4)
        offsets = rng.uniform(-offset_max, offset_max, (2, 3))
        mis = np.zeros((2, 3)) if misalignment is None else misalignment
        return cls(zero, gear, offsets, mis)

    def with_(self, **changes) -> "FegErrors":
        """A copy with some fields replaced (e.g. ``misalignment=...``)."""
        d = dict(zero_error=self.zero_error, gear_error=self.gear_error,
                 mount_offsets=self.mount_offsets, misalignment=self.misalignment)
        d.update(changes)
        return FegErrors(**d)

    # ------------------------------------------------------------ the encoder model

    def reported_from_true(self, q_true) -> np.ndarray:
        """q_reported = (q_true - z) / (1 + g), all four joints."""
        q = _arr(q_true, (4,), "q_true")
        return (q - self.zero_error) / (1.0 + self.gear_error)

    def true_from_reported(self, q_reported) -> np.ndarray:
        """q_true = z + (1 + g) q_reported, all four joints."""
        q = _arr(q_reported, (4,), "q_reported")
        return self.zero_error + (1.0 + self.gear_error) * q

    def mount_offsets_pair(self) -> tuple[np.ndarray, np.ndarray]:
        """(d1, d2) in the form ``stereo.compensate_focal_points`` takes."""
        return self.mount_offsets[0].copy(), self.mount_offsets[1].copy()

    def to_dict(self) -> dict:
        return {
            "zero_error_rad": self.zero_error.tolist(),
            "gear_error": self.gear_error.tolist(),
            "mount_offsets_cam_m": self.mount_offsets.tolist(),
            "misalignment_rotvec_feg_rad": self.misalignment.tolist(),
            "encoder_model": "q_reported = (q_true - zero_error) / (1 + gear_error)",
            "joint_order": "theta1 (cam 1 tilt), theta2 (cam 1 pan), theta3 (cam 2 tilt), theta4 (cam 2 pan)",
        }


class ErroneousGimbal:
    """One twin gimbal seen through wrong encoder zeros and gear ratios (a ``hw.Gimbal``).

    ``read()`` reports (q_true - z)/(1 + g) and qd/(1 + g); ``command(tau)``
    applies tau/(1 + g) at the joint. ``true_q``/``set_q`` stay in true joint
    angles (ground truth for experiments); ``set_reported_q`` places the joints
    where the encoders will read the given angles.
    """

    def __init__(self, inner, zero_error, gear_error):
        self._inner = inner
        self.zero_error = _arr(zero_error, (2,), "zero_error")
        self.gear_error = _arr(gear_error, (2,), "gear_error")
        if np.any(self.gear_error <= -1.0):
            raise ValueError("gear_error must be > -1")
        self._k = 1.0 + self.gear_error
        self.joint_names = inner.joint_names
        self.torque_limit = np.asarray(inner.torque_limit, float).copy()
        # the 400 Hz read and servo command in plain floats per joint when the
        # inner device offers them (the twin's does): numpy's per-call overhead
        # dominates for two joints; same arithmetic, element by element
        self._z_list, self._k_list = self.zero_error.tolist(), self._k.tolist()
        self._fast = hasattr(inner, "read_lists") and hasattr(inner, "servo_lists")

    @property
    def inner(self):
        return self._inner

    def reported_from_true(self, q_true) -> np.ndarray:
        return (np.asarray(q_true, float) - self.zero_error) / self._k

    def true_from_reported(self, q_reported) -> np.ndarray:
        return self.zero_error + self._k * np.asarray(q_reported, float)

    def read(self) -> JointState:
        if self._fast:
            t, q, qd = self._inner.read_lists()
            z, k = self._z_list, self._k_list
            return JointState(t, np.array([(q[0] - z[0]) / k[0], (q[1] - z[1]) / k[1]]),
                              np.array([qd[0] / k[0], qd[1] / k[1]]))
        s = self._inner.read()
        return JointState(s.t, (s.q - self.zero_error) / self._k, s.qd / self._k)

    def command(self, tau) -> None:
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (2,):
            raise ValueError(f"expected 2 torques for {self.joint_names}, got shape {tau.shape}")
        self._inner.command(tau / self._k)

    def command_servo(self, q_d, qd_d, kp, kd, tau_ff=None) -> None:
        """The low-level PD in reported units, tau = tau_ff - kp (q_rep - q_d) - kd (qd_rep - qd_d),
        mapped to the joint: set points z + (1 + g) q_d and (1 + g) qd_d, gains kp/(1 + g)^2,
        kd/(1 + g)^2, feed-forward tau_ff/(1 + g) (the torque reaches the joint divided by 1 + g)."""
        if not hasattr(self._inner, "command_servo"):
            raise ValueError(f"{self.joint_names} have no low-level servo; use command()")
        q_d = np.asarray(q_d, dtype=float)
        qd_d = np.asarray(qd_d, dtype=float)
        if q_d.shape != (2,) or qd_d.shape != (2,):
            raise ValueError(f"q_d and qd_d must have shape (2,), got {q_d.shape} and {qd_d.shape}")
        key = (_gain_key(kp), _gain_key(kd))
        if key != getattr(self, "_gain_key", None):  # the gains rarely change: convert once
            k2 = self._k**2
            self._gains = (np.broadcast_to(np.asarray(kp, float), (2,)) / k2,
                           np.broadcast_to(np.asarray(kd, float), (2,)) / k2)
            self._gains_key = (tuple(self._gains[0].tolist()), tuple(self._gains[1].tolist()))
            self._gain_key = key
        if not self._fast:
            ff = None if tau_ff is None else np.asarray(tau_ff, dtype=float) / self._k
            self._inner.command_servo(self.zero_error + self._k * q_d, self._k * qd_d, *self._gains, ff)
            return
        z, k = self._z_list, self._k_list
        (q1, q2), (w1, w2) = q_d.tolist(), qd_d.tolist()
        if tau_ff is None:
            ff = None
        else:
            ff = np.asarray(tau_ff, dtype=float)
            if ff.shape != (2,):
                raise ValueError(f"expected 2 torques for {self.joint_names}, got shape {ff.shape}")
            f1, f2 = ff.tolist()
            ff = [f1 / k[0], f2 / k[1]]
        self._inner.servo_lists([z[0] + k[0] * q1, z[1] + k[1] * q2], [k[0] * w1, k[1] * w2], self._gains_key, ff)

    def true_q(self) -> np.ndarray:
        return self._inner.true_q()

    def set_q(self, q_true) -> None:
        self._inner.set_q(q_true)

    def set_reported_q(self, q_reported) -> None:
        self._inner.set_q(self.true_from_reported(_arr(q_reported, (2,), "q_reported")))


def _gain_key(k):
    """A servo gain (a scalar or per-joint values) as a hashable value to compare with the last."""
    if type(k) is tuple:  # the eyes' own gains (EyeParams.kp/kd): the key as it is
        return k
    return k if np.isscalar(k) else tuple(np.asarray(k, float).tolist())


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise ValueError(f"the twin's model has no {kind.name.removeprefix('mjOBJ_').lower()} {name!r}")
    return i


def apply_feg_errors(twin, errors: FegErrors) -> tuple[ErroneousGimbal, ErroneousGimbal]:
    """Put ``errors`` into ``twin``'s model and return its gimbals as the stack sees them.

    The scene places each focal point at its centre of rotation and each mount
    parallel to the FEG frame (models/feg.xml, scene.xml); this sets them
    absolutely: ``cam_pos = R_BODY_CAM @ d`` (the offset in the camera link's
    frame) and ``body_quat`` of the mount = the misalignment rotation (the
    mount's parent, ``feg_frame``, has the FEG frame's axes). Calling it again
    replaces the previous errors. Returns the wrapped (camera 1, camera 2) gimbals.
    """
    if not isinstance(errors, FegErrors):
        raise ValueError("errors must be a FegErrors")
    m = twin.model
    for k in range(2):
        cam = _id(m, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA_NAMES[k])
        m.cam_pos[cam] = R_BODY_CAM @ errors.mount_offsets[k]
        body = _id(m, mujoco.mjtObj.mjOBJ_BODY, MOUNT_BODIES[k])
        x, y, z, w = Rotation.from_rotvec(np.array(errors.misalignment[k])).as_quat()
        m.body_quat[body] = [w, x, y, z]
    mujoco.mj_forward(m, twin.data)
    for g in twin.gimbals:
        g.reset_sensors()
    return tuple(
        ErroneousGimbal(twin.gimbals[k], errors.zero_error[2 * k : 2 * k + 2], errors.gear_error[2 * k : 2 * k + 2])
        for k in range(2)
    )


def pitch_misalignment(camera: int, angle: float) -> np.ndarray:
    """(2, 3) misalignment with one gimbal's mount pitched by ``angle`` rad about the baseline (FEG x).

    The calibration experiment's "one eye 1 deg off parallel": that camera's
    line of sight at home is tilted by ``angle`` while the pair's tilt axes stay
    collinear, so eqs. 3.20-3.22 (mean tilt) see the world turned by angle/2
    about the baseline: a rigid error the one-DOF fit of 3.3.2 cannot absorb.
    """
    if camera not in (1, 2):
        raise ValueError(f"camera must be 1 or 2, got {camera!r}")
    mis = np.zeros((2, 3))
    mis[camera - 1, 0] = float(angle)
    return mis
