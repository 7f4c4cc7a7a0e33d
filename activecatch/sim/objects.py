"""Floor objects for the grasp-and-sort experiment (3.5, Fig. 3-13).

The thesis picks "up to fifteen objects semi-randomly placed about the full
workspace of the WAM", not allowed to overlap (3.5, footnote 4), and sorts
them by aspect ratio (spherical or not) and by weight. Here the objects are
fluorescent-orange balls and boxes (the fast camera path keys only spheres
and boxes, ``sim.vision_link``); a "long cylinder" is modelled as a long box.

``sample_objects(rng, n)`` draws the ground truth; ``build_model(objects)``
adds them to the lab scene as free bodies with ``mujoco.MjSpec`` and compiles.
Positions are drawn in the WAM frame (radius 0.38-0.70 m, on the thrower's
side, WAM -x) and kept in world coordinates in ``FloorObject``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from activecatch.config import DEFAULT, Config
from activecatch.sim.scene import SCENE_XML

KINDS = ("ball", "block", "rod")
#: Mass range of the objects, kg (brief: light and heavy, 30-300 g).
MASS_RANGE = (0.03, 0.30)
#: Light/heavy boundary used for sorting, kg (choose: the middle of the range).
HEAVY_MASS = 0.12
#: Placement annulus in the WAM frame, m, and azimuth half-width about WAM -x (choose).
RADIUS_RANGE = (0.38, 0.70)
AZIMUTH_HALF_WIDTH = math.radians(80.0)
#: Free space kept between the footprints of two objects, m (choose).
CLEARANCE = 0.04
#: Contact of the objects on the foam and with the fingers (choose; like the ball's).
OBJECT_CONTACT = dict(condim=4, friction=[1.0, 0.01, 0.002], solref=[0.004, 1.0], solimp=[0.95, 0.99, 0.001, 0.5, 2.0])


@dataclass(frozen=True)
class FloorObject:
    """Ground truth of one object: ``size`` is MuJoCo's (radius, or box half sizes), m."""

    name: str
    kind: str  # "ball", "block" or "rod"
    size: tuple
    mass: float  # kg
    p_world: tuple  # centre, m
    yaw: float  # rotation of the box's long (x) axis about world z, rad

    @property
    def spherical(self) -> bool:
        return self.kind == "ball"

    @property
    def heavy(self) -> bool:
        return self.mass >= HEAVY_MASS

    @property
    def footprint_radius(self) -> float:
        """Radius of the circle around the top-view footprint, m."""
        s = self.size
        return float(s[0]) if self.kind == "ball" else float(math.hypot(s[0], s[1]))

    @property
    def height(self) -> float:
        """Height of the centre above the floor when resting, m."""
        return float(self.size[0] if self.kind == "ball" else self.size[2])

    def top_view_aspect(self) -> float:
        """Aspect ratio of the top-view silhouette as the vision board reports it
        (2.3: sqrt of the ratio of principal second moments); for a w x l
        rectangle the moments go as l^2 and w^2, so the aspect is l / w."""
        if self.kind == "ball":
            return 1.0
        return float(self.size[0] / self.size[1])

    def axis_world(self) -> np.ndarray:
        """Unit major axis in the floor plane (world frame)."""
        return np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])

    def to_dict(self) -> dict:
        d = asdict(self)
        d["size"] = list(self.size)
        d["p_world"] = list(self.p_world)
        return d


def _draw_shape(rng: np.random.Generator, kind: str) -> tuple:
    """Sizes (choose): fit between the Talon's fingers, 0.03 m wide jaws."""
    if kind == "ball":
        return (float(rng.uniform(0.025, 0.035)),)
    if kind == "block":
        w = float(rng.uniform(0.020, 0.026))
        return (float(w * rng.uniform(1.6, 2.0)), w, float(rng.uniform(0.022, 0.028)))
    w = float(rng.uniform(0.017, 0.022))
    return (float(rng.uniform(0.07, 0.09)), w, w)


def sample_objects(rng: np.random.Generator, n: int = 15, config: Config = DEFAULT,
                   max_tries: int = 5000) -> list[FloorObject]:
    """``n`` non-overlapping objects on the floor within the arm's reach (3.5).

    Kinds cycle ball, block, rod so every class is present; masses are drawn
    log-uniformly in ``MASS_RANGE``, alternating light and heavy halves so that
    both weights occur."""
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"need a positive number of objects, got {n!r}")
    room = config.room
    out: list[FloorObject] = []
    tries = since_last = 0
    lo, hi = math.log(MASS_RANGE[0]), math.log(MASS_RANGE[1])
    mid = math.log(HEAVY_MASS)
    while len(out) < n:
        tries += 1
        since_last += 1
        if since_last > 200:  # a crowded start: begin again
            out, since_last = [], 0
        if tries > max_tries:
            raise ValueError(f"could not place {n} objects apart within the reach annulus")
        i = len(out)
        kind = KINDS[i % 3]
        size = _draw_shape(rng, kind)
        heavy = (i // 3) % 2 == 1
        mass = float(math.exp(rng.uniform(mid + 0.2, hi) if heavy else rng.uniform(lo, mid - 0.2)))
        r = float(rng.uniform(*RADIUS_RANGE))
        az = math.pi + float(rng.uniform(-AZIMUTH_HALF_WIDTH, AZIMUTH_HALF_WIDTH))
        height = size[0] if kind == "ball" else size[2]
        p_wam = np.array([r * math.cos(az), r * math.sin(az), -room.wam_base_height + height])
        p_world = room.wam_to_world(p_wam)
        p_world[2] = height
        yaw = 0.0 if kind == "ball" else float(rng.uniform(-math.pi / 2, math.pi / 2))
        obj = FloorObject(f"object{i}", kind, size, mass, tuple(float(v) for v in p_world), yaw)
        if all(np.hypot(*(np.array(obj.p_world[:2]) - o.p_world[:2])) > obj.footprint_radius + o.footprint_radius + CLEARANCE
               for o in out):
            out.append(obj)
            since_last = 0
    return out


def build_spec(objects: list[FloorObject], scene_xml=SCENE_XML) -> mujoco.MjSpec:
    """The lab scene as an ``MjSpec`` with one free body per object."""
    spec = mujoco.MjSpec.from_file(str(scene_xml.resolve()))
    names = set()
    for o in objects:
        if o.name in names:
            raise ValueError(f"duplicate object name {o.name!r}")
        names.add(o.name)
        half = o.yaw / 2
        body = spec.worldbody.add_body(name=o.name, pos=list(o.p_world),
                                       quat=[math.cos(half), 0.0, 0.0, math.sin(half)])
        body.add_freejoint(name=f"{o.name}_free")
        gtype = mujoco.mjtGeom.mjGEOM_SPHERE if o.kind == "ball" else mujoco.mjtGeom.mjGEOM_BOX
        size = list(o.size) + [0.0] * (3 - len(o.size))
        body.add_geom(name=f"{o.name}_geom", type=gtype, size=size, mass=o.mass, material="fluoro_orange",
                      contype=1, conaffinity=3, **OBJECT_CONTACT)
    return spec


def build_model(objects: list[FloorObject], scene_xml=SCENE_XML) -> mujoco.MjModel:
    """Compiled lab model with the objects (see ``build_spec``)."""
    return build_spec(objects, scene_xml).compile()


class ObjectIndex:
    """Where the objects' free joints and geoms sit in a compiled model."""

    def __init__(self, model: mujoco.MjModel, objects: list[FloorObject]):
        self.objects = list(objects)
        self.qpos, self.qvel, self.geom, self.body = {}, {}, {}, {}
        for o in objects:
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{o.name}_free")
            if j < 0:
                raise ValueError(f"model has no object {o.name!r}")
            self.qpos[o.name] = int(model.jnt_qposadr[j])
            self.qvel[o.name] = int(model.jnt_dofadr[j])
            self.geom[o.name] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{o.name}_geom")
            self.body[o.name] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, o.name)

    def position(self, data: mujoco.MjData, name: str) -> np.ndarray:
        a = self.qpos[name]
        return data.qpos[a : a + 3].copy()

    def park(self, data: mujoco.MjData, name: str, p_world) -> None:
        """Put an object somewhere at rest (e.g. out of the way once sorted)."""
        a, v = self.qpos[name], self.qvel[name]
        data.qpos[a : a + 3] = p_world
        data.qvel[v : v + 6] = 0.0
