"""Campaign runner: Wilson interval by hand, seeds by index, W-independence, replay, lines on disk, resume."""

import functools
import json
import os
import re
import signal

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from activecatch.experiments import campaign, record
from conftest import gone, wait_until
from activecatch.experiments.campaign import catch_worker, longest_run, run_campaign, toss_seed, wilson_interval
from activecatch.experiments.catch import MISS_MODES
from activecatch.experiments.difficulty import difficulty
from activecatch.experiments.repeatability import repeatability


def test_wilson_interval_by_hand():
    # 53 of 75 (5.2): p = 0.706667, z^2 = 3.841459
    # centre = (p + z^2/150) / (1 + z^2/75) = 0.732276 / 1.051219 = 0.696597
    # half = z sqrt(p(1-p)/75 + z^2/22500) / 1.051219 = 1.959964 * 0.054171 / 1.051219 = 0.101002
    lo, hi = wilson_interval(53, 75)
    assert lo == pytest.approx(0.595596, abs=2e-6)
    assert hi == pytest.approx(0.797599, abs=2e-6)
    # no successes: lower bound 0, upper z^2/n / (1 + z^2/n) = 0.384146 / 1.384146
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.277533, abs=2e-6)
    lo2, hi2 = wilson_interval(10, 10)  # mirror image
    assert lo2 == pytest.approx(1 - hi) and hi2 == 1.0
    for k, n in ((-1, 5), (6, 5), (0, 0)):
        with pytest.raises(ValueError):
            wilson_interval(k, n)


def test_toss_seeds_are_the_spawned_children():
    children = np.random.SeedSequence(12).spawn(5)
    assert [toss_seed(12, i) for i in range(5)] == [int(c.generate_state(1, np.uint32)[0]) for c in children]
    assert len({toss_seed(0, i) for i in range(200)}) == 200
    assert toss_seed(0, 3) != toss_seed(1, 3)
    with pytest.raises(ValueError):
        toss_seed(-1, 0)


def test_longest_run():
    assert longest_run([True, True, False, True, True, True, False]) == 3
    assert longest_run([]) == 0 and longest_run([False]) == 0


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="policy"):
        run_campaign(2, 0, "juggle", 1, tmp_path)
    with pytest.raises(ValueError, match="tosses"):
        run_campaign(0, 0, "thesis", 1, tmp_path)
    with pytest.raises(ValueError, match="workers"):
        run_campaign(2, 0, "thesis", 0, tmp_path)
    with pytest.raises(ValueError, match="non-negative"):
        run_campaign(2, -1, "thesis", 1, tmp_path)
    assert not any(tmp_path.iterdir())  # refused before anything was written


def test_toss_seeds_are_the_toss_seed_of_each_index():
    from activecatch.experiments.campaign import toss_seeds

    seeds = toss_seeds(7, 3)
    assert list(seeds) == [toss_seed(7, i) for i in range(3)] and len(seeds) == 3
    assert seeds[-1] == seeds[2] and seeds[1:] == [seeds[1], seeds[2]]
    with pytest.raises(IndexError):
        seeds[3]
    for tosses in (0, -2):
        with pytest.raises(ValueError, match="tosses"):
            toss_seeds(7, tosses)
    with pytest.raises(ValueError, match="seed"):
        toss_seeds(-1, 3)
    many = toss_seeds(7, 10**11)  # drawn when asked for: a long run starts at once
    assert len(many) == 10**11 and many[10**11 - 1] == toss_seed(7, 10**11 - 1)


@pytest.fixture(scope="module")
def two_campaigns(tmp_path_factory):
    out1, out2 = tmp_path_factory.mktemp("w1"), tmp_path_factory.mktemp("w2")
    s1 = run_campaign(4, 5, "thesis", 1, out1, progress=False)
    s2 = run_campaign(4, 5, "thesis", 2, out2, progress=False)
    return (out1, s1), (out2, s2)


def test_results_do_not_depend_on_workers(two_campaigns):
    (out1, s1), (out2, s2) = two_campaigns
    lines1 = (out1 / "results.jsonl").read_text().splitlines()
    lines2 = (out2 / "results.jsonl").read_text().splitlines()
    assert len(lines1) == 4 and lines1 == lines2
    rows = [json.loads(x) for x in lines1]
    assert [r["index"] for r in rows] == [0, 1, 2, 3]
    assert [r["toss_seed"] for r in rows] == [toss_seed(5, i) for i in range(4)]
    for key in ("tosses", "caught", "success_rate", "ci95", "misses_by_mode", "sim_seconds", "longest_catch_run"):
        assert s1[key] == s2[key], key
    assert s1["workers"] == 1 and s2["workers"] == 2


def test_the_summaries_read_their_lines_once(two_campaigns):
    from activecatch.experiments.arm_tracking import tracking_block
    from activecatch.experiments.repeatability import keep_fields

    (out, s), _ = two_campaigns
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    # a single-pass iterator gives what the list gives, and what the campaign's summary holds
    assert repeatability(iter(rows)) == repeatability(rows) == s["repeatability"]
    assert difficulty(iter(rows)) == difficulty(rows) == s["difficulty"]
    assert tracking_block(iter(rows)) == tracking_block(rows) == s["arm_tracking"]
    assert keep_fields([{"a": 1, "b": 2}, {"b": 3}], ("b", "c")) == [{"b": 2}, {"b": 3}]


def test_no_toss_raised(two_campaigns):
    (out, s), _ = two_campaigns
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    errors = [f"toss {r['index']} (seed {r['toss_seed']}): {r['error']}" for r in rows if "error" in r]
    assert not errors and s["errors"] == 0, "; ".join(errors)


def test_summary_is_consistent_with_the_lines(two_campaigns):
    (out, s), _ = two_campaigns
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["tosses"] == 4 and on_disk["policy"] == "thesis" and on_disk["seed"] == 5
    caught = sum(r["caught"] for r in rows)
    assert on_disk["caught"] == caught and on_disk["success_rate"] == caught / 4
    assert tuple(on_disk["ci95"]) == pytest.approx(wilson_interval(caught, 4))
    assert sum(on_disk["misses_by_mode"].values()) == 4 - caught
    assert sum(on_disk["misses_by_contact"].values()) == 4 - caught and "unknown" not in on_disk["misses_by_contact"]
    assert set(MISS_MODES) <= set(on_disk["misses_by_mode"])
    for r in rows:
        if not r["caught"]:
            assert r["failure_mode"] in MISS_MODES + (campaign.ERROR_MODE,)
    assert on_disk["sim_seconds"] == pytest.approx(sum(r["sim_seconds"] for r in rows))
    assert on_disk["sim_seconds"] > 4 * 0.5 and on_disk["sim_per_wall"] > 0
    # the thesis's accounting of the same lines (5.2)
    assert on_disk["repeatability"] == json.loads(json.dumps(repeatability(rows)))
    # the rate by release speed and catch distance (5.2), every toss in one speed bin
    assert on_disk["difficulty"] == json.loads(json.dumps(difficulty(rows)))
    assert sum(b["tosses"] for b in on_disk["difficulty"]["by_release_speed_m_s"]) == 4
    png = out / on_disk["figure"]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert on_disk["repeatability"]["tosses"] == 4


def test_a_toss_seed_replays_its_line(two_campaigns):
    (out, _), _ = two_campaigns
    row = json.loads((out / "results.jsonl").read_text().splitlines()[2])
    # replayed alone, as toss 0 of nothing: the same line but for the index (a raising toss raises again)
    replay = json.loads(json.dumps(campaign._run_one(catch_worker, 0, row["toss_seed"], "thesis")))
    assert {**row, "index": 0} == replay


def test_misses_are_counted_by_where_the_ball_met_the_hand():
    def contact(between):
        return {"after_release_s": 0.5, "after_catch_time_s": -0.01, "part": "talon_finger1_proximal",
                "relative_speed_m_s": 2.0, "between_fingers": between}

    lines = [
        {"caught": True, "failure_mode": None, "first_hand_contact": contact(True)},
        {"caught": False, "failure_mode": "passed through the fingers", "first_hand_contact": contact(True)},
        {"caught": False, "failure_mode": "passed through the fingers", "first_hand_contact": None},
        {"caught": False, "failure_mode": "hit the hand", "first_hand_contact": contact(False)},
        {"caught": False, "failure_mode": "hit the hand", "first_hand_contact": contact(True)},
        {"caught": False, "failure_mode": "judged uncatchable"},  # written before the contact was kept
    ]
    assert [campaign.miss_contact(r) for r in lines[1:]] == [
        "between the fingers", "never touched", "outside the fingers", "between the fingers", "unknown"]
    by_mode, by_contact = campaign.count_misses(lines, MISS_MODES, campaign.CONTACTS)
    assert by_mode == {"hit the hand": 2, "passed through the fingers": 2, "out of reach": 0,
                       "judged uncatchable": 1, "lost by the eyes": 0}
    assert by_contact == {"between the fingers": 2, "outside the fingers": 1, "never touched": 1, "unknown": 1}
    s = campaign.summarise_results(lines)
    assert s["misses_by_mode"] == by_mode and s["misses_by_contact"] == by_contact


def test_a_raising_toss_is_recorded_not_fatal(tmp_path, monkeypatch):
    def work(seed, policy):
        if seed == 2:
            raise RuntimeError("boom")
        return {"seed": seed, "policy": policy, "caught": seed % 2 == 1, "failure_mode": None if seed % 2
                else "hit the hand", "sim_seconds": 1.0}

    res = campaign.run_tosses([0, 1, 2, 3], "thesis", 1, tmp_path / "r.jsonl", fn=work, progress=False)
    assert [r["caught"] for r in res] == [False, True, False, True]
    assert res[2]["failure_mode"] == campaign.ERROR_MODE and "boom" in res[2]["error"]
    s = campaign.summarise_results(res)
    assert s["errors"] == 1 and s["misses_by_mode"]["hit the hand"] == 1 and s["caught"] == 2
    assert len((tmp_path / "r.jsonl").read_text().splitlines()) == 4


def test_jobs_in_flight_are_bounded_and_each_is_yielded_once():
    started, in_flight, most = [], set(), [0]

    def start(job):
        started.append(job)
        in_flight.add(job)
        most[0] = max(most[0], len(in_flight))
        return job

    def wait_any(pending):  # finishes the oldest two at a time, as a pool might
        done = pending[:2]
        in_flight.difference_update(done)
        return done, pending[2:]

    def jobs():  # a generator: nothing is drawn ahead of the limit
        for i in range(50):
            assert len(started) <= len(out) + 3
            yield i

    out = []
    for res in campaign._as_finished(start, wait_any, lambda job: -job, jobs(), 3):
        out.append(res)
    assert sorted(out) == sorted(-i for i in range(50)) and most[0] == 3
    assert list(campaign._as_finished(start, wait_any, lambda job: job, iter(()), 3)) == []


def test_the_returned_lines_are_the_files_lines_in_index_order(tmp_path):
    arrived = []

    def work(seed, policy):
        arrived.append(seed)
        return {"seed": seed, "policy": policy, "caught": seed % 3 == 0, "failure_mode": None, "sim_seconds": 0.5,
                "note": "é" * (seed % 4)}  # lines of different lengths, one not ASCII

    class LastFirst:  # a stand-in for Ray whose tasks finish newest first: lines arrive out of order
        @staticmethod
        def remote(num_cpus):
            return lambda task: type("Task", (), {"remote": staticmethod(lambda *a: (lambda: task(*a)))})

        @staticmethod
        def wait(refs, num_returns):
            return refs[-1:], refs[:-1]

        @staticmethod
        def get(ref):
            return ref()

    path = tmp_path / "r.jsonl"
    res = campaign._run_and_write([5, 4, 3, 2, 1, 0], "thesis", 2, path, work, False, None, LastFirst)
    from_file = [json.loads(line) for line in path.read_text().splitlines()]
    assert [r["index"] for r in from_file] == list(range(6)) and [r["seed"] for r in from_file] == [5, 4, 3, 2, 1, 0]
    assert res == from_file and list(res) == from_file and len(res) == 6
    assert res[-1] == from_file[5] and res[2:4] == from_file[2:4] and res[2]["note"] == "ééé"
    assert arrived == [4, 3, 2, 1, 0, 5]  # the seeds in the order their lines were written
    with pytest.raises(IndexError):
        res[6]
    assert campaign.summarise_results(res) == campaign.summarise_results(from_file)


def test_lines_are_on_disk_before_the_campaign_ends(tmp_path):
    path = tmp_path / "r.jsonl"

    def work(seed, policy):
        if seed == 2:
            assert len(path.read_text().splitlines()) == 2  # tosses 0 and 1 already written
            raise KeyboardInterrupt  # not an Exception: ends the campaign like a crash would
        return {"seed": seed, "policy": policy, "caught": True, "failure_mode": None, "sim_seconds": 1.0}

    with pytest.raises(KeyboardInterrupt):
        campaign.run_tosses([0, 1, 2, 3], "thesis", 1, path, fn=work, progress=False)
    assert [json.loads(x)["index"] for x in path.read_text().splitlines()] == [0, 1]


def _fake_toss(seed, policy):
    return {"seed": seed, "policy": policy, "caught": seed % 2 == 0, "failure_mode": None, "sim_seconds": 1.5}


def test_a_stopped_run_resumes_where_it_stopped(tmp_path):
    seeds = campaign.toss_seeds(9, 6)
    whole = tmp_path / "whole.jsonl"
    campaign.run_tosses(seeds, "thesis", 1, whole, fn=_fake_toss, progress=False)
    path = tmp_path / "r.jsonl"
    stop_at, ran = [seeds[3]], []

    def counted(seed, policy):  # one worker function for both runs: a resume needs the same one
        if seed in stop_at:
            raise KeyboardInterrupt
        ran.append(seed)
        return _fake_toss(seed, policy)

    with pytest.raises(KeyboardInterrupt):  # stopped at toss 3 of 4, with its lines 0-2 on disk
        campaign.run_tosses(seeds[:4], "thesis", 1, path, fn=counted, progress=False)
    with path.open("ab") as fh:
        fh.write(b'{"index": 3, "toss_se')  # and a line cut short as the run stopped
    stop_at.clear(), ran.clear()
    res = campaign.run_tosses(seeds, "thesis", 1, path, fn=counted, progress=False, resume=True)
    assert ran == list(seeds[3:])  # only the tosses the earlier run lacked, six asked for now
    assert path.read_bytes() == whole.read_bytes() and res.resumed == 3 and res.resumed_sim_seconds == 4.5
    again = campaign.run_tosses(seeds, "thesis", 1, path, fn=counted, progress=False, resume=True)
    assert len(ran) == 3 and again.resumed == 6 and path.read_bytes() == whole.read_bytes()  # nothing left to run


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(stop=st.integers(0, 5), torn=st.floats(0.0, 0.99))
def test_a_run_stopped_anywhere_resumes_to_the_same_file(tmp_path, stop, torn):
    seeds = campaign.toss_seeds(9, 6)
    whole = tmp_path / "whole.jsonl"
    if not whole.exists():
        campaign.run_tosses(seeds, "thesis", 1, whole, fn=_fake_toss, progress=False)
    lines = whole.read_bytes().splitlines(keepends=True)
    path = tmp_path / "r.jsonl"  # the first `stop` lines, then part of the next as a stop mid-write leaves it
    path.write_bytes(b"".join(lines[:stop]) + lines[stop][:int(torn * (len(lines[stop]) - 1))])
    campaign.writer_path(path).write_bytes(campaign.writer_path(whole).read_bytes())  # the same code wrote both
    res = campaign.run_tosses(seeds, "thesis", 1, path, fn=_fake_toss, progress=False, resume=True)
    assert res.resumed == stop and path.read_bytes() == whole.read_bytes()


@pytest.mark.parametrize("seed, policy, tosses, says", [(10, "thesis", 6, "another run"),
                                                        (9, "improved", 6, "another run"),
                                                        (9, "thesis", 2, "beyond the 2 tosses")])
def test_resuming_another_runs_file_is_refused_and_loses_nothing(tmp_path, seed, policy, tosses, says):
    path = tmp_path / "r.jsonl"
    campaign.run_tosses(campaign.toss_seeds(9, 3), "thesis", 1, path, fn=_fake_toss, progress=False)
    before = path.read_bytes()
    with pytest.raises(campaign.ResumeError, match=says):
        campaign.run_tosses(campaign.toss_seeds(seed, tosses), policy, 1, path, fn=_fake_toss, progress=False,
                            resume=True)
    path.write_bytes(b"not json\n")
    with pytest.raises(campaign.ResumeError, match="not a result line"):
        campaign.run_tosses(campaign.toss_seeds(9, 3), "thesis", 1, path, fn=_fake_toss, progress=False, resume=True)
    assert path.read_bytes() == b"not json\n" and before


def test_the_run_names_the_code_that_writes_its_lines_before_the_first(tmp_path):
    path = tmp_path / "r.jsonl"

    def stops_at_once(seed, policy):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        campaign.run_tosses([0, 1], "thesis", 1, path, fn=stops_at_once, progress=False)
    assert path.read_bytes() == b"" and campaign.writer_path(path) == tmp_path / "r.software.json"
    w = json.loads(campaign.writer_path(path).read_text())
    assert w == campaign.writer(stops_at_once) and w["software"] == record.software()
    assert w["worker"] == ("test_campaign.test_the_run_names_the_code_that_writes_its_lines_before_the_first"
                           ".<locals>.stops_at_once")
    assert campaign.worker_name(functools.partial(_fake_toss, policy="x")) == "test_campaign._fake_toss(policy='x')"


def _other(sw: dict, key: str) -> dict:
    return {**sw, key: f"{sw[key]}-other"}


@pytest.mark.parametrize("change, says", [
    ("source", "source sha256:"), ("mujoco", "mujoco "), ("numpy", "numpy "), ("python", "python "),
    ("worker", "worker test_campaign._fake_toss against test_campaign._other_toss"),
    ("no record", "has no r.software.json"), ("bad record", "is not a record of the software")])
def test_lines_of_other_code_are_not_resumed_and_lose_nothing(tmp_path, change, says):
    path, seeds = tmp_path / "r.jsonl", campaign.toss_seeds(9, 4)
    campaign.run_tosses(seeds[:2], "thesis", 1, path, fn=_fake_toss, progress=False)
    w = campaign.writer_path(path)
    if change == "no record":
        w.unlink()
    elif change == "bad record":
        w.write_text("{}")
    elif change != "worker":  # the earlier run's software differed in one result-defining entry
        earlier = json.loads(w.read_text())
        w.write_text(json.dumps({**earlier, "software": _other(earlier["software"], change)}))
    before = path.read_bytes(), w.read_bytes() if w.exists() else None
    fn = _other_toss if change == "worker" else _fake_toss
    with pytest.raises(campaign.ResumeError, match=re.escape(says)) as err:
        campaign.run_tosses(seeds, "thesis", 1, path, fn=fn, progress=False, resume=True)
    assert "\n" not in str(err.value)
    assert (path.read_bytes(), w.read_bytes() if w.exists() else None) == before


def test_a_commit_that_changes_no_code_still_resumes(tmp_path, monkeypatch):
    path, seeds = tmp_path / "r.jsonl", campaign.toss_seeds(9, 4)
    campaign.run_tosses(seeds[:2], "thesis", 1, path, fn=_fake_toss, progress=False)
    sw = record.software()
    monkeypatch.setattr(record, "software", lambda: {**sw, "commit": "0" * 40, "modified": not sw["modified"]})
    res = campaign.run_tosses(seeds, "thesis", 1, path, fn=_fake_toss, progress=False, resume=True)
    assert res.resumed == 2 and len(res) == 4
    assert json.loads(campaign.writer_path(path).read_text())["software"]["commit"] == "0" * 40


def _other_toss(seed, policy):
    return _fake_toss(seed, policy)


def test_a_campaign_resumed_with_more_tosses_is_the_longer_campaign(two_campaigns, tmp_path):
    (out1, s1), _ = two_campaigns  # 4 tosses of campaign seed 5, thesis policy
    run_campaign(2, 5, "thesis", 1, tmp_path, progress=False)
    s = run_campaign(4, 5, "thesis", 2, tmp_path, progress=False, resume=True)
    assert (tmp_path / "results.jsonl").read_text() == (out1 / "results.jsonl").read_text()
    assert s["resumed"] == 2 and s1["resumed"] == 0
    for key in ("tosses", "caught", "success_rate", "ci95", "misses_by_mode", "sim_seconds", "repeatability"):
        assert s[key] == s1[key], key


def test_the_ray_backend_gives_the_processes_lines(two_campaigns, local_ray, tmp_path):
    (out1, s1), _ = two_campaigns
    s = run_campaign(4, 5, "thesis", 2, tmp_path, progress=False, backend="ray")
    assert (tmp_path / "results.jsonl").read_text() == (out1 / "results.jsonl").read_text()
    for key in ("tosses", "caught", "success_rate", "ci95", "misses_by_mode", "sim_seconds"):
        assert s[key] == s1[key], key
    assert s["backend"] == "ray" and s1["backend"] == "processes"
    assert local_ray.is_initialized()  # an instance the campaign found is left running


def test_the_ray_backend_records_a_raising_toss_and_keeps_the_rest(local_ray, tmp_path):
    def work(seed, policy):
        if seed == 2:
            raise RuntimeError("boom")
        return {"seed": seed, "policy": policy, "caught": True, "failure_mode": None, "sim_seconds": 1.0}

    res = campaign.run_tosses([0, 1, 2, 3, 4], "thesis", 2, tmp_path / "r.jsonl", fn=work, progress=False,
                              backend="ray")
    assert [r["index"] for r in res] == [0, 1, 2, 3, 4]
    assert res[2]["failure_mode"] == campaign.ERROR_MODE and "boom" in res[2]["error"]
    assert all(r["caught"] for i, r in enumerate(res) if i != 2)


def test_the_ray_backend_resumes_a_run_of_local_processes(local_ray, tmp_path):
    def work(seed, policy):
        return {"seed": seed, "policy": policy, "caught": seed % 2 == 0, "failure_mode": None, "sim_seconds": 1.0}

    seeds = campaign.toss_seeds(4, 5)
    whole, path = tmp_path / "whole.jsonl", tmp_path / "r.jsonl"
    campaign.run_tosses(seeds, "thesis", 1, whole, fn=work, progress=False)
    campaign.run_tosses(seeds[:2], "thesis", 1, path, fn=work, progress=False)
    res = campaign.run_tosses(seeds, "thesis", 2, path, fn=work, progress=False, backend="ray", resume=True)
    assert res.resumed == 2 and path.read_bytes() == whole.read_bytes()


def test_backend_arguments_are_checked(tmp_path):
    with pytest.raises(ValueError, match="backend"):
        run_campaign(2, 0, "thesis", 1, tmp_path / "x", backend="mpi")
    assert not (tmp_path / "x").exists()  # refused before anything is written
    with pytest.raises(ValueError, match="ray_address"):
        campaign.run_tosses([0], "thesis", 1, tmp_path / "r.jsonl", ray_address="auto")


def test_the_ray_backend_without_ray_is_a_clear_error(tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *args, **kwargs):
        if name == "ray":
            raise ImportError("No module named 'ray'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(campaign.BackendError, match="needs Ray"):
        campaign.run_tosses([0], "thesis", 1, tmp_path / "r.jsonl", backend="ray", progress=False)


def test_a_ray_head_nodes_address_passes_the_probe(local_ray):
    # the GCS of a real Ray instance answers the HTTP/2 handshake that ray.init's address is checked with
    campaign._check_reachable(local_ray.get_runtime_context().gcs_address)


@pytest.mark.parametrize("reply", [b"HTTP/1.1 400 Bad Request\r\n\r\n", b"", None])
def test_a_listening_service_that_is_not_ray_is_refused(reply):
    """An HTTP/1 server, one that hangs up, one that never answers: each is refused in one BackendError
    instead of ray.init's ~20 s of retries."""
    import socket
    import threading

    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    done = threading.Event()

    def serve():
        conn, _ = server.accept()
        with conn:
            conn.recv(64)
            if reply is not None:
                conn.sendall(reply)
            else:
                done.wait(5.0)  # silent until the probe gives up

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        with pytest.raises(campaign.BackendError, match="does not answer as a Ray head node"):
            campaign._check_reachable(f"127.0.0.1:{port}", timeout=0.5)
    finally:
        done.set()
        thread.join(5.0)
        server.close()


def test_a_pool_worker_ends_once_its_driver_is_gone():
    import subprocess
    import sys

    # a driver that starts a pool worker (busy for a minute) and is then killed, leaving it an orphan
    driver = subprocess.Popen([sys.executable, "-c", (
        "import os, sys, time\n"
        "from concurrent.futures import ProcessPoolExecutor\n"
        "from multiprocessing import get_context\n"
        "from activecatch.experiments.campaign import init_pool_worker\n"
        "pool = ProcessPoolExecutor(1, mp_context=get_context('spawn'), initializer=init_pool_worker,"
        " initargs=(os.getpid(),))\n"
        "print(pool.submit(os.getpid).result(timeout=60), flush=True)\n"
        "pool.submit(time.sleep, 300)\n"
        "time.sleep(60)\n")], stdout=subprocess.PIPE, text=True)
    worker = int(driver.stdout.readline())
    assert not gone(worker)
    driver.kill()
    driver.wait()
    try:
        assert wait_until(lambda: gone(worker), 30.0), "the orphaned worker is still running"
    finally:
        if not gone(worker):
            os.kill(worker, signal.SIGKILL)
