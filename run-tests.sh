#!/usr/bin/env bash
# The test suite: sets the machine up on first use, then runs pytest on both cores.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$root/scripts/bootstrap.sh"
cd "$root"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
exec .venv/bin/python -m pytest -n 2 --dist loadgroup "$@"
