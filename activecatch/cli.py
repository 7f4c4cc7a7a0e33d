"""The ``activecatch`` command line.

Every sub-command takes explicit seeds and an output folder. Bad arguments,
and a machine that cannot run the command (a rendering back end that cannot
start, no Ray cluster at the address, a disk that fills up), get a one-line
error on stderr and exit status 2, never a traceback. Ctrl-C stops a command
with one line and exit status 130. A run that writes toss lines keeps them,
never writes over an earlier run's without ``--overwrite``, and goes on from
them with ``--resume``.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import inspect
import json
import math
import os
import sys
from contextlib import contextmanager
from pathlib import Path

from activecatch.experiments.record import write_summary


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse prints usage + exits 2; keep it to one line
        raise CliError(f"{self.prog}: {message}")


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"seed must be a non-negative integer, got {text!r}")
    return value


def _out_dir(text: str) -> Path:
    """The output folder, checked before any work: a folder this process may write in, or
    one it can make (its nearest existing ancestor is such a folder). Nothing is made here."""
    if not text.strip():
        raise argparse.ArgumentTypeError("--out must name a folder, got an empty name")
    path = Path(text)
    try:  # a name too long, or a folder above it that this process may not enter
        if path.exists() and not path.is_dir():
            raise argparse.ArgumentTypeError(f"--out {text!r} exists and is not a folder")
        ancestor = path.absolute()
        while not ancestor.exists():
            ancestor = ancestor.parent
    except OSError as err:
        raise argparse.ArgumentTypeError(f"--out {text!r} cannot be used: {err.strerror or err}") from None
    if not ancestor.is_dir():
        raise argparse.ArgumentTypeError(f"--out {text!r} cannot be made: {str(ancestor)!r} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"--out {text!r}: {str(ancestor)!r} is not writable")
    return path


#: the largest count (tosses, rounds, workers, objects) taken: far beyond any run, well within an index
MAX_COUNT = 10**9


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if not 0 < value <= MAX_COUNT:
        raise argparse.ArgumentTypeError(f"must be a positive integer up to {MAX_COUNT:,}, got {text!r}")
    return value


#: the slowest arm loop or cable taken (Hz): far below any that can catch, above a rate that underflows
MIN_FREQUENCY_HZ = 1.0


def _frequency_hz(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a frequency in Hz, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"must be a positive frequency in Hz, got {text!r}")
    if value < MIN_FREQUENCY_HZ:  # a rate near 0 underflows the gains and the cables' stiffness
        raise argparse.ArgumentTypeError(f"must be at least {MIN_FREQUENCY_HZ:g} Hz, got {text!r}")
    return value


def _arm_hz(text: str) -> float:
    from activecatch.config import DEFAULT

    value = _frequency_hz(text)
    if value > DEFAULT.rates.servo_hz:
        raise argparse.ArgumentTypeError(f"must be at most the physics' {DEFAULT.rates.servo_hz:g} Hz, got {text!r}")
    return value


POLICY_CHOICES = ("thesis", "improved", "snatch")
ARM_CONTROLLER_CHOICES = ("adaptive", "feedforward", "pd")  # experiments.catch.ARM_CONTROLLERS
#: the experiments that throw seeded tosses through ``campaign.run_tosses`` (--tosses, --workers, --backend)
TOSS_EXPERIMENTS = "snatch-vs-catch, hand-tolerance, estimation-budget, arm-control, toss-speed, cable-stiffness"


def _add_backend_options(parser: argparse.ArgumentParser, what: str) -> None:
    """``--backend`` and ``--ray-address`` on a sub-command whose ``what`` runs through
    ``campaign.run_tosses``; ``_backend_options`` checks them."""
    from activecatch.experiments.campaign import BACKENDS

    parser.add_argument("--backend", choices=BACKENDS, default=None,
                        help=f"run {what} on local processes (the default), or as Ray tasks "
                             "(a local Ray instance, or the cluster at --ray-address)")
    parser.add_argument("--ray-address", default=None,
                        help="Ray cluster to run on ('auto': the one 'ray start' began here; host:port); "
                             "needs --backend ray")


def _backend_options(args: argparse.Namespace) -> dict:
    """The ``backend`` and ``ray_address`` keywords of a run from ``_add_backend_options``'s
    options; ``CliError`` for ``--ray-address`` without ``--backend ray``."""
    if args.ray_address is not None and args.backend != "ray":
        raise CliError(f"activecatch {args.command}: --ray-address needs --backend ray")
    return {"backend": args.backend or "processes", "ray_address": args.ray_address}


@contextmanager
def _run_errors(args: argparse.Namespace):
    """A backend that cannot run here (Ray not installed, no cluster at the address), or
    results that ``--resume`` cannot go on from, as a ``CliError``: the runs find both
    before writing anything, so there is nothing to clean up. Likewise a simulation that
    went unstable (``SimulationUnstable``), with MuJoCo's own warning of it kept off stderr."""
    import mujoco

    from activecatch.experiments.campaign import BackendError, ResumeError
    from activecatch.sim.twin import SimulationUnstable

    mujoco.set_mju_user_warning(_mujoco_warning)  # the one line below says an unstable simulation
    try:
        yield
    except BackendError as err:
        raise CliError(f"activecatch {args.command}: {err}") from None
    except ResumeError as err:
        raise CliError(f"activecatch {args.command}: --resume: {err}") from None
    except SimulationUnstable as err:
        from activecatch.config import DEFAULT

        cable = getattr(args, "cable_hz", None)
        why = (f": cables of {cable:g} Hz are stiffer than its {1000 * DEFAULT.rates.physics_dt:g} ms step integrates"
               if cable is not None else "")
        raise CliError(f"activecatch {args.command}: {err}{why}") from None


def _mujoco_warning(message: str) -> None:
    """MuJoCo's warnings, on stderr as it prints them, but for an unstable simulation's: the twin
    raises ``SimulationUnstable`` for it, which the command says in its one line."""
    if "simulation is unstable" not in message:
        print(f"WARNING: {message}", file=sys.stderr)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="activecatch", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, required=True)

    toss = sub.add_parser("toss", help="simulate one seeded toss with the arm at home and the eyes still")
    toss.add_argument("--seed", type=_seed, default=0, help="toss seed (non-negative integer)")
    toss.add_argument("--out", type=_out_dir, default=Path("out/toss"), help="output folder")
    toss.add_argument("--no-video", action="store_true", help="skip the MP4 (faster)")

    catch = sub.add_parser("catch", help="simulate one seeded catch and write its summary and figures (5.2)")
    catch.add_argument("--seed", type=_seed, default=0, help="toss seed (non-negative integer)")
    catch.add_argument("--policy", choices=POLICY_CHOICES, default="thesis", help="catching policy")
    catch.add_argument("--out", type=_out_dir, default=Path("out/catch"), help="output folder")
    catch.add_argument("--arm-controller", choices=ARM_CONTROLLER_CHOICES, default="adaptive",
                       help="the WAM's controller (2.1.1): adaptive, feed-forward (the prior, fixed) or PD")
    catch.add_argument("--toss-band", default=None, metavar="BAND",
                       help="throw from one of experiment toss-speed's bands (e.g. 3.0-3.5m, flat-12-18deg) "
                            "instead of the thesis's 1.5-2.5 m")
    catch.add_argument("--true-flight", action="store_true",
                       help="give the catcher the ball's true flight at the release instead of the eyes' fit")
    catch.add_argument("--cable-hz", type=_frequency_hz, default=None, metavar="HZ",
                       help="the arm's cable transmissions as springs, each joint's locked-rotor mode at HZ "
                            "(default: a rigid arm)")
    catch.add_argument("--arm-hz", type=_arm_hz, default=None, metavar="HZ",
                       help="run the arm's loop (trajectory, adaptation, control) at HZ instead of 200 Hz (2.2); "
                            "below 200 Hz the adaptive controller's gains scale with the rate (A.20)")
    catch.add_argument("--no-video", action="store_true", help="skip the MP4 (faster)")

    camp = sub.add_parser("campaign", help="N seeded catches on W processes: success rate and misses by mode (5.2)")
    camp.add_argument("--tosses", type=_positive_int, default=75, help="number of tosses (positive integer)")
    camp.add_argument("--seed", type=_seed, default=0, help="campaign seed (non-negative integer)")
    camp.add_argument("--policy", choices=POLICY_CHOICES, default="thesis", help="catching policy")
    camp.add_argument("--workers", type=_positive_int, default=1,
                      help="worker processes, or tosses in flight on Ray (positive integer)")
    camp.add_argument("--out", type=_out_dir, required=True, help="output folder")
    again = camp.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true",
                       help="go on from the lines a stopped run of the same campaign (--seed, --policy) left in "
                            "--out's results.jsonl: run only the tosses it lacks (refused if other code wrote them: "
                            "results.software.json)")
    again.add_argument("--overwrite", action="store_true",
                       help="start afresh where --out holds an earlier run's lines (without it, or --resume, the "
                            "run is refused: lines are not written over by mistake)")
    _add_backend_options(camp, "the tosses")

    game = sub.add_parser("game", help="the game of catch (4.8, Fig. 4-7): N rounds of catch, floor pick-up, toss back")
    game.add_argument("--rounds", type=_positive_int, default=10, help="number of rounds (positive integer)")
    game.add_argument("--seed", type=_seed, default=0, help="game seed (non-negative integer)")
    game.add_argument("--policy", choices=POLICY_CHOICES, default="improved", help="catching policy")
    game.add_argument("--out", type=_out_dir, default=Path("out/game"), help="output folder")
    game.add_argument("--audio", action="store_true", help="spoken cues (needs espeak-ng) mixed into the video")
    game.add_argument("--no-video", action="store_true", help="skip the MP4 (faster)")

    from activecatch.experiments import EXPERIMENTS

    exp = sub.add_parser("experiment", help="run one of the thesis's experiments")
    exp.add_argument("name", choices=sorted(EXPERIMENTS), metavar="NAME",
                     help="; ".join(f"{k}: {v[1]}" for k, v in sorted(EXPERIMENTS.items())))
    exp.add_argument("--out", type=_out_dir, required=True, help="output folder")
    exp.add_argument("--seed", type=_seed, default=0, help="seed (non-negative integer)")
    exp.add_argument("--objects", type=_positive_int, default=None,
                     help="number of floor objects (grasp-sort only)")
    exp.add_argument("--tosses", type=_positive_int, default=None,
                     help=f"number of seeded tosses ({TOSS_EXPERIMENTS})")
    exp.add_argument("--policy", choices=POLICY_CHOICES, default=None,
                     help="catching policy (the experiments above but snatch-vs-catch; each has its default)")
    exp.add_argument("--workers", type=_positive_int, default=None,
                     help=f"worker processes, or tosses in flight on Ray ({TOSS_EXPERIMENTS})")
    exp.add_argument("--cable-hz", type=_frequency_hz, default=None, metavar="HZ",
                     help="the arm's cable transmissions as springs of this locked-rotor frequency (arm-control only)")
    exp.add_argument("--arm-hz", type=_arm_hz, default=None, metavar="HZ",
                     help="the arm's loop at HZ instead of 200 Hz (arm-control only; below 200 Hz the adaptive "
                          "controller's gains scale with the rate, A.20)")
    exp.add_argument("--rendered", action="store_true",
                     help="use rendered camera images instead of the fast camera path (where supported)")
    again = exp.add_mutually_exclusive_group()
    again.add_argument("--resume", action="store_true",
                       help=f"go on from the lines a stopped run with the same options left in --out: run only the "
                            f"tosses they lack ({TOSS_EXPERIMENTS}; refused if other code wrote them)")
    again.add_argument("--overwrite", action="store_true",
                       help=f"start afresh where --out holds an earlier run's toss lines ({TOSS_EXPERIMENTS}; "
                            f"without it, or --resume, the run is refused)")
    _add_backend_options(exp, f"the tosses ({TOSS_EXPERIMENTS})")
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except CliError as err:
        print(str(err), file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # Ctrl-C before the run began (the parser and the imports): nothing written
        print("activecatch: stopped", file=sys.stderr)
        return 130


@contextmanager
def _out_errors(args: argparse.Namespace):
    """The output folder (or a folder above it) that cannot be made, e.g. where the access test
    of ``_out_dir`` passes but the file system refuses (nothing was written), a file in it that
    cannot be read or written, or a disk that fills up during the run (what was written stays), as
    a ``CliError``."""
    try:
        yield
    except OSError as err:
        out = getattr(args, "out", None)
        if out is not None and err.errno in (errno.ENOSPC, errno.EDQUOT):  # the disk filled up during the run
            kept = ("; the lines written so far are kept, and the same command with --resume goes on once there is "
                    "room") if _resumable(args) else ""
            raise CliError(f"activecatch {args.command}: cannot write under --out {str(out)!r}: "
                           f"{err.strerror or err}{kept}") from None
        if out is None or err.filename is None:
            raise
        at, root = Path(err.filename).absolute(), Path(out).absolute()
        if root.is_relative_to(at):  # --out itself, or a folder above it
            raise CliError(f"activecatch {args.command}: --out {str(out)!r} cannot be made: "
                           f"{err.strerror or err}") from None
        if at.is_relative_to(root):  # a file in --out that cannot be read or written (its mode, a folder in its place)
            raise CliError(f"activecatch {args.command}: cannot use {str(err.filename)!r}: "
                           f"{err.strerror or err}") from None
        raise


def _main(argv: list[str] | None) -> int:
    """``main`` but for the one-line error: a user error raises ``CliError``."""
    args = build_parser().parse_args(argv)
    try:
        with _out_errors(args), _render_errors(args), _run_errors(args):
            return _run(args)
    except KeyboardInterrupt:  # Ctrl-C: one line, and how to go on where that can be done
        print(_stopped(args), file=sys.stderr)
        return 130


def _keep_earlier_lines(args: argparse.Namespace) -> None:
    """Refuse a run that would write over the toss lines an earlier run left in ``--out`` (a long
    campaign stopped part way, and the same command given again without ``--resume``), unless
    ``--resume`` goes on from them or ``--overwrite`` says to start afresh."""
    out = Path(args.out)
    if args.resume or args.overwrite or not out.is_dir():
        return
    earlier = next((f for f in sorted(out.rglob("*.jsonl")) if f.is_file() and f.stat().st_size > 0), None)
    if earlier is not None:
        raise CliError(f"activecatch {args.command}: {str(earlier)!r} holds the toss lines of an earlier run: "
                       f"--resume goes on from them, --overwrite starts afresh")


def _resumable(args: argparse.Namespace) -> bool:
    """Whether the command writes toss lines that ``--resume`` can go on from (campaigns, toss experiments)."""
    from activecatch.experiments import load

    return args.command == "campaign" or (
        args.command == "experiment" and "resume" in inspect.signature(load(args.name).run).parameters)


def _stopped(args: argparse.Namespace) -> str:
    """What a run stopped by Ctrl-C says: the lines it wrote stay, and ``--resume`` goes on from them."""
    said = f"activecatch {args.command}: stopped"
    if _resumable(args):
        said += f"; the tosses done are kept under {args.out}, and the same command with --resume goes on from them"
    return said


@contextmanager
def _render_errors(args: argparse.Namespace):
    """An OpenGL back end that MuJoCo does not know (``MUJOCO_GL``: MuJoCo refuses it on import) or
    that cannot start here (``sim.render.RenderError``, before the first simulated step) as a ``CliError``."""
    try:
        importlib.import_module("mujoco")  # every command needs it; a bad MUJOCO_GL fails here
    except RuntimeError as err:
        if "MUJOCO_GL" not in str(err):
            raise
        raise CliError(f"activecatch {args.command}: {err} (egl, or osmesa for the software fallback)") from None
    from activecatch.sim.render import RenderError

    try:
        yield
    except RenderError as err:
        raise CliError(f"activecatch {args.command}: {err}") from None


def _run(args: argparse.Namespace) -> int:
    if args.command == "toss":
        from activecatch.experiments import toss

        summary = toss.run(args.seed, args.out, video=not args.no_video)
        print(json.dumps({k: summary[k] for k in (
            "seed", "release_point_wam", "release_velocity_wam", "flight_time_to_closest_approach")}, indent=2))
        print(f"wrote {args.out}/summary.json" + ("" if args.no_video else f", {args.out}/toss.mp4") +
              f", {args.out}/path.png")
        return 0
    if args.command == "catch":
        return _catch(args)
    if args.command == "game":
        return _game(args)
    if args.command == "campaign":
        from activecatch.experiments.campaign import run_campaign

        backend = _backend_options(args)
        _keep_earlier_lines(args)
        summary = run_campaign(args.tosses, args.seed, args.policy, args.workers, args.out,
                               resume=args.resume, **backend)
        print(json.dumps({k: summary[k] for k in (
            "policy", "tosses", "caught", "success_rate", "ci95", "misses_by_mode", "misses_by_contact",
            "longest_catch_run",
            "sim_per_wall")}, indent=2))
        rep = summary["repeatability"]
        if rep["success_rate"] is not None:
            lo, hi = rep["ci95"]
            print(f"as the thesis counted (5.2: attempts with final catch points in one 2-ft cube): "
                  f"{rep['caught']}/{rep['in_cube']} = {rep['success_rate']:.0%} ({lo:.0%}-{hi:.0%})")
        arm = summary["arm_tracking"]
        if arm["tosses"]:
            print(f"arm tracking error in the last {arm['window_s']:g} s before the catch (5.1: within 1 cm): "
                  f"worst per toss, median {1000 * arm['max']['median_m']:.1f} mm, 90 % {1000 * arm['max']['p90_m']:.1f} mm; "
                  f"within 1 cm in {arm['within_1cm']:.0%} of {arm['tosses']} tosses")
        if summary["resumed"]:
            print(f"kept {summary['resumed']} tosses of the earlier run, ran {summary['tosses'] - summary['resumed']}")
        print(f"wrote {args.out}/results.jsonl, {args.out}/summary.json and {args.out}/difficulty.png")
        if summary["errors"]:
            print(f"activecatch campaign: {summary['errors']} of {summary['tosses']} tosses raised; "
                  f"see 'error' in {args.out}/results.jsonl", file=sys.stderr)
            return 1
        return 0
    if args.command == "experiment":
        from activecatch.experiments import EXPERIMENTS, load

        takes = inspect.signature(load(args.name).run).parameters
        backend = _backend_options(args)
        if args.objects is not None and args.objects > 40:
            raise CliError(f"activecatch experiment: --objects must be at most 40, got {args.objects}")
        given = {  # option: (keywords of run, whether this experiment takes it)
            "--backend": (backend if args.backend is not None else None, "backend" in takes),
            "--objects": (args.objects is not None and {"objects": args.objects}, args.name == "grasp-sort"),
            "--tosses": (args.tosses is not None and {"tosses": args.tosses}, "tosses" in takes),
            "--policy": (args.policy is not None and {"policy": args.policy}, "policy" in takes),
            "--workers": (args.workers is not None and {"workers": args.workers}, "workers" in takes),
            "--rendered": (args.rendered and {"rendered": True}, EXPERIMENTS[args.name][2]),
            "--cable-hz": (args.cable_hz is not None and {"cable_hz": args.cable_hz}, "cable_hz" in takes),
            "--arm-hz": (args.arm_hz is not None and {"arm_hz": args.arm_hz}, "arm_hz" in takes),
            "--resume": (args.resume and {"resume": True}, "resume" in takes),
        }
        options = {}
        for flag, (keywords, accepted) in given.items():
            if keywords:
                if not accepted:
                    raise CliError(f"activecatch experiment: {args.name} has no {flag} option")
                options.update(keywords)
        if _resumable(args):
            _keep_earlier_lines(args)
        elif args.overwrite:
            raise CliError(f"activecatch experiment: {args.name} has no --overwrite option")
        summary = load(args.name).run(args.out, seed=args.seed, **options)
        print(json.dumps(_headline(summary), indent=2, default=str))
        if summary.get("resumed"):
            print(f"kept {summary['resumed']} of the {summary['result_lines']} toss lines from the earlier run, "
                  f"ran {summary['result_lines'] - summary['resumed']}")
        print(f"wrote {args.out}/summary.json and figures")
        if _resumable(args) and summary.get("errors"):  # a toss experiment's count of tosses that raised
            print(f"activecatch experiment: {summary['errors']} tosses raised; see 'error' in the results "
                  f"lines under {args.out}", file=sys.stderr)
            return 1
        return 0
    return 2  # unreachable: argparse requires a command


def _catch(args) -> int:
    """One seeded catch: summary.json (outcome, catch time and point, fit
    constants, arm tracking error), the figures of 5.2 and, unless --no-video, catch.mp4."""
    from activecatch.experiments.catch import simulate_catch, summarise
    from activecatch.experiments.catch_plots import table_5_1_rows, write_catch_figures

    thrower = None
    if args.toss_band is not None:
        from activecatch.experiments.toss_speed import band_thrower

        try:
            thrower = band_thrower(args.toss_band)
        except ValueError as err:
            raise CliError(f"activecatch catch: {err}") from None
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    video = None if args.no_video else out / "catch.mp4"
    rec = simulate_catch(args.seed, args.policy, video_path=video, arm_controller=args.arm_controller,
                         thrower=thrower, oracle=args.true_flight, cable_hz=args.cable_hz,
                         arm_hz=args.arm_hz)
    summary = summarise(rec)
    summary["toss_band"], summary["true_flight"] = args.toss_band, args.true_flight
    summary["fit_constants_table"] = table_5_1_rows(rec)
    summary["figures"] = [Path(f).name for f in write_catch_figures(rec, out)]
    write_summary(out, summary)
    print(json.dumps({k: summary[k] for k in (
        "seed", "policy", "caught", "failure_mode", "catch_time_after_release", "catch_point_wam")}, indent=2))
    print(f"wrote {out}/summary.json" + ("" if video is None else f", {video}") + " and figures")
    return 0


def _game(args) -> int:
    """The game of catch: summary.json (per-round records with their toss seeds) and,
    unless --no-video, game.mp4 (with --audio, game_with_audio.mp4)."""
    from activecatch.experiments import game

    if args.audio:
        from activecatch.experiments.game_audio import AudioUnavailable, require_espeak

        try:
            require_espeak()
        except AudioUnavailable as err:
            print(f"activecatch game: {err}", file=sys.stderr)
            return 2
    summary = game.run(args.out, rounds=args.rounds, seed=args.seed, policy=args.policy, audio=args.audio,
                       video=not args.no_video)
    print(json.dumps({k: summary[k] for k in (
        "rounds", "catches", "floor_recoveries", "throws_back_reached", "stuck", "sim_seconds")}, indent=2))
    wrote = [f"{args.out}/summary.json"]
    if not args.no_video:
        wrote.append(f"{args.out}/game.mp4")
    if summary.get("audio") and summary["audio"].get("video"):
        wrote.append(f"{args.out}/{summary['audio']['video']} (with the spoken cues)")
    elif summary.get("audio"):
        wrote.append(f"{args.out}/{summary['audio']['track']}")
    print("wrote " + ", ".join(wrote))
    return 0


def _headline(summary: dict, limit: int = 12) -> dict:
    """The first few scalar entries of a summary, for the terminal."""
    out = {}
    for k, v in summary.items():
        if isinstance(v, (int, float, str, bool)) or v is None:
            out[k] = v
        elif isinstance(v, dict) and all(isinstance(x, (int, float, str, bool, type(None))) for x in v.values()):
            out[k] = v
        if len(out) >= limit:
            break
    return out


if __name__ == "__main__":
    sys.exit(main())
