"""The command line: bad input gets one line and exit status 2; a toss runs."""

import json
import subprocess
import sys

import pytest

from activecatch.cli import main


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
])
def test_bad_input_exits_2_with_one_line(args):
    proc = run_cli(*args)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_out_that_is_a_file_is_refused(tmp_path):
    f = tmp_path / "not_a_dir"
    f.write_text("keep me")
    proc = run_cli("toss", "--out", str(f))
    assert proc.returncode == 2 and "not a folder" in proc.stderr
    assert f.read_text() == "keep me"  # nothing lost


def test_toss_writes_summary_and_plot(tmp_path, capsys):
    assert main(["toss", "--seed", "4", "--out", str(tmp_path), "--no-video"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert len(summary["release_point_wam"]) == 3 and len(summary["release_velocity_wam"]) == 3
    assert summary["flight_time_to_closest_approach"] > 0.3
    assert (tmp_path / "path.png").stat().st_size > 10_000
    assert "flight_time_to_closest_approach" in capsys.readouterr().out
