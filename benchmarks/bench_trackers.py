"""Speed of the eyes' trackers: microseconds per measure() and per reference().

Run: .venv/bin/python benchmarks/bench_trackers.py

Both gimbals (4 joints). measure() is timed on in-order 60 Hz packets and, for
the Kalman tracker, also on packets arriving 3 frames late (each one replays the
later ones, 6.2.2). reference() is the 400 Hz call of the eye controller.
"""

from __future__ import annotations

import time

import numpy as np

from activecatch.estimation.joint_tracker import GeneralizedTracker
from activecatch.estimation.kalman_tracker import KalmanJointTracker

N_JOINTS = 4
N_PACKETS = 3000
T_D = 0.035


def _packets(rng):
    tc = np.arange(N_PACKETS) / 60.0
    offs = 1e-3 * rng.standard_normal((N_PACKETS, N_JOINTS))
    return tc, offs


def _fill_history(tr, t0, t1):
    for t in np.arange(t0, t1, 1 / 400.0):
        tr.record_eye(float(t), np.full(N_JOINTS, 0.1 * t))


def bench_measure(cls, late: int = 0) -> float:
    rng = np.random.default_rng(0)
    tc, offs = _packets(rng)
    tr = cls(N_JOINTS)
    total = 0.0
    order = np.arange(N_PACKETS)
    if late:  # every block of late+1 packets arrives with its first one last
        for s in range(0, N_PACKETS - late, late + 1):
            order[s:s + late + 1] = np.roll(order[s:s + late + 1], -1)
    # The history holds 2.5 s; feed it in chunks just ahead of the packets.
    t_hist = 0.0
    for k in order:
        t = tc[k]
        while t_hist <= tc[min(k + late + 1, N_PACKETS - 1)] + 0.01:
            tr.record_eye(t_hist, np.full(N_JOINTS, 0.1 * t_hist))
            t_hist += 1 / 400.0
        t0 = time.perf_counter()
        tr.measure(float(t), float(t) + T_D, offs[k])
        total += time.perf_counter() - t0
    return 1e6 * total / N_PACKETS


def bench_reference(cls, n: int = 20000) -> float:
    tr = cls(N_JOINTS)
    _fill_history(tr, 0.0, 0.5)
    for k in range(20):
        tr.measure(k / 60.0, k / 60.0 + T_D, np.full(N_JOINTS, 1e-3))
    ts = 20 / 60.0 + np.arange(n) * 1e-6
    t0 = time.perf_counter()
    for t in ts:
        tr.reference(float(t))
    return 1e6 * (time.perf_counter() - t0) / n


def bench_record_eye(cls, n: int = 20000) -> float:
    tr = cls(N_JOINTS)
    q = np.zeros(N_JOINTS)
    t0 = time.perf_counter()
    for k in range(n):
        tr.record_eye(k / 400.0, q)
    return 1e6 * (time.perf_counter() - t0) / n


def main() -> None:
    print(f"trackers, {N_JOINTS} joints, microseconds per call (time.perf_counter)")
    for cls in (GeneralizedTracker, KalmanJointTracker):
        print(f"{cls.__name__:20s} measure {bench_measure(cls):7.1f}   reference {bench_reference(cls):6.1f}"
              f"   record_eye {bench_record_eye(cls):5.1f}")
    print(f"{'KalmanJointTracker':20s} measure, packet 3 frames late (replay) {bench_measure(KalmanJointTracker, late=3):7.1f}")


if __name__ == "__main__":
    main()
