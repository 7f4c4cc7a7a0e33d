"""The fast geometric camera path: vision packets without rendering (2.3, 3.4.3, 5.3.2).

Blocks
------
``FastCameras.analyse(data, k) -> FrameContent``: what FEG camera ``k`` (0 or 1) would
give its blob-detector board, computed from the MuJoCo state instead of from a
rendered image. ``GeometricBoard.process_all(content, t_capture)`` then applies the
board's timing and overrun rule (``vision.board.BoardClock``, ``compute_time``,
``serial_time``) exactly as ``VisionBoard.process_all`` does, so both paths drop the
same fields and deliver packets at the same times for the same content.

What is modelled (per camera, per coloured object: by default the ball and the two
calibration squares, the geoms with the fluorescent-orange material of scene.xml)
--------------------------------------------------------------------------------
* pose: the camera's focal point and axes from ``data.cam_xpos`` / ``data.cam_xmat``
  (any mounting offset included); MuJoCo's camera looks along its -z with image right
  = +x and image up = +y.
* projection: the pin-hole of ``config.CameraModel`` (fx, fy, cx, cy; non-square
  pixels), which is the projection MuJoCo renders with for the ``focalpixel`` camera of
  feg.xml; the centre of pixel ``image[r, c]`` is at (row, col) = (r, c).
* footprint and quantisation: a pixel belongs to the object when the ray through its
  centre hits it (exact ray-sphere / ray-box tests), which rasterises the projected
  ellipse (sphere) or polygon (box) onto the pixel grid. The silhouette is shrunk by
  ``edge_shrink_px`` because the rendered image is anti-aliased: a rim pixel only
  half covered is a blend with the background, which does not key.
* field of view: only the board's usable window (2.3, ``BoardParams.window``) is
  looked at, so blobs at the border are partial and outside it nothing is seen.
* occlusion: every visible geom (render groups 0-2) that might lie between the focal
  point and the object (bounding-sphere cone test, then a separating-face test on its
  box) makes the object's keyed pixels under its image footprint cast a ray
  (``mujoco.mj_multiRay``) from the focal point; a pixel whose ray meets another geom
  first is hidden. The camera's own body, and any geom whose bounding sphere lies
  within the near-plane distance of the focal point (the eye's own base and yoke),
  are excluded, as the render's near plane (``znear`` x extent = 0.16 m) clips them.
* lighting and keying (3.4.3, 5.3.2): each pixel's colour is predicted with the
  fixed-function lighting MuJoCo renders with: ``emission*rgba + headlight ambient *
  rgba + sum_lights (diffuse * rgba * max(0, n.l) + specular * max(0, n.h)^(128 *
  shininess)) * attenuation * spot``, with ``attenuation = 1/(a0 + a1 d + a2 d^2)``,
  ``spot = cos(angle)^exponent`` inside the cut-off, the headlight a directional light
  along the camera's line of sight, and shadows: rays from each shadow-casting light
  to five points of the object find it lit, dark, or crossed by a shadow edge, and in
  the last case one ray per pixel decides (5.3.2). The predicted colour
  (clipped, 8 bits) is then keyed with the board's own colour look-up table, so the
  shadowed side of the ball, whose colour falls outside the trained histogram, drops
  out and moves the centre of area, as under the lab's lights (3.4.3); parts brighter
  than anything trained ("white spots", 5.3.2) drop out too. ``gain_jitter_sd`` adds a
  seeded per-field gain on the predicted colour (flicker, camera gain; the render has
  none, so it defaults to a small value, 0.3 %, that leaves the agreement intact).
  By default the light direction, attenuation and spot factor of each light, and the
  view direction, are taken at the object's centre (``exact_lighting=False``: the lights
  are >= 0.5 m away, the ball 3 cm across); ``exact_lighting=True`` evaluates them per
  pixel.
* blobs: the keyed pixels of every colour are analysed as the board does (8-connected
  components, moments, ``find_blobs``, ``boundary_length``).

Calibration against the rendered path (tests/test_fast_camera.py, twelve seeded ball
positions, both cameras): predicted and rendered colours of the ball's inner pixels
agreed to ~1 grey level once two constants were fitted: ``sphere_light_gain`` = 0.985
(MuJoCo shades its tessellated sphere ~1.5 % below the smooth sphere's Lambertian
value: least-squares fit of rendered vs predicted green over ~36000 pixels) and
``edge_shrink_px`` = 0.45 (the 4x multisampled rim: the value that makes the mean
fast/rendered pixel-count ratio 1.00). Light vectors at the object's centre gave the
same agreement as per-pixel ones (median centroid difference 0.08 px either way).
Resulting agreement over 30 camera views (free flight under bright and dim lights,
window edges, thrower's and Talon's hands): centroid difference median 0.07 px, p95
0.2 px, max 0.25 px; pixel counts within 2 %. Not modelled: the render's shadow-map
acne (sparse dark pixels near a shadow-casting light's terminator, which the rendered
path reports as extra 1-3 px blobs and edges, so its packets can arrive ~0.1-1 ms
later) and the faint floor reflection.

Objects not in ``coloured_geoms`` are assumed never to key (the colour was chosen
so that the background has none of it, 2.3).

Speed (benchmarks/bench_cameras.py)
-----------------------------------
The sphere (the ball) takes a whole-array path, ``_sphere_fast``, that computes the same
model in a few passes over its bounding box: every lighting term is a dot product of the
normal n = (t d - c) / rho with a fixed direction, so one matrix product gives them all
from (t u, t v, t, 1), and a second one the three channels already scaled to the table's
bins (floor(clip(col) * 255 / 2^s + 0.5 / 2^s) is the 8-bit value shifted right by s).
Occlusion rays and shadow rays are only cast when a conservative clearance test
(``_clear``: bounding spheres off the segment, else a separating face of the geom's box,
capsules and cylinders by their axis segment, the faces of geoms welded to the world
cached per light and camera) cannot rule every drawn geom out; then the rays are exactly
those of the per-pixel model above, tested in closed form (``sim.geom_rays``, MuJoCo's own
formulas) against only the geoms left in the way instead of ``mj_multiRay`` against the
whole scene (``closed_form_rays``; the same hidden and shadowed pixels, tested against
``mj_multiRay``). Occlusion is decided on the whole footprint before any lighting, so
hidden pixels cost no lighting or shadow rays, and a candidate holding a sphere that
covers the object's whole view cone in front of it (the ball behind the thrower's torso,
about a third of the fields of a toss) hides it with no rays at all. The lights at the
object's centre (factors, shadow states, the geoms between a light and the object) do not
depend on the camera: the second camera of a field reuses the first one's. Objects
outside the window's view pyramid are dropped before any per-pixel work, and a keyed set
that is one 8-connected run per row (the ball, whole or cut by a lighting edge) is
measured in closed form (``_single_blob``); anything else goes through the board's own
analysis (``vision.board.analyse_mask``: blobs, pixels and edges in one pass).
Boxes (the calibration squares) and ``exact_lighting=True`` take the per-pixel path
(``_footprint``, ``_colour``). Both paths give the same packets up to floating-point
rounding (tests/test_fast_camera.py compares them with the original implementation).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from activecatch.config import DEFAULT, CameraModel
from activecatch.sim import geom_rays
from activecatch.vision.board import (
    BoardClock,
    BoardParams,
    FrameContent,
    analyse_mask,
    blob_from_moments,
    compute_time,
)
from activecatch.vision.colour import ColourTable
from activecatch.vision.packet import BlobPacket

#: The geoms of scene.xml with the fluorescent-orange material (2.3, 3.2.1).
DEFAULT_COLOURED_GEOMS = ("ball_geom", "calib_square1", "calib_square2")

#: Geom groups the renderer draws (mjvOption default: groups 0, 1, 2).
RENDERED_GROUPS = (1, 1, 1, 0, 0, 0)

_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
_CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)


@dataclass(frozen=True)
class FastCameraParams:
    """Parameters of the geometric camera path, each with where it comes from."""

    # calibrated against the rendered path: the anti-aliased rim keys ~0.45 px inside the
    # pixel-centre silhouette (module docstring)
    edge_shrink_px: float = 0.45
    # calibrated against the rendered path: MuJoCo shades its tessellated sphere
    # (numslices 28, numstacks 16) ~1.5 % below the smooth sphere's Lambertian value
    # (fit of rendered vs predicted green over ~36000 inner ball pixels)
    sphere_light_gain: float = 0.985
    # choose: relative sd of a per-field gain on the predicted colours (lamp flicker,
    # camera gain; 3.4.3 "small oscillations"); seeded
    gain_jitter_sd: float = 0.003
    # rays to shadow-casting lights from each object's centre
    shadows: bool = True
    # Blinn-Phong specular term of the fixed-function lighting
    specular: bool = True
    # per-pixel light vectors instead of the object-centre values (slower, module docstring)
    exact_lighting: bool = False
    # geom groups that are drawn, hence occlude and cast shadows (mjvOption default)
    visible_groups: tuple[int, ...] = RENDERED_GROUPS
    # occlusion and per-pixel shadow rays tested in closed form against the few geoms
    # that can be in the way (sim.geom_rays, MuJoCo's formulas) instead of mj_multiRay
    # against the whole scene: the same answers, several times faster
    closed_form_rays: bool = True

    def __post_init__(self) -> None:
        for name in ("edge_shrink_px", "gain_jitter_sd", "sphere_light_gain"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"FastCameraParams.{name} must be finite and >= 0, got {v!r}")
        if len(self.visible_groups) != 6:
            raise ValueError("FastCameraParams.visible_groups needs 6 flags (mjvOption.geomgroup)")


@dataclass(frozen=True)
class _Lights:
    """The scene's lights in the form the fixed-function lighting uses (per channel)."""

    head_ambient: np.ndarray  # (3,)
    head_diffuse: np.ndarray  # (3,)
    head_specular: np.ndarray  # (3,)
    head_active: bool
    diffuse: np.ndarray  # (k, 3)
    specular: np.ndarray  # (k, 3)
    ambient: np.ndarray  # (3,) sum over lights
    attenuation: np.ndarray  # (k, 3)
    cos_cutoff: np.ndarray  # (k,)
    exponent: np.ndarray  # (k,)
    directional: np.ndarray  # (k,) bool
    spot: np.ndarray  # (k,) bool
    castshadow: np.ndarray  # (k,) bool
    active: np.ndarray  # (k,) bool

    @classmethod
    def from_model(cls, m: mujoco.MjModel) -> _Lights:
        k = m.nlight
        ltype = np.asarray(m.light_type, int) if k else np.zeros(0, int)
        directional = ltype == int(mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
        spot = ltype == int(mujoco.mjtLightType.mjLIGHT_SPOT)
        hl = m.vis.headlight
        return cls(
            head_ambient=np.array(hl.ambient, float),
            head_diffuse=np.array(hl.diffuse, float),
            head_specular=np.array(hl.specular, float),
            head_active=bool(hl.active),
            diffuse=np.array(m.light_diffuse, float).reshape(k, 3),
            specular=np.array(m.light_specular, float).reshape(k, 3),
            ambient=np.array(m.light_ambient, float).reshape(k, 3)[np.asarray(m.light_active, bool)].sum(0)
            if k else np.zeros(3),
            attenuation=np.array(m.light_attenuation, float).reshape(k, 3),
            cos_cutoff=np.cos(np.radians(np.array(m.light_cutoff, float))),  # degrees in MJCF
            exponent=np.array(m.light_exponent, float),
            directional=directional,
            spot=spot,
            castshadow=np.array(m.light_castshadow, bool),
            active=np.array(m.light_active, bool),
        )


@dataclass(frozen=True)
class _Object:
    geom: int
    body: int  # -1 for the world body (no exclusion possible)
    kind: int
    rgba: np.ndarray  # (3,)
    emission: float
    specular: float
    shininess: float


def _material(m: mujoco.MjModel, g: int) -> tuple[np.ndarray, float, float, float]:
    mat = int(m.geom_matid[g])
    if mat >= 0:
        return (np.array(m.mat_rgba[mat, :3], float), float(m.mat_emission[mat]),
                float(m.mat_specular[mat]), float(m.mat_shininess[mat]))
    return np.array(m.geom_rgba[g, :3], float), 0.0, 0.5, 0.5


def _segment_distance(A: np.ndarray, C: np.ndarray, pos: np.ndarray, xmat: np.ndarray, h: float) -> float:
    """Shortest distance between the segment A -> C and a geom's axis segment (centre
    ``pos``, half-length ``h`` along the z column of ``xmat``), in scalar arithmetic
    (the closest-points method of Ericson, Real-Time Collision Detection, 5.1.9)."""
    ax, ay, az = float(A[0]), float(A[1]), float(A[2])
    d1x, d1y, d1z = float(C[0]) - ax, float(C[1]) - ay, float(C[2]) - az
    zx, zy, zz = float(xmat[2]), float(xmat[5]), float(xmat[8])
    px, py, pz = float(pos[0]) - h * zx, float(pos[1]) - h * zy, float(pos[2]) - h * zz
    d2x, d2y, d2z = 2.0 * h * zx, 2.0 * h * zy, 2.0 * h * zz
    rx, ry, rz = ax - px, ay - py, az - pz
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    if a <= 1e-300:
        s, t = 0.0, (min(max(f / e, 0.0), 1.0) if e > 1e-300 else 0.0)
    else:
        c = d1x * rx + d1y * ry + d1z * rz
        if e <= 1e-300:
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        else:
            b = d1x * d2x + d1y * d2y + d1z * d2z
            den = a * e - b * b
            s = min(max((b * f - c * e) / den, 0.0), 1.0) if den > 0.0 else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                s, t = min(max(-c / a, 0.0), 1.0), 0.0
            elif t > 1.0:
                s, t = min(max((b - c) / a, 0.0), 1.0), 1.0
    dx = rx + d1x * s - d2x * t
    dy = ry + d1y * s - d2y * t
    dz = rz + d1z * s - d2z * t
    return math.sqrt(dx * dx + dy * dy + dz * dz)


def _power(x: np.ndarray, e: float) -> np.ndarray:
    """x ** e, by repeated squaring when e is a power of two (the usual 128 * 0.5 = 64)."""
    k = int(e)
    if k == e and k >= 1 and k & (k - 1) == 0:
        y = x.copy()
        while k > 1:
            np.multiply(y, y, out=y)
            k >>= 1
        return y
    return x**e


def _power_inplace(x: np.ndarray, e: float) -> None:
    """x **= e in place, by repeated squaring when e is a power of two (as _power)."""
    k = int(e)
    if k == e and k >= 1 and k & (k - 1) == 0:
        while k > 1:
            np.multiply(x, x, out=x)
            k >>= 1
    else:
        np.power(x, e, out=x)


class FastCameras:
    """The geometric camera path of both FEG cameras (module docstring).

    Ports: in the MuJoCo state (``data``, after ``mj_forward``/``mj_step``); out one
    ``FrameContent`` per camera (``analyse``) or the keyed-colour code image the
    board would build from a render (``codes``). Results depend on the state alone (the
    only caches are model constants, the world-welded geoms' faces per light/camera, and
    the last lights-at-the-object result, keyed on the bytes of the state it read).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        camera_ids: Sequence[int],
        table: ColourTable | None,
        params: FastCameraParams = FastCameraParams(),
        board_params: BoardParams = BoardParams(),
        coloured_geoms: Sequence[str | int] = DEFAULT_COLOURED_GEOMS,
        camera_model: CameraModel = DEFAULT.camera,
    ) -> None:
        if table is not None and (not isinstance(table, ColourTable) or len(table) == 0):
            raise ValueError("the fast camera path needs a ColourTable with at least one trained colour")
        if (board_params.image_height, board_params.image_width) != (camera_model.height, camera_model.width):
            raise ValueError("board image size differs from the camera model's")
        self.model = model
        self.table = table
        self.params = params
        self.board_params = board_params
        self.camera_model = camera_model
        self.camera_ids = tuple(int(i) for i in camera_ids)
        if len(self.camera_ids) < 1 or any(not 0 <= i < model.ncam for i in self.camera_ids):
            raise ValueError(f"camera ids {camera_ids!r} are not cameras of the model")
        self._cam_body = [int(model.cam_bodyid[i]) for i in self.camera_ids]
        self._lights = _Lights.from_model(model)
        self._active_lights = np.flatnonzero(self._lights.active)
        # table None: only object_pixels (colour prediction, e.g. to train a table) works
        self._lut = None if table is None else np.ascontiguousarray(table.code_lut.reshape(-1))
        self._bits = 5 if table is None else table.bits
        self._shift = 8 - self._bits
        self._near = float(model.vis.map.znear * model.stat.extent)
        self._groups = np.array(params.visible_groups, np.uint8)
        objs = []
        for g in coloured_geoms:
            gid = int(g) if isinstance(g, (int, np.integer)) else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g)
            if gid < 0 or gid >= model.ngeom:
                raise ValueError(f"no geom named {g!r} in the model")
            kind = int(model.geom_type[gid])
            if kind not in (_SPHERE, _BOX):
                raise ValueError(f"coloured geom {g!r} must be a sphere or a box, got type {kind}")
            rgba, em, spec, shin = _material(model, gid)
            body = int(model.geom_bodyid[gid])
            objs.append(_Object(gid, body if body > 0 else -1, kind, rgba, em, spec, shin))
        self._objects = tuple(objs)
        # candidate occluders: drawn geoms with some opacity
        groups = np.asarray(model.geom_group, int)
        drawn = np.array([0 <= gr < 6 and params.visible_groups[gr] for gr in groups], bool)
        self._drawn = np.flatnonzero(drawn)
        alpha = np.array([
            model.mat_rgba[model.geom_matid[i], 3] if model.geom_matid[i] >= 0 else model.geom_rgba[i, 3]
            for i in range(model.ngeom)
        ])
        self._occluders = np.flatnonzero(drawn & (alpha > 0))
        self._plane = np.asarray(model.geom_type, int)[self._occluders] == int(mujoco.mjtGeom.mjGEOM_PLANE)
        aabb = np.asarray(model.geom_aabb, float)[self._occluders]
        self._aabb_c, self._aabb_h = aabb[:, :3], aabb[:, 3:]
        self._rbound = np.asarray(model.geom_rbound, float)[self._occluders]
        self._rb_inf = np.where(self._plane, np.inf, self._rbound)
        # per camera: occluders other than the camera's own body (inside the near plane)
        occ_body = np.asarray(model.geom_bodyid, int)[self._occluders]
        self._occ_idx = [np.flatnonzero(occ_body != b) for b in self._cam_body]
        self._occ_pos = np.full(model.ngeom, -1, np.intp)  # geom id -> index in _occluders
        self._occ_pos[self._occluders] = np.arange(len(self._occluders))
        self._geom_kind = [int(x) for x in model.geom_type]
        # per geom: has a closed-form ray test (sim.geom_rays)
        self._closed_form = np.isin(np.asarray(model.geom_type, int), list(geom_rays.SUPPORTED))
        # per-camera ray directions through every pixel centre, cam frame (x right, y up, -z forward)
        cm = camera_model
        self._u = (np.arange(cm.width) - cm.cx) / cm.fx  # right, per column
        self._v = (np.arange(cm.height) - cm.cy) / cm.fy  # down, per row
        rows, cols = board_params.window
        self._r0, self._r1, self._c0, self._c1 = rows.start, rows.stop, cols.start, cols.stop
        self._shrink = params.edge_shrink_px / math.sqrt(cm.fx * cm.fy)  # rad
        self._geomid = np.zeros(1, np.int32)
        # the eight corners of a unit box (signs per axis), for box corners = centre + signs * half
        self._corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        self._lights_memo = None  # (state key, _object_lights result) of the last call
        self._init_fast_path()

    @property
    def coloured_geoms(self) -> tuple[int, ...]:
        return tuple(o.geom for o in self._objects)

    # --- per object -------------------------------------------------------------------

    def _pose(self, data: mujoco.MjData, k: int) -> tuple[np.ndarray, np.ndarray]:
        cam = self.camera_ids[k]
        O = np.array(data.cam_xpos[cam])
        # columns: image right, image down, forward (the pin-hole frame of geometry.gimbal)
        R = np.array(data.cam_xmat[cam]).reshape(3, 3) * np.array([1.0, -1.0, -1.0])
        return O, R

    def _bbox_sphere(self, c: np.ndarray, rho: float) -> tuple[int, int, int, int] | None:
        """Pixel rows/cols (inclusive start, exclusive stop) of a sphere's silhouette in the window."""
        X, Y, Z = c
        if Z - rho <= self._near:
            return None  # behind the focal point or cut by the near plane: not imaged
        cm = self.camera_model
        lims = []
        for a, f, cc in ((X, cm.fx, cm.cx), (Y, cm.fy, cm.cy)):
            phi = math.atan2(a, Z)
            alpha = math.asin(min(1.0, rho / math.hypot(a, Z)))
            lims.append((cc + f * math.tan(phi - alpha), cc + f * math.tan(phi + alpha)))
        (cl, ch), (rl, rh) = lims
        return self._clip_box(rl, rh, cl, ch)

    def _pixel_rays(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Ray directions (u, v, 1) through the centres of pixels (rows, cols), cam frame (n x 3)."""
        d = np.empty((len(cols), 3))
        d[:, 0] = self._u[cols]
        d[:, 1] = self._v[rows]
        d[:, 2] = 1.0
        return d

    def _clip_box(self, rl: float, rh: float, cl: float, ch: float) -> tuple[int, int, int, int] | None:
        r0 = max(self._r0, math.ceil(rl))
        r1 = min(self._r1, math.floor(rh) + 1)
        c0 = max(self._c0, math.ceil(cl))
        c1 = min(self._c1, math.floor(ch) + 1)
        if r0 >= r1 or c0 >= c1:
            return None
        return r0, r1, c0, c1

    def _bbox_points(self, pts_cam: np.ndarray) -> tuple[int, int, int, int] | None:
        """Window bbox of the projections of points (cam frame); whole window if any is
        not in front of the near plane but some are. In scalar arithmetic (a box's eight
        corners: cheaper than whole-array calls, the same operations in the same order)."""
        pts = pts_cam.tolist()
        near = self._near
        n_behind = sum(p[2] <= near for p in pts)
        if n_behind == len(pts):
            return None
        if n_behind:
            return self._r0, self._r1, self._c0, self._c1
        cm = self.camera_model
        fx, fy, cx, cy = cm.fx, cm.fy, cm.cx, cm.cy
        col = [cx + fx * x / z for x, _, z in pts]
        row = [cy + fy * y / z for _, y, z in pts]
        return self._clip_box(min(row), max(row), min(col), max(col))

    def _footprint(self, data, obj: _Object, O, R):
        """Pixels of the object inside the window: bbox, hit mask, ray parameter t and the
        hit points and normals (cam frame) of the hit pixels; None if nothing is imaged."""
        g = obj.geom
        C_w = np.array(data.geom_xpos[g])
        c = R.T @ (C_w - O)
        if obj.kind == _SPHERE:
            rho = float(self.model.geom_size[g, 0])
            box = self._bbox_sphere(c, rho)
            if box is None:
                return None
            r0, r1, c0, c1 = box
            u = self._u[c0:c1][None, :]
            v = self._v[r0:r1][:, None]
            rho_e = rho - self._shrink * c[2]
            if rho_e <= 0:
                return None
            b = u * c[0] + v * c[1] + c[2]
            a = u * u + v * v + 1.0
            disc = b * b - a * (c @ c - rho_e * rho_e)
            hit = disc >= 0.0
            if not hit.any():
                return None
            uu = np.broadcast_to(u, hit.shape)[hit]
            vv = np.broadcast_to(v, hit.shape)[hit]
            # the true sphere (not the shrunk one) is what is lit
            disc_t = b[hit] ** 2 - a[hit] * (c @ c - rho * rho)
            t = (b[hit] - np.sqrt(np.maximum(disc_t, 0.0))) / a[hit]
            P = np.stack([uu * t, vv * t, t], axis=1)
            n = (P - c) / rho
            return box, hit, t, P, n, c
        # box: slab test in the box frame; first a quick look at its bounding sphere
        rb = float(self.model.geom_rbound[g])
        if c[2] - rb > self._near and self._bbox_sphere(c, rb) is None:
            return None
        h = np.array(self.model.geom_size[g], float)
        Rb = R.T @ np.array(data.geom_xmat[g]).reshape(3, 3)  # box axes in the cam frame
        corners = c + (self._corners * h) @ Rb.T
        box = self._bbox_points(corners)
        if box is None:
            return None
        r0, r1, c0, c1 = box
        shape = (r1 - r0, c1 - c0)
        d = np.empty(shape + (3,))
        d[..., 0] = self._u[c0:c1][None, :]
        d[..., 1] = self._v[r0:r1][:, None]
        d[..., 2] = 1.0
        db = d @ Rb  # ray directions in the box frame
        ob = Rb.T @ (-c)  # focal point in the box frame
        depth = max(float(c[2]), self._near)
        he = np.maximum(h - self._shrink * depth, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / db
            t1 = (-he - ob) * inv
            t2 = (he - ob) * inv
        tmin = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2))
        tmax = np.where(np.isnan(t1), np.inf, np.maximum(t1, t2))
        tn = tmin.max(axis=-1)
        tf = tmax.min(axis=-1)
        hit = (tn <= tf) & (tn > 0)
        if not hit.any():
            return None
        axis = tmin.argmax(axis=-1)[hit]
        dh = d[hit]
        # the true box is lit; the face hit by the shrunk box is the true one for all but rim pixels
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.nanmax(np.minimum((-h - ob) / db[hit], (h - ob) / db[hit]), axis=-1)
        P = dh * t[:, None]
        sign = -np.sign(db[hit][np.arange(len(axis)), axis])
        n = Rb[:, axis].T * sign[:, None]
        return box, hit, t, P, n, c

    def _colour(self, data, obj: _Object, O, R, P, n, c, gain: float) -> np.ndarray:
        """Predicted 8-bit RGB (N x 3) of hit points P with normals n (cam frame)."""
        L = self._lights
        rgba = obj.rgba
        base = obj.emission * rgba + (L.ambient + (L.head_ambient if L.head_active else 0.0)) * rgba
        act = self._active_lights
        lpos_w = np.asarray(data.light_xpos, float)[act]
        lpos = (lpos_w - O) @ R  # light positions, cam frame
        ldir = np.asarray(data.light_xdir, float)[act] @ R
        exact = self.params.exact_lighting
        # per light: direction (3,) or (N, 3), factor (scalar or (N,)), lit mask or None
        if exact:
            to_l = lpos[:, None, :] - P[None, :, :]  # k x N x 3
            dist = np.sqrt((to_l * to_l).sum(-1))
            lv = to_l / dist[..., None]
            cs = -(lv * ldir[:, None, :]).sum(-1)
        else:
            to_l = lpos - c
            dist = np.sqrt((to_l * to_l).sum(-1))
            lv = to_l / dist[:, None]
            cs = -(lv * ldir).sum(-1)
        a = L.attenuation[act]
        if exact:
            f = 1.0 / (a[:, 0, None] + a[:, 1, None] * dist + a[:, 2, None] * dist * dist)
            spot_f = np.where(cs >= L.cos_cutoff[act, None], np.maximum(cs, 0.0) ** L.exponent[act, None], 0.0)
            f = np.where(L.spot[act, None], f * spot_f, f)
            dirl = L.directional[act]
            if dirl.any():
                lv[dirl] = -ldir[dirl][:, None, :]
                f[dirl] = 1.0
        else:
            f = 1.0 / (a[:, 0] + a[:, 1] * dist + a[:, 2] * dist * dist)
            spot_f = np.where(cs >= L.cos_cutoff[act], np.maximum(cs, 0.0) ** L.exponent[act], 0.0)
            f = np.where(L.spot[act], f * spot_f, f)
            dirl = L.directional[act]
            if dirl.any():
                lv[dirl] = -ldir[dirl]
                f[dirl] = 1.0
        lit = [None] * len(act)
        if self.params.shadows:
            C_w = None
            P_w = None
            for j in np.flatnonzero(L.castshadow[act]):
                if not np.any(f[j] > 0):
                    continue
                if C_w is None:
                    C_w = O + R @ c
                state = self._shadow_state(data, obj, C_w, int(act[j]))
                if state == 0:
                    f[j] = 0.0
                elif state < 0:  # a shadow edge crosses the object: one ray per pixel
                    if P_w is None:
                        P_w = O + P @ R.T
                    lit[j] = self._lit_pixels(data, obj, lpos_w[j], P_w, ('light', j))
        diffuse = L.diffuse[act] * rgba
        specular = L.specular[act] * obj.specular
        use_spec = self.params.specular and obj.specular > 0
        shin = 128.0 * obj.shininess
        if exact:
            ndl = np.maximum((n[None] * lv).sum(-1), 0.0) * f  # k x N
            for j, m_lit in enumerate(lit):
                if m_lit is not None:
                    ndl[j] *= m_lit
            col = ndl.T @ diffuse
            if use_spec and specular.any():
                vv = -P / np.sqrt((P * P).sum(1))[:, None]
                hv = lv + vv[None]
                hv /= np.sqrt((hv * hv).sum(-1))[..., None]
                ndh = _power(np.maximum((n[None] * hv).sum(-1), 0.0), shin) * (ndl > 0) * f
                col += ndh.T @ specular
        else:
            on = np.flatnonzero(f > 0)
            Lm = lv[on].T  # 3 x k'
            ndl = n @ Lm
            np.maximum(ndl, 0.0, out=ndl)
            for jj, j in enumerate(on):
                if lit[j] is not None:
                    ndl[:, jj] *= lit[j]
            col = ndl @ (diffuse[on] * f[on, None])
            S = specular[on] * f[on, None]
            if use_spec and S.any():
                view_c = -c / math.sqrt(c @ c)  # toward the camera, at the object's centre
                Hm = Lm + view_c[:, None]
                Hm /= np.sqrt((Hm * Hm).sum(0))
                ndh = _power(np.maximum(n @ Hm, 0.0), shin)
                ndh[ndl <= 0] = 0.0
                col += ndh @ S
        if L.head_active:
            # the headlight: directional, along the line of sight (toward the camera = -z)
            col += np.maximum(-n[:, 2], 0.0)[:, None] * (L.head_diffuse * rgba)
        if obj.kind == _SPHERE:
            col *= self.params.sphere_light_gain
        col += base
        if gain != 1.0:
            col *= gain
        np.clip(col, 0.0, 1.0, out=col)
        return (col * 255.0 + 0.5).astype(np.uint8)

    def _shadow_state(self, data, obj: _Object, C_w: np.ndarray, i: int) -> int:
        """Light i on the object (5.3.2's shadows): 1 lit, 0 in shadow, -1 a shadow edge
        crosses it. Rays from the light to the centre and four points around it."""
        lpos = np.array(data.light_xpos[i])
        if self._lights.directional[i]:
            vec = -np.array(data.light_xdir[i])
            start = C_w + vec * (float(self.model.geom_rbound[obj.geom]) + 1e-4)
            dist = mujoco.mj_ray(self.model, data, start, vec, self._groups, 1, obj.body, self._geomid)
            return 0 if dist >= 0 else 1
        u = C_w - lpos
        du = math.sqrt(u @ u)
        if du <= 0:
            return 1
        u = u / du
        # two unit vectors across the light's direction
        a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = a - (a @ u) * u
        e1 /= math.sqrt(e1 @ e1)
        e2 = np.array([u[1] * e1[2] - u[2] * e1[1], u[2] * e1[0] - u[0] * e1[2], u[0] * e1[1] - u[1] * e1[0]])
        r = 0.9 * float(self.model.geom_rbound[obj.geom])
        n_lit = 0
        for pt in (C_w, C_w + r * e1, C_w - r * e1, C_w + r * e2, C_w - r * e2):
            vec = pt - lpos
            dist = mujoco.mj_ray(self.model, data, lpos, vec, self._groups, 1, -1, self._geomid)
            n_lit += not (dist >= 0 and int(self._geomid[0]) != obj.geom and dist < 1.0 - 1e-6)
        return 1 if n_lit == 5 else (0 if n_lit == 0 else -1)

    def _lit_pixels(self, data, obj: _Object, lpos: np.ndarray, pts_w: np.ndarray, key=None, left=None) -> np.ndarray:
        """Per point: does the segment from the light reach it (or the object) unblocked?

        The model is ``mj_multiRay`` from the light (nearest geom other than the object,
        closer than the point: blocked). With ``closed_form_rays`` the rays are tested
        only against the object and the geoms that the clearance tests of ``_clear``
        cannot rule out of the segments from the light to the object (no other geom can
        be met before the point), nearest first in geom order as MuJoCo takes them
        (``sim.geom_rays``); ``key`` names the light for the clearance cache."""
        vec = np.ascontiguousarray(pts_w - lpos)
        nray = len(pts_w)
        cand = None
        if self.params.closed_form_rays:
            gset = self._shadow_pre[obj.geom]
            if left is None:  # (``left``: the caller's _in_the_way for this light and object)
                left = self._in_the_way(data, lpos, np.asarray(data.geom_xpos[obj.geom]), gset,
                                        key if key is not None else ("light at", tuple(lpos.tolist())))
            if left is not None:
                gids = gset["gid"][left]
                if self._closed_form[gids].all():
                    cand = sorted(set(gids.tolist()) | {obj.geom})
        if cand is not None:
            m = self.model
            xpos, xmat = data.geom_xpos, data.geom_xmat
            a = vec[:, 0] * vec[:, 0] + vec[:, 1] * vec[:, 1] + vec[:, 2] * vec[:, 2]
            dist = np.full(nray, -1.0)
            gid = np.full(nray, -1, np.intp)
            for g in cand:  # ascending geom ids, the object's included: MuJoCo's order and tie rule
                x = geom_rays.ray_geom(m.geom_type[g], m.geom_size[g], xpos[g], xmat[g], lpos, vec, a)
                closer = (x >= 0) & ((x < dist) | (dist < 0))
                dist[closer] = x[closer]
                gid[closer] = g
            return ~((gid >= 0) & (gid != obj.geom) & (dist < 1.0 - 1e-6))
        gid = np.empty(nray, np.int32)
        dist = np.empty(nray)
        mujoco.mj_multiRay(self.model, data, lpos, vec.reshape(-1), self._groups, 1, -1, gid, dist, None, nray,
                           math.inf)
        return ~((gid >= 0) & (gid != obj.geom) & (dist < 1.0 - 1e-6))

    def _occlusion(self, data, k: int, obj: _Object, O, R, c, box, t, pix_r, pix_c, cand_gids=None):
        """Boolean per keyed pixel: hidden behind another geom (rays only where needed).
        ``cand_gids``: the geoms that can be in the way, already found by a conservative
        test (``_in_the_way`` from the focal point); None: found here (step 1)."""
        m = self.model
        rho_t = float(m.geom_rbound[obj.geom])
        dC = math.sqrt(float(c.dot(c)))  # = np.linalg.norm(c), without its dispatch
        if dC <= rho_t:
            return None
        C_w = O + R @ c
        u = (C_w - O) / dC
        if cand_gids is None:
            idx = self._occ_idx[k]
            gid = self._occluders[idx]
            # 1. bounding spheres (planes: infinite) outside the cone from the focal point to the object
            xpos = np.asarray(data.geom_xpos)[gid]
            to_g = xpos - O
            dg = np.sqrt((to_g * to_g).sum(1))
            rb = self._rb_inf[idx]
            with np.errstate(invalid="ignore", divide="ignore"):
                cos_ang = (to_g @ u) / dg
                reach = math.asin(min(1.0, rho_t / dC)) + np.arcsin(np.minimum(rb / dg, 1.0))
                cand = (dg <= rb) | ((cos_ang >= np.cos(np.minimum(reach, math.pi))) & (dg - rb < dC + rho_t))
            cand &= (gid != obj.geom) & self._past_near(data, O, gid)
            if not cand.any():
                return None
            sub = cand.nonzero()[0]
            idx, gid = idx[sub], gid[sub]
            xpos, dg, rb = xpos[sub], dg[sub], rb[sub]
        else:
            if len(cand_gids) == 0:
                return None
            gid = np.asarray(cand_gids, np.intp)
            idx = self._occ_pos[gid]
            xpos = np.asarray(data.geom_xpos)[gid]
            to_g = xpos - O
            dg = np.sqrt((to_g * to_g).sum(1))
            rb = self._rb_inf[idx]
        xmat = np.asarray(data.geom_xmat)[gid].reshape(-1, 3, 3)
        centre = xpos + np.einsum("nij,nj->ni", xmat, self._aabb_c[idx])
        half = self._aabb_h[idx]
        inside = dg <= rb
        # 2. a face plane of the geom's box with both the focal point and the object outside it
        Ol = np.einsum("nji,nj->ni", xmat, O - centre)
        Cl = np.einsum("nji,nj->ni", xmat, C_w - centre)
        sep = ((Ol - half > 0) & (Cl - half > rho_t)) | ((-Ol - half > 0) & (-Cl - half > rho_t))
        cand = ~sep.any(axis=1)
        # 3. the box wholly beyond the object along the line of sight
        ul = np.einsum("nji,j->ni", xmat, u)
        near_proj = (centre - O) @ u - (np.abs(ul) * np.minimum(half, 1e6)).sum(1)
        cand &= ~(near_proj >= dC + rho_t)
        if not cand.any():
            return None
        # image region that each candidate can cover (None: all of the object's box)
        r0, r1, c0, c1 = box
        cj = cand.nonzero()[0]
        # per geom: may cover all of the object's box (around the focal point, a plane, huge)
        whole = (inside | ~np.isfinite(rb) | (half.max(axis=1) > 1e3)).tolist()
        regions = []
        for j in cj:
            g = int(gid[j])
            if self._geom_kind[g] in (_CAPSULE, _CYLINDER):
                # 4. capsules and cylinders (inside the capsule of the same axis and radius):
                # the axis segment further than radius + rho from the segment O -> C_w, or
                # the whole capsule beyond the object along the line of sight
                r_g, h_g = float(m.geom_size[g, 0]), float(m.geom_size[g, 1])
                X = data.geom_xmat[g]
                if _segment_distance(O, C_w, data.geom_xpos[g], X, h_g) > (r_g + rho_t) * (1.0 + 1e-9) + 1e-9:
                    continue
                z_u = abs(float(X[2] * u[0] + X[5] * u[1] + X[8] * u[2]))
                if float((data.geom_xpos[g] - O) @ u) - h_g * z_u - r_g >= (dC + rho_t) * (1.0 + 1e-9) + 1e-9:
                    continue
            if whole[j]:
                regions.append((j, None))
                continue
            pts = centre[j] + (self._corners * half[j]) @ xmat[j].T
            b = self._bbox_points((pts - O) @ R)
            if b is None:
                continue
            rr0, rr1, cc0, cc1 = max(b[0], r0), min(b[1], r1), max(b[2], c0), min(b[3], c1)
            if rr0 < rr1 and cc0 < cc1:
                regions.append((j, (rr0, rr1, cc0, cc1)))
        if not regions:
            return None
        if self.params.closed_form_rays and self._closed_form[gid[cj]].all():
            # a candidate that holds a sphere covering the object's whole view cone, all
            # of it nearer than the object, hides every pixel: no rays needed
            beta = math.asin(min(1.0, rho_t / dC))
            for j, _ in regions:
                if self._covers(data, int(gid[j]), O, u, beta, dC - rho_t):
                    return np.ones(len(pix_r), bool)
            # the rays against the candidates alone: a pixel is hidden when one of them is
            # met nearer than the object (any other geom was ruled out above, and the
            # object itself is met at t, so MuJoCo's nearest-geom answer is the same)
            hidden = np.zeros(len(pix_r), bool)
            n_hidden = 0
            for j, reg in regions:
                # only pixels no earlier candidate has hidden (the answer is an "or")
                if reg is None:
                    sel = (~hidden).nonzero()[0] if n_hidden else np.arange(len(pix_r))
                else:
                    rr0, rr1, cc0, cc1 = reg
                    sel = ((pix_r >= rr0) & (pix_r < rr1) & (pix_c >= cc0) & (pix_c < cc1) & ~hidden).nonzero()[0]
                    if len(sel) == 0:
                        continue
                d_cam = self._pixel_rays(pix_r[sel], pix_c[sel])
                g = int(gid[j])
                x = geom_rays.ray_geom(m.geom_type[g], m.geom_size[g], data.geom_xpos[g], data.geom_xmat[g],
                                       O, d_cam @ R.T)
                hidden[sel] = (x >= 0) & (x < t[sel] - 1e-7)
                n_hidden = int(np.count_nonzero(hidden))
                if n_hidden == len(pix_r):
                    break
            return hidden
        region = np.zeros((r1 - r0, c1 - c0), bool)
        for _, reg in regions:
            if reg is None:
                region[:] = True
                break
            rr0, rr1, cc0, cc1 = reg
            region[rr0 - r0 : rr1 - r0, cc0 - c0 : cc1 - c0] = True
        need = region[pix_r - r0, pix_c - c0]
        if not need.any():
            return None
        sel = np.flatnonzero(need)
        d_cam = self._pixel_rays(pix_r[sel], pix_c[sel])
        vec = np.ascontiguousarray((d_cam @ R.T).reshape(-1))
        nray = len(sel)
        hit_id = np.empty(nray, np.int32)
        dist = np.empty(nray)
        cutoff = float(np.max(t[sel]) * np.linalg.norm(d_cam, axis=1).max()) + 1e-3
        mujoco.mj_multiRay(m, data, O, vec, self._groups, 1, self._cam_body[k], hit_id, dist, None, nray, cutoff)
        hidden = np.zeros(len(pix_r), bool)
        hidden[sel] = (hit_id >= 0) & (hit_id != obj.geom) & (dist < t[sel] - 1e-7)
        return hidden

    def _covers(self, data, g: int, O: np.ndarray, u: np.ndarray, beta: float, d_near: float) -> bool:
        """True when geom ``g`` (a sphere, capsule or cylinder) holds a sphere that covers
        the cone from O along unit ``u`` of half-angle ``beta`` (the object's view cone)
        and lies wholly nearer to O than ``d_near`` (the object's nearest point): every
        pixel ray through the object then meets ``g`` first, by more than ``_occlusion``'s
        1e-7 tolerance. Margins of 1e-9 (relative) keep it conservative under rounding."""
        kind = self._geom_kind[g]
        size = self.model.geom_size[g]
        pos = data.geom_xpos[g]
        if kind == _SPHERE:
            X, r_s = pos, float(size[0])
        elif kind in (_CAPSULE, _CYLINDER):
            r, h = float(size[0]), float(size[1])
            X_mat = data.geom_xmat[g]
            z = np.array((X_mat[2], X_mat[5], X_mat[8]))
            # the axis point closest to the line of sight O + s u
            w = pos - O
            zu = float(z @ u)
            den = 1.0 - zu * zu
            s_ax = 0.0 if den < 1e-12 else float((zu * (w @ u) - (w @ z)) / den)
            s_ax = min(max(s_ax, -h), h)
            X = pos + s_ax * z
            r_s = r if kind == _CAPSULE else min(r, h - abs(s_ax))
            if r_s <= 0.0:
                return False
        else:
            return False
        v = X - O
        dX = math.sqrt(float(v @ v))
        # wholly in front with room to spare: a pixel is hidden when the geom is met 1e-7
        # (ray parameter, |d| < 1.2) before the object, so keep 1e-6 m between them
        if dX <= r_s or dX + r_s >= d_near * (1.0 - 1e-9) - 1e-6:
            return False  # around the focal point, or not wholly in front
        cos_ang = min(1.0, max(-1.0, float(v @ u) / dX))
        return math.acos(cos_ang) + beta <= math.asin(r_s / dX) * (1.0 - 1e-9) - 1e-12

    # --- fast sphere path (module docstring, "Speed") -----------------------------------

    def _init_fast_path(self) -> None:
        """Static caches of the fast paths: pixel-ray norms, light constants, keying
        constants, the window's side planes and the occluders' bounding spheres."""
        m = self.model
        cm = self.camera_model
        u, v = self._u, self._v
        # |d|^2 of the pixel rays d = (u, v, 1): the same values _footprint forms per box
        self._ray_a = (u * u)[None, :] + (v * v)[:, None] + 1.0
        L = self._lights
        act = self._active_lights
        self._all_active = len(act) == m.nlight
        self._l_att = L.attenuation[act]
        self._l_cos = L.cos_cutoff[act]
        self._l_exp = L.exponent[act]
        self._l_spot = L.spot[act]
        self._l_dir = L.directional[act]
        self._l_any_dir = bool(self._l_dir.any())
        self._l_cast = [int(j) for j in np.flatnonzero(L.castshadow[act])] if self.params.shadows else []
        self._l_diffuse = L.diffuse[act]
        self._l_specular = L.specular[act]
        self._fast_sphere = not self.params.exact_lighting
        # keying: (8-bit value) >> s = floor(clip(col, 0, 1) * 255 / 2^s + 0.5 / 2^s)
        step = float(1 << self._shift)
        self._q_scale = 255.0 / step
        self._q_off = 0.5 / step
        self._q_max = float((1 << self._bits) - 1)
        self._q_w = np.array([float(1 << (2 * self._bits)), float(1 << self._bits), 1.0])
        # the window's four side planes through the focal point (cam frame, outward unit
        # normals), half a pixel outside the outermost pixel centres: a geom whose bounding
        # sphere lies beyond one of them meets no pixel ray of the window
        cl, ch = (self._c0 - 0.5 - cm.cx) / cm.fx, (self._c1 - 0.5 - cm.cx) / cm.fx
        rl, rh = (self._r0 - 0.5 - cm.cy) / cm.fy, (self._r1 - 0.5 - cm.cy) / cm.fy
        planes = np.array([[-1.0, 0.0, cl], [1.0, 0.0, -ch], [0.0, -1.0, rl], [0.0, 1.0, -rh]])
        self._side = planes / np.sqrt((planes * planes).sum(1))[:, None]
        self._obj_geoms = np.array([o.geom for o in self._objects], np.intp)
        # moment weights 1, x, x^2 per column and 1, y, y^2 per row (exact integers)
        x = np.arange(cm.width, dtype=float)
        y = np.arange(cm.height, dtype=float)
        self._w_cols = np.stack([np.ones(cm.width), x, x * x], axis=1)
        self._w_rows = np.stack([np.ones(cm.height), y, y * y])
        self._obj_rb = np.asarray(m.geom_rbound, float)[self._obj_geoms]
        self._rho = {o.geom: float(m.geom_size[o.geom, 0]) for o in self._objects if o.kind == _SPHERE}
        self._static_data = mujoco.MjData(m)
        mujoco.mj_kinematics(m, self._static_data)
        # clearance pre-tests: per (camera, object) the candidate occluders other than the
        # object and the camera's body (as _occlusion); per object every drawn geom but
        # itself (the shadow rays of _shadow_state exclude no body)
        self._occ_pre = [{o.geom: self._geom_set(idx[self._occluders[idx] != o.geom], o) for o in self._objects}
                         for idx in self._occ_idx]
        # (opaque geoms only: mj_ray does not see the others, and the closed-form shadow
        # rays of _lit_pixels take their candidates from this set)
        opaque = self._occluders
        self._shadow_pre = {o.geom: self._geom_set(None, o, opaque[opaque != o.geom]) for o in self._objects}

    def _geom_set(self, sel, obj: _Object, gids=None):
        """Constants of a clearance test against a set of geoms (``_clear``): ``sel``
        indexes the candidate occluders, or ``gids`` are geom ids."""
        m = self.model
        gid = self._occluders[sel] if gids is None else np.asarray(gids, np.intp)
        plane = np.asarray(m.geom_type, int)[gid] == int(mujoco.mjtGeom.mjGEOM_PLANE)
        aabb = np.asarray(m.geom_aabb, float)[gid]
        half = aabb[:, 3:].copy()
        # a plane is one face (its +z side, MuJoCo's rays meet planes from there only)
        half[plane] = (1e300, 1e300, 0.0)
        offset = aabb[:, :3].copy()
        offset[plane] = 0.0
        rb = float(m.geom_rbound[obj.geom])
        reach = np.where(plane, np.inf, np.asarray(m.geom_rbound, float)[gid] + rb) * (1.0 + 1e-9) + 1e-9
        static = np.asarray(m.body_weldid)[np.asarray(m.geom_bodyid)[gid]] == 0  # welded to the world
        return {"gid": gid, "half": half, "offset": offset if offset.any() else None, "static": static,
                "planes": {}, "all": np.arange(len(gid)),
                "rb": rb, "reach2": reach * reach,
                "rbg": np.where(plane, np.inf, np.asarray(m.geom_rbound, float)[gid]) * (1.0 + 1e-9) + 1e-9,
                # capsules and cylinders: (axis half-length, radius + rb with margin), else None
                "round": [(float(m.geom_size[g, 1]), (float(m.geom_size[g, 0]) + rb) * (1.0 + 1e-9) + 1e-9)
                          if int(m.geom_type[g]) in (_CAPSULE, _CYLINDER) else None for g in gid]}

    def _past_near(self, data, O: np.ndarray, gids: np.ndarray) -> np.ndarray:
        """Per geom: can some of it lie beyond the render's near plane from the focal point O?
        False for one whose bounding sphere lies within ``_near`` of O (the eye's own base and
        yoke, 4-10 cm from its focal point): every point of it is nearer than the near plane,
        which clips it away, so it hides nothing (planes: True)."""
        rel = np.asarray(data.geom_xpos)[gids] - O
        reach = np.sqrt(np.einsum("ij,ij->i", rel, rel)) + self._rb_inf[self._occ_pos[gids]]
        return reach >= self._near

    def _clear(self, data, A: np.ndarray, C_w: np.ndarray, gset, key) -> bool:
        """Conservative: True only when no geom of ``gset`` can meet a segment from the
        point A to a point of the object's bounding sphere (centre C_w, radius rb): for
        every geom a face plane of its box (its local AABB) has A and the whole sphere
        outside it (the test of _occlusion, step 2), or its bounding sphere stays away
        from the segment A -> C_w. The faces of geoms welded to the world are cached per
        apex ``key`` (lights and focal points hardly move) and re-validated every call;
        with more than four geoms left near the segment it gives up (False)."""
        left = self._in_the_way(data, A, C_w, gset, key, give_up=4)
        return left is not None and len(left) == 0

    def _in_the_way(self, data, A: np.ndarray, C_w: np.ndarray, gset, key, give_up: int | None = None):
        """Indices into ``gset`` of the geoms that ``_clear``'s tests cannot rule out of
        the segments from A to the object's bounding sphere (every other geom of the set
        meets none of them); None when more than ``give_up`` are left near the segment
        after the bounding-sphere test."""
        rb = gset["rb"]
        planes = gset["planes"].get(key)
        if planes is None:
            planes = gset["planes"][key] = self._static_planes(A, gset)
        normals, offsets, sel, rest = planes
        if len(sel):
            sa = (normals @ A).reshape(-1, 3)
            sc = (normals @ C_w).reshape(-1, 3)
            fail = ~((sa > offsets) & (sc > offsets + rb)).any(axis=1)
            if fail.any():  # the apex or the object crossed the cached faces: test those geoms fully
                rest = np.concatenate([rest, sel[fail]])
        if len(rest) == 0:
            return rest
        gid = gset["gid"][rest]
        w = C_w - A
        dC = math.sqrt(float(w @ w))
        if dC <= 0.0:
            return None
        e = w / dC
        xpos_all = np.asarray(data.geom_xpos)
        rel = xpos_all[gid] - A
        s_raw = rel @ e
        s = np.minimum(np.maximum(s_raw, 0.0), dC)  # np.clip's values (the sign of a zero aside: squared below)
        off = rel - s[:, None] * e
        # bounding spheres away from the segment A -> C_w (every segment from A to the
        # object stays within rb of it), or wholly beyond the object as seen from A
        near = ((np.einsum("ij,ij->i", off, off) <= gset["reach2"][rest])
                & (s_raw - gset["rbg"][rest] <= dC + rb)).nonzero()[0]
        if len(near) == 0:
            return near
        if give_up is not None and len(near) > give_up:
            return None  # crowded (a hand around the ball): the rays decide
        # the few others: a face plane of the box with A and the whole sphere outside it
        g_near = gid[near]
        X = np.asarray(data.geom_xmat)[g_near].reshape(-1, 3, 3)
        xpos = xpos_all[g_near]
        if gset["offset"] is not None:
            xpos = xpos + np.einsum("nij,nj->ni", X, gset["offset"][rest[near]])
        half = gset["half"][rest[near]]
        al = np.einsum("nji,nj->ni", X, A - xpos)
        cl = np.einsum("nji,nj->ni", X, C_w - xpos)
        sep = ((al - half > 0) & (cl - half > rb)) | ((-al - half > 0) & (-cl - half > rb))
        left = rest[near[~sep.any(axis=1)]]
        if len(left) == 0:
            return left
        # capsules and cylinders (inside the capsule of the same axis and radius): their
        # axis segment further than radius + rb from the segment A -> C_w
        rnd = gset["round"]
        keep = [i for i in left.tolist() if rnd[i] is None
                or _segment_distance(A, C_w, xpos_all[gset["gid"][i]], data.geom_xmat[gset["gid"][i]], rnd[i][0])
                <= rnd[i][1]]
        return np.array(keep, np.intp)

    def _static_planes(self, A: np.ndarray, gset):
        """For the apex A (a light, a focal point): per geom welded to the world, the
        planes of the (up to three) faces of its box that A lies more than 1 mm outside
        (world normals, offsets n . x_face; unused slots never pass), so that ``_clear``
        tests all of them with one product; the indices of those geoms and of the others."""
        gid = gset["gid"]
        # poses of world-welded geoms from the model alone (whatever state ``data`` is in)
        X = np.asarray(self._static_data.geom_xmat)[gid].reshape(-1, 3, 3)
        xpos = np.asarray(self._static_data.geom_xpos)[gid]
        if gset["offset"] is not None:
            xpos = xpos + np.einsum("nij,nj->ni", X, gset["offset"])
        half = gset["half"]
        al = np.einsum("nji,nj->ni", X, A - xpos)
        sign = np.where(al >= 0.0, 1.0, -1.0)
        usable = np.abs(al) - half > 1e-3  # (n, 3): A outside the face of this axis
        ok = gset["static"] & usable.any(axis=1)
        n = np.swapaxes(X, 1, 2) * sign[:, :, None]  # (n, 3 axes, 3): outward face normals
        d = np.einsum("nij,nj->ni", n, xpos) + half
        d[~usable] = np.inf
        sel = np.flatnonzero(ok)
        return n[sel].reshape(-1, 3).copy(), d[sel].copy(), sel, np.flatnonzero(~ok)

    def _object_lights(self, data, obj: _Object, C_w: np.ndarray):
        """Per active light at the object's centre C_w (world frame): positions ``xl``,
        unit directions ``lv``, factors ``f`` (attenuation x spot, 0 in shadow) and the
        ``edge`` list of (light, its _in_the_way result) whose shadow edge crosses the
        object. They depend on the state alone, not on the camera, so the second camera
        of a field reuses the first one's (read-only arrays), found by the bytes of
        everything they read: geom and light poses (and flex vertices, for mj_ray)."""
        key = (obj.geom, C_w.tobytes(), data.geom_xpos.tobytes(), data.geom_xmat.tobytes(), data.light_xpos.tobytes(),
               data.light_xdir.tobytes(), data.flexvert_xpos.tobytes() if self.model.nflex else b"")
        memo = self._lights_memo
        if memo is not None and memo[0] == key:
            return memo[1]
        xl = np.array(data.light_xpos)  # a copy: the memo must not follow a later state
        xd = np.asarray(data.light_xdir)
        if not self._all_active:
            xl, xd = xl[self._active_lights], xd[self._active_lights]
        to_l = xl - C_w
        dist = np.sqrt(np.einsum("ij,ij->i", to_l, to_l))
        lv = to_l / dist[:, None]
        cs = -np.einsum("ij,ij->i", lv, xd)
        att = self._l_att
        f = 1.0 / (att[:, 0] + att[:, 1] * dist + att[:, 2] * dist * dist)
        spot_f = np.where(cs >= self._l_cos, np.maximum(cs, 0.0) ** self._l_exp, 0.0)
        f = np.where(self._l_spot, f * spot_f, f)
        if self._l_any_dir:
            dl = self._l_dir
            lv[dl] = -xd[dl]
            f[dl] = 1.0
        edge = []  # lights whose shadow edge crosses the object
        for j in self._l_cast:
            if not f[j] > 0:
                continue
            i_l = int(self._active_lights[j])
            left = None
            if not self._l_dir[j]:
                left = self._in_the_way(data, xl[j], C_w, self._shadow_pre[obj.geom], ('light', j))
                if left is not None and len(left) == 0:
                    continue  # nothing between the light and the object: lit (state 1)
            state = self._shadow_state(data, obj, C_w, i_l)
            if state == 0:
                f[j] = 0.0
            elif state < 0:  # one shadow ray per pixel, cast below
                edge.append((j, left))
        for a in (xl, lv, f):
            a.flags.writeable = False
        out = xl, lv, f, edge
        self._lights_memo = (key, out)
        return out

    def _sphere_fast(self, data, k: int, obj: _Object, O: np.ndarray, R: np.ndarray, gain: float, C_w: np.ndarray):
        """(box, codes) of a sphere: its keyed colour codes on its bounding box (h x w
        uint8, 0 off the object or where it does not key), None if nothing keys.

        The same model as ``_footprint`` + ``_colour`` (object-centre light vectors) +
        keying + ``_occlusion``, evaluated on the box's pixel grid in a few whole-array
        passes: every lighting term is a dot product of the normal n = (t d - c) / rho
        with a fixed direction, i.e. linear in (t u, t v, t, 1), so one matrix product
        gives all of them and a second one the three colour channels, already scaled to
        the table's bins (module docstring, "Speed")."""
        rho = self._rho[obj.geom]
        w_c = C_w - O
        c = R.T @ w_c
        box = self._bbox_sphere(c, rho)
        if box is None:
            return None
        r0, r1, c0, c1 = box
        cz = c[2]
        rho_e = rho - self._shrink * cz
        if rho_e <= 0:
            return None
        u = self._u[c0:c1]
        v = self._v[r0:r1]
        b = (u * c[0])[None, :] + (v * c[1])[:, None]
        b += cz
        a = self._ray_a[r0:r1, c0:c1]
        cc = c @ c
        bb = b * b
        hit = bb - a * (cc - rho_e * rho_e) >= 0.0
        if not hit.any():
            return None
        h, w = hit.shape
        hw = h * w
        # the true sphere (not the shrunk one) is what is lit: ray parameter t per pixel
        P4 = np.empty((4, h, w))
        t = P4[2]
        np.subtract(bb, a * (cc - rho * rho), out=t)
        np.maximum(t, 0.0, out=t)
        np.sqrt(t, out=t)
        np.subtract(b, t, out=t)
        np.divide(t, a, out=t)
        np.multiply(t, u, out=P4[0])
        np.multiply(t, v[:, None], out=P4[1])
        P4[3] = 1.0
        # occlusion first, on the whole footprint: hidden pixels need no lighting and no
        # shadow rays (the answer per pixel is the same as testing the keyed ones after),
        # and a ball wholly behind the thrower costs no lighting at all
        gset = self._occ_pre[k][obj.geom]
        left = self._in_the_way(data, O, C_w, gset, ('cam', k))
        if left is not None and len(left):
            left = left[self._past_near(data, O, gset["gid"][left])]
        if left is None or len(left):
            rr, cc = np.nonzero(hit)
            hidden = self._occlusion(data, k, obj, O, R, c, box, t[rr, cc], rr + r0, cc + c0,
                                     None if left is None else gset["gid"][left])
            if hidden is not None and hidden.any():
                if hidden.all():
                    return None  # nothing of it can key
                hit[rr[hidden], cc[hidden]] = False
        # lights at the object's centre (world frame), as _colour; the same for both cameras
        L = self._lights
        xl, lv, f, edge = self._object_lights(data, obj, C_w)
        on = (f > 0).nonzero()[0]
        n_on = len(on)
        f_on = f[on]
        rgba = obj.rgba
        diffuse = self._l_diffuse[on] * rgba * f_on[:, None]  # (n_on, 3)
        spec = self._l_specular[on] * obj.specular * f_on[:, None]
        use_spec = self.params.specular and obj.specular > 0 and bool(spec.any())
        head = L.head_active
        # rows: diffuse per light on, headlight, ones (base), half vectors per light on
        i_head = n_on
        i_one = n_on + head
        i_spec = i_one + 1
        m = i_spec + (n_on if use_spec else 0)
        D_w = np.zeros((m, 3))
        D_w[:n_on] = lv[on]
        if head:
            D_w[i_head] = -R[:, 2]  # toward the camera along its line of sight
        if use_spec:
            view = -w_c / math.sqrt(float(w_c @ w_c))
            hv = lv[on] + view
            D_w[i_spec:] = hv / np.sqrt(np.einsum("ij,ij->i", hv, hv))[:, None]
        E = np.empty((m, 4))
        E[:, :3] = D_w @ R
        E[:, 3] = -(D_w @ w_c)
        E *= 1.0 / rho
        E[i_one] = (0.0, 0.0, 0.0, 1.0)
        X = E @ P4.reshape(4, hw)  # n . direction per pixel, and the ones row
        np.maximum(X, 0.0, out=X)
        for j, left in edge:
            row = X[int(np.searchsorted(on, j))]
            # pixels facing away from the light are dark with or without its shadow
            need = (hit.ravel() & (row > 0.0)).nonzero()[0]
            if len(need):
                P_w = O + P4[:3].reshape(3, hw)[:, need].T @ R.T
                row[need[~self._lit_pixels(data, obj, xl[j], P_w, ('light', j), left)]] = 0.0
        if use_spec:
            Y = X[i_spec:]
            _power_inplace(Y, 128.0 * obj.shininess)
            Y *= X[:n_on] > 0.0
        sg = self.params.sphere_light_gain
        qg = gain * self._q_scale
        K = np.empty((3, m))
        K[:, :n_on] = diffuse.T * (sg * qg)
        if head:
            K[:, i_head] = L.head_diffuse * rgba * (sg * qg)
        base = obj.emission * rgba + (L.ambient + (L.head_ambient if L.head_active else 0.0)) * rgba
        K[:, i_one] = base * qg + self._q_off
        if use_spec:
            K[:, i_spec:] = spec.T * (sg * qg)
        Q = K @ X
        np.floor(Q, out=Q)
        np.minimum(Q, self._q_max, out=Q)
        np.maximum(Q, 0.0, out=Q)
        code = self._lut.take((self._q_w @ Q).astype(np.intp)).reshape(h, w)
        code *= hit
        return box, code

    def _keyed_general(self, data, k: int, obj: _Object, O, R, gain: float):
        """(box, codes) of any coloured object through _footprint and _colour."""
        fp = self._footprint(data, obj, O, R)
        if fp is None:
            return None
        box, hit, t, P, n, c = fp
        rgb = self._colour(data, obj, O, R, P, n, c, gain)
        s = self._shift
        idx = ((rgb[:, 0] >> s).astype(np.intp) << (2 * self._bits)) | (
            (rgb[:, 1] >> s).astype(np.intp) << self._bits) | (rgb[:, 2] >> s)
        code = self._lut[idx]
        on = code != 0
        if not on.any():
            return None
        rr, cc = np.nonzero(hit)
        rr = rr[on] + box[0]
        cc = cc[on] + box[2]
        code = code[on]
        hidden = self._occlusion(data, k, obj, O, R, c, box, t[on], rr, cc)
        if hidden is not None:
            vis = ~hidden
            rr, cc, code = rr[vis], cc[vis], code[vis]
        grid = np.zeros((box[1] - box[0], box[3] - box[2]), np.uint8)
        grid[rr - box[0], cc - box[2]] = code
        return box, grid

    def _in_window(self, data, O: np.ndarray, R: np.ndarray):
        """Per coloured object: its world centre, or None where its bounding sphere lies
        wholly behind the near plane or beyond a side of the window's view pyramid (then
        no pixel of the window sees it)."""
        C = np.asarray(data.geom_xpos)[self._obj_geoms]
        cam = (C - O) @ R
        rb = self._obj_rb
        out_side = (cam @ self._side.T).max(axis=1) > rb
        behind = cam[:, 2] + rb <= self._near
        gone = out_side | behind
        return [None if gone[i] else C[i] for i in range(len(gone))]

    def _single_blob(self, mb: np.ndarray, r0: int, c0: int):
        """(blob or None, pixels, edges) of a boolean mask (h x w, origin (r0, c0)) that
        is one 8-connected set with one run of pixels per row (the footprint of a ball,
        whole or cut by a lighting edge), in closed form from the runs; None when the
        mask is not of that form (then the board's general analysis applies)."""
        rows_on = mb.any(axis=1)
        ri = rows_on.nonzero()[0]
        nr = len(ri)
        if nr == 0 or int(ri[-1]) - int(ri[0]) + 1 != nr:
            return None
        mm = mb[ri[0] : ri[-1] + 1]
        w = mm.shape[1]
        # horizontal edges (outside the mask counts as unset): two per run
        hx = (int(np.count_nonzero(mm[:, 1:] != mm[:, :-1])) + int(np.count_nonzero(mm[:, 0]))
              + int(np.count_nonzero(mm[:, -1])))
        if hx != 2 * nr:
            return None
        first = mm.argmax(axis=1).astype(float)
        last = (w - 1.0) - mm[:, ::-1].argmax(axis=1)
        lo = np.maximum(first[1:], first[:-1])
        hi = np.minimum(last[1:], last[:-1])
        ov = hi - lo
        if nr > 1 and float(ov.min()) < -1.0:
            return None  # two runs of consecutive rows do not touch: more than one blob
        # moments: sums of 1, x, x^2 per row (one product), then over rows with 1, y, y^2
        S = self._w_rows[:, :nr] @ (mm.astype(float) @ self._w_cols[:w])  # S[p, q] = sum y^p x^q
        pixels = int(S[0, 0])
        # vertical edges: the symmetric differences of consecutive runs, top and bottom runs
        np.maximum(ov, -1.0, out=ov)
        edges = hx + 2 * pixels - 2 * int(ov.sum() + (nr - 1))
        if pixels < self.board_params.min_blob_pixels:
            return None, pixels, edges
        m00 = float(pixels)
        m10 = float(S[0, 1])
        m01 = float(S[1, 0])
        mu20 = float(S[0, 2]) - m10 * m10 / m00
        mu11 = float(S[1, 1]) - m10 * m01 / m00
        mu02 = float(S[2, 0]) - m01 * m01 / m00
        blob = blob_from_moments(m00, m10, m01, mu20, mu11, mu02, row0=r0 + int(ri[0]), col0=c0)
        return blob, pixels, edges


    # --- per camera -------------------------------------------------------------------

    def _keyed(self, data: mujoco.MjData, k: int, gain: float):
        """[(box, codes)] per coloured object with keyed pixels: codes is the box's
        h x w uint8 colour codes (bit j = colour j), 0 where nothing keys."""
        if not 0 <= k < len(self.camera_ids):
            raise ValueError(f"camera index must be in [0, {len(self.camera_ids)}), got {k!r}")
        if self._lut is None:
            raise ValueError("keying needs a ColourTable: this FastCameras was built without one")
        O, R = self._pose(data, k)
        out = []
        for obj, C_w in zip(self._objects, self._in_window(data, O, R)):
            if C_w is None:
                continue
            if obj.kind == _SPHERE and self._fast_sphere:
                r = self._sphere_fast(data, k, obj, O, R, gain, C_w)
            else:
                r = self._keyed_general(data, k, obj, O, R, gain)
            if r is not None:
                out.append(r)
        return out

    def object_pixels(
        self, data: mujoco.MjData, k: int, geom: str | int, gain: float = 1.0, visible_only: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rows, cols, rgb) of a coloured object's footprint in camera ``k``'s window with
        its predicted colours (N x 3 uint8), before keying; hidden pixels dropped unless
        ``visible_only`` is False (for training and diagnostics)."""
        gid = int(geom) if isinstance(geom, (int, np.integer)) else mujoco.mj_name2id(
            self.model, mujoco.mjtObj.mjOBJ_GEOM, geom)
        objs = [o for o in self._objects if o.geom == gid]
        if not objs:
            raise ValueError(f"{geom!r} is not one of the coloured geoms")
        if not 0 <= k < len(self.camera_ids):
            raise ValueError(f"camera index must be in [0, {len(self.camera_ids)}), got {k!r}")
        O, R = self._pose(data, k)
        fp = self._footprint(data, objs[0], O, R)
        if fp is None:
            return np.zeros(0, int), np.zeros(0, int), np.zeros((0, 3), np.uint8)
        box, hit, t, P, n, c = fp
        rr, cc = np.nonzero(hit)
        rr, cc = rr + box[0], cc + box[2]
        rgb = self._colour(data, objs[0], O, R, P, n, c, gain)
        if visible_only:
            hidden = self._occlusion(data, k, objs[0], O, R, c, box, t, rr, cc)
            if hidden is not None:
                rr, cc, rgb = rr[~hidden], cc[~hidden], rgb[~hidden]
        return rr, cc, rgb

    def codes(self, data: mujoco.MjData, k: int, gain: float = 1.0) -> np.ndarray:
        """H x W uint8 colour codes (bit j = colour j) that the board would key from a
        render of camera ``k`` (0-based), zero outside the usable window."""
        cm = self.camera_model
        img = np.zeros((cm.height, cm.width), np.uint8)
        for (r0, r1, c0, c1), code in self._keyed(data, k, gain):
            img[r0:r1, c0:c1] |= code
        return img

    def analyse(self, data: mujoco.MjData, k: int, gain: float = 1.0) -> FrameContent:
        """Blobs per colour, keyed pixels and edges that camera ``k`` (0-based) would give
        its board (2.3, 3.2.3): same analysis as ``VisionBoard.analyse`` on a render."""
        keyed = self._keyed(data, k, gain)
        names = self.table.names
        p = self.board_params
        if not keyed:
            return FrameContent(blobs={name: () for name in names}, pixels=0, edges=0)
        if len(keyed) == 1:
            (r0, _r1, c0, _c1), roi = keyed[0]
        else:
            r0 = min(b[0][0] for b in keyed)
            r1 = max(b[0][1] for b in keyed)
            c0 = min(b[0][2] for b in keyed)
            c1 = max(b[0][3] for b in keyed)
            roi = np.zeros((r1 - r0, c1 - c0), np.uint8)
            for (br0, br1, bc0, bc1), code in keyed:
                roi[br0 - r0 : br1 - r0, bc0 - c0 : bc1 - c0] |= code
        blobs: dict[str, tuple] = {}
        pixels = edges = 0
        single = len(names) == 1
        for j, name in enumerate(names):
            mask = roi if single else (roi & np.uint8(1 << j))
            # one colour: codes are 0 or 1, so the mask is its own boolean view
            res = self._single_blob(mask.view(bool) if single else mask != 0, r0, c0)
            if res is not None:
                blob, n_px, n_edges = res
                blobs[name] = () if blob is None else (blob,)
                pixels += n_px
                edges += n_edges
                continue
            # the board's own analysis (VisionBoard.analyse): blobs, pixels, edges in one pass
            blobs[name], n_px, n_edges = analyse_mask(mask, p.max_blobs, p.min_blob_pixels, (r0, c0))
            pixels += n_px
            edges += n_edges
        return FrameContent(blobs=blobs, pixels=pixels, edges=edges)


class GeometricBoard:
    """The board's clock for the geometric path: ``VisionBoard.process_all``'s timing
    and overrun rule (5.3.2) applied to a ``FrameContent`` instead of an image.

    With the same ``rng`` seed and the same content it returns the same packets, frame
    counts and arrival times as ``VisionBoard`` (one jitter draw per admitted field).
    """

    def __init__(self, camera: int, colours: Sequence[str], params: BoardParams, rng: np.random.Generator):
        if isinstance(camera, bool) or camera not in (1, 2):
            raise ValueError(f"camera must be 1 or 2, got {camera!r}")
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if not colours:
            raise ValueError("the board needs at least one colour")
        self.camera = int(camera)
        self.colours = tuple(colours)
        self.params = params
        self.rng = rng
        self.clock = BoardClock(params)

    @property
    def frame_count(self) -> int:
        return self.clock.frame_count

    def admit(self, t_capture: float) -> int | None:
        """Register the field taken at ``t_capture``; its frame count, or None if missed."""
        return self.clock.admit(t_capture)

    def finish(self, frame: int, content: FrameContent, t_capture: float) -> dict[str, BlobPacket]:
        """The packets of an admitted field with the work its content costs."""
        p = self.params
        jitter = 0.0
        if p.jitter_sd_s > 0:
            cap = 3.0 * p.jitter_sd_s
            jitter = min(max(float(self.rng.normal(0.0, p.jitter_sd_s)), -cap), cap)  # = np.clip
        work = max(0.0, compute_time(p, content.pixels, content.edges, content.n_blobs) + jitter)
        t_arrival = self.clock.finish(work, content.n_blobs)
        t = float(t_capture)
        return {name: BlobPacket(self.camera, name, frame, t, t_arrival, tuple(content.blobs.get(name, ())))
                for name in self.colours}

    def process_all(self, content: FrameContent, t_capture: float) -> dict[str, BlobPacket] | None:
        """One packet per colour for the field at ``t_capture``, or None if missed (5.3.2)."""
        frame = self.admit(t_capture)
        if frame is None:
            return None
        return self.finish(frame, content, t_capture)
