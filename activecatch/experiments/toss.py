"""One seeded toss in the twin, the arm at home and the eyes still.

The eyes are held on the thrower's release point (where the game of 4.8 finds
the ball, in the thrower's hand), so both eye views show the swing and the
release; the overview camera shows the whole flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from activecatch.control.hold import FEG_HOLD_GAINS, TALON_HOLD_GAINS, WAM_HOLD_GAINS, JointHold
from activecatch.experiments.record import write_summary
from activecatch.geometry.stereo import aim
from activecatch.sim.thrower import Toss, sample_toss
from activecatch.sim.twin import TALON_OPEN, WAM_HOME, Twin

#: simulated time after release (s): the flight (~0.5 s) and the landing
AFTER_RELEASE = 1.0


@dataclass
class TossRecord:
    """Ground truth of one simulated toss."""

    toss: Toss
    t: np.ndarray  # s
    p_ball_world: np.ndarray  # (N, 3)
    v_ball_world: np.ndarray  # (N, 3)
    q_feg: np.ndarray  # (4,) the still eyes' joint angles (theta1..theta4)

    def after_release(self) -> np.ndarray:
        return self.t >= self.toss.t_release - 1e-12


def closest_horizontal_approach(t: np.ndarray, p_wam: np.ndarray) -> tuple[float, float]:
    """Time and distance of the smallest x-y distance to the WAM base axis,
    refined by a parabola through the three samples around the minimum."""
    r = np.hypot(p_wam[:, 0], p_wam[:, 1])
    i = int(np.argmin(r))
    if 0 < i < len(r) - 1:
        r0, r1, r2 = r[i - 1], r[i], r[i + 1]
        denom = r0 - 2 * r1 + r2
        if denom > 0:
            shift = 0.5 * (r0 - r2) / denom
            h = t[i + 1] - t[i]
            return float(t[i] + shift * h), float(r1 - 0.25 * (r0 - r2) * shift)
    return float(t[i]), float(r[i])


def eyes_on(twin: Twin, p_world) -> np.ndarray:
    """FEG joint angles (eqs. 3.23-3.25) that look at a world point."""
    result = aim(twin.world_to_feg(p_world))
    if not result.valid:
        raise ValueError(f"the eyes cannot look at {np.round(p_world, 3).tolist()}: {result.reason}")
    return result.q


def simulate_toss(seed: int, video_path: str | Path | None = None, log_hz: float = 500.0) -> TossRecord:
    """Simulate one toss; optionally write the overview + eyes video."""
    toss = sample_toss(seed)
    twin = Twin()
    twin.set_toss(toss)
    twin.reset(WAM_HOME, TALON_OPEN)
    q_feg = eyes_on(twin, toss.p_release)
    for i, gimbal in enumerate(twin.gimbals):
        gimbal.set_q(q_feg[2 * i : 2 * i + 2])

    loop = twin.loop
    rates = twin.config.rates
    holds = [JointHold(twin.gimbals[i], q_feg[2 * i : 2 * i + 2], **FEG_HOLD_GAINS) for i in range(2)]
    holds.append(JointHold(twin.hand, TALON_OPEN, **TALON_HOLD_GAINS))
    arm_hold = JointHold(twin.arm, WAM_HOME, **WAM_HOLD_GAINS)
    loop.add_block("servo", rates.servo_hz, lambda t: [h.update(t) for h in holds])
    loop.add_block("arm_control", rates.arm_control_hz, arm_hold.update)

    log_t, log_p, log_v = [], [], []

    def log(t: float) -> None:
        log_t.append(t)
        log_p.append(twin.ball_position())
        log_v.append(twin.ball_velocity())

    loop.add_block("log", log_hz, log)

    recorder = None
    if video_path is not None:
        from activecatch.sim.render import FegCameras, VideoRecorder

        cameras = FegCameras(twin.model, twin.ix.feg_cameras)
        recorder = VideoRecorder(twin.model, video_path, twin.ix.overview_camera)
        loop.add_block("cameras", rates.camera_hz,
                       lambda t: recorder.set_eye_images([f.image for f in cameras.capture(twin.data)]))
        # video frames land on the same ticks as every second camera frame
        loop.add_block("video", recorder.fps,
                       lambda t: recorder.write(twin.data, f"seed {seed}   t = {t - toss.t_release:+.2f} s from release"))
    try:
        loop.run_until(toss.t_release + AFTER_RELEASE)
    finally:
        if recorder is not None:
            recorder.close()
            cameras.close()
    return TossRecord(toss, np.array(log_t), np.array(log_p), np.array(log_v), q_feg)


def summarise(record: TossRecord, twin_room=None) -> dict:
    from activecatch.config import DEFAULT

    room = twin_room or DEFAULT.room
    toss = record.toss
    p_wam = room.world_to_wam(record.p_ball_world)
    after = record.after_release()
    # the flight: from release until the ball first comes down to the floor
    flight = after & (record.p_ball_world[:, 2] > DEFAULT.ball.radius + 0.005)
    first_landing = np.flatnonzero(after & ~flight)
    end = first_landing[0] if len(first_landing) else len(record.t)
    idx = np.flatnonzero(flight[:end])
    t_ca, d_ca = closest_horizontal_approach(record.t[idx], p_wam[idx])
    return {
        "seed": toss.seed,
        "release_time": toss.t_release,
        "release_point_wam": room.world_to_wam(toss.p_release).tolist(),
        "release_velocity_wam": (toss.v_release @ room.R_world_wam).tolist(),
        "release_speed": float(np.linalg.norm(toss.v_release)),
        "release_spin_world": toss.omega_release.tolist(),
        "release_distance_from_base": float(math.hypot(*toss.p_release[:2])),
        "aim_point_wam": room.world_to_wam(toss.p_aim).tolist(),
        "aim_flight_time": toss.t_aim,
        "flight_time_to_closest_approach": t_ca - toss.t_release,
        "closest_approach_distance": d_ca,
        "closest_approach_point_wam": p_wam[idx][np.argmin(np.abs(record.t[idx] - t_ca))].tolist(),
        "landing_time_after_release": (
            float(record.t[end] - toss.t_release) if len(first_landing) else None
        ),
        "eyes_q_feg": record.q_feg.tolist(),
        "frames": {"world": "floor below the WAM base, x toward the thrower's side, z up",
                   "wam": "DH frame 0 of Table B.1 (yawed half a turn: the thrower is at -x)",
                   "units": "SI"},
    }


def plot_path(record: TossRecord, path: str | Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from activecatch.config import DEFAULT

    room = DEFAULT.room
    p = room.world_to_wam(record.p_ball_world)
    t = record.t - record.toss.t_release
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    after = t >= 0
    ax.plot(*p[~after].T, color="0.6", label="in the thrower's hand")
    ax.plot(*p[after].T, color="tab:orange", label="flight")
    ax.scatter(*p[after][0], color="k", s=15, label="release")
    ax.scatter([0], [0], [0], color="tab:blue", marker="^", s=40, label="WAM base")
    th = np.linspace(0, 2 * np.pi, 60)
    for z in (-0.45, 0.75):
        ax.plot(0.25 * np.cos(th), 0.25 * np.sin(th), z + 0 * th, color="tab:blue", lw=0.6)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"toss seed {record.toss.seed}, WAM frame")
    ax.legend(fontsize=7)
    ax2 = fig.add_subplot(1, 2, 2)
    for k, name in enumerate("xyz"):
        ax2.plot(t, p[:, k], label=name)
    ax2.axvline(0, color="k", lw=0.6)
    ax2.set_xlabel("time from release (s)")
    ax2.set_ylabel("ball position, WAM frame (m)")
    ax2.legend()
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(seed: int, out_dir: str | Path, video: bool = True) -> dict:
    """``activecatch toss``: simulate, then write summary.json, toss.mp4 and path.png."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    record = simulate_toss(seed, out / "toss.mp4" if video else None)
    summary = summarise(record)
    summary["files"] = {"video": "toss.mp4" if video else None, "plot": "path.png"}
    plot_path(record, out / "path.png")
    write_summary(out, summary)
    return summary
