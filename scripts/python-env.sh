#!/usr/bin/env bash
# Creates (or checks) the Python venv for python/ (cdpr_ipc, its examples and tools) and prints
# the venv's python as its only stdout line:
#   PY=$(scripts/python-env.sh) && "$PY" python/examples/observer.py --rig default
# The venv is ${CDPR_VENV:-<repo>/target/python-venv}; it gets python/requirements.txt (pinned)
# and python/ itself on its path (a .pth file: the package is used in place, no build step).
# Idempotent: a stamp file holds the hash of requirements.txt and the python/ path, so a
# re-run on a complete venv does nothing. Needs CPython >= 3.11 (python3, or $PYTHON) with the
# venv module, and PyPI.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${CDPR_VENV:-$repo/target/python-venv}
req=$repo/python/requirements.txt
stamp=$venv/.cdpr-stamp
want="$(sha256sum "$req" | cut -d' ' -f1) $repo/python"
py=$venv/bin/python
if [ -x "$py" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  echo "$py"
  exit 0
fi
base=${PYTHON:-python3}
if ! "$base" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
  echo "python-env: $base is not CPython >= 3.11 (set PYTHON=...)" >&2
  exit 1
fi
echo "python-env: setting up $venv" >&2
rm -f "$stamp"
if [ ! -x "$py" ]; then
  if ! "$base" -m venv "$venv" >&2; then
    echo "python-env: '$base -m venv' failed (on Debian: apt-get install python3-venv)" >&2
    exit 1
  fi
fi
"$py" -m pip install --quiet --disable-pip-version-check --no-input -r "$req" >&2
site=$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
echo "$repo/python" > "$site/cdpr_ipc_repo.pth"
"$py" -c 'import cdpr_ipc, iceoryx2, mcap, websockets' >&2
echo "$want" > "$stamp"
echo "$py"
