"""The arm's tracking error over a campaign's lines, and the arm-control experiment (5.1, 4.1.2)."""

import json

import numpy as np
import pytest

from activecatch.experiments import arm_control as ac
from activecatch.experiments.arm_tracking import THESIS_ERROR, tracking_block
from activecatch.experiments.catch import make_arm_controller
from activecatch.sim.twin import WAM_HOME


def line(caught, worst, rms=None, seed=0):
    err = None if worst is None else {"max_m": worst, "rms_m": worst / 2 if rms is None else rms}
    return {"toss_seed": seed, "caught": caught, "arm_tracking_error": err}


def test_the_block_sums_up_the_tosses_with_a_window():
    lines = [line(True, 0.002), line(True, 0.004), line(False, 0.03), line(True, 0.008),
             line(False, None), {"toss_seed": 9, "caught": False},  # no window; a line from before the field
             {"toss_seed": 8, "caught": False, "arm_tracking_error": {"max_m": None, "rms_m": None}}]
    b = tracking_block(lines)
    assert b["tosses"] == 4 and b["window_s"] == 0.2
    assert b["max"]["median_m"] == pytest.approx(0.006)
    assert b["max"]["p90_m"] == pytest.approx(np.percentile([0.002, 0.004, 0.008, 0.03], 90))
    assert b["rms"]["median_m"] == pytest.approx(0.003)
    assert b["within_1cm"] == pytest.approx(0.75)
    assert b["max_caught"] == {"n": 3, "median_m": pytest.approx(0.004), "p90_m": pytest.approx(0.0072)}
    assert b["max_missed"]["n"] == 1 and b["max_missed"]["median_m"] == pytest.approx(0.03)
    # exactly 1 cm is within it
    assert tracking_block([line(True, THESIS_ERROR)])["within_1cm"] == 1.0


def test_no_windows_give_an_empty_block():
    b = tracking_block([line(False, None), {"caught": True}])
    assert b["tosses"] == 0 and b["within_1cm"] is None and b["max"] == {"n": 0, "median_m": None, "p90_m": None}


def test_paired_counts_and_the_exact_mcnemar_test():
    ref = [line(c, 0.001, seed=i) for i, c in enumerate([True, True, True, False, False, True, True, True])]
    other = [line(c, 0.001, seed=i) for i, c in enumerate([True, False, False, False, False, False, False, False])]
    p = ac.paired(ref, other)
    assert (p["both"], p["only_reference"], p["only_this"], p["neither"]) == (1, 5, 0, 2)
    assert p["mcnemar_p"] == pytest.approx(2 * 0.5**5)  # 5 discordant tosses, all one way
    assert ac.paired(ref, ref)["mcnemar_p"] == 1.0
    with pytest.raises(ValueError):
        ac.paired(ref, other[::-1])


def state_and_move(t):
    """A joint-space desired motion near home and a state lagging it (4 joints)."""
    q_d = WAM_HOME + 0.2 * np.sin(3.0 * t) * np.array([1.0, 0.5, -0.5, 1.0])
    qd_d = 0.6 * np.cos(3.0 * t) * np.array([1.0, 0.5, -0.5, 1.0])
    return q_d - 0.02, qd_d * 0.9, q_d, qd_d, -1.8 * np.sin(3.0 * t) * np.array([1.0, 0.5, -0.5, 1.0])


def test_the_improved_policy_is_compared_against_its_own_nominal_gains():
    assert ac.reference_setting("improved") == "adaptive_nominal_gains"


def test_the_cad_prior_knows_the_links_but_not_the_rotors_or_the_friction():
    from activecatch.control.wam_controllers import PARAM_NAMES
    from activecatch.experiments.catch import wam_prior

    model, cad = wam_prior("model"), wam_prior("cad")
    unknown = [i for i, n in enumerate(PARAM_NAMES) if n.startswith(("armature", "viscous", "coulomb"))]
    assert np.all(cad[unknown] == 0) and np.all(model[unknown] > 0)
    # the link masses are the same; the first two rotors' armature sits in the base parameters Iyy_1, Iyy_2
    differ = {PARAM_NAMES[i] for i in np.flatnonzero(model != cad)}
    assert differ == {PARAM_NAMES[i] for i in unknown} | {"Iyy_1", "Iyy_2"}
    with pytest.raises(ValueError):
        wam_prior("guess")


def test_the_feedforward_controller_keeps_its_prior_and_the_adaptive_one_learns():
    ff, ad = make_arm_controller("feedforward"), make_arm_controller("adaptive")
    for c in (ff, ad):
        c.set_adaptation_gain(5.0)  # what the catcher does at the trigger (4.1.2)
    for k in range(40):
        x = state_and_move(0.005 * k)
        ff.step(0.005 * k, *x)
        ad.step(0.005 * k, *x)
    assert np.array_equal(ff.a_hat, ff.a0)
    assert not np.array_equal(ad.a_hat, ad.a0)
    # the same law: with the same estimates they give the same torque
    assert np.allclose(ff.torque(0.2, *x), make_arm_controller("adaptive").torque(0.2, *x))
    assert not hasattr(make_arm_controller("pd"), "set_adaptation_gain")
    with pytest.raises(ValueError):
        make_arm_controller("pid")


def test_the_arm_controllers_take_the_gains_of_their_loop_rate():
    from activecatch.control import wam_controllers as wc

    slow = wc.gains_at(100.0)
    for name in ("adaptive", "feedforward", "pd"):
        at_200, at_100 = make_arm_controller(name), make_arm_controller(name, arm_hz=100.0)
        assert np.array_equal(at_200.kd, wc.DEFAULT_KD) and np.array_equal(at_200.kp, wc.DEFAULT_KP)
        if name == "pd":  # no lambda, no adaptation: PD keeps the 200 Hz gains
            assert np.array_equal(at_100.kd, wc.DEFAULT_KD) and np.array_equal(at_100.kp, wc.DEFAULT_KP)
        else:
            assert np.array_equal(at_100.kd, slow.kd) and np.array_equal(at_100.kp, slow.kp)
            assert (at_200.lam, at_100.lam) == (wc.DEFAULT_LAMBDA, slow.lam)
            assert np.array_equal(at_200.gamma_base, wc.default_gamma())
            assert np.allclose(at_100.gamma_base, slow.gamma_scale * wc.default_gamma())
    for name in ("adaptive", "pd"):
        with pytest.raises(ValueError):
            make_arm_controller(name, arm_hz=0.0)


@pytest.fixture(scope="module")
def arm_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("arm")
    return out, ac.run(out, seed=5, tosses=1, workers=1, progress=False)


def test_the_experiment_runs_every_setting_on_the_same_toss(arm_run):
    from activecatch.experiments.campaign import catch_worker

    out, s = arm_run
    assert s["experiment"] == "arm-control" and s["policy"] == "thesis" and set(s["settings"]) == set(ac.SETTINGS)
    assert s["errors"] == 0
    lines = {k: json.loads((out / k / "results.jsonl").read_text()) for k in ac.SETTINGS}
    assert len({ln["toss_seed"] for ln in lines.values()}) == 1
    for k, ln in lines.items():
        assert ln["arm_setting"] == k and "error" not in ln
        assert (ln["arm_controller"], ln["arm_prior"]) == (ac.SETTINGS[k].controller, ac.SETTINGS[k].prior)
    # the reference is the thesis policy as written: the campaign's own line for that toss
    assert s["paired_reference"] == "adaptive_catch_gains" == ac.reference_setting("thesis")
    own = json.loads(json.dumps(catch_worker(lines["pd"]["toss_seed"], "thesis")))
    ref = lines["adaptive_catch_gains"]
    assert {k: v for k, v in ref.items() if k in own} == {k: v for k, v in own.items() if k in ref}
    assert set(s["paired"]) == set(ac.SETTINGS) - {s["paired_reference"]}
    assert s["within_1cm"] == {k: s["settings"][k]["arm_tracking"]["within_1cm"] for k in ac.SETTINGS}
    assert all(s["settings"][k]["repeatability"]["tosses"] == 1 for k in ac.SETTINGS)
    assert (out / "arm_control.png").stat().st_size > 0
    assert json.loads((out / "summary.json").read_text())["experiment"] == "arm-control"


def test_the_adaptation_can_stop_at_the_catch_time(monkeypatch):
    import dataclasses

    from activecatch.behaviours.catching import policy
    from activecatch.control.wam_controllers import CATCH_GAIN_SCALE
    from activecatch.experiments import catch
    from activecatch.experiments.campaign import toss_seed

    seen = []
    make = catch.make_arm_controller

    def spied(*args):
        c = make(*args)
        step = c.step

        def recorded(t, *x):
            tau = step(t, *x)
            seen.append((t, c.adaptation_gain, c.a_hat.copy()))
            return tau

        c.step = recorded
        return c

    monkeypatch.setattr(catch, "make_arm_controller", spied)
    pol = dataclasses.replace(policy("thesis"), adaptation_gain_after_catch=0.0)
    rec = catch.simulate_catch(toss_seed(5, 0), "thesis", record=False, policy_obj=pol)
    t_trigger, t_catch = rec.log.t_trigger, rec.log.t_catch
    assert t_catch is not None
    # the trigger's sample reaches the arm block a vision latency (~35 ms) after its time stamp
    during = [g for t, g, _ in seen if t_trigger + 0.1 < t < t_catch]
    after = [(g, a) for t, g, a in seen if t >= t_catch]
    assert during and all(g == CATCH_GAIN_SCALE for g in during)  # 4.1.2's large gains through the flight
    assert after and all(g == 0.0 for g, _ in after)
    assert all(np.array_equal(a, after[0][1]) for _, a in after)  # and no adaptation from the catch time on


def test_bad_arguments_are_refused_before_any_work(tmp_path):
    for kw in ({"tosses": 0}, {"policy": "juggle"}):
        with pytest.raises(ValueError):
            ac.run(tmp_path / "x", **kw)
    assert not (tmp_path / "x").exists()


def test_the_block_sums_up_the_true_end_points_error_apart():
    lines = [{**line(True, 0.002), "arm_tracking_error_true": {"max_m": 0.004, "rms_m": 0.002}},
             {**line(True, 0.003), "arm_tracking_error_true": {"max_m": 0.012, "rms_m": 0.006}},
             line(False, 0.03)]  # a line from before the true error was kept
    b = tracking_block(lines)
    assert b["tosses"] == 3 and b["true_max"]["n"] == 2
    assert b["true_max"]["median_m"] == pytest.approx(0.008)
    assert b["true_within_1cm"] == pytest.approx(0.5)
    assert tracking_block([line(True, 0.002)])["true_within_1cm"] is None


def test_the_worker_runs_its_toss_with_the_cables_asked_for(catch_spy):
    from conftest import SpyStop

    with pytest.raises(SpyStop):
        ac.arm_control_worker(3, "improved", "pd", cable_hz=15.0)
    assert catch_spy["cable_hz"] == 15.0 and catch_spy["arm_controller"] == "pd" and catch_spy["seed"] == 3
    with pytest.raises(ValueError):
        ac.run("/tmp/never-written", tosses=1, cable_hz=-2.0)
