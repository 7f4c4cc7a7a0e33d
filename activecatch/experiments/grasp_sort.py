"""Pick and sort floor objects into four bins, driven by the eyes (3.5, Figs. 3-12 and 3-13).

``run(out_dir, seed, objects)`` places up to 15 objects on the foam apart
from one another (``sim.objects``), then repeats the Fig. 3-12 sequence until
the floor search finds nothing more: the eyes search the floor, the arm
grasps what they found (``behaviours.grasp``), the eyes verify the lift, the
arm weighs the object dynamically and drops it into the bin of its class
(spherical or not, light or heavy). An unsuccessful grasp is followed by a
re-search (3.5); a place where ``MAX_ATTEMPTS`` grasps failed is given up and
the search told to ignore it.

What is measured by what (say so in reports):

* Floor search, position: the floor search of 3.4.1 (``behaviours.search``,
  Fig. 3-10: raster, second camera, floor-height check, "Obstructed") on both
  vision boards' packets, and the triangulation of the two cameras' angles
  (3.2.2; "Obstructed": the first camera's line of sight met with the floor).
  The boards see the objects through the fast camera path by default
  (``sim.fast_camera``: exact ray-sphere / ray-box footprints, the scene's
  lighting and shadows keyed with the trained colour table, occlusion by the
  arm and the base), or rendered MuJoCo images through ``vision.board`` with
  ``rendered=True``.
* Major axis: the level axis from the two blobs' major-axis angles (3.2.3,
  ``geometry.orientation.floor_axis``); the Talon's forearm angle from it
  (``grasp.forearm_angle``).
* Spherical or not: the blobs' aspect ratio on square pixels (the board's
  aspect, 2.3, corrected for the 1.25:1 pixels) against
  ``EyeGraspParams.spherical_aspect``.
* Light or heavy: the twin's dynamic weighing (joint torques with and
  without the object), against ``objects.HEAVY_MASS``. Fully physical.
* The grasp, the lift and the drop: contact physics (no welds). Whether the
  lift succeeded is decided by the eyes (``FloorEyes.verify``: the object is
  gone from its floor spot and a blob is seen at the hand) and, where the
  fingers hide a held object from both eyes, by the weighing (a payload of at
  least ``MIN_HELD_MASS``).
* The verdicts in ``summary.json`` (picked, sorted, causes of failure, which
  object an attempt went for) are the twin's ground truth, used for judging
  only: nothing the robot decides reads it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np

from activecatch.behaviours.grasp import P_WEIGH_WAM, GraspController, tool_down_ik
from activecatch.behaviours.grasp_eyes import EyeGraspParams, FloorEyes, floor_region
from activecatch.behaviours.search import FOUND, NO_OBJECT
from activecatch.behaviours.servo import gravity_models
from activecatch.experiments.catch import make_arm_controller
from activecatch.experiments.floor_map import FLOOR_MAP_WAM_Q, THROWER_ASIDE
from activecatch.experiments.record import write_summary
from activecatch.kinematics.wam import endpoint_pose
from activecatch.sim.fast_camera import DEFAULT_COLOURED_GEOMS
from activecatch.sim.objects import (
    AZIMUTH_HALF_WIDTH,
    HEAVY_MASS,
    RADIUS_RANGE,
    ObjectIndex,
    build_model,
    sample_objects,
)
from activecatch.sim.twin import Twin
from activecatch.sim.vision_link import TrainingPose, TwinVisionLink, train_ball_colour

MAX_ATTEMPTS = 3
#: Bin of each class (choose): (spherical, heavy) -> bin name.
BIN_OF = {(True, False): "bin1", (True, True): "bin2", (False, False): "bin3", (False, True): "bin4"}
BIN_HALF = 0.13  # inner half width of a bin, m (scene.xml)
#: Arm pose while the eyes search (choose): folded back and down under the eyes, out of
#: their lines of sight to the floor annulus (the floor map's pose).
Q_SEARCH = FLOOR_MAP_WAM_Q
#: Height of an object's centre assumed by the floor search, m (choose: the middle of the
#: objects' 1.7-3.5 cm; the search's z_tolerance is 6 cm).
OBJECT_CENTRE_Z = 0.025
#: The grasp height comes from the triangulated centre, clipped to this range, m (choose:
#: the foam is soft and the fingers reach under, 3.5; keeps a bad triangulation off the floor).
GRASP_Z_RANGE = (0.015, 0.04)
#: Two found points this near (m, floor plane) are the same object for the attempt count (choose).
SAME_PLACE = 0.06
#: A found point farther than this outside the reach annulus is not grasped (m, choose).
REACH_MARGIN = 0.10
#: The fingers hide a small held object from the ceiling's view; then the weighing decides:
#: a payload below this means an empty hand, kg (choose: half the lightest object, 30 g).
MIN_HELD_MASS = 0.015
#: After a failed attempt the hand opens this high above the floor, m (choose: anything the
#: eyes did not see in the hand falls back onto the foam without bouncing far).
RELEASE_Z = 0.12
#: Where the colour is trained: the ball on the floor in the middle of the annulus (world, m).
TRAIN_AT_WORLD = (0.5, 0.0, 0.0325)
#: Overview video: frames per simulated second (choose: a few, the run is minutes long).
VIDEO_FPS = 4.0


def _streams(seed: int) -> dict[str, np.random.Generator | int]:
    """Every draw from the seed: the objects, and the seed of the boards' jitter and the
    fast path's lighting (``TwinVisionLink``). ("locate" fed the truth-plus-noise stand-in
    this experiment had before the eyes; kept so the objects of a seed stay the same.)"""
    names = ("objects", "locate", "boards")
    kids = np.random.SeedSequence([int(seed), 3517]).spawn(len(names))
    return {"objects": np.random.default_rng(kids[0]), "boards": int(kids[2].generate_state(1)[0])}


def _in_bin(p_world, p_bin) -> bool:
    return bool(np.all(np.abs(np.asarray(p_world)[:2] - p_bin[:2]) < BIN_HALF) and p_world[2] < 0.15)


def _in_annulus(room, p_world, margin: float) -> bool:
    p = room.world_to_wam(p_world)
    r = math.hypot(p[0], p[1])
    return RADIUS_RANGE[0] - margin <= r <= RADIUS_RANGE[1] + margin


def _make_link(twin, objs, seed: int, rendered: bool) -> TwinVisionLink:
    room = twin.config.room
    p = np.asarray(TRAIN_AT_WORLD, float)
    pose = TrainingPose.at(room, p)
    table = train_ball_colour(twin, rendered=rendered, pose=pose)
    geoms = tuple(DEFAULT_COLOURED_GEOMS) + tuple(f"{o.name}_geom" for o in objs)
    return TwinVisionLink(twin, "rendered" if rendered else "fast", colour_table=table, seed=seed,
                          coloured_geoms=geoms)


class _Video:
    """Overview camera with both eyes' keyed (binary) views below, at VIDEO_FPS of sim time."""

    def __init__(self, twin, path, table, geoms):
        from activecatch.sim.fast_camera import FastCameras
        from activecatch.sim.render import VideoRecorder

        cam = mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_CAMERA, "overview")
        self.rec = VideoRecorder(twin.model, path, cam, fps=2 * VIDEO_FPS, width=640, height=352)
        self.fc = FastCameras(twin.model, twin.ix.feg_cameras, table, coloured_geoms=geoms)
        self.twin = twin
        self.caption = ""
        twin.loop.add_block("video", VIDEO_FPS, self)

    def __call__(self, t: float) -> None:
        d = self.twin.data
        mujoco.mj_kinematics(self.twin.model, d)
        eyes = []
        for k in range(2):
            c = self.fc.codes(d, k)
            eyes.append(np.repeat((np.where(c > 0, 255, 40)).astype(np.uint8)[..., None], 3, axis=2))
        self.rec.set_eye_images(eyes)
        self.rec.write(d, f"t = {t:6.1f} s  {self.caption}")

    def close(self) -> None:
        self.twin.loop.remove("video")
        self.rec.close()


def run(out_dir, seed: int = 0, objects: int = 15, rendered: bool = False, video: bool = True,
        eye_params: EyeGraspParams = EyeGraspParams()) -> dict:
    """Place ``objects`` objects, find, pick and sort them with the eyes; write ``summary.json``
    (and ``grasp_sort.mp4`` unless ``video`` is False) in ``out_dir``."""
    if not isinstance(objects, (int, np.integer)) or not 1 <= objects <= 40:
        raise ValueError(f"objects must be an integer in 1..40, got {objects!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = _streams(seed)
    objs = sample_objects(rng["objects"], int(objects))
    model = build_model(objs)
    twin = Twin(model=model)
    room = twin.config.room
    ix = ObjectIndex(model, objs)
    d = twin.data
    # the thrower stands aside and the ball lies out of the eyes' view (floor map)
    d.mocap_pos[twin.ix.thrower_mocap] = THROWER_ASIDE
    d.mocap_pos[twin.ix.thrower_arm_mocap] = THROWER_ASIDE + np.array([0.0, 0.2, 1.42])
    qa = twin.ix.ball_qpos
    d.qpos[qa : qa + 3] = (-2.3, -3.5, twin.config.ball.radius)
    twin.arm.set_q(Q_SEARCH)
    bins = {f"bin{k}": d.xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"bin{k}")].copy()
            for k in range(1, 5)}
    link = _make_link(twin, objs, rng["boards"], rendered)
    region = floor_region(room, RADIUS_RANGE, AZIMUTH_HALF_WIDTH)
    floor_z_feg = -room.feg_height + OBJECT_CENTRE_Z
    eyes = FloorEyes(twin, link, twin.gimbals, gravity_models(twin), region, floor_z_feg, eye_params)
    gc = GraspController(twin, make_arm_controller("pd"))
    q_weigh = tool_down_ik(P_WEIGH_WAM, np.array([0.0, 1.0, 0.0, 1.4]))[0]
    vid = None
    if video:
        vid = _Video(twin, out / "grasp_sort.mp4", link.colour_table, link._fast.coloured_geoms
                     if link._fast is not None else tuple(DEFAULT_COLOURED_GEOMS) + tuple(
                         f"{o.name}_geom" for o in objs))
    gc.hand.close(twin.time)
    baseline = gc.weigh_motion(q_weigh)
    gc.baseline = baseline

    def truth_nearest(p_world):
        ds = [math.dist(ix.position(d, o.name)[:2], p_world[:2]) for o in objs]
        i = int(np.argmin(ds))
        return (objs[i].name, float(ds[i])) if ds[i] < 0.1 else (None, float(ds[i]))

    attempts, targets, ignore_feg = [], [], []
    searches = dict(found=0, obstructed=0, rejected=0)
    cap = MAX_ATTEMPTS * len(objs) + 10
    while len(attempts) < cap and sum(searches.values()) < 3 * cap:
        # the arm out of the eyes' way, then search the floor
        gc.joint_to(q_weigh, 1.5)
        gc.settle(0.05, 1.0)
        gc.joint_to(Q_SEARCH, 1.5)
        gc.settle(0.05, 1.0)
        if vid:
            vid.caption = "searching"
        sr = eyes.search(ignore_feg)
        if sr.status == NO_OBJECT:
            break
        p_feg = sr.p_feg
        p_world = room.R_world_feg @ p_feg + room.p_world_feg
        if any(_in_bin(np.r_[p_world[:2], 0.0], b) for b in bins.values()) or not _in_annulus(room, p_world, REACH_MARGIN):
            searches["rejected"] += 1
            ignore_feg.append(p_feg)
            continue
        searches["found" if sr.status == FOUND else "obstructed"] += 1
        tgt = next((t for t in targets if math.dist(t["p"], p_world[:2]) < SAME_PLACE), None)
        if tgt is not None and tgt["given_up"]:
            searches["rejected"] += 1
            ignore_feg.append(p_feg)
            continue
        if tgt is None:
            tgt = dict(p=p_world[:2].copy(), attempts=0, given_up=False)
            targets.append(tgt)
        tgt["p"] = p_world[:2].copy()
        tgt["attempts"] += 1
        looks = eyes.look()
        cams = (1, 2)
        if sr.status != FOUND:
            # "Obstructed": the second camera was aimed where the first one's line of sight
            # meets the floor; if it sees the object there, its view is whole, while the first
            # camera may have acquired an edge peeking past the arm (3.5); else the first only
            b = 3 - sr.first_camera
            cams = (b,) if looks[b - 1].sees else (sr.first_camera,)
        shape = eyes.shape(looks, cams)
        eyes.detach()
        aim_name, aim_dist = truth_nearest(p_world)
        rec = dict(search=sr.status, p_world=p_world.tolist(), looks=[lk.to_dict() for lk in looks],
                   **shape, target=aim_name, target_distance=aim_dist, attempt_at_place=tgt["attempts"])
        spherical = bool(shape["spherical"]) if shape["spherical"] is not None else False
        axis = None if spherical or shape["axis_world"] is None else np.array(shape["axis_world"])
        z = float(np.clip(p_world[2], *GRASP_Z_RANGE))
        if vid:
            vid.caption = f"grasp ({'spherical' if spherical else 'elongated'}, aspect {shape['aspect'] or 0:.2f})"
        gc.joint_to(q_weigh, 1.5)  # out of the folded search pose, over the floor
        gc.settle(0.05, 1.0)
        res = gc.grasp(np.r_[p_world[:2], z], axis, z)
        cause = res.cause
        rec["forearm"] = res.forearm
        if cause is None:
            ver = eyes.verify(looks)
            eyes.detach()
            rec.update(still_on_floor=ver["still_on_floor"], seen_at_hand=ver["seen_at_hand"])
            rec["truth_lifted"] = bool(aim_name is not None and ix.position(d, aim_name)[2] > 0.3)
            if ver["still_on_floor"]:
                cause = "not grasped (eyes: still on the floor)"
        if cause is None:
            rec_w = gc.weigh_motion(q_weigh)
            m_est = GraspController.mass_from(rec_w, baseline)
            rec["mass_estimate_kg"] = m_est
            if ver["seen_at_hand"] is False and m_est < MIN_HELD_MASS:
                # gone from the floor, not seen at the hand and nothing weighed: not held
                cause = "not grasped (eyes: not at the hand, weighing: empty)"
        if cause is None:
            heavy = bool(m_est >= HEAVY_MASS)
            b = BIN_OF[(spherical, heavy)]
            if vid:
                vid.caption = f"to {b} ({m_est * 1000:.0f} g)"
            gc.place(bins[b], res)
            cause = res.cause
            rec.update(mass_estimate_kg=m_est, classified_heavy=heavy, bin=b)
            if aim_name is not None:
                rec["truth_in_bin_at_drop"] = _in_bin(ix.position(d, aim_name), bins[b])
        rec["cause"] = cause
        attempts.append(rec)
        if cause is not None:
            p_low = endpoint_pose(twin.arm.read().q)[0]  # the arm's own kinematics, WAM frame
            if p_low[2] + room.wam_base_height > RELEASE_Z + 0.05:
                # an object the eyes missed may still be in the hand: put it down near the floor
                p_low[2] = RELEASE_Z - room.wam_base_height
                gc.line_to(p_low, speed=0.35)
                gc.settle(0.03, 1.0)
            gc.hand.open()
            gc.wait(0.4)
            if tgt["attempts"] >= MAX_ATTEMPTS:
                tgt["given_up"] = True
                ignore_feg.append(p_feg)
        gc.hand.close(twin.time)
    eyes.detach()
    if vid:
        vid.close()

    # judge (ground truth): where every object ended and which attempts went for it
    records, failures = [], {}
    for o in objs:
        mine = [a for a in attempts if a["target"] == o.name]
        p = ix.position(d, o.name)
        right = BIN_OF[(o.spherical, o.heavy)]
        final = next((k for k, b in bins.items() if _in_bin(p, b)), None)
        last = next((a for a in reversed(mine) if a.get("bin")), None)
        picked = last is not None and final == last["bin"]
        records.append(dict(
            name=o.name, kind=o.kind, mass_kg=o.mass, attempts=len(mine), picked=bool(picked),
            bin=None if last is None else last["bin"],
            final_p_world=p.tolist(), final_bin=final, true_bin=right, sorted_correctly=final == right,
            classified_spherical=None if last is None else last["spherical"],
            classified_heavy=None if last is None else last["classified_heavy"],
            aspect=None if last is None else last["aspect"],
            mass_estimate_kg=None if last is None else last["mass_estimate_kg"],
            axis_error_deg=None if last is None or last["axis_world"] is None or o.spherical else
            math.degrees(math.acos(min(1.0, abs(float(np.dot(last["axis_world"][:2], o.axis_world()[:2])))))),
        ))
    final_of = {r["name"]: r["final_bin"] for r in records}
    for a in attempts:
        c = a["cause"]
        if c is None and a["target"] is not None:
            a["truth_final_bin"] = final_of[a["target"]]
        if c is None and a["target"] is not None and a["truth_final_bin"] != a.get("bin"):
            c = "missed the bin or dropped (truth)"
        if c is None and a["target"] is None:
            c = "no object there (truth)"
        if c is not None:
            failures[c] = failures.get(c, 0) + 1
    n_truth = sum(1 for a in attempts if "truth_lifted" in a)
    summary = dict(
        seed=int(seed), objects=len(objs),
        picked=sum(r["picked"] for r in records),
        sorted_correctly=sum(r["sorted_correctly"] for r in records),
        attempts=[r["attempts"] for r in records],
        attempts_total=len(attempts),
        failures=failures,
        searches=searches,
        verify_agreed_with_truth=sum(
            1 for a in attempts if "truth_lifted" in a
            and a["truth_lifted"] == (not (a["cause"] or "").startswith("not grasped"))),
        verify_checks=n_truth,
        shape_correct=sum(1 for r, o in zip(records, objs) if r["classified_spherical"] is not None
                          and r["classified_spherical"] == o.spherical),
        weight_correct=sum(1 for r, o in zip(records, objs) if r["classified_heavy"] is not None
                           and r["classified_heavy"] == o.heavy),
        mass_error_kg=[None if r["mass_estimate_kg"] is None else r["mass_estimate_kg"] - r["mass_kg"]
                       for r in records],
        sim_seconds=float(twin.time),
        camera_fields=eyes.fields_looked,
        camera_path="rendered" if rendered else "fast",
        position_source="floor search (3.4.1) + triangulation (3.2.2) on the vision boards' packets",
        axis_source="level axis from both blobs' major-axis angles (3.2.3, orientation.floor_axis)",
        shape_source=f"blob aspect on square pixels <= {eye_params.spherical_aspect} (2.3, 3.5)",
        weight_source="dynamic weighing in the twin",
        verify_source="eyes: gone from the floor spot, and a blob at the hand or a weighed payload (3.5)",
        records=records,
        attempt_log=attempts,
        truth=[o.to_dict() for o in objs],
        video="grasp_sort.mp4" if video else None,
    )
    write_summary(out, summary, indent=1, default=float)
    return summary


if __name__ == "__main__":  # pragma: no cover
    import sys

    s = run(sys.argv[1] if len(sys.argv) > 1 else "out/grasp_sort", int(sys.argv[2]) if len(sys.argv) > 2 else 0,
            video="--no-video" not in sys.argv)
    print(json.dumps({k: s[k] for k in ("objects", "picked", "sorted_correctly", "attempts", "failures",
                                        "searches", "shape_correct", "weight_correct", "sim_seconds")}))
