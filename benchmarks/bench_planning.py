"""Time per call of the catching planners (4.4-4.6) and the WAM IK.
Prints microseconds per call.

Run: .venv/bin/python benchmarks/bench_planning.py
"""

from __future__ import annotations


import numpy as np
from _timing import time_per_call

from activecatch.kinematics import wam_ik
from activecatch.planning import (
    CatchPointPlanner,
    PostCatchPath,
    ball_path_from_constants,
    forearm_angle,
    plan_catch_path,
)


def _time(label: str, fn, args_list, repeat: int = 3) -> None:
    time_per_call(label, fn, args_list, repeat, width=52, decimals=1)


def main(n: int = 300, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    planner = CatchPointPlanner()
    # Random under-hand tosses from 1.2-2.5 m; keep the catchable ones.
    paths, plans = [], []
    while len(paths) < n:
        x0, y0, vx, vy, vz, z0 = rng.uniform([1.2, -1.5, -5, -2, 0.5, -0.2], [2.5, 1.5, -0.5, 2, 4, 0.8])
        path = ball_path_from_constants(np.array([[0, vx, x0], [0, vy, y0], [-9.81, vz, z0]]), 0.0)
        plan = planner.plan(path, 0.0, 0.0)
        if plan.catchable:
            paths.append(path)
            plans.append(plan)
    print(f"catching planners, {n} random catchable tosses, best of 3")
    _time("CatchPointPlanner.plan (4.4.2)", planner.plan, [(p, 0.0, 0.0) for p in paths])

    p_arm, v_arm = np.array([0.5, -0.3, 0.2]), np.zeros(3)

    def cubic(plan):
        path = plan_catch_path(0.1, p_arm, v_arm, plan.t_catch, plan.p_catch, plan.v_catch)
        ts = np.linspace(0.1, plan.t_catch, 100)
        for t in ts:
            path.sample(t)
        return path

    _time("plan_catch_path (alpha search) + 100 x sample", cubic, [(pl,) for pl in plans])
    _time(
        "plan_catch_path alone (alpha search)",
        plan_catch_path,
        [(0.1, p_arm, v_arm, pl.t_catch, pl.p_catch, pl.v_catch) for pl in plans],
    )
    cp = plan_catch_path(0.1, p_arm, v_arm, plans[0].t_catch, plans[0].p_catch, plans[0].v_catch)
    _time("CubicPath.sample", cp.sample, [(t,) for t in np.linspace(0.1, plans[0].t_catch, 2000)])
    alphas = [plan_catch_path(0.1, p_arm, v_arm, pl.t_catch, pl.p_catch, pl.v_catch).alpha for pl in plans]
    print(f"    alpha chosen: mean {np.mean(alphas):.2f}, share alpha = 1: {np.mean(np.array(alphas) == 1):.2f}")

    def post(path, plan):
        pc = PostCatchPath(path, plan.t_catch)
        for t in np.arange(plan.t_catch, plan.t_catch + 0.5, 0.005):
            pc.sample(t)

    _time("PostCatchPath: 0.5 s at 200 Hz (100 samples)", post, list(zip(paths, plans))[:100])

    # IK: cold solves from q = 0 over the workspace, and warm 200 Hz tracking.
    targets = [pl.p_catch for pl in plans]
    _time("position_ik, cold (seed q = 0)", wam_ik.position_ik, [(p, np.zeros(4)) for p in targets])
    res = [wam_ik.position_ik(p, np.zeros(4)) for p in targets]
    print(f"    cold success {np.mean([r.success for r in res]):.3f}, mean iterations "
          f"{np.mean([r.iterations for r in res]):.1f}")
    warm = []
    for r, p in zip(res, targets):
        if r.success:
            warm.append((p + rng.normal(0.0, 0.01, 3), r.q))  # one 200 Hz tick of 2 m/s
    _time("position_ik, warm (1 cm from the seed's point)", wam_ik.position_ik, warm)
    qs = [r.q for r in res if r.success]
    _time("joint_velocity", wam_ik.joint_velocity, [(q, rng.normal(size=3)) for q in qs])
    _time(
        "joint_acceleration",
        wam_ik.joint_acceleration,
        [(q, rng.normal(size=4), rng.normal(size=3)) for q in qs],
    )
    _time("forearm_angle (4.6, B.2)", forearm_angle, [(q, pl.v_catch) for q, pl in zip(qs, plans)])


if __name__ == "__main__":
    main()
