"""A closed loop with a perfect eye, shared by the tracker tests."""

from __future__ import annotations

import numpy as np

T_D = 0.035
FRAME_HZ = 60.0
EYE_HZ = 400.0


def simulate(tracker, target, t_end, rng=None, sigma=0.0, delay=T_D, drop=0.0, noise_fn=None,
             frame_period=1.0 / FRAME_HZ, q_start=None):
    """Closed loop with a perfect eye: at each 400 Hz tick the eyes sit on the
    tracker's reference (before the first packet at ``q_start``, default the
    target at t = 0); each 60 Hz image sees target(t_c) - eye(t_c) (+ noise)
    and arrives ``delay`` later. Returns tick times and reference errors."""
    n = tracker.n_joints
    q_start = np.asarray(target(0.0), dtype=float) if q_start is None else q_start
    pending: list[tuple[float, float, np.ndarray | None]] = []
    next_capture = 0.0
    m = 0
    ts, errs = [], []
    for i in range(int(round(t_end * EYE_HZ)) + 1):
        t = i / EYE_HZ
        while pending and pending[0][0] <= t + 1e-12:
            ta, tc, off = pending.pop(0)
            tracker.measure(tc, ta, off)
        q_eye = tracker.reference(t)[0] if tracker.has_track else q_start
        tracker.record_eye(t, q_eye)
        ts.append(t)
        errs.append(q_eye - target(t))
        while next_capture <= t + 1e-12:
            tc = next_capture
            off = target(tc) - tracker.history.at(tc)
            if noise_fn is not None:
                off = off + noise_fn(m, tc)
            if sigma > 0.0:
                off = off + sigma * rng.standard_normal(n)
            if rng is not None and drop > 0.0 and rng.random() < drop:
                off = None
            pending.append((tc + delay, tc, off))
            m += 1
            next_capture = m * frame_period
    return np.array(ts), np.array(errs)
