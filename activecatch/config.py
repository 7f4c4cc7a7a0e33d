"""One source of truth for the twin's and the stack's parameters.

Every number here is SI and names where it comes from: a thesis section or
figure (Hong 1995, ``shared/spec/thesis-hong-1995.md``), a named public source,
or "choose" where the thesis gives none and the project picked a value
(documented in ``activecatch/models/README.md``).

Frames used across the project:

* ``world``: on the floor (z = 0) straight below the WAM base; x points
  from the arm toward the thrower's side of the room (where the eyes look), z up.
* ``wam``: DH frame 0 of Table B.1, at the shoulder (the intersection of
  joints 1 and 2), z up. It is turned half a turn about z from the world, so
  the thrower stands on the WAM frame's -x side: with Table B.1's signs and
  Barrett's joint ranges (J4 -0.9...3.1 rad) the arm reaches out toward -x,
  fingers first, in mid-range postures (see models/README.md).
* ``feg``: origin at the mid-point of the stereo baseline, x along the
  baseline toward camera 1, y forward (the cameras' line of sight at home),
  z up (Fig. 3-7, ERRATA on eqs. 3.20-3.25).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

GRAVITY = 9.81  # m/s^2, the value the thesis uses (4.2.2)
#: WAM joint angles of the ready pose between catches (choose; ``sim.twin.WAM_HOME``): the upper
#: arm leans toward the thrower and the open hand points at the thrower, 0.6 m out and 0.3 m above
#: the shoulder, all joints mid-range.
WAM_HOME_Q = (0.0, 0.4, 0.0, 1.6)


@dataclass(frozen=True)
class Rates:
    """Block rates of the VMEbus system (2.2) and cameras (2.1.2)."""

    servo_hz: float = 2000.0  # low-level PD for FEGs and Talon (2.2); also the physics step
    eye_control_hz: float = 400.0  # FEG adaptive control and trajectories (2.2)
    arm_control_hz: float = 200.0  # WAM trajectory, adaptation, control, kinematics (2.2)
    camera_hz: float = 60.0  # NTSC field rate, both cameras externally synchronised (2.1.2, 4.2.2)

    @property
    def physics_dt(self) -> float:
        return 1.0 / self.servo_hz


@dataclass(frozen=True)
class CameraModel:
    """Pin-hole model of one FEG camera as the vision board sees it.

    The board digitises one interlaced field (half of the CCD's lines) at about
    256 columns (2.3), so images are 256 x 240. The 50 mm lens gives about
    +/-5 degrees horizontally (2.1.2). The 4:3 CCD sampled 256 x 240 has pixels
    1.25 times wider than tall, so the vertical focal length in pixels is
    1.25 times the horizontal one.
    """

    width: int = 256
    height: int = 240
    half_fov_x_rad: float = math.radians(5.0)
    pixel_aspect: float = (4.0 / 3.0) * 240.0 / 256.0  # pixel width / height

    @property
    def fx(self) -> float:
        """Horizontal focal length in pixels."""
        return (self.width / 2.0) / math.tan(self.half_fov_x_rad)

    @property
    def fy(self) -> float:
        """Vertical focal length in pixels."""
        return self.fx * self.pixel_aspect

    @property
    def cx(self) -> float:
        return (self.width - 1) / 2.0

    @property
    def cy(self) -> float:
        return (self.height - 1) / 2.0


@dataclass(frozen=True)
class RoomLayout:
    """Where things stand in the lab (Fig. 2-1, 3.2.2, 5)."""

    feg_height: float = 2.13  # ceiling rafter ~7 ft above the floor (Fig. 2-1)
    feg_behind_wam: float = 0.91  # ~3 ft behind the WAM base (Fig. 2-1)
    half_baseline: float = 0.41275  # D; baseline 2D = 0.8255 m (3.2.2)
    # choose: height of DH frame 0 (the shoulder) above the floor. Inferred from
    # Table 5.1 (ball at z = 0.428 m in the WAM frame just after a release at
    # about waist height, ~1.0 m) and the need to reach the foam floor (3.5).
    wam_base_height: float = 0.60
    ceiling_height: float = 2.60  # choose: room ceiling above the rafter
    thrower_distance_range: tuple[float, float] = (1.5, 2.5)  # from the WAM base (5)

    # choose: yaw of the WAM base frame in the world (see the module docstring)
    wam_yaw: float = math.pi

    @property
    def p_world_wam(self) -> np.ndarray:
        """Position of the WAM base frame in the world frame."""
        return np.array([0.0, 0.0, self.wam_base_height])

    @property
    def R_world_wam(self) -> np.ndarray:
        """Rotation of the WAM base frame in the world (a yaw about z)."""
        c, s = math.cos(self.wam_yaw), math.sin(self.wam_yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def world_to_wam(self, p_world) -> np.ndarray:
        """Points (..., 3) from the world frame to the WAM base frame."""
        return (np.asarray(p_world, float) - self.p_world_wam) @ self.R_world_wam

    def wam_to_world(self, p_wam) -> np.ndarray:
        return np.asarray(p_wam, float) @ self.R_world_wam.T + self.p_world_wam

    def world_to_feg(self, p_world) -> np.ndarray:
        """Points (..., 3) from the world frame to the FEG frame."""
        return (np.asarray(p_world, float) - self.p_world_feg) @ self.R_world_feg

    @property
    def p_world_feg(self) -> np.ndarray:
        """Position of the FEG frame origin (mid-baseline) in the world frame."""
        return np.array([-self.feg_behind_wam, 0.0, self.feg_height])

    @property
    def R_world_feg(self) -> np.ndarray:
        """Rotation of the FEG frame in the world: FEG y (forward) is world +x,
        FEG x (toward camera 1) is world -y."""
        return np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class BallModel:
    """The fluorescent-orange ball (5, NUMBERS.md: "a 6.5 cm, 57 g ball fits the hand")."""

    radius: float = 0.0325  # a tennis-ball-sized sphere, 6.5 cm across
    mass: float = 0.057  # tennis ball mass (ITF rules: 56.0-59.4 g)
    drag_coefficient: float = 0.5  # sphere at Re ~ 1e4-1e5 (tennis ball ~0.5-0.6)
    air_density: float = 1.204  # kg/m^3, dry air at 20 C
    air_viscosity: float = 1.81e-5  # Pa s, air at 20 C


@dataclass(frozen=True)
class WamLimits:
    """WAM joint limits (Barrett WAM User's Manual D1001, Table 6) and drive."""

    lower: tuple[float, ...] = (-2.6, -2.0, -2.8, -0.9)
    upper: tuple[float, ...] = (2.6, 2.0, 2.8, 3.1)
    motor_peak_torque: float = 1.5  # N m per motor (2.1.1)
    # choose within the thesis's 1:20-1:30 two-stage cable reductions (2.1.1)
    gear_ratio: tuple[float, ...] = (30.0, 30.0, 25.0, 20.0)
    # motors acting on each joint: the second axis is driven through a
    # differential (2.1.1) by two motors (on the Barrett WAM, M2 and M3 drive J2
    # and J3 together), so both can push J2
    motors_per_joint: tuple[int, ...] = (1, 2, 1, 1)
    resolver_bits: int = 12  # 12-bit resolvers on the motors (2.1.1)

    @property
    def peak_joint_torque(self) -> tuple[float, ...]:
        return tuple(self.motor_peak_torque * n * k for n, k in zip(self.gear_ratio, self.motors_per_joint))

    @property
    def joint_resolution(self) -> tuple[float, ...]:
        """Joint-angle quantum of a motor-side resolver seen through the reduction."""
        return tuple(2.0 * math.pi / (2**self.resolver_bits) / n for n in self.gear_ratio)


@dataclass(frozen=True)
class CableDrive:
    """The arm's four cable transmissions, as springs between motor and link (``sim.wam_cable``:
    the model, and where its magnitudes come from); ``locked_rotor_hz=None``: a rigid arm."""

    locked_rotor_hz: tuple[float, ...] | None = None
    damping_ratio: float = 0.05  # choose (sim.wam_cable)
    # each motor's drive (rotor, pulleys, cable drum) at the motor, kg m^2: Barrett's WAM motors
    # M1-M4 (1.49 N m continuous, the thesis's 1.5 N m class), WAM Inertial Specifications AC-02
    drive_inertia: tuple[float, ...] = (1.1631e-4, 1.1831e-4, 1.1831e-4, 1.0686e-4)

    def __post_init__(self) -> None:
        f = self.locked_rotor_hz
        if f is not None:
            if len(f) != 4 or not all(math.isfinite(x) and x > 0.0 for x in f):
                raise ValueError(f"locked_rotor_hz must be 4 positive frequencies (Hz), got {f!r}")
        if not (math.isfinite(self.damping_ratio) and self.damping_ratio >= 0.0):
            raise ValueError(f"damping_ratio must be finite and >= 0, got {self.damping_ratio!r}")
        if len(self.drive_inertia) != 4 or not all(math.isfinite(x) and x > 0.0 for x in self.drive_inertia):
            raise ValueError(f"drive_inertia must be 4 positive inertias (kg m^2), got {self.drive_inertia!r}")

    @classmethod
    def uniform(cls, hz: float | None, damping_ratio: float = 0.05) -> "CableDrive":
        """Every joint's locked-rotor mode at ``hz`` (None: rigid)."""
        if hz is None:
            return cls(None, damping_ratio)
        try:
            f = float(hz)
        except (TypeError, ValueError):
            raise ValueError(f"cable frequency must be a number of Hz, got {hz!r}") from None
        return cls((f,) * 4, damping_ratio)

    @property
    def rigid(self) -> bool:
        return self.locked_rotor_hz is None

    def rotor_inertia(self, wam: "WamLimits") -> np.ndarray:
        """Each joint's rotor inertia seen at the joint (kg m^2): its motors' drive inertia times the
        reduction squared (J2's two motors through the shoulder differential, ``motors_per_joint``)."""
        n, motors = np.asarray(wam.gear_ratio, float), np.asarray(wam.motors_per_joint, float)
        return np.asarray(self.drive_inertia, float) * n**2 * motors

    def stiffness_damping(self, link_inertia) -> tuple[np.ndarray, np.ndarray]:
        """(k, c) per joint (N m/rad, N m s/rad) for the link-side inertias ``link_inertia`` (kg m^2)."""
        inertia = np.asarray(link_inertia, dtype=float)
        w = 2.0 * math.pi * np.asarray(self.locked_rotor_hz, dtype=float)
        k = inertia * w**2
        return k, 2.0 * self.damping_ratio * np.sqrt(k * inertia)


@dataclass(frozen=True)
class TalonLimits:
    """The Talon hand (2.1.3)."""

    forearm_range: float = math.radians(90.0)  # +/-90 deg
    forearm_speed: float = math.radians(180.0) / 0.25  # 180 deg in < 0.3 s (choose 0.25 s)
    finger_open: float = math.radians(70.0)  # each finger opens ~70 deg from closed
    finger_close_time: float = 0.33  # fully open to closed (2.1.3, 4.6)

    @property
    def finger_speed(self) -> float:
        return self.finger_open / self.finger_close_time


@dataclass(frozen=True)
class FegLimits:
    """Fast Eye Gimbals (2.1.2, 3.1)."""

    tilt_range: float = math.radians(90.0)  # first axis +/-90 deg
    pan_range: float = math.radians(45.0)  # second axis +/-45 deg
    camera_mass: float = 0.45  # ~1 lb camera and lens (2.1.2)
    # choose: encoder quantum at the joint (must be well below the 0.001 rad homing, 3.2.1)
    encoder_resolution: float = 2.0 * math.pi / 65536.0


@dataclass(frozen=True)
class Config:
    rates: Rates = field(default_factory=Rates)
    camera: CameraModel = field(default_factory=CameraModel)
    room: RoomLayout = field(default_factory=RoomLayout)
    ball: BallModel = field(default_factory=BallModel)
    wam: WamLimits = field(default_factory=WamLimits)
    wam_cable: CableDrive = field(default_factory=CableDrive)  # rigid unless given (sim.wam_cable)
    talon: TalonLimits = field(default_factory=TalonLimits)
    feg: FegLimits = field(default_factory=FegLimits)


DEFAULT = Config()
