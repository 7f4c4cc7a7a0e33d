"""Writing a run's ``summary.json`` with the software that produced it.

Every command that writes a summary (``activecatch catch``, ``campaign``, ``game``,
each experiment) writes it through ``write_summary``, which adds a ``software``
block: this package's version and, when it runs from a git clone, the commit and
whether tracked files differ from it; Python's, MuJoCo's and NumPy's versions. A
figure in a summary can so be traced to the code that made it, and a campaign
resumed with other code (``campaign --resume``) can be told apart.
"""

from __future__ import annotations

import functools
import json
import platform
import subprocess
from pathlib import Path

#: the clone this package runs from, if it is one (activecatch/experiments/record.py -> root)
_ROOT = Path(__file__).resolve().parents[2]


def _git(*args: str) -> str | None:
    """``git -C <root> args`` stdout, stripped; None where git or the clone is missing."""
    try:
        done = subprocess.run(["git", "-C", str(_ROOT), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


@functools.cache
def software() -> dict:
    """The versions behind a result: ``activecatch`` (and ``commit``, ``modified``: the
    clone's HEAD and whether tracked files differ from it, None outside a clone),
    ``python``, ``mujoco``, ``numpy``."""
    import mujoco
    import numpy as np

    import activecatch

    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {
        "activecatch": activecatch.__version__,
        "commit": commit,
        "modified": None if status is None else bool(status),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
    }


def write_summary(out_dir, summary: dict, **dump_options) -> Path:
    """Add ``software()`` to ``summary`` (in place) and write it to ``out_dir/summary.json``
    (``json.dumps`` with ``indent=2`` unless ``dump_options`` say otherwise). Returns the path."""
    summary["software"] = dict(software())  # a copy: the cached block stays as it was
    path = Path(out_dir) / "summary.json"
    path.write_text(json.dumps(summary, **{"indent": 2, **dump_options}))
    return path
