"""Writing a run's ``summary.json`` with the software that produced it.

Every command that writes a summary (``activecatch catch``, ``campaign``, ``game``,
each experiment) writes it through ``write_summary``, which adds a ``software``
block: this package's version, a digest of its source files and, when it runs from
a git clone, the commit and whether tracked files differ from it; Python's, MuJoCo's
and NumPy's versions. A figure in a summary can so be traced to the code that made
it. ``software_differences`` compares two blocks on what decides a result, so that a
run resumed with other code (``campaign --resume``, ``experiment --resume``) is refused.
"""

from __future__ import annotations

import functools
import hashlib
import json
import platform
import subprocess
from pathlib import Path

#: the clone this package runs from, if it is one (activecatch/experiments/record.py -> root)
_ROOT = Path(__file__).resolve().parents[2]
#: the package's own folder, whose files ``source_digest`` covers
_PACKAGE = Path(__file__).resolve().parents[1]
#: the entries of ``software()`` a result depends on: the code, and the interpreter and libraries it ran on
#: (the commit is not among them: a commit that changes only documents gives the same results)
RESULT_DEFINING = ("source", "python", "mujoco", "numpy")


def _git(*args: str) -> str | None:
    """``git -C <root> args`` stdout, stripped; None where git or the clone is missing."""
    try:
        done = subprocess.run(["git", "-C", str(_ROOT), *args], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def source_digest(package: Path = _PACKAGE) -> str:
    """``sha256:<hex>`` over the package's files (their paths relative to ``package``, and
    their bytes), all but the Python caches and the Markdown notes: the same code gives the
    same digest in any clone, committed or not."""
    h = hashlib.sha256()
    for path in sorted(p for p in package.rglob("*") if p.is_file()):
        rel = path.relative_to(package)
        if "__pycache__" in rel.parts or path.suffix in (".pyc", ".md"):
            continue
        data = path.read_bytes()
        h.update(f"{rel.as_posix()}\0{len(data)}\0".encode())
        h.update(data)
    return f"sha256:{h.hexdigest()}"


@functools.cache
def software() -> dict:
    """The versions behind a result: ``activecatch`` and ``source`` (``source_digest``),
    ``commit`` and ``modified`` (the clone's HEAD and whether tracked files differ from it,
    None outside a clone), ``python``, ``mujoco``, ``numpy``."""
    import mujoco
    import numpy as np

    import activecatch

    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {
        "activecatch": activecatch.__version__,
        "source": source_digest(),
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


def software_differences(earlier: dict, now: dict | None = None) -> list[str]:
    """What of ``RESULT_DEFINING`` differs between a ``software()`` block written
    earlier and ``now`` (by default this process's), as "<entry> <earlier> against
    <now>" phrases; empty when a result of either would be the same."""
    now = software() if now is None else now
    return [f"{key} {earlier.get(key)} against {now.get(key)}" for key in RESULT_DEFINING
            if earlier.get(key) != now.get(key)]
