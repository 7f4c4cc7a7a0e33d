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


def test_the_source_digest_follows_the_code_and_nothing_else(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub" / "__pycache__").mkdir(parents=True)
    (pkg / "a.py").write_text("x = 1\n")
    (pkg / "sub" / "scene.xml").write_text("<mujoco/>")
    d = record.source_digest(pkg)
    assert re.fullmatch(r"sha256:[0-9a-f]{64}", d)
    (pkg / "sub" / "__pycache__" / "a.cpython-311.pyc").write_bytes(b"\0")  # caches and notes: no part of it
    (pkg / "README.md").write_text("notes")
    assert record.source_digest(pkg) == d
    (pkg / "sub" / "scene.xml").write_text("<mujoco />")  # a model file is code here
    changed = record.source_digest(pkg)
    (pkg / "sub" / "scene.xml").rename(pkg / "scene.xml")  # so is where a file lies
    assert len({d, changed, record.source_digest(pkg)}) == 3
    assert record.software()["source"] == record.source_digest()


def test_software_differences_name_what_decides_a_result():
    sw = record.software()
    assert record.software_differences(dict(sw)) == []
    assert record.software_differences({**sw, "commit": "0" * 40, "modified": True}) == []
    assert record.software_differences({**sw, "mujoco": "3.0.0", "source": "sha256:0"}) == [
        f"source sha256:0 against {sw['source']}", f"mujoco 3.0.0 against {sw['mujoco']}"]
    assert record.software_differences({}, sw) == [f"{k} None against {sw[k]}" for k in record.RESULT_DEFINING]
