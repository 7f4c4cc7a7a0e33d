#!/usr/bin/env bash
# The main job: sets the machine up on first use, then runs the activecatch CLI.
#   ./activecatch.sh toss --seed 1 --out out/toss
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$root/scripts/bootstrap.sh"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
exec "$root/.venv/bin/activecatch" "$@"
