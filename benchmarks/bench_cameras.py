"""Cost of the twin's two camera paths (sim/fast_camera.py, sim/vision_link.py).

* fast path: microseconds per packet (one camera field through ``FastCameras.analyse``
  and ``GeometricBoard``), for the ball alone in view, the ball behind the thrower's
  hand (occlusion rays), and nothing in view; target <= 20 us per packet.
* rendered path: milliseconds per camera frame, the MuJoCo render and the
  ``VisionBoard`` separately.

    .venv/bin/python benchmarks/bench_cameras.py
"""

from __future__ import annotations

import time

import numpy as np

from activecatch.geometry.stereo import aim
from activecatch.sim.fast_camera import FastCameras, GeometricBoard
from activecatch.sim.thrower import sample_toss
from activecatch.sim.twin import Twin
from activecatch.sim.vision_link import train_ball_colour
from activecatch.vision import BoardParams, VisionBoard


def place(tw: Twin, p, look=None) -> None:
    qa = tw.ix.ball_qpos
    tw.data.qpos[qa : qa + 3] = p
    q = aim(tw.world_to_feg(np.asarray(look if look is not None else p, float))).q
    for i, g in enumerate(tw.gimbals):
        g.set_q(q[2 * i : 2 * i + 2])


def timed(fn, n: int) -> float:
    for _ in range(min(n, 20)):
        fn()
    best = float("inf")
    for _ in range(5):  # best of 5: the figure least disturbed by the machine
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    tw = Twin()
    table = train_ball_colour(tw, rendered=False)
    fast = FastCameras(tw.model, tw.ix.feg_cameras, table)
    board = GeometricBoard(1, table.names, BoardParams(), np.random.default_rng(0))
    k = iter(range(10**9))

    def packet():
        content = fast.analyse(tw.data, 0)
        board.process_all(content, next(k) / 60.0)

    scenes = {}
    place(tw, [1.2, 0.1, 1.1])
    scenes["ball in flight, 2.4 m"] = timed(packet, 300)
    n_px = fast.analyse(tw.data, 0).pixels
    place(tw, [1.2, 0.1, 1.1], look=[1.2, 0.6, 1.1])
    scenes["nothing in view"] = timed(packet, 300)
    tw2 = Twin()
    tw2.set_toss(sample_toss(1))
    place(tw2, tw2.ball_position())
    fast2 = FastCameras(tw2.model, tw2.ix.feg_cameras, table)
    scenes["ball in the thrower's hand (rays)"] = timed(
        lambda: board.process_all(fast2.analyse(tw2.data, 0), next(k) / 60.0), 100)
    print(f"fast path, us per packet (one camera field; ball blob {n_px} px); target <= 20 us:")
    for name, t in scenes.items():
        print(f"  {name:36s} {t * 1e6:8.1f} us")

    try:
        from activecatch.sim.render import FegCameras

        cams = FegCameras(tw.model, tw.ix.feg_cameras)
    except Exception as exc:
        print(f"rendered path: no MuJoCo rendering here ({exc})")
        return
    place(tw, [1.2, 0.1, 1.1])
    vb = VisionBoard(1, table, BoardParams(), np.random.default_rng(0))
    t_render = timed(lambda: cams.capture(tw.data), 10) / 2.0  # capture renders both cameras
    image = cams.capture(tw.data)[0].image
    t_board = timed(lambda: vb.process(image, next(k) / 60.0), 200)
    cams.close()
    print("rendered path, ms per camera frame:")
    print(f"  MuJoCo render (256 x 240)            {t_render * 1e3:8.2f} ms")
    print(f"  VisionBoard.process                  {t_board * 1e3:8.3f} ms")
    print(f"  total                                {(t_render + t_board) * 1e3:8.2f} ms")


if __name__ == "__main__":
    main()
