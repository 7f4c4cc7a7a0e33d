"""The software block every summary.json carries."""

import json
import re

import mujoco
import numpy as np

import activecatch
from activecatch.experiments import record


def test_the_summary_names_the_software_that_wrote_it(tmp_path):
    summary = {"caught": True, "bins": [1.5, float("nan")]}
    path = record.write_summary(tmp_path, summary, default=float)
    sw = json.loads(path.read_text())["software"]
    assert summary["software"] == sw and path == tmp_path / "summary.json"
    assert sw["activecatch"] == activecatch.__version__ and sw["mujoco"] == mujoco.__version__
    assert sw["numpy"] == np.__version__ and re.fullmatch(r"3\.\d+\.\d+", sw["python"])
    # run from this clone (the tests do): its commit, and whether tracked files differ from it
    assert sw["commit"] is None or re.fullmatch(r"[0-9a-f]{40}", sw["commit"])
    assert (sw["modified"] is None) == (sw["commit"] is None)


def test_outside_a_clone_there_is_no_commit(monkeypatch, tmp_path):
    monkeypatch.setattr(record, "_ROOT", tmp_path)  # a folder that is not a git clone
    record.software.cache_clear()
    try:
        sw = record.software()
        assert sw["commit"] is None and sw["modified"] is None and sw["activecatch"] == activecatch.__version__
    finally:
        record.software.cache_clear()
