"""Test-wide settings: headless rendering before anything imports MuJoCo; fixtures shared by modules."""

import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402

# Property tests draw their examples deterministically, so a run is reproducible.
from hypothesis import settings  # noqa: E402

settings.register_profile("activecatch", derandomize=True, deadline=None)
settings.load_profile("activecatch")


#: the xdist group of the tests that start a local Ray instance, and of those that need none running: Ray's
#: "auto" address finds any instance on the machine, so they run on one worker, one after another
#: (run-tests.sh: --dist loadgroup)
RAY_GROUP = "ray"


#: module fixtures that take seconds to build, and the xdist group of every test that uses one: one worker runs
#: them all, so each is built once (a fixture that a Ray test uses goes with the Ray group)
SHARED_FIXTURE_GROUPS = {
    "two_campaigns": RAY_GROUP,  # tests/test_campaign.py
    "budget_run": RAY_GROUP,  # tests/test_estimation_budget.py
    "calibration_cases": "calibration_cases",  # tests/test_calibrate_experiment.py
}


def pytest_collection_modifyitems(items):
    for item in items:
        groups = {RAY_GROUP} if "local_ray" in item.fixturenames else set()
        groups |= {SHARED_FIXTURE_GROUPS[name] for name in item.fixturenames if name in SHARED_FIXTURE_GROUPS}
        assert len(groups) <= 1, f"{item.nodeid} would need two xdist groups: {sorted(groups)}"
        if groups:
            item.add_marker(pytest.mark.xdist_group(groups.pop()))


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray instance of 2 CPUs for one module's Ray tests (run_tosses uses the one it finds)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


class SpyStop(Exception):
    """Raised by ``catch_spy``'s stand-in for ``simulate_catch``, once it has seen its call."""


@pytest.fixture
def catch_spy(monkeypatch):
    """``experiments.catch.simulate_catch`` replaced by a spy: it records the seed, the policy and
    the keywords it was called with in the dict returned, then raises ``SpyStop``."""
    from activecatch.experiments import catch

    seen = {}

    def spy(seed, policy, **kw):
        seen.update(seed=seed, policy=policy, **kw)
        raise SpyStop

    monkeypatch.setattr(catch, "simulate_catch", spy)
    return seen


def _stat(pid) -> list[str] | None:
    """The fields of ``/proc/PID/stat`` after the command name (state, parent, ...); None once the process is gone.
    The name, in parentheses, may hold spaces and parentheses itself, hence the split at the last ")"."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:  # gone, or ended while we looked
        return None


def gone(pid: int) -> bool:
    """Whether process ``pid`` has ended (gone, or a zombie not yet reaped)."""
    stat = _stat(pid)
    return stat is None or stat[0] == "Z"  # a zombie has ended


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid``, from ``/proc`` (``pgrep -P`` needs procps, which a minimal Debian lacks)."""
    kids = []
    for entry in Path("/proc").iterdir():
        stat = _stat(entry.name) if entry.name.isdigit() else None
        if stat is not None and int(stat[1]) == pid:
            kids.append(int(entry.name))
    return kids


def wait_until(done, limit_s: float = 60.0) -> bool:
    """Poll ``done()`` until it holds or ``limit_s`` of wall time pass (a bound on a hang, not a timing test)."""
    end = time.monotonic() + limit_s
    while not done():
        if time.monotonic() > end:
            return False
        time.sleep(0.05)
    return True
