"""The command line: bad input gets one line and exit status 2; a toss runs."""

import inspect
import json
import os
import subprocess
import sys
import warnings

import pytest

from activecatch.cli import main
from activecatch.experiments.calibrate import CALIBRATION_POINTS
from activecatch.experiments.eye_control import THESIS_REGIME
from conftest import SpyStop, children, gone, wait_until


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "activecatch.cli", *args], capture_output=True, text=True)


@pytest.mark.parametrize("args", [
    ["toss", "--seed", "-3"],
    ["toss", "--seed", "abc"],
    ["toss", "--bogus"],
    ["fly"],
    [],
    ["experiment", "bogus", "--out", "/tmp/x"],
    ["experiment", "calibrate"],
    ["experiment", "eye-control", "--out", "/tmp/x", "--rendered"],
    ["experiment", "grasp-sort", "--out", "/tmp/x", "--objects", "0"],
    ["experiment", "grasp-sort", "--out", "/tmp/x", "--objects", "99"],
    ["experiment", "delay", "--out", "/tmp/x", "--objects", "3"],
    ["catch", "--policy", "juggle"],
    ["catch", "--seed", "-1"],
    ["campaign", "--tosses", "0", "--out", "/tmp/x"],
    ["campaign", "--tosses", "many", "--out", "/tmp/x"],
    ["campaign", "--workers", "0", "--out", "/tmp/x"],
    ["campaign", "--workers", "-2", "--out", "/tmp/x"],
    ["campaign", "--policy", "fast", "--out", "/tmp/x"],
    ["campaign", "--tosses", "3"],
    ["experiment", "snatch-vs-catch", "--out", "/tmp/x", "--rendered"],
    ["experiment", "estimation-budget", "--out", "/tmp/x", "--tosses", "0"],
    ["experiment", "delay", "--out", "/tmp/x", "--tosses", "3"],
    ["experiment", "delay", "--out", "/tmp/x", "--backend", "ray"],
    ["experiment", "hand-tolerance", "--out", "/tmp/x", "--backend", "mpi"],
    ["experiment", "delay", "--out", "/tmp/x", "--workers", "2"],
    ["experiment", "snatch-vs-catch", "--out", "/tmp/x", "--workers", "0"],
    ["experiment", "arm-control", "--out", "/tmp/x", "--policy", "juggle"],
    ["experiment", "grasp-sort", "--out", "/tmp/x", "--policy", "thesis"],
    ["experiment", "snatch-vs-catch", "--out", "/tmp/x", "--policy", "thesis"],
    ["catch", "--arm-controller", "pid"],
    ["catch", "--toss-band", "4.0-5.0m", "--out", "/tmp/x"],
    ["experiment", "toss-speed", "--out", "/tmp/x", "--tosses", "0"],
    ["experiment", "toss-speed", "--out", "/tmp/x", "--objects", "3"],
    ["catch", "--cable-hz", "0", "--out", "/tmp/x"],
    ["catch", "--cable-hz", "stiff", "--out", "/tmp/x"],
    ["experiment", "arm-control", "--out", "/tmp/x", "--cable-hz", "nan"],
    ["experiment", "toss-speed", "--out", "/tmp/x", "--cable-hz", "20"],
    ["experiment", "cable-stiffness", "--out", "/tmp/x", "--cable-hz", "20"],  # it sweeps them itself
    ["catch", "--arm-hz", "4000", "--out", "/tmp/x"],
    ["experiment", "toss-speed", "--out", "/tmp/x", "--arm-hz", "400"],
    ["campaign", "--tosses", "1", "--out", ""],  # not the working folder
    ["toss", "--out", " "],
    ["experiment", "calibrate", "--out", "/tmp/x", "--overwrite"],
    ["campaign", "--out", "/tmp/x", "--resume", "--overwrite"],
    ["campaign", "--tosses", "1" + "0" * 21, "--out", "/tmp/x"],  # a count no index holds
    ["catch", "--arm-hz", "5e-324", "--out", "/tmp/x"],  # a rate whose gains underflow
    ["catch", "--cable-hz", "1e-300", "--out", "/tmp/x"],
    ["toss", "--out", "/tmp/" + "a" * 300],  # a name too long for the file system
    ["catch", "--seed", "1", "--cable-hz", "300", "--no-video", "--out", "/tmp/x"],  # stiffer than the step: unstable
])
def test_bad_input_exits_2_with_one_line(args):
    proc = run_cli(*args)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_a_rendering_back_end_mujoco_does_not_know_exits_2_with_one_line(tmp_path):
    env = {**os.environ, "MUJOCO_GL": "bogus"}
    proc = subprocess.run([sys.executable, "-m", "activecatch.cli", "toss", "--no-video", "--out", str(tmp_path / "t")],
                          capture_output=True, text=True, env=env)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()] and "MUJOCO_GL" in proc.stderr
    assert not (tmp_path / "t" / "summary.json").exists()


def test_a_rendering_back_end_that_cannot_start_exits_2_with_one_line(tmp_path, monkeypatch, capsys):
    import mujoco

    def no_context(*args, **kwargs):
        warnings.warn("the display is missing")  # as glfw warns before it fails
        raise mujoco.FatalError("an OpenGL platform library has not been loaded into this process")

    monkeypatch.setattr(mujoco, "Renderer", no_context)
    assert main(["toss", "--seed", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("activecatch toss: cannot render headless with MUJOCO_GL=") and "\n" not in err
    assert "OpenGL platform library" in err and "--no-video" in err
    assert not (tmp_path / "summary.json").exists()  # it fails before the toss runs
    assert main(["toss", "--seed", "1", "--no-video", "--out", str(tmp_path)]) == 0  # which needs no renderer


@pytest.mark.parametrize("name", ["snatch-vs-catch", "hand-tolerance", "estimation-budget", "arm-control", "toss-speed",
                                  "cable-stiffness"])
def test_experiment_options_reach_the_run(name, tmp_path, monkeypatch, capsys):
    import functools

    from activecatch.experiments import load

    seen = {}
    module = load(name)

    @functools.wraps(module.run)  # keeps the signature the CLI reads the options from
    def fake_run(out, **kw):
        seen.update(out=out, **kw)
        return {"done": True}

    monkeypatch.setattr(module, "run", fake_run)
    argv = ["experiment", name, "--out", str(tmp_path), "--seed", "4", "--tosses", "3", "--workers", "2"]
    assert main(argv) == 0
    assert seen == {"out": tmp_path, "seed": 4, "tosses": 3, "workers": 2}
    assert main([*argv, "--backend", "processes"]) == 0
    assert seen["backend"] == "processes" and seen["ray_address"] is None
    assert '"done": true' in capsys.readouterr().out
    if "policy" in inspect.signature(module.run).parameters:
        assert main([*argv, "--policy", "snatch"]) == 0 and seen["policy"] == "snatch"
    if "cable_hz" in inspect.signature(module.run).parameters:
        assert main([*argv, "--cable-hz", "20"]) == 0 and seen["cable_hz"] == 20.0
    if "arm_hz" in inspect.signature(module.run).parameters:
        assert main([*argv, "--arm-hz", "400"]) == 0 and seen["arm_hz"] == 400.0


def test_an_experiment_whose_tosses_raised_exits_1(tmp_path, monkeypatch, capsys):
    import functools

    from activecatch.experiments import load

    module = load("arm-control")

    @functools.wraps(module.run)
    def fake_run(out, **kw):
        return {"experiment": "arm-control", "errors": 2}

    monkeypatch.setattr(module, "run", fake_run)
    assert main(["experiment", "arm-control", "--out", str(tmp_path), "--tosses", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "2 tosses raised" in err[0]


def test_catch_passes_the_arm_controller(tmp_path, catch_spy):
    seen = catch_spy
    with pytest.raises(SpyStop):
        main(["catch", "--seed", "3", "--arm-controller", "pd", "--out", str(tmp_path), "--no-video"])
    assert seen["arm_controller"] == "pd" and seen["seed"] == 3
    assert seen["thrower"] is None and seen["oracle"] is False  # the thesis's tosses, the eyes' fit
    assert seen["cable_hz"] is None  # a rigid arm unless asked
    with pytest.raises(SpyStop):
        main(["catch", "--seed", "3", "--cable-hz", "12.5", "--arm-hz", "400", "--out", str(tmp_path), "--no-video"])
    assert seen["cable_hz"] == 12.5 and seen["arm_hz"] == 400.0


def test_catch_throws_from_a_toss_band(tmp_path, catch_spy):
    from activecatch.experiments.toss_speed import band_thrower

    seen = catch_spy
    with pytest.raises(SpyStop):
        main(["catch", "--seed", "3", "--toss-band", "3.0-3.5m", "--true-flight", "--out", str(tmp_path), "--no-video"])
    assert seen["thrower"] == band_thrower("3.0-3.5m") and seen["oracle"] is True


def test_the_arm_controller_choices_are_the_catchs():
    from activecatch.cli import ARM_CONTROLLER_CHOICES
    from activecatch.experiments.catch import ARM_CONTROLLERS

    assert ARM_CONTROLLER_CHOICES == ARM_CONTROLLERS


def test_out_that_is_a_file_is_refused(tmp_path):
    f = tmp_path / "not_a_dir"
    f.write_text("keep me")
    proc = run_cli("toss", "--out", str(f))
    assert proc.returncode == 2 and "not a folder" in proc.stderr
    assert f.read_text() == "keep me"  # nothing lost


@pytest.mark.parametrize("below", ["x", "x/y"])
def test_out_below_a_file_is_refused(tmp_path, below):
    f = tmp_path / "not_a_dir"
    f.write_text("keep me")
    proc = run_cli("catch", "--seed", "1", "--out", str(f / below))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "is not a folder" in proc.stderr
    assert f.read_text() == "keep me"


def test_out_that_cannot_be_written_or_made_is_refused():
    """/proc/1 refuses writes even to root; /proc itself lets root pass the access test,
    but no folder can be made in it: both are one line before any work."""
    if not os.path.isdir("/proc/1") or os.access("/proc/1", os.W_OK):
        pytest.skip("needs /proc/1, a folder this process cannot write in")
    for out in ("/proc/1", "/proc/1/activecatch-out", "/proc/activecatch-out"):
        proc = run_cli("campaign", "--tosses", "1", "--out", out)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
        assert "not writable" in proc.stderr or "cannot be made" in proc.stderr


def test_out_that_can_be_made_is_taken_and_not_made_by_the_parser(tmp_path):
    from activecatch.cli import build_parser

    out = tmp_path / "new" / "deeper"
    args = build_parser().parse_args(["toss", "--out", str(out)])
    assert args.out == out and not (tmp_path / "new").exists()


def test_toss_writes_summary_and_plot(tmp_path, capsys):
    assert main(["toss", "--seed", "4", "--out", str(tmp_path), "--no-video"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["release_point_wam"]) == 3 and len(summary["release_velocity_wam"]) == 3
    assert summary["flight_time_to_closest_approach"] > 0.3
    assert (tmp_path / "path.png").stat().st_size > 10_000
    assert "flight_time_to_closest_approach" in capsys.readouterr().out


def test_catch_replays_a_campaign_toss(tmp_path, capsys):
    from activecatch.experiments.campaign import catch_worker, toss_seed

    seed = toss_seed(5, 0)
    assert main(["catch", "--seed", str(seed), "--policy", "thesis", "--out", str(tmp_path), "--no-video"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    line = json.loads(json.dumps(catch_worker(seed, "thesis")))  # what a campaign writes for that toss
    for key in ("caught", "failure_mode", "catch_time", "catch_point_wam", "fit_constants", "fit_points",
                "arm_controller", "arm_tracking_error"):
        assert summary[key] == line[key], key
    assert summary["arm_controller"] == "adaptive"
    assert set(summary["arm_tracking_error"]) >= {"max_m", "rms_m", "within_1cm"}
    assert "catch_xyz.png" in summary["figures"] and (tmp_path / "catch_xyz.png").stat().st_size > 15_000
    assert not (tmp_path / "catch.mp4").exists()
    assert '"caught"' in capsys.readouterr().out


@pytest.mark.xdist_group("ray")  # conftest.RAY_GROUP: no local Ray instance of another test may be running
@pytest.mark.parametrize("command", [
    ["campaign"],
    ["experiment", "estimation-budget"],
    ["experiment", "hand-tolerance"],
    ["experiment", "snatch-vs-catch"],
    ["experiment", "arm-control"],
])
def test_backend_errors_are_one_line_and_exit_2(command, tmp_path, capsys, monkeypatch):
    out = tmp_path / "c"
    args = [*command, "--tosses", "1", "--out", str(out)]
    assert main([*args, "--ray-address", "auto"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "needs --backend ray" in err[0] and err[0].startswith(f"activecatch {command[0]}: ")
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    # no Ray cluster was started on this machine: 'auto' finds none
    assert main([*args, "--backend", "ray", "--ray-address", "auto"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no Ray cluster" in err[0] and err[0].startswith(f"activecatch {command[0]}: ")
    # an address where nothing listens, and one that is no address
    for address, says in ((f"127.0.0.1:{closed_port()}", "no Ray cluster"), ("somewhere", "host:port"),
                          ("ray://127.0.0.1:10001", "host:port")):
        assert main([*args, "--backend", "ray", "--ray-address", address]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0] and err[0].startswith(f"activecatch {command[0]}: "), err
    assert not out.exists()  # refused before anything was written


def closed_port() -> int:
    """A local TCP port nothing listens on (bound, then released)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_cluster_is_one_line_of_stderr(tmp_path):
    # the process's own stderr, Ray's native logging included: it is not asked to connect
    proc = run_cli("campaign", "--tosses", "1", "--out", str(tmp_path / "c"), "--backend", "ray",
                   "--ray-address", f"127.0.0.1:{closed_port()}")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "no Ray cluster" in proc.stderr, proc.stderr
    assert not (tmp_path / "c").exists()


def test_campaign_writes_results_and_summary(tmp_path, capsys):
    assert main(["campaign", "--tosses", "1", "--seed", "5", "--workers", "1", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["tosses"] == 1 and summary["workers"] == 1 and summary["policy"] == "thesis"
    assert len((tmp_path / "results.jsonl").read_text().splitlines()) == 1
    out = capsys.readouterr().out
    assert '"success_rate"' in out
    rep = summary["repeatability"]
    assert rep["tosses"] == 1
    # one attempt is its own cube's median: counted, and said so
    assert (rep["in_cube"] == 1) == (rep["attempts"] == 1) == ("as the thesis counted" in out)
    # the toss (campaign seed 5, toss 0) has a catch time: its tracking error is summed up and printed
    arm = summary["arm_tracking"]
    assert arm["tosses"] == arm["max"]["n"] == 1 and 0 < arm["max"]["median_m"] < 0.05
    assert "arm tracking error in the last 0.2 s" in out


def test_campaign_resume(tmp_path, capsys):
    args = ["campaign", "--tosses", "1", "--seed", "5", "--workers", "1", "--out", str(tmp_path)]
    assert main(args) == 0
    lines = (tmp_path / "results.jsonl").read_bytes()
    capsys.readouterr()
    assert main(args + ["--resume"]) == 0  # nothing left to run: the same line, kept
    assert (tmp_path / "results.jsonl").read_bytes() == lines
    assert "kept 1 tosses of the earlier run, ran 0" in capsys.readouterr().out
    assert main(["campaign", "--tosses", "1", "--seed", "6", "--out", str(tmp_path), "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("activecatch campaign: --resume:") and "another run" in err and "\n" not in err
    assert (tmp_path / "results.jsonl").read_bytes() == lines  # refused before anything was written


@pytest.mark.parametrize("damage", [
    lambda line: {k: v for k, v in line.items() if k != "caught"},
    lambda line: {**line, "index": str(line["index"])},
    lambda line: {**line, "index": float("inf")},
    lambda line: {**line, "sim_seconds": "abc"},
], ids=["no verdict", "index a string", "index infinite", "time a string"])
def test_resume_refuses_a_damaged_line_with_one_line(damage, tmp_path, capsys):
    args = ["campaign", "--tosses", "2", "--seed", "5", "--workers", "1", "--out", str(tmp_path)]
    assert main(args[:2] + ["1"] + args[3:]) == 0
    results = tmp_path / "results.jsonl"
    results.write_text(json.dumps(damage(json.loads(results.read_text()))) + "\n")
    lines = results.read_bytes()
    capsys.readouterr()
    assert main(args + ["--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert "is not a result line" in err and "\n" not in err
    assert results.read_bytes() == lines  # refused before anything was written


def test_a_file_of_the_run_it_cannot_write_is_one_line(tmp_path, capsys):
    (tmp_path / "results.jsonl").mkdir()  # a folder where the lines go
    assert main(["campaign", "--tosses", "1", "--workers", "1", "--out", str(tmp_path), "--overwrite"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]  # after the progress bar's start
    assert err.startswith("activecatch campaign: cannot use") and err.endswith("results.jsonl': Is a directory")


def test_ctrl_c_before_the_run_begins_is_one_line(monkeypatch, capsys):
    import activecatch.cli as cli

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert main(["toss"]) == 130
    assert capsys.readouterr().err.strip() == "activecatch: stopped"


def test_a_run_does_not_write_over_earlier_lines_unless_told(tmp_path, capsys):
    args = ["campaign", "--tosses", "1", "--seed", "5", "--workers", "1", "--out", str(tmp_path)]
    assert main(args) == 0
    lines = (tmp_path / "results.jsonl").read_bytes()
    summary = (tmp_path / "summary.json").read_bytes()
    capsys.readouterr()
    other = ["campaign", "--tosses", "1", "--seed", "6", "--workers", "1", "--out", str(tmp_path)]
    assert main(other) == 2  # the same folder again, without --resume: refused
    err = capsys.readouterr().err.strip()
    assert "holds the toss lines of an earlier run" in err and "--overwrite" in err and "\n" not in err
    assert (tmp_path / "results.jsonl").read_bytes() == lines and (tmp_path / "summary.json").read_bytes() == summary
    assert main(other + ["--overwrite"]) == 0  # told: the other campaign's line replaces it
    assert json.loads((tmp_path / "results.jsonl").read_text())["toss_seed"] != json.loads(lines)["toss_seed"]
    assert main(args + ["--resume", "--overwrite"]) == 2
    assert "not allowed with argument --resume" in capsys.readouterr().err


def test_a_disk_that_fills_up_during_a_run_gives_one_line(tmp_path, monkeypatch, capsys):
    import errno

    from activecatch.experiments import campaign

    def full(*args, **kwargs):  # as a write of results.jsonl fails part way through a run
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(campaign, "_run_and_write", full)
    assert main(["campaign", "--tosses", "2", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("activecatch campaign: cannot write under --out") and "No space left" in err
    assert "--resume" in err and "\n" not in err


def test_the_toss_experiments_named_in_the_help_are_those_that_take_tosses():
    from activecatch.cli import TOSS_EXPERIMENTS
    from activecatch.experiments import EXPERIMENTS, load

    takes = {n for n in EXPERIMENTS if "tosses" in inspect.signature(load(n).run).parameters}
    assert set(TOSS_EXPERIMENTS.split(", ")) == takes
    assert takes == {n for n in EXPERIMENTS if "resume" in inspect.signature(load(n).run).parameters}


def test_an_experiment_resumes_what_a_stopped_run_left(tmp_path, capsys):
    args = ["experiment", "estimation-budget", "--tosses", "1", "--seed", "5", "--workers", "1", "--out", str(tmp_path)]
    assert main(args) == 0
    files = {m: tmp_path / m / "results.jsonl" for m in ("oracle", "true_positions", "eyes")}
    whole = {m: f.read_bytes() for m, f in files.items()}
    files["eyes"].write_bytes(whole["eyes"][:40])  # the last mode stopped while writing its one line
    capsys.readouterr()
    assert main(args + ["--resume"]) == 0
    assert {m: f.read_bytes() for m, f in files.items()} == whole
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["resumed"], summary["result_lines"]) == (2, 3)  # the cut line ran again
    assert "kept 2 of the 3 toss lines from the earlier run, ran 1" in capsys.readouterr().out
    assert main(args[:-2] + ["--policy", "thesis", "--out", str(tmp_path), "--resume"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("activecatch experiment: --resume:") and "another run" in err and "\n" not in err
    assert {m: f.read_bytes() for m, f in files.items()} == whole  # refused before anything was written
    assert main(["experiment", "calibrate", "--out", str(tmp_path / "c"), "--resume"]) == 2
    assert "calibrate has no --resume option" in capsys.readouterr().err


def test_ctrl_c_stops_a_campaign_with_one_line_and_it_resumes(tmp_path, capsys):
    import signal

    out = tmp_path / "c"
    args = ["campaign", "--tosses", "10", "--seed", "4", "--workers", "2", "--out", str(out)]
    # A foreground job's Ctrl-C disposition: a shell starts a background job (the suite run with `&`) with
    # SIGINT ignored, its children inherit that, and Python then sets no KeyboardInterrupt handler.
    proc = subprocess.Popen([sys.executable, "-m", "activecatch.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    lines = out / "results.jsonl"
    wait_until(lambda: lines.exists() and lines.read_bytes().count(b"\n") >= 1, 120.0)  # the first toss written
    workers = children(proc.pid)
    assert len(workers) >= 2, workers  # the two pool workers (and multiprocessing's resource tracker)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: every process of the group
    _, err = proc.communicate(timeout=120)
    said = [line for line in err.replace("\r", "\n").splitlines() if line.strip() and not line.startswith("thesis:")]
    assert proc.returncode == 130 and len(said) == 1, err
    assert said[0].startswith("activecatch campaign: stopped") and "--resume" in said[0]
    assert wait_until(lambda: all(gone(w) for w in workers)), "a process of the run was left behind"
    kept = lines.read_bytes().count(b"\n")
    assert 1 <= kept < 10
    assert main(args + ["--resume"]) == 0
    assert f"kept {kept} tosses of the earlier run" in capsys.readouterr().out
    assert lines.read_bytes().count(b"\n") == 10


#: every experiment that throws no seeded tosses, cut down to seconds (keywords of its ``run``)
CUT_DOWN = {
    "floor-map": {"n": 2, "calibration_squares": False, "timeout": 2.0},
    "calibrate": {"points_wam": CALIBRATION_POINTS[:5]},
    "eye-control": {"trajectories": ("3.17",), "omegas": (5.0,), "duration": 1.5, "settle": 0.5,
                    "gains": THESIS_REGIME, "thesis_regime": False},  # the gains' tuning: tests/test_eye_control.py
    "delay": {"frequencies": (2.0,), "duration": 1.5},
    "tracking-limit": {"speeds": (2.0, 6.0)},
    "grasp-sort": {"objects": 1, "video": False},
}


def test_every_experiment_is_cut_down_here_or_throws_tosses():
    from activecatch.cli import TOSS_EXPERIMENTS
    from activecatch.experiments import EXPERIMENTS

    assert set(EXPERIMENTS) == set(CUT_DOWN) | set(TOSS_EXPERIMENTS.split(", "))


@pytest.mark.parametrize("name", sorted(CUT_DOWN))
def test_an_experiment_without_tosses_ends_with_status_0_and_its_summary(name, tmp_path, capsys, monkeypatch):
    """Each experiment that throws no tosses, through the CLI as the README runs it (cut down):
    status 0, its headline and summary. floor-map's summary names the eyes' errors it mapped
    with (``feg_errors``); only a toss experiment's ``errors``, the tosses that raised, end the
    CLI with status 1."""
    from functools import partial

    from activecatch.experiments import load

    module = load(name)
    monkeypatch.setattr(module, "run", partial(module.run, **CUT_DOWN[name]))
    assert main(["experiment", name, "--out", str(tmp_path)]) == 0
    said = capsys.readouterr()
    assert "raised" not in said.err and said.out.strip().endswith("and figures")
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["software"]["activecatch"]
    if name == "floor-map":
        assert summary["n_points"] == 4 and "zero_error_rad" in summary["feg_errors"]
