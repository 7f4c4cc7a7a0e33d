"""The estimation budget: the same tosses with the true flight, the true positions and the eyes."""

import json

import numpy as np
import pytest

from activecatch.experiments import estimation_budget as eb
from activecatch.experiments.catch import TrueFlightPath, simulate_catch
from activecatch.sim.twin import Twin


def test_true_positions_feed_the_fit_the_balls_true_path_after_the_release():
    seed = 7
    given = simulate_catch(seed, "improved", record=False, true_positions=True)
    seen = simulate_catch(seed, "improved", record=False)
    twin = Twin()
    twin.set_toss(given.toss)
    path = TrueFlightPath(twin.model, twin, given.toss)
    t0 = given.toss.t_release

    def errors(rec):
        return np.array([np.linalg.norm(np.asarray(p) - path.predict(t)[0]) for t, p in rec.log.samples if t >= t0])

    e_given, e_seen = errors(given), errors(seen)
    assert len(e_given) > 15 and len(e_seen) > 15
    assert e_given.max() < 1e-9  # the true positions, at the eyes' own sample times
    assert np.median(e_seen) > 1e-3  # the eyes' triangulated points are millimetres off
    # before the release the trigger still works from the eyes
    assert given.log.t_trigger is not None and abs(given.log.t_trigger - t0) < 0.05


def test_oracle_and_true_positions_are_refused_together():
    with pytest.raises(ValueError):
        simulate_catch(1, "improved", record=False, oracle=True, true_positions=True)


@pytest.fixture(scope="module")
def budget_run(tmp_path_factory):
    """Two seeded tosses three ways on local processes: (out folder, summary)."""
    out = tmp_path_factory.mktemp("budget")
    return out, eb.run(out, seed=3, tosses=2, workers=1, progress=False)


def test_the_budget_runs_the_three_ways_and_writes_its_summary(budget_run, tmp_path):
    out, s = budget_run
    assert s["tosses"] == 2 and set(s["modes"]) == set(eb.MODES) and s["backend"] == "processes"
    assert s["errors"] == 0
    for mode in eb.MODES:
        lines = (out / mode / "results.jsonl").read_text().splitlines()
        assert len(lines) == 2 and all(json.loads(x)["budget_mode"] == mode for x in lines)
    r = s["success_rate"]
    assert s["fit_share"] == pytest.approx(r["oracle"] - r["true_positions"])
    assert s["measurement_share"] == pytest.approx(r["true_positions"] - r["eyes"])
    assert json.loads((out / "summary.json").read_text())["experiment"] == "estimation-budget"
    assert (out / "estimation_budget.png").stat().st_size > 0
    with pytest.raises(ValueError):
        eb.run(tmp_path, tosses=0)
    with pytest.raises(ValueError):
        eb.run(tmp_path, policy="juggle")


def test_the_ray_backend_gives_the_processes_lines(budget_run, local_ray, tmp_path):
    out, s1 = budget_run
    s = eb.run(tmp_path, seed=3, tosses=2, workers=2, progress=False, backend="ray")
    for mode in eb.MODES:  # the partial(budget_worker, mode=...) went to Ray tasks and back
        assert (tmp_path / mode / "results.jsonl").read_text() == (out / mode / "results.jsonl").read_text(), mode
    assert s["modes"] == s1["modes"] and s["backend"] == "ray"
    assert local_ray.is_initialized()  # the three runs joined the instance they found and left it running
