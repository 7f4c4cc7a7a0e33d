"""Time per call of the stereo transforms (3.2.2, A.3). Prints microseconds per call.

Run: .venv/bin/python benchmarks/bench_stereo.py
"""

from __future__ import annotations


import numpy as np
from _timing import time_per_call

from activecatch.geometry import stereo


def _time(label: str, fn, args_list, repeat: int = 3) -> None:
    time_per_call(label, fn, args_list, repeat, width=44, decimals=2)


def main(n: int = 5000, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(1, 3, n), rng.uniform(-2, 0.5, n)])
    pts = np.array([p for p in pts if stereo.aim(p).valid])  # time the valid path only
    n = len(pts)
    qs = [stereo.aim(p).q for p in pts]
    qd = rng.normal(size=(n, 4))
    pd = rng.normal(size=(n, 3))
    pdd = rng.normal(size=(n, 3))
    print(f"stereo transforms, {n} random valid states, best of 3")
    _time("triangulate (eqs. 3.20-3.22)", stereo.triangulate, [(q,) for q in qs])
    _time("aim (eqs. 3.23-3.25)", stereo.aim, [(p,) for p in pts])
    _time("triangulation_jacobian J", stereo.triangulation_jacobian, [(q,) for q in qs])
    _time("triangulation_jacobian J, J_dot", stereo.triangulation_jacobian, list(zip(qs, qd)))
    _time("aim_jacobian J_aim", stereo.aim_jacobian, [(p,) for p in pts])
    _time("aim_jacobian J_aim, J_aim_dot", stereo.aim_jacobian, list(zip(pts, pd)))
    _time("cartesian_motion (p, v, a)", stereo.cartesian_motion, list(zip(qs, qd, qd)))
    _time("joint_motion (q, qd, qdd)", stereo.joint_motion, list(zip(pts, pd, pdd)))
    _time("triangulate_general (two rays)", stereo.triangulate_general, [(q,) for q in qs])
    _time("compensate_focal_points (A.4)", stereo.compensate_focal_points, [(q,) for q in qs])


if __name__ == "__main__":
    main()
