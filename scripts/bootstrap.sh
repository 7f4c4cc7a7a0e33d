#!/usr/bin/env bash
# Prepare a fresh machine (Debian, Python >= 3.11) to run activecatch: the
# Debian libraries for headless OpenGL (EGL, OSMesa as fallback), a virtual
# environment in .venv and the package with its test tools. Idempotent: it
# does nothing when everything is already in place.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

log() { echo "[bootstrap] $*" >&2; }

need_libs=()
ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1' || need_libs+=(libegl1)
ldconfig -p 2>/dev/null | grep -q 'libEGL_mesa.so.0' || need_libs+=(libegl-mesa0)
ldconfig -p 2>/dev/null | grep -q 'libOSMesa.so' || need_libs+=(libosmesa6)
ldconfig -p 2>/dev/null | grep -q 'libGL.so.1' || need_libs+=(libgl1)
python3 -c 'import ensurepip, venv' 2>/dev/null || need_libs+=(python3-venv)
if ((${#need_libs[@]})); then
  if command -v apt-get >/dev/null 2>&1; then
    log "installing Debian packages: ${need_libs[*]}"
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${need_libs[@]}" >/dev/null
  else
    log "missing system libraries (${need_libs[*]}) and no apt-get: install them by hand"
  fi
fi

python3 - <<'PY' || { log "Python >= 3.11 is required"; exit 1; }
import sys
sys.exit(0 if sys.version_info >= (3, 11) else 1)
PY

stamp=".venv/.activecatch-installed"
want="$(sha256sum pyproject.toml | cut -d' ' -f1)"
if [ ! -x .venv/bin/python ]; then
  log "creating the virtual environment .venv"
  python3 -m venv .venv
fi
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  log "installing activecatch and its dependencies into .venv (first run: a few minutes)"
  .venv/bin/python -m pip install -q --upgrade pip >/dev/null
  .venv/bin/python -m pip install -q -e ".[test]"
  echo "$want" > "$stamp"
fi
