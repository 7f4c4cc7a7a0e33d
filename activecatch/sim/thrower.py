"""A seeded model of a person tossing the ball under-hand (chapter 5, 4.2.1).

The thesis's tosses came "from random locations approximately 1.5-2.5 meters
distant from the base of the WAM" (5), under-hand, taking about 0.5 s to reach
the hand (5, 5.3.1). The toss trigger of 4.2.1 keys on the thrower's
back-swing, so the ball here is carried by a moving hand through a back-swing
and a forward swing before it is released, and the hand follows through.

The distribution (every draw from one ``numpy.random.Generator``):

* thrower: distance ``r ~ U(1.5, 2.5)`` m from the WAM base axis, azimuth
  ``U(-35, 35)`` deg about world +x (where the eyes look, Fig. 2-1);
* release: ``r`` and azimuth as above, height ``N(1.0, 0.05)`` m above the
  floor (waist height), clipped to [0.85, 1.15];
* aim: the person aims at a point of the arm's catchable region (4.4.1):
  radius ``U(0.35, 0.75)`` m from the base axis, azimuth within +/-60 deg of
  the thrower's, height ``U(-0.20, 0.40)`` m in the WAM frame; the person lets
  go with the arm ``U(30, 36)`` deg ahead of the low point of the swing (a
  consistent release, the assumption behind the trigger of 4.2.1) and the
  ball leaves along the arc, so the flight time ``T`` to the aim point is the
  one that gives that elevation (aim points needing ``T`` outside
  ``(0.40, 0.70)`` s are drawn again); the aim allows for air drag (a
  practised thrower), not for spin;
* execution spread: speed x ``(1 + N(0, 0.02))``, direction turned by
  ``N(0, 1 deg)`` in azimuth and elevation;
* spin: back-spin ``U(0, 15)`` rad/s about the horizontal axis across the
  throw plus ``N(0, 3)`` rad/s on each axis;
* swing: hold ``U(0.3, 0.6)`` s, back-swing to ``U(-40, -20)`` deg in ``U(0.3, 0.45)`` s,
  a forward swing of constant angular acceleration that reaches the release
  angle (the release velocity's elevation) at the release angular rate
  ``|v| / L``, then a 35 deg follow-through. Arm length (shoulder to ball
  centre) ``L = 0.66`` m.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from activecatch.config import DEFAULT, GRAVITY, BallModel, RoomLayout


@dataclass(frozen=True)
class ThrowerParams:
    distance_range: tuple[float, float] = (1.5, 2.5)  # (5)
    azimuth_range_deg: tuple[float, float] = (-35.0, 35.0)
    release_height_mean: float = 1.0  # waist height (choose)
    release_height_sd: float = 0.05
    release_height_clip: tuple[float, float] = (0.85, 1.15)
    flight_time_range: tuple[float, float] = (0.40, 0.70)  # ~0.5 s flight (5.1, 5.3.1)
    release_angle_range_deg: tuple[float, float] = (30.0, 36.0)  # arm angle ahead of the low point
    target_radius_range: tuple[float, float] = (0.35, 0.75)  # inside the 0.25-1.0 m shell (4.4.1)
    target_azimuth_offset_deg: float = 60.0
    target_height_range_wam: tuple[float, float] = (-0.20, 0.40)
    speed_sd: float = 0.02  # relative
    direction_sd_deg: float = 1.0
    backspin_range: tuple[float, float] = (0.0, 15.0)  # rad/s
    spin_sd: float = 3.0  # rad/s per axis
    arm_length: float = 0.66  # shoulder to ball centre
    hold_range: tuple[float, float] = (0.3, 0.6)
    backswing_angle_range_deg: tuple[float, float] = (-40.0, -20.0)
    backswing_time_range: tuple[float, float] = (0.30, 0.45)
    follow_through_deg: float = 35.0


@dataclass(frozen=True)
class Toss:
    """One toss, fully determined by its seed. Positions in the world frame."""

    seed: int
    t_release: float  # s from the start of the simulation
    p_release: np.ndarray  # ball centre at release (world)
    v_release: np.ndarray  # ball velocity at release (world)
    omega_release: np.ndarray  # ball angular velocity at release (world)
    p_aim: np.ndarray  # the point the thrower aimed at (world)
    t_aim: float  # flight time to the aim point
    shoulder: np.ndarray  # centre of the arm's swing (world)
    swing_dir: np.ndarray  # unit horizontal throw direction
    phi_back: float  # back-swing angle (rad, from hanging)
    phi_release: float
    omega_arm_release: float  # arm angular rate at release (rad/s)
    t_hold: float
    t_back: float
    t_forward: float
    t_follow: float
    arm_length: float

    def to_json(self) -> dict:
        out = {}
        for k, v in asdict(self).items():
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        return out

    def arm_angle(self, t: float) -> tuple[float, float]:
        """Arm angle from hanging (rad, positive forward) and its rate at time t."""
        t1 = self.t_hold
        t2 = t1 + self.t_back
        t3 = t2 + self.t_forward  # == t_release
        t4 = t3 + self.t_follow
        if t <= t1:
            return 0.0, 0.0
        if t <= t2:  # quintic rest-to-rest back-swing
            s = (t - t1) / self.t_back
            h = 10 * s**3 - 15 * s**4 + 6 * s**5
            hd = (30 * s**2 - 60 * s**3 + 30 * s**4) / self.t_back
            return self.phi_back * h, self.phi_back * hd
        if t <= t3:  # constant angular acceleration forward swing
            alpha = self.omega_arm_release / self.t_forward
            tau = t - t2
            return self.phi_back + 0.5 * alpha * tau**2, alpha * tau
        if t <= t4:  # constant deceleration follow-through
            decel = self.omega_arm_release / self.t_follow
            tau = t - t3
            return (
                self.phi_release + self.omega_arm_release * tau - 0.5 * decel * tau**2,
                self.omega_arm_release - decel * tau,
            )
        return self.phi_release + 0.5 * self.omega_arm_release * self.t_follow, 0.0

    def hand(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity of the ball centre while held at time t (world)."""
        p, v = self._hand_at(*self.arm_angle(t))
        return np.array(p), np.array(v)

    def _hand_at(self, phi: float, phid: float) -> tuple[tuple, tuple]:
        """``hand`` for an arm angle and rate, as floats: p = shoulder + L (sin(phi) u - cos(phi) z),
        v = L phid (cos(phi) u + sin(phi) z), z up, element by element in numpy's order."""
        s, c = math.sin(phi), math.cos(phi)
        L = self.arm_length
        Lw = L * phid
        (ux, uy, uz), (ox, oy, oz) = self.swing_dir.tolist(), self.shoulder.tolist()
        p = (ox + L * (s * ux - c * 0.0), oy + L * (s * uy - c * 0.0), oz + L * (s * uz - c * 1.0))
        v = (Lw * (c * ux + s * 0.0), Lw * (c * uy + s * 0.0), Lw * (c * uz + s * 1.0))
        return p, v

    def arm_quat(self, t: float) -> np.ndarray:
        """Orientation (w, x, y, z) of the thrower's arm body: its -z axis points
        from the shoulder to the hand."""
        phi, _ = self.arm_angle(t)
        n = np.cross(self.swing_dir, [0.0, 0.0, 1.0])
        n /= np.linalg.norm(n)
        return np.concatenate([[math.cos(phi / 2)], math.sin(phi / 2) * n])


def drag_constant(ball: BallModel = DEFAULT.ball) -> float:
    """k in a = g - k |v| v for quadratic drag, 1/m."""
    area = math.pi * ball.radius**2
    return 0.5 * ball.air_density * ball.drag_coefficient * area / ball.mass


def fly_with_drag(p0, v0, duration: float, k: float, dt: float = 0.002) -> tuple[np.ndarray, np.ndarray]:
    """Ball state after ``duration`` under gravity and quadratic drag (RK4).

    Plain floats, in numpy's order of operations (bit for bit the array form
    a = g - k |v| v): for a 6-state ODE numpy's per-call overhead dominates.
    """
    px, py, pz = np.array(p0, dtype=float).tolist()
    vx, vy, vz = np.array(v0, dtype=float).tolist()
    gx, gy, gz = DEFAULT_GRAVITY.tolist()
    sqrt = math.sqrt
    n = max(1, int(round(duration / dt)))
    h = duration / n
    h2, h6 = 0.5 * h, h / 6
    for _ in range(n):
        # stages: k1 = (a1, v), k2 = (a2, u), k3 = (a3, w), k4 = (a4, q)
        ks = k * sqrt(vx * vx + vy * vy + vz * vz)
        a1x, a1y, a1z = gx - ks * vx, gy - ks * vy, gz - ks * vz
        ux, uy, uz = vx + h2 * a1x, vy + h2 * a1y, vz + h2 * a1z
        ks = k * sqrt(ux * ux + uy * uy + uz * uz)
        a2x, a2y, a2z = gx - ks * ux, gy - ks * uy, gz - ks * uz
        wx, wy, wz = vx + h2 * a2x, vy + h2 * a2y, vz + h2 * a2z
        ks = k * sqrt(wx * wx + wy * wy + wz * wz)
        a3x, a3y, a3z = gx - ks * wx, gy - ks * wy, gz - ks * wz
        qx, qy, qz = vx + h * a3x, vy + h * a3y, vz + h * a3z
        ks = k * sqrt(qx * qx + qy * qy + qz * qz)
        a4x, a4y, a4z = gx - ks * qx, gy - ks * qy, gz - ks * qz
        px = px + h6 * (vx + 2 * ux + 2 * wx + qx)
        py = py + h6 * (vy + 2 * uy + 2 * wy + qy)
        pz = pz + h6 * (vz + 2 * uz + 2 * wz + qz)
        vx = vx + h6 * (a1x + 2 * a2x + 2 * a3x + a4x)
        vy = vy + h6 * (a1y + 2 * a2y + 2 * a3y + a4y)
        vz = vz + h6 * (a1z + 2 * a2z + 2 * a3z + a4z)
    return np.array([px, py, pz]), np.array([vx, vy, vz])


DEFAULT_GRAVITY = np.array([0.0, 0.0, -9.81])


def aim_with_drag(p0, p_target, duration: float, k: float, iterations: int = 5) -> np.ndarray:
    """Release velocity that reaches ``p_target`` after ``duration`` with drag
    (shooting on the drag-free solution)."""
    p0 = np.asarray(p0, float)
    p_target = np.asarray(p_target, float)
    v = (p_target - p0) / duration - 0.5 * DEFAULT_GRAVITY * duration
    for _ in range(iterations):
        p_end, _ = fly_with_drag(p0, v, duration, k)
        v = v + (p_target - p_end) / duration
    return v


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    return (
        v * math.cos(angle)
        + np.cross(axis, v) * math.sin(angle)
        + axis * np.dot(axis, v) * (1 - math.cos(angle))
    )


def sample_toss(
    seed: int,
    params: ThrowerParams = ThrowerParams(),
    room: RoomLayout = DEFAULT.room,
    ball: BallModel = DEFAULT.ball,
    dt: float = DEFAULT.rates.physics_dt,
) -> Toss:
    """Draw one toss from the documented distribution."""
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng(seed)
    P = params
    r = rng.uniform(*P.distance_range)
    az = math.radians(rng.uniform(*P.azimuth_range_deg))
    z_rel = float(np.clip(rng.normal(P.release_height_mean, P.release_height_sd), *P.release_height_clip))
    p_release = np.array([r * math.cos(az), r * math.sin(az), z_rel])

    # The thrower's style: the arm always lets go at about the same angle ahead
    # of the low point of the swing (the assumption behind the trigger of
    # 4.2.1), and the toss leaves along the arm's arc, so the flight time to the
    # aim point is the one that makes the release velocity's elevation that
    # angle. Aim points whose flight time would fall outside the range are
    # drawn again.
    release_angle = math.radians(rng.uniform(*P.release_angle_range_deg))
    for _ in range(100):
        rho = rng.uniform(*P.target_radius_range)
        az_t = az + math.radians(rng.uniform(-P.target_azimuth_offset_deg, P.target_azimuth_offset_deg))
        z_t = room.wam_base_height + rng.uniform(*P.target_height_range_wam)
        p_aim = np.array([rho * math.cos(az_t), rho * math.sin(az_t), z_t])
        horiz = math.hypot(*(p_aim - p_release)[:2])
        T2 = (math.tan(release_angle) * horiz - (z_t - z_rel)) / (0.5 * GRAVITY)
        if T2 > 0 and P.flight_time_range[0] <= math.sqrt(T2) <= P.flight_time_range[1]:
            T = math.sqrt(T2)
            break
    else:  # pragma: no cover - the ranges make this practically impossible
        raise RuntimeError(f"seed {seed}: no aim point reachable at the thrower's release angle")

    k = drag_constant(ball)
    v = aim_with_drag(p_release, p_aim, T, k)
    # execution spread: speed and direction
    speed = np.linalg.norm(v) * (1.0 + rng.normal(0.0, P.speed_sd))
    d = v / np.linalg.norm(v)
    d = _rotate(d, np.array([0.0, 0.0, 1.0]), math.radians(rng.normal(0.0, P.direction_sd_deg)))
    horiz = np.array([d[0], d[1], 0.0])
    across = np.cross(horiz, [0.0, 0.0, 1.0])
    d = _rotate(d, across, math.radians(rng.normal(0.0, P.direction_sd_deg)))
    v_release = speed * d

    u = np.array([v_release[0], v_release[1], 0.0])
    u /= np.linalg.norm(u)
    backspin_axis = np.cross(u, [0.0, 0.0, 1.0])
    omega = rng.uniform(*P.backspin_range) * backspin_axis + rng.normal(0.0, P.spin_sd, 3)

    L = P.arm_length
    phi_r = math.atan2(v_release[2], math.hypot(v_release[0], v_release[1]))
    w = speed / L
    shoulder = p_release - L * (math.sin(phi_r) * u - math.cos(phi_r) * np.array([0.0, 0.0, 1.0]))
    phi_b = math.radians(rng.uniform(*P.backswing_angle_range_deg))
    t_hold = rng.uniform(*P.hold_range)
    t_back = rng.uniform(*P.backswing_time_range)
    t_forward = 2.0 * (phi_r - phi_b) / w
    # release on a physics tick, so the twin releases exactly this state
    t_release = math.ceil((t_hold + t_back + t_forward) / dt) * dt
    t_hold = t_release - t_back - t_forward
    t_follow = 2.0 * math.radians(P.follow_through_deg) / w

    return Toss(
        seed=int(seed),
        t_release=float(t_release),
        p_release=p_release,
        v_release=v_release,
        omega_release=omega,
        p_aim=p_aim,
        t_aim=float(T),
        shoulder=shoulder,
        swing_dir=u,
        phi_back=phi_b,
        phi_release=phi_r,
        omega_arm_release=w,
        t_hold=float(t_hold),
        t_back=float(t_back),
        t_forward=float(t_forward),
        t_follow=float(t_follow),
        arm_length=L,
    )


class ThrowerActor:
    """Moves the thrower's mocap bodies and carries the ball until release.

    The swing is tabulated once per toss on the physics tick grid, so carrying
    the ball costs a few array copies per step.
    """

    #: the tossing shoulder in the thrower body's frame (scene.xml)
    SHOULDER_IN_BODY = np.array([0.0, -0.22, 1.42])

    def __init__(self, toss: Toss, index, dt: float = DEFAULT.rates.physics_dt):
        self.toss = toss
        self.ix = index
        self.dt = dt
        self.released = False
        yaw = math.atan2(toss.swing_dir[1], toss.swing_dir[0])
        self._body_quat = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        c, s = math.cos(yaw), math.sin(yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self._body_pos = toss.shoulder - R @ self.SHOULDER_IN_BODY
        self._k_release = int(round(toss.t_release / dt))
        self._k_end = int(math.ceil((toss.t_release + toss.t_follow) / dt)) + 1
        ticks = np.arange(self._k_end + 1) * dt
        angles = [toss.arm_angle(t) for t in ticks]
        self._ball_qpos = np.zeros((self._k_release + 1, 7))
        self._ball_qvel = np.zeros((self._k_release + 1, 6))
        if self._k_release > 0:
            held = [toss._hand_at(phi, phid) for phi, phid in angles[: self._k_release]]
            self._ball_qpos[: self._k_release, :3] = [p for p, _ in held]
            self._ball_qvel[: self._k_release, :3] = [v for _, v in held]
        self._ball_qpos[:, 3] = 1.0
        self._ball_qpos[self._k_release, :3] = toss.p_release
        self._ball_qvel[self._k_release, :3] = toss.v_release
        self._ball_qvel[self._k_release, 3:] = toss.omega_release  # body frame = world at identity
        # the swing's axis is fixed, so the arm's orientation is a function of its angle alone
        axis = np.cross(toss.swing_dir, [0.0, 0.0, 1.0])
        axis /= np.linalg.norm(axis)
        half = 0.5 * np.array([phi for phi, _ in angles])
        self._arm_quat = np.column_stack([np.cos(half), np.outer(np.sin(half), axis)])
        self._arm_rest = toss.arm_quat(toss.t_release + 2 * toss.t_follow)

    def active(self, t: float) -> bool:
        """Whether the thrower still moves (swing and follow-through) at time ``t``."""
        return not self.released or int(round(t / self.dt)) <= self._k_end

    def apply(self, data, t: float) -> None:
        """Set the thrower's pose for time ``t`` and, up to release, the ball's state."""
        ix = self.ix
        k = int(round(t / self.dt))
        data.mocap_pos[ix.thrower_mocap] = self._body_pos
        data.mocap_quat[ix.thrower_mocap] = self._body_quat
        data.mocap_pos[ix.thrower_arm_mocap] = self.toss.shoulder
        data.mocap_quat[ix.thrower_arm_mocap] = self._arm_quat[k] if k <= self._k_end else self._arm_rest
        if self.released:
            return
        k = min(k, self._k_release)
        qa, va = ix.ball_qpos, ix.ball_qvel
        data.qpos[qa : qa + 7] = self._ball_qpos[k]
        data.qvel[va : va + 6] = self._ball_qvel[k]
        if k == self._k_release:
            self.released = True


class ShiftedThrowerActor:
    """A ``ThrowerActor`` whose toss starts at a later simulated time (the game
    of catch, 4.8: every round's toss begins where the game has got to).

    Until :meth:`start` is called the thrower stands with the ball in the hand
    at the toss's start pose (the person waits for the robot to look); after
    ``start(t0)`` the toss runs as ``ThrowerActor`` would at time ``t - t0``,
    so the release is at ``t0 + toss.t_release``. ``t0`` is put on the physics
    tick grid. The actor's table stays that of the unshifted toss (no growth
    with the game's length). Same interface as ``ThrowerActor`` (``active``,
    ``apply``, ``released``) so ``Twin`` drives it unchanged.
    """

    def __init__(self, toss: Toss, index, dt: float = DEFAULT.rates.physics_dt):
        self._actor = ThrowerActor(toss, index, dt)
        self.toss = toss
        self.dt = dt
        self.t0: float | None = None

    @property
    def released(self) -> bool:
        return self._actor.released

    @released.setter
    def released(self, value: bool) -> None:
        self._actor.released = bool(value)

    def start(self, t0: float) -> float:
        """Begin the toss at ``t0`` (rounded up to a tick); returns the release time."""
        self.t0 = math.ceil(float(t0) / self.dt - 1e-9) * self.dt
        return self.t0 + self.toss.t_release

    @property
    def t_release(self) -> float | None:
        return None if self.t0 is None else self.t0 + self.toss.t_release

    def _local(self, t: float) -> float:
        if self.t0 is None:
            return 0.0
        return max(0.0, t - self.t0)

    def active(self, t: float) -> bool:
        return self.t0 is None or self._actor.active(self._local(t))

    def apply(self, data, t: float) -> None:
        self._actor.apply(data, self._local(t))
