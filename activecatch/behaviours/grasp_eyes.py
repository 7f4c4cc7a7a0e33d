"""The eyes' part of the grasp sequence (3.5, Fig. 3-12; 3.2.2, 3.2.3, 3.4.1).

Fig. 3-12 starts and ends with the eyes: the FEGs search the foam for an
object (the floor search of 3.4.1, ``behaviours.search``), the object's
position comes from the two cameras' angles (triangulation, 3.2.2), its major
axis from the two blobs' major-axis angles (3.2.3) and whether it is spherical
from the blobs' aspect ratio (3.5); after the lift the FEGs check that the
grasp succeeded, and "in the case of unsuccessful grasps, the FEGs re-search".

:class:`FloorEyes` does this on the twin's vision link (both boards' packets,
``sim.vision_link``) and gimbals:

* ``search(ignore_points_feg)``: the floor search over the arm's floor
  annulus (``floor_region``), servoing cameras following the blob they
  acquired (``SearchParams.follow_nearest``: several objects are in view at
  once); "Found" is the triangulated point, "Obstructed" the first camera's
  line of sight met with the floor.
* ``look(duration)``: with both eyes on the object, ``duration`` of fields;
  per camera the blob nearest the image centre (within ``centre_px``): median
  centre, pixel count, and the square-pixel aspect and major axis
  (``geometry.orientation.square_pixel_shape``).
* ``shape(looks, cameras)``: spherical or not (the largest square-pixel
  aspect of the ``cameras`` that see it against ``spherical_aspect``) and the level major
  axis in the world (``geometry.orientation.floor_axis``: each camera's plane
  through its image line, the axis lying on the floor).
* ``verify(before)``: after the lift, the eyes (still on the object's floor
  spot) look again: the object is "still on the floor" if a camera sees a
  blob where it saw the object before with at least ``still_fraction`` of its
  pixels; then the eyes aim at the hand (the arm's forward kinematics) and
  look for a blob there ("seen at the hand": the fingers hide the middle of
  what they hold, so any keyed blob within ``hand_px``; a floor object far
  behind the hand in the same view would pass too).

Every time is the loop's; nothing reads the twin's ground truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from activecatch.behaviours.search import FLOOR, SearchParams, SearchRegion, SearchResult, _Ramp, run_search
from activecatch.geometry.orientation import floor_axis, square_pixel_shape
from activecatch.geometry.stereo import aim
from activecatch.kinematics.wam import endpoint_pose


@dataclass(frozen=True)
class EyeGraspParams:
    """Choices of the eyes' part of Fig. 3-12 (the thesis gives the flow, not the numbers)."""

    look_s: float = 0.15  # choose: ~9 fields at 60 Hz, a few board overruns allowed
    centre_px: float = 10.0  # choose: blob centre this near the image centre is the object the eyes are on
    # choose: smaller blobs are not looked at (a sliver of an object peeking past the arm's
    # shoulder); the smallest object at the farthest range images as >= 600 px
    min_pixels: int = 60
    # choose: square-pixel aspect at or below which a blob is spherical; the twin's balls on
    # the floor key at 1.1-1.25 (their shadowed lower rim drops out), blocks at >= 1.45
    spherical_aspect: float = 1.33
    # choose: verify -- a blob where the object was with at least this share of its pixels
    # means it is still on the floor
    still_fraction: float = 0.4
    still_px: float = 8.0  # choose: ...and within this of its old centre, px
    # choose: a keyed blob of at least hand_min_pixels this near the image centre when the eyes
    # aim at the hand; the fingers hide the middle of a held object, so what shows is its ends,
    # up to a rod's half length (9 cm, ~60 px at the hand's ~2 m range) from the hand
    hand_px: float = 60.0
    hand_min_pixels: int = 15
    move_speed: float = 2.0  # rad/s, the eyes' moves between looks (as SearchParams.move_speed)
    accel: float = 40.0
    settle_s: float = 0.2  # choose: after a move, before looking
    kp: tuple[float, float] = (4.0, 4.0)  # the 2 kHz servo, as behaviours.search
    kd: tuple[float, float] = (0.08, 0.08)


#: The floor search's parameters for the objects (choose): servoing follows the acquired
#: blob; the objects' centres lie 1.7-3.5 cm above the foam, inside z_tolerance.
#: Centred tilts more than 0.012 rad apart (~15 px; the centring tolerance is 2 px, the joint
#: errors of 3.2.4 ~0.003 rad) are two objects.
FLOOR_SEARCH = SearchParams(follow_nearest=True, overall_timeout_s=40.0, tilt_tolerance=0.012)


@dataclass
class CameraLook:
    """What one camera saw at its image centre over a look (medians over the fields)."""

    camera: int
    fields: int = 0
    seen: int = 0
    col: float = float("nan")
    row: float = float("nan")
    pixels: float = 0.0
    aspect_sq: float = float("nan")
    angle_px: float = float("nan")  # pixel-grid angle of the square-pixel major axis
    q: np.ndarray = field(default_factory=lambda: np.full(2, np.nan))  # gimbal (tilt, pan) when looking

    @property
    def sees(self) -> bool:
        return self.seen > 0 and self.seen * 2 >= self.fields

    def to_dict(self) -> dict:
        return dict(camera=self.camera, fields=self.fields, seen=self.seen, col=self.col, row=self.row,
                    pixels=self.pixels, aspect_sq=self.aspect_sq, angle_px=self.angle_px, q=self.q.tolist())


def _median_axis(angles) -> float:
    """Median of axis angles (mod pi), about their circular mean."""
    a = np.asarray(angles, float)
    m = 0.5 * math.atan2(float(np.sin(2 * a).mean()), float(np.cos(2 * a).mean()))
    d = (a - m + math.pi / 2) % math.pi - math.pi / 2
    r = m + float(np.median(d))
    return (r + math.pi / 2) % math.pi - math.pi / 2 if r <= -math.pi / 2 or r > math.pi / 2 else r


def floor_region(room, radius_range, azimuth_half_width, margin: float = 0.06, n: int = 9) -> SearchRegion:
    """The joint-space square (3.4.1) covering the floor annulus about the WAM base in
    which the objects lie (``sim.objects``: WAM frame, about WAM -x), plus ``margin``
    rad (choose: about the window's half width, so edge objects come well into view)."""
    qs = []
    for r in np.linspace(*radius_range, n):
        for az in np.linspace(math.pi - azimuth_half_width, math.pi + azimuth_half_width, 2 * n):
            p_wam = np.array([r * math.cos(az), r * math.sin(az), -room.wam_base_height])
            a = aim(room.world_to_feg(room.wam_to_world(p_wam)), limits=None)
            if a.valid:
                qs.append(a.q)
    q = np.array(qs)
    lo, hi = q.min(0) - margin, q.max(0) + margin
    t = (max(lo[0], -math.pi / 2), min(hi[0], math.pi / 2))
    p = math.pi / 4
    return SearchRegion(t, (max(lo[1], -p), min(hi[1], p)), (max(lo[3], -p), min(hi[3], p)))


class FloorEyes:
    """Both eyes for the grasp sequence (module docstring).

    twin: the ``sim.twin.Twin`` (its loop and arm encoders); link: the vision link
    (``attach``/``receive``; attached only while the eyes look, and drained first);
    gimbals, gravity: as for ``behaviours.search``; region: the search region;
    floor_z_feg: the height of an object's centre in the FEG frame.
    """

    def __init__(self, twin, link, gimbals, gravity, region: SearchRegion, floor_z_feg: float,
                 params: EyeGraspParams = EyeGraspParams(), search_params: SearchParams = FLOOR_SEARCH):
        self.twin, self.link, self.gimbals, self.gravity = twin, link, tuple(gimbals), dict(gravity or {})
        self.region, self.floor_z = region, float(floor_z_feg)
        self.params, self.search_params = params, search_params
        self.camera = twin.config.camera
        self._attached = False
        self.fields_looked = 0
        self.last_search = None  # the EyeSearch of the last search (trace)

    # ----------------------------------------------------------- the link
    def attach(self) -> None:
        if not self._attached:
            self.link.receive(math.inf)  # drop what was still in flight
            self.link.attach(self.twin.loop)
            self._attached = True

    def detach(self) -> None:
        if self._attached:
            self.twin.loop.remove("vision")
            self._attached = False

    # ----------------------------------------------------------- behaviours
    def search(self, ignore_points_feg=()) -> SearchResult:
        """The floor search (3.4.1, Fig. 3-10); the eyes end on the object."""
        self.attach()
        res, s = run_search(self.twin.loop, self.link, self.gimbals, self.region, FLOOR, self.search_params,
                            self.gravity, self.floor_z, self.twin.config.rates, ignore_points_feg=ignore_points_feg)
        self.last_search = s
        return res

    def q_feg(self) -> np.ndarray:
        return np.concatenate([g.read().q for g in self.gimbals])

    def point(self, q_feg) -> None:
        """Move both eyes to ``q_feg`` (rest to rest, ``move_speed``), then settle."""
        p = self.params
        loop = self.twin.loop
        q0 = self.q_feg()
        q1 = np.asarray(q_feg, float)
        t0 = loop.time
        ramps = [_Ramp(q0[i], q1[i], t0, p.move_speed, p.accel) for i in range(4)]
        T = max(r.T for r in ramps)

        def tick(t):
            for k, g in enumerate(self.gimbals):
                qd = [ramps[2 * k + i].at(t) for i in range(2)]
                fn = self.gravity.get(k + 1)
                ff = np.asarray(fn(g.read().q), float) if fn is not None else None
                g.command_servo(np.array([qd[0][0], qd[1][0]]), np.array([qd[0][1], qd[1][1]]), p.kp, p.kd, ff)

        loop.add_block("eyes_point", self.twin.config.rates.eye_control_hz, tick)
        try:
            loop.run_until(t0 + T + p.settle_s)
        finally:
            loop.remove("eyes_point")

    def look(self, duration: float | None = None, near_px=None, radius_px: float | None = None,
             min_pixels: int | None = None) -> list[CameraLook]:
        """Per camera, the blob of at least ``min_pixels`` (default ``params.min_pixels``)
        nearest the image centre (or ``near_px[k]`` = (col, row)) within ``radius_px``
        (default ``centre_px``) over ``duration`` of fields."""
        p = self.params
        radius = p.centre_px if radius_px is None else float(radius_px)
        min_pixels = p.min_pixels if min_pixels is None else int(min_pixels)
        self.attach()
        self.link.receive(math.inf)
        t_end = self.twin.time + (p.look_s if duration is None else duration)
        self.twin.loop.run_until(t_end)
        cm = self.camera
        out = []
        q = self.q_feg()
        packets = self.link.receive(self.twin.time)
        for k in (1, 2):
            ref = (cm.cx, cm.cy) if near_px is None or near_px[k - 1] is None else near_px[k - 1]
            lk = CameraLook(k, q=q[2 * k - 2 : 2 * k].copy())
            rows = []
            for pk in packets:
                if pk.camera != k:
                    continue
                lk.fields += 1
                bl = [b for b in pk.blobs if math.hypot(b.col - ref[0], b.row - ref[1]) <= radius
                      and b.pixels >= min_pixels]
                if bl:
                    b = min(bl, key=lambda b: math.hypot(b.col - ref[0], b.row - ref[1]))
                    a_sq, ang = square_pixel_shape(b.aspect, b.angle, cm)
                    rows.append((b.col, b.row, b.pixels, a_sq, ang))
            self.fields_looked += lk.fields
            if rows:
                r = np.array(rows)
                lk.seen = len(rows)
                lk.col, lk.row, lk.pixels, lk.aspect_sq = (float(np.median(r[:, i])) for i in range(4))
                lk.angle_px = _median_axis(r[:, 4])
            out.append(lk)
        return out

    def shape(self, looks: list[CameraLook], cameras=(1, 2)) -> dict:
        """Spherical or not (aspect, 3.5) and the level major axis in the world (3.2.3)
        from those of the ``cameras`` that see the object."""
        p = self.params
        seen = [lk for lk in looks if lk.sees and lk.camera in cameras]
        if not seen:
            return dict(seen_by=[], aspect=None, spherical=None, axis_world=None, axis_reason="not seen")
        # a sphere is round from every side: elongated in any view is not spherical
        aspect = max(lk.aspect_sq for lk in seen)
        spherical = bool(aspect <= p.spherical_aspect)
        est = floor_axis([(lk.camera, lk.angle_px, (lk.col, lk.row), lk.q[0], lk.q[1]) for lk in seen],
                         self.camera, self.twin.config.room.half_baseline)
        axis_world = None
        if est.valid:
            axis_world = self.twin.config.room.R_world_feg @ est.axis
        return dict(seen_by=[lk.camera for lk in seen], aspect=float(aspect), spherical=spherical,
                    axis_world=None if axis_world is None else axis_world.tolist(), axis_reason=est.reason)

    def aim_world(self, p_world) -> bool:
        """Point both eyes at a world point (3.2.2's inverse, ``stereo.aim``)."""
        a = aim(self.twin.world_to_feg(np.asarray(p_world, float)))
        if not a.valid:
            return False
        self.point(a.q)
        return True

    def verify(self, before: list[CameraLook]) -> dict:
        """After the lift (3.5): is the object still on the floor where it was seen, and is
        a blob seen at the hand? The eyes are where ``before`` was looked from."""
        p = self.params
        q_before = np.concatenate([lk.q for lk in before])
        if np.max(np.abs(self.q_feg() - q_before)) > 0.01:
            self.point(q_before)
        near = [(lk.col, lk.row) if lk.sees else None for lk in before]
        again = self.look(near_px=near, min_pixels=1)
        still = False
        for b, a in zip(before, again):
            if b.sees and a.seen > 0 and a.pixels >= p.still_fraction * b.pixels \
                    and math.hypot(a.col - b.col, a.row - b.row) <= p.still_px:
                still = True
        q_arm = self.twin.arm.read().q
        p_hand = self.twin.config.room.wam_to_world(endpoint_pose(q_arm)[0])
        at_hand = None
        if self.aim_world(p_hand):
            at_hand = any(lk.seen > 0 for lk in self.look(radius_px=p.hand_px, min_pixels=p.hand_min_pixels))
        return dict(still_on_floor=still, seen_at_hand=at_hand, floor_look=[lk.to_dict() for lk in again])
