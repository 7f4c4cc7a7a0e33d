"""The snatch-vs-catch experiment (5.1, 5.2) end to end: both policies on the same tosses."""

from __future__ import annotations

import json

import numpy as np
import pytest

from activecatch.experiments import snatch_vs_catch as svc
from activecatch.experiments.campaign import catch_worker, toss_seeds


def _lines(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_both_policies_meet_the_same_tosses_and_the_summary_counts_their_lines(tmp_path):
    summary = svc.run(tmp_path, seed=0, tosses=2, workers=1, progress=False)
    seeds = toss_seeds(0, 2)
    for pol in svc.POLICIES:
        lines = _lines(tmp_path / pol / "results.jsonl")
        assert [line["seed"] for line in lines] == list(seeds)
        assert summary[f"{pol}_success_rate"] == pytest.approx(np.mean([bool(line["caught"]) for line in lines]))
        assert summary[f"{pol}_errors"] == 0
        # the timing table is the median over the lines that have a distance at that offset
        for o in svc.OFFSETS_MS:
            d = [line["hand_ball_distance_m"][str(o)] for line in lines
                 if line["hand_ball_distance_m"][str(o)] is not None]
            row = summary["policies"][pol]["timing_sensitivity"][str(o)]
            assert row["n"] == len(d)
            assert row["median_m"] == (pytest.approx(float(np.median(d))) if d else None)
    # recording the toss changes nothing: the thesis line is the campaign's line for that seed
    thesis = _lines(tmp_path / "thesis" / "results.jsonl")[0]
    plain = catch_worker(seeds[0], "thesis")
    for key in ("caught", "failure_mode", "catch_time", "catch_point_wam"):
        assert thesis[key] == plain[key]
    assert (tmp_path / "snatch_vs_catch.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((tmp_path / "summary.json").read_text()) == json.loads(json.dumps(summary))
