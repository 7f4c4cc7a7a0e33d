"""Time per 256 x 240 field of the vision board's keying + blob analysis (2.3).

Target: <= 0.5 ms per field on one core (the 1995 68332 board took ~33 ms, 2.3).
The frame: a shaded, slightly noisy background and a ball-sized orange blob
(radius 20 px, a ball ~2.4 m from the camera) plus a small distractor.

    .venv/bin/python benchmarks/bench_blobs.py
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from activecatch.vision import BoardParams, ColourHistogram, ColourTable, VisionBoard

ORANGE = np.array([255, 120, 20])


def make_frame(rng: np.random.Generator) -> np.ndarray:
    rows = np.linspace(40, 110, 240)[:, None, None]
    img = np.broadcast_to(rows + np.array([0, 10, 20]), (240, 256, 3)).astype(np.float64)
    img = img + rng.normal(0, 3, img.shape)
    ball = np.zeros((240, 256), np.uint8)
    cv2.circle(ball, (140, 110), 20, 1, -1)
    yy, xx = np.mgrid[0:240, 0:256]
    shade = 1.0 - 0.25 * np.clip(((xx - 130) ** 2 + (yy - 100) ** 2) / 400.0, 0, 1)  # lit from top-left
    img[ball == 1] = (ORANGE * shade[ball == 1, None])
    cv2.circle(img, (40, 200), 3, ORANGE.tolist(), -1)
    return np.clip(img, 0, 255).astype(np.uint8)


def main() -> None:
    cv2.setNumThreads(1)  # one core
    rng = np.random.default_rng(0)
    frame = make_frame(rng)
    ball_mask = np.zeros((240, 256), bool)
    cv2.circle(ball_mask.view(np.uint8), (140, 110), 20, 1, -1)
    table = ColourTable([ColourHistogram.from_image("orange", frame, ball_mask, grow=1)])
    board = VisionBoard(1, table, BoardParams(), np.random.default_rng(1))

    content = board.analyse(frame)
    blobs = content.blobs["orange"]
    b = blobs[0]
    print(f"blobs: {len(blobs)}; largest {b.pixels} px at (row {b.row:.2f}, col {b.col:.2f}), "
          f"aspect {b.aspect:.3f}; keyed {content.pixels} px, {content.edges} edges")

    def timed(fn, n: int) -> float:
        for _ in range(50):
            fn()
        best = float("inf")
        for _ in range(5):  # best of 5 runs: the figure least disturbed by the machine
            t0 = time.perf_counter()
            for _ in range(n):
                fn()
            best = min(best, (time.perf_counter() - t0) / n)
        return best

    window = frame[board.params.window]
    t_classify = timed(lambda: table.codes(window), 2000)
    t_analyse = timed(lambda: board.analyse(frame), 2000)
    k = iter(range(10**9))
    t_process = timed(lambda: board.process(frame, next(k) / 60.0), 2000)
    print(f"classify (LUT look-up of the 230x230 window): {t_classify * 1e3:.3f} ms")
    print(f"classify + blobs (VisionBoard.analyse):        {t_analyse * 1e3:.3f} ms"
          "  (target <= 0.5 ms; 1995 board ~33 ms)")
    print(f"full process() incl. timing model + packet:    {t_process * 1e3:.3f} ms")
    print("meets target" if t_analyse <= 0.5e-3 else "MISSES target")


if __name__ == "__main__":
    main()
