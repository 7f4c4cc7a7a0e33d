"""The game of catch (4.8, Fig. 4-7): N rounds in a row on one twin.

``run(out_dir, rounds, seed, policy, audio, video)`` builds one world from the
seed (the eyes' joint errors, the vision boards' latency and overruns, the
stack's 13-point calibration, as ``experiments.catch`` does) and plays
``rounds`` rounds of ``behaviours.game.CatchGame``: each round's toss comes
from ``sim.thrower.sample_toss`` with a seed drawn from the game's seed, so
a round can be replayed (``activecatch catch --seed TOSS_SEED`` shows the
same toss). Writes ``summary.json`` (``rounds``, ``catches``,
``floor_recoveries``, ``set_downs`` (caught balls set down and picked up again, centred),
``rakes`` (strokes that rolled a ball lying out of the floor reach toward it),
``throws_back_reached``, ``stuck``: [{round, cause, kind}],
``stuck_by_kind`` (``behaviours.game.CAUSE_KINDS``: a ball out of the arm's floor reach
or in a sorting bin is said so, apart from one not found or not picked up),
and one record per round) and, unless ``video=False``, ``game.mp4`` from
the overview camera; with ``audio=True`` the spoken cues of 4.8 (espeak-ng)
are mixed at their game times into ``game_audio.wav`` and muxed into the
video (``game_with_audio.mp4``; see ``activecatch.experiments.game_audio``).

What is judged by what (say so in reports): ``catches`` counts the twin's
contact physics (``experiments.catch.GraspJudge``: held between both fingers
0.5 s after the close); the robot's own decisions use its sensors (finger
encoders, the eyes). ``throws_back_reached``: the ball's true flight passes
within ``GameParams.reach_radius`` of the thrower's hand.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from activecatch.behaviours.catching import policy as get_policy
from activecatch.behaviours.game import CAUSE_KINDS, DONE, GAME, CatchGame, GameParams, cause_kind
from activecatch.experiments.record import write_summary
from activecatch.sim.thrower import sample_toss

#: Constant mixed into the game's seed (like the other experiments' streams).
SEED_SALT = 4807


def game_streams(seed: int) -> dict[str, np.random.Generator]:
    names = ("tosses", "errors", "calibration", "vision")
    kids = np.random.SeedSequence([int(seed), SEED_SALT]).spawn(len(names))
    return {n: np.random.default_rng(k) for n, k in zip(names, kids)}


def toss_seeds(seed: int, rounds: int) -> list[int]:
    """The toss seed of each round, drawn from the game's seed."""
    return [int(s) for s in game_streams(seed)["tosses"].integers(0, 2**31 - 1, size=int(rounds))]


def build_game(seed: int, policy: str = "improved", params: GameParams = GAME, cue=None, force_miss=None,
               eye_errors: bool = True):
    """The twin, its eyes and the stack for a game (the world of experiments.catch)."""
    from activecatch.behaviours.servo import gravity_models
    from activecatch.control.feg_dynamics import FegParams
    from activecatch.experiments.catch import (GraspJudge, _geom_ids, make_arm_controller, policy_colour_table,
                                               stack_calibration)
    from activecatch.sim.feg_errors import FegErrors, apply_feg_errors
    from activecatch.sim.twin import TALON_OPEN, Twin
    from activecatch.sim.vision_link import TwinVisionLink

    import mujoco

    pol = get_policy(policy)
    streams = game_streams(seed)
    twin = Twin()
    q_home = np.array(pol.home_q) if pol.home_q is not None else None
    twin.reset(q_home if q_home is not None else np.array([0.0, 0.4, 0.0, 1.6]), TALON_OPEN)
    gravity = gravity_models(twin)
    errors = FegErrors.sample(streams["errors"]) if eye_errors else FegErrors.none()
    gimbals = apply_feg_errors(twin, errors)
    cal, cal_info = stack_calibration(twin, errors, streams["calibration"], triangulation=pol.triangulation,
                                      method=pol.calibration)
    link = TwinVisionLink(twin, "fast", colour_table=policy_colour_table(twin, pol),
                          seed=int(streams["vision"].integers(2**31)))
    f1, f2 = _geom_ids(twin.model, "talon_finger1"), _geom_ids(twin.model, "talon_finger2")
    centre = mujoco.mj_name2id(twin.model, mujoco.mjtObj.mjOBJ_SITE, "talon_grasp_centre")
    game = CatchGame(twin, gimbals, link, cal, pol, make_arm_controller, FegParams.from_mjcf(twin.model, "feg1_"),
                     gravity=gravity, params=params, cue=cue, judge_factory=lambda tw: GraspJudge(tw, f1, f2, centre),
                     force_miss=force_miss)
    return game, cal_info


def run(out_dir, rounds: int = 10, seed: int = 0, policy: str = "improved", audio: bool = False,
        video: bool = True, params: GameParams = GAME, force_miss_rounds=()) -> dict:
    """Play ``rounds`` rounds; write summary.json (and game.mp4, the audio) in ``out_dir``.

    ``force_miss_rounds``: rounds (0-based) whose catch is made to miss on purpose
    (the hand goes 0.5 m off the catch point), to exercise the floor recovery."""
    if not isinstance(rounds, (int, np.integer)) or rounds < 1:
        raise ValueError(f"rounds must be a positive integer, got {rounds!r}")
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    get_policy(policy)  # unknown policy: ValueError before any work
    if audio:
        from activecatch.experiments.game_audio import require_espeak

        require_espeak()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cues: list[tuple[float, str]] = []
    forced = {int(r) for r in force_miss_rounds}
    game, cal_info = build_game(seed, policy, params, cue=lambda t, text: cues.append((float(t), text)),
                                force_miss=lambda r: r in forced)
    twin = game.twin
    recorder = None
    if video:
        from activecatch.sim.render import VideoRecorder

        recorder = VideoRecorder(twin.model, out / "game.mp4", twin.ix.overview_camera, fps=30.0)

        def frame(t):
            recorder.write(twin.data, f"round {game.round_no + 1}/{rounds}  {game.state_name}  t = {t:6.2f} s")

        twin.loop.add_block("video", recorder.fps, frame)
    records = []
    try:
        with open(out / "rounds.jsonl", "w") as f:  # one line per round as it ends (a long game's progress)
            for r, ts in enumerate(toss_seeds(seed, rounds)):
                rec = game.play_round(r, sample_toss(ts))
                records.append(rec.to_json())
                f.write(json.dumps(records[-1], default=_json_default) + "\n")
                f.flush()
    finally:
        if recorder is not None:
            recorder.close()
    summary = {
        "seed": int(seed),
        "policy": policy,
        "rounds": len(records),
        "done": sum(r["status"] == DONE for r in records),
        "catches": sum(bool(r["caught"]) for r in records),
        "robot_says_caught": sum(bool(r["robot_says_caught"]) for r in records),
        "floor_recoveries": sum(bool(r["floor_recovered"]) and bool(r["thrown_back"]) for r in records),
        "set_downs": sum(bool(r["set_down"]) for r in records),
        "rakes": sum(int(r["rakes"]) for r in records),
        "throws_back": sum(bool(r["thrown_back"]) for r in records),
        "throws_back_reached": sum(bool(r["reached_thrower"]) for r in records),
        "stuck": [{"round": r["round"], "cause": r["cause"], "kind": cause_kind(r["cause"])}
                  for r in records if r["status"] != DONE],
        "stuck_by_kind": {k: sum(cause_kind(r["cause"]) == k for r in records if r["status"] != DONE)
                          for k in CAUSE_KINDS},
        "forced_misses": sorted(forced),
        "reach_radius_m": params.reach_radius,
        "sim_seconds": float(twin.time),
        "calibration": cal_info,
        "toss_seeds": [r["toss_seed"] for r in records],
        "cues": [[round(t, 4), text] for t, text in cues],
        "records": records,
    }
    if audio:
        from activecatch.experiments.game_audio import render_cues

        summary["audio"] = render_cues(cues, out, float(twin.time), video=(out / "game.mp4") if video else None)
    write_summary(out, summary, indent=1, default=_json_default)
    return summary


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(type(x).__name__)
