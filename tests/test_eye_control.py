"""Tests of the eye-control experiment (experiments/eye_control.py): the test
trajectories of 3.1.4, a short run's summary and the adaptive-vs-PD result on
the cable-loaded FEG, the PD tuning scan, and seeded determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from activecatch.experiments import eye_control as ec


@pytest.mark.parametrize("kind", ec.TRAJECTORIES)
def test_trajectories_and_their_derivatives(kind):
    f = ec.trajectory(kind, 7.0)
    q, qd, qdd = f(0.0)
    amp = 0.5 if kind == "3.17" else 0.7 * np.sin(np.sin(1.0))
    np.testing.assert_allclose(q, [amp, amp], rtol=1e-12)  # both start at their peak, at rest
    np.testing.assert_allclose(qd, [0.0, 0.0], atol=1e-12)
    h = 1e-5
    for t in (0.13, 0.71, 1.9):
        np.testing.assert_allclose((f(t + h)[0] - f(t - h)[0]) / (2 * h), f(t)[1], rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose((f(t + h)[1] - f(t - h)[1]) / (2 * h), f(t)[2], rtol=1e-6, atol=1e-6)
    # second joint at 1.7 omega (eq. 3.17): q2(t) = q1(1.7 t)
    assert f(0.4)[0][1] == pytest.approx(f(0.68)[0][0], rel=1e-12)
    with pytest.raises(ValueError, match="trajectory"):
        ec.trajectory("3.19", 5.0)
    with pytest.raises(ValueError, match="omega"):
        ec.trajectory("3.17", 0.0)


def test_short_run_summary_and_adaptive_beats_pd_with_the_cable(tmp_path):
    s = ec.run(tmp_path, seed=0, trajectories=("3.17",), omegas=(5.0,), duration=1.5, settle=1.0,
               gains=ec.THESIS_REGIME, thesis_regime=False, figures=True)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["results"] == json.loads(json.dumps(s["results"]))
    assert {r["controller"] for r in s["results"]} == set(ec.CONTROLLERS)
    for r in s["results"]:
        assert {"trajectory", "omega", "controller", "rms_error_rad", "max_error_rad"} <= set(r)
        assert r["trajectory"] == "3.17" and r["omega"] == 5.0
        assert 0.0 < r["rms_error_rad"] <= r["max_error_rad"] < 0.2
        assert max(r["max_abs_torque_nm"]) <= 0.5 + 1e-12
    for key in ("gains", "gamma", "gamma_thesis", "ratios", "cable", "pd_tuning", "final_estimates"):
        assert key in s
    assert s["gains"]["lambda"] == 50.0
    np.testing.assert_allclose(s["gamma"], np.array(s["gamma_thesis"]) * s["gamma_scale"])
    for name in s["files"].values():
        assert (tmp_path / name).stat().st_size > 10_000
    by = {r["controller"]: r for r in s["results"]}
    ratio = by["PD"]["rms_error_rad"] / by["adaptive"]["rms_error_rad"]
    assert s["ratios"][0]["pd_over_adaptive_rms"] == pytest.approx(ratio)
    # the thesis: ~4x after the transients (3.1.4); the cable keeps the adaptive from doing much better
    assert ratio > 2.5
    assert by["adaptive"]["rms_error_rad"] < np.radians(0.5)
    assert by["PD"]["rms_error_rad"] > np.radians(0.5)
    # the integral term helps PD against the cable and gravity (3.1.2)
    assert by["PID"]["rms_error_rad"] < by["PD"]["rms_error_rad"]


def test_cable_makes_the_adaptive_controller_worse():
    """What the thesis blames the cable for: unmodelled, it is what is left
    for the adaptive controller to track against."""
    f = ec.trajectory("3.17", 5.0)
    kp, kd = ec.THESIS_REGIME
    free = ec.errors(ec.simulate(ec.make_controller("adaptive", kp, kd), f, 1.5, cable=None))
    cabled = ec.errors(ec.simulate(ec.make_controller("adaptive", kp, kd), f, 1.5))
    assert cabled["rms_error_rad"] > 2.0 * free["rms_error_rad"]


def test_pd_tuning_returns_gains_that_do_not_oscillate_on_a_step():
    t = ec.tune_pd(kp_start=32.0, kp_factor=2.0, kp_max=1024.0, track_duration=0.0)
    scan = t["scan"]
    assert [s["oscillates"] for s in scan[:-1]] == [False] * (len(scan) - 1)
    assert scan[-1]["oscillates"]  # the scan stopped on an oscillating candidate ...
    assert t["kp"] == scan[-2]["kp"]  # ... and backed off one step
    assert t["first_oscillating_kp"] == pytest.approx(scan[-1]["kp"][0])
    # K_D keeps the damping ratio at the twin's inertia
    np.testing.assert_allclose(t["kd"], 2 * ec.ZETA * np.sqrt(np.array(t["kp"]) * np.array(t["inertia_kg_m2"])))
    # an independent look at the chosen gains' step: settled, still, no buzz
    step = ec.step_test(t["kp"], t["kd"])
    tail = step.t >= step.t[-1] - 0.3
    assert np.abs(step.error[tail]).max() < 0.1 * ec.STEP_SIZE
    assert np.ptp(step.q[tail], axis=0).max() < ec.OSC_BAND
    assert np.sqrt(np.mean(np.diff(step.tau[tail], axis=0) ** 2)) < ec.HOLD_CHATTER
    # while the first oscillating candidate's torque buzzes
    bad = ec.step_test(scan[-1]["kp"], scan[-1]["kd"])
    assert np.sqrt(np.mean(np.diff(bad.tau[tail], axis=0) ** 2)) > ec.HOLD_CHATTER


def test_runs_are_deterministic_with_a_seed():
    f = ec.trajectory("3.18", 7.0)
    kp, kd = ec.THESIS_REGIME

    def once(seed):
        return ec.simulate(ec.make_controller("adaptive", kp, kd), f, 0.4, seed=seed)

    a, b, c = once(5), once(5), once(6)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau, b.tau)
    np.testing.assert_array_equal(a.a_hat, b.a_hat)
    assert np.abs(a.q - c.q).max() > 1e-6  # another seed draws another cable


def test_bad_options_raise(tmp_path):
    with pytest.raises(ValueError, match="settle"):
        ec.run(tmp_path, duration=1.0, settle=1.0, gains=ec.THESIS_REGIME)
    with pytest.raises(ValueError, match="controller"):
        ec.make_controller("LQR", 1.0, 0.1)
    with pytest.raises(ValueError, match="duration"):
        ec.simulate(ec.make_controller("PD", 1.0, 0.1), ec.trajectory("3.17", 5.0), 0.0)
