"""The delay experiment (3.4.3): latency from the phase shift of a sinusoidal camera motion."""

import json
import math

import numpy as np
import pytest

from activecatch.experiments.delay import fit_sinusoid, measure_latency, run
from activecatch.vision.board import BoardParams


def test_fit_sinusoid_recovers_phase():
    t = np.linspace(0, 2, 301)
    w = 2 * math.pi * 1.7
    a, phi, c = fit_sinusoid(t, 0.3 * np.sin(w * t - 0.7) + 2.0, w)
    assert (a, phi, c) == pytest.approx((0.3, -0.7, 2.0), abs=1e-9)
    with pytest.raises(ValueError):
        fit_sinusoid(t[:3], t[:3], w)


@pytest.mark.parametrize("extra", [0.0, 0.012])
def test_latency_is_recovered(extra):
    """The phase shift finds the boards' mean latency, and follows it when the boards slow down."""
    board = BoardParams(compute_base_s=BoardParams().compute_base_s + extra)
    r = measure_latency(seed=3, frequencies=(2.0,), duration=1.6, board_params=board)
    assert r["board_mean_latency_s"] == pytest.approx(0.0356 + extra, abs=0.002)
    assert abs(r["latency_s"] - r["board_mean_latency_s"]) < 0.002
    # against the commanded angle the servo's lag adds a few ms
    assert r["latency_vs_command_s"] > r["latency_s"]


def test_the_run_writes_the_latency_it_measured_and_its_plot(tmp_path):
    summary = run(tmp_path, seed=3, frequencies=(2.0,), duration=1.6)
    direct = measure_latency(seed=3, frequencies=(2.0,), duration=1.6)
    assert summary["latency_s"] == direct["latency_s"]  # seeded: the run is the measurement
    assert summary["error_s"] == pytest.approx(summary["latency_s"] - summary["board_mean_latency_s"])
    assert abs(summary["latency_s"] - summary["thesis_latency_s"]) < 0.005
    assert json.loads((tmp_path / "summary.json").read_text())["latency_s"] == summary["latency_s"]
    assert (tmp_path / "delay.png").stat().st_size > 0
