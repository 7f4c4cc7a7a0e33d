"""Pick and sort floor objects into four bins (3.5, Figs. 3-12 and 3-13).

``run(out_dir, seed, objects)`` places up to 15 objects on the foam apart
from one another (``sim.objects``), then for each: locates it, grasps it
with the Fig. 3-12 sequence (``behaviours.grasp``), weighs it dynamically,
classifies it spherical or not and light or heavy, and drops it into one of
the four bins; a failed attempt is retried after locating the object again.

What is measured by what (say so in reports):

* Position and major axis: the object's true pose plus Gaussian errors
  (``LOCATE_SIGMA_M``, ``AXIS_SIGMA_RAD``), a stand-in for the eyes' floor
  search (``behaviours.search``), which is not wired in here.
* Spherical or not: the aspect ratio of the object's top-view silhouette
  computed from its true geometry (``FloorObject.top_view_aspect``), i.e. what
  an ideal vision board would report (Blob.aspect, 2.3), against
  ``SPHERICAL_ASPECT``. Not from rendered images.
* Light or heavy: the twin's dynamic weighing (joint torques with and
  without the object), against ``objects.HEAVY_MASS``. Fully physical.
* The grasp, the lift and the drop: contact physics (no welds); judged from
  the twin's ground truth.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np

from activecatch.behaviours.grasp import P_WEIGH_WAM, GraspController, GraspResult, tool_down_ik
from activecatch.experiments.catch import make_arm_controller
from activecatch.sim.objects import HEAVY_MASS, ObjectIndex, build_model, sample_objects
from activecatch.sim.twin import Twin

#: Aspect ratio below which a blob counts as spherical (choose).
SPHERICAL_ASPECT = 1.3
#: Errors of the stand-in for the eyes' location (choose: ~the 3.3 calibration residuals).
LOCATE_SIGMA_M = 0.004
AXIS_SIGMA_RAD = math.radians(4.0)
MAX_ATTEMPTS = 3
#: Bin of each class (choose): (spherical, heavy) -> bin name.
BIN_OF = {(True, False): "bin1", (True, True): "bin2", (False, False): "bin3", (False, True): "bin4"}
BIN_HALF = 0.13  # inner half width of a bin, m (scene.xml)


def _streams(seed: int) -> dict[str, np.random.Generator]:
    names = ("objects", "locate")
    kids = np.random.SeedSequence([int(seed), 3517]).spawn(len(names))
    return {n: np.random.default_rng(k) for n, k in zip(names, kids)}


def _in_bin(p_world, p_bin) -> bool:
    return bool(np.all(np.abs(np.asarray(p_world)[:2] - p_bin[:2]) < BIN_HALF) and p_world[2] < 0.15)


def run(out_dir, seed: int = 0, objects: int = 15) -> dict:
    """Place ``objects`` objects, pick and sort them; write ``summary.json`` in ``out_dir``."""
    if not isinstance(objects, (int, np.integer)) or not 1 <= objects <= 40:
        raise ValueError(f"objects must be an integer in 1..40, got {objects!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = _streams(seed)
    objs = sample_objects(rng["objects"], int(objects))
    model = build_model(objs)
    twin = Twin(model=model)
    ix = ObjectIndex(model, objs)
    bins = {f"bin{k}": twin.data.xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"bin{k}")].copy()
            for k in range(1, 5)}
    gc = GraspController(twin, make_arm_controller("pd"))
    q_weigh = tool_down_ik(P_WEIGH_WAM, np.array([0.0, 1.0, 0.0, 1.4]))[0]
    gc.hand.close(twin.time)
    baseline = gc.weigh_motion(q_weigh)
    gc.baseline = baseline

    records, failures = [], {}
    for o in objs:
        rec = dict(name=o.name, kind=o.kind, mass_kg=o.mass, attempts=0, picked=False, causes=[])
        for _ in range(MAX_ATTEMPTS):
            rec["attempts"] += 1
            # locate (stand-in for the floor search): truth plus errors
            p_true = ix.position(twin.data, o.name)
            if p_true[2] > 0.15 or any(_in_bin(p_true, b) for b in bins.values()):
                rec["causes"].append("not on the floor")
                failures["not on the floor"] = failures.get("not on the floor", 0) + 1
                break
            p_seen = p_true + np.r_[rng["locate"].normal(0.0, LOCATE_SIGMA_M, 2), 0.0]
            q_body = twin.data.xquat[ix.body[o.name]]
            R = np.empty(9)
            mujoco.mju_quat2Mat(R, q_body)
            axis = R.reshape(3, 3)[:, 0].copy()
            axis[2] = 0.0
            yaw = math.atan2(axis[1], axis[0]) + rng["locate"].normal(0.0, AXIS_SIGMA_RAD)
            aspect = o.top_view_aspect()
            spherical = aspect < SPHERICAL_ASPECT
            axis_seen = None if spherical else np.array([math.cos(yaw), math.sin(yaw), 0.0])
            res: GraspResult = gc.grasp(p_seen, axis_seen, o.height, truth=lambda: ix.position(twin.data, o.name))
            if res.lifted:
                rec_w = gc.weigh_motion(q_weigh)
                m_est = GraspController.mass_from(rec_w, baseline)
                still = ix.position(twin.data, o.name)[2] > 0.3
                if not still:
                    res.cause = "dropped while weighing"
                else:
                    heavy = m_est >= HEAVY_MASS
                    b = BIN_OF[(spherical, heavy)]
                    gc.place(bins[b], res, lambda: _in_bin(ix.position(twin.data, o.name), bins[b]))
                    rec.update(mass_estimate_kg=m_est, aspect=aspect, classified_spherical=spherical,
                               classified_heavy=heavy, bin=b)
            if res.cause is None and res.placed:
                rec["picked"] = True
                break
            rec["causes"].append(res.cause)
            failures[res.cause] = failures.get(res.cause, 0) + 1
            gc.hand.open()
            gc.joint_to(q_weigh, 1.5)
            gc.settle(0.05, 1.0)
        records.append(rec)
        gc.joint_to(q_weigh, 1.5)
        gc.settle(0.05, 1.0)

    # judge where every object ended (later drops may knock earlier ones)
    for o, rec in zip(objs, records):
        p = ix.position(twin.data, o.name)
        right = BIN_OF[(o.spherical, o.heavy)]
        rec["final_bin"] = next((k for k, b in bins.items() if _in_bin(p, b)), None)
        rec["sorted_correctly"] = rec["final_bin"] == right
        rec["true_bin"] = right
    summary = dict(
        seed=int(seed), objects=len(objs),
        picked=sum(r["picked"] for r in records),
        sorted_correctly=sum(r["sorted_correctly"] for r in records),
        attempts=[r["attempts"] for r in records],
        failures=failures,
        mass_error_kg=[r.get("mass_estimate_kg", float("nan")) - r["mass_kg"] for r in records],
        sim_seconds=float(twin.time),
        position_source=f"twin truth + N(0, {LOCATE_SIGMA_M} m) (stand-in for the floor search)",
        shape_source="top-view aspect from the true geometry (ideal Blob.aspect)",
        weight_source="dynamic weighing in the twin",
        records=records,
        truth=[o.to_dict() for o in objs],
    )
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    return summary


if __name__ == "__main__":  # pragma: no cover
    import sys

    s = run(sys.argv[1] if len(sys.argv) > 1 else "out/grasp_sort", int(sys.argv[2]) if len(sys.argv) > 2 else 0)
    print(json.dumps({k: s[k] for k in ("objects", "picked", "sorted_correctly", "attempts", "failures")}))
