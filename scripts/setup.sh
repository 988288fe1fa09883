#!/usr/bin/env bash
# Set up topo-drake on a Debian/Ubuntu machine with Python 3.11: the Debian packages it needs,
# a virtual environment in .venv, and the package (editable) with its test extras.
# Idempotent: a second run checks and returns in a second or two.
set -euo pipefail
cd "$(dirname "$0")/.."

# Debian packages: libusb for open3d; chromium for the test that opens a grasp's HTML replay.
apt_needed=()
for pkg in libusb-1.0-0 chromium; do
  dpkg -s "$pkg" >/dev/null 2>&1 || apt_needed+=("$pkg")
done
if [ ${#apt_needed[@]} -gt 0 ]; then
  sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  echo "setup: installing Debian packages: ${apt_needed[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${apt_needed[@]}" >/dev/null
fi

python=${PYTHON:-}
if [ -z "$python" ]; then
  for candidate in python3.11 python3; do
    if command -v "$candidate" >/dev/null 2>&1; then python=$candidate; break; fi
  done
fi
"$python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || {
  echo "setup: topo-drake needs Python 3.11 (drake's wheels on PyPI); found $("$python" --version 2>&1)" >&2
  exit 2
}

[ -x .venv/bin/python ] || "$python" -m venv .venv
stamp=.venv/.topo-drake-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  echo "setup: installing topo-drake and its dependencies into .venv"
  log=.venv/setup-pip.log
  if ! { .venv/bin/python -m pip install -q --upgrade pip && .venv/bin/python -m pip install -q -e ".[test]"; } >"$log" 2>&1; then
    tail -n 30 "$log" >&2
    echo "setup: pip install failed (full log: $log)" >&2
    exit 1
  fi
  touch "$stamp"
fi
# compile the topology kernels (numba, cached on disk) now, not in the user's first command
.venv/bin/python -c "import topo_drake.topology" || {
  echo "setup: the topology kernels failed to compile (numba)" >&2
  exit 1
}
echo "setup: ready ($(.venv/bin/topo-drake --version))"
