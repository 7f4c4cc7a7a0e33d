"""Speed of the estimation blocks (4.2.1, 4.2.2, drag fit): prints figures, asserts nothing.

Run: .venv/bin/python benchmarks/bench_estimation.py
"""

from __future__ import annotations

import time

import numpy as np

from activecatch.estimation import DragFit, ParabolicFit, TossTrigger, drag_constant, simulate_drag

DT = 1 / 60  # camera rate (2.1.2)
N = 40  # points in a long fit (5.3.1: 20-40)
TOSSES = 200


def toss_samples(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    p0 = np.array([1.378, 0.911, 0.428]) + rng.normal(0, 0.05, 3)
    v0 = np.array([-1.928, -1.587, 2.335]) + rng.normal(0, 0.2, 3)
    t = 10.0 + np.arange(N) * DT
    P, _ = simulate_drag(p0, v0, t - t[0], drag_constant())
    return t, P + rng.normal(0, 0.003, P.shape)


def per_call(fn, items) -> np.ndarray:
    out = np.empty(len(items))
    for i, it in enumerate(items):
        t0 = time.perf_counter()
        fn(*it)
        out[i] = time.perf_counter() - t0
    return out


def main() -> None:
    rng = np.random.default_rng(20240601)
    data = [toss_samples(rng) for _ in range(TOSSES)]

    upd, pred, pred_arr, trig = [], [], [], []
    for t, P in data:
        fit = ParabolicFit()
        upd.append(per_call(fit.update, list(zip(t, P))))
        pred.append(per_call(fit.predict, [(t[-1] + 0.5,)] * 20))
        pred_arr.append(per_call(fit.predict, [(t[-1] + np.linspace(0, 0.5, 100),)] * 5))
        tr = TossTrigger()
        trig.append(per_call(tr.update, list(zip(t, P))))
    print(f"ParabolicFit.update          {1e6 * np.mean(upd):8.1f} us mean  ({1e6 * np.max(upd):.1f} max)")
    print(f"ParabolicFit.predict(t)      {1e6 * np.mean(pred):8.1f} us mean")
    print(f"ParabolicFit.predict(100 t)  {1e6 * np.mean(pred_arr):8.1f} us mean")
    print(f"TossTrigger.update           {1e6 * np.mean(trig):8.1f} us mean")

    for tag, kw in (("DragFit", {}), ("DragFit(estimate_k=True)", {"estimate_k": True}),
                    ("DragFit(estimate_lift=True)", {"estimate_lift": True})):
        upd, pred = [], []
        relin = 0
        for t, P in data:
            fit = DragFit(**kw)
            upd.append(per_call(fit.update, list(zip(t, P))))
            pred.append(per_call(fit.predict, [(t[-1] + 0.5,)] * 5))
            relin += fit.relinearizations
        upd = np.concatenate(upd)
        tag = f"{tag:28s}"
        print(
            f"{tag}.update  {1e3 * upd.mean():6.3f} ms mean, {1e3 * np.percentile(upd, 99):6.3f} ms p99, "
            f"{1e3 * upd.max():6.3f} ms max; {relin / len(data):.1f} re-linearisations per {N}-point toss"
        )
        print(f"{tag}.predict 0.5 s ahead  {1e3 * np.mean(pred):6.3f} ms mean")


if __name__ == "__main__":
    main()
