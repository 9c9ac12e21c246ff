#!/usr/bin/env bash
# The Python module `cdpr` (python/cdpr): builds its wheel with maturin (release, abi3 for
# CPython >= 3.11, from the repository so the workspace's target flags apply and the bits are
# tuner-proc's), installs it into a clean venv of its own with python/cdpr/requirements.txt
# (pinned), and prints that venv's python as its only stdout line:
#   PY=$(scripts/python-module.sh) && "$PY" -c 'import cdpr; print(cdpr.evaluate()["itae"])'
#   scripts/python-module.sh --test [PYTEST ARGS]   # then runs the module's tests (python/cdpr/tests)
# The venv is ${CDPR_MODULE_VENV:-<repo>/target/cdpr-venv}: the requirements and the wheel,
# nothing of the repository on its path. Re-made when requirements.txt changes; the wheel is
# rebuilt (cargo decides what to recompile) and reinstalled on every call. Needs CPython >= 3.11
# ($PYTHON or python3) with its venv module, the Rust toolchain and PyPI.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${CDPR_MODULE_VENV:-$repo/target/cdpr-venv}
req=$repo/python/cdpr/requirements.txt
stamp=$venv/.cdpr-stamp
want=$(sha256sum "$req" | cut -d' ' -f1)
py=$venv/bin/python
base=${PYTHON:-python3}
if ! [ -x "$py" ] || ! [ -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  if ! "$base" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
    echo "python-module: $base is not CPython >= 3.11 (set PYTHON=...)" >&2
    exit 1
  fi
  echo "python-module: setting up $venv" >&2
  rm -rf "$venv"
  if ! "$base" -m venv "$venv" >&2; then
    echo "python-module: '$base -m venv' failed (on Debian: apt-get install python3-venv)" >&2
    exit 1
  fi
  "$py" -m pip install --quiet --disable-pip-version-check --no-input -r "$req" >&2
  echo "$want" > "$stamp"
fi
cd "$repo"
wheels=$repo/target/wheels
rm -f "$wheels"/cdpr-*.whl
"$venv/bin/maturin" build --release --locked --quiet -m python/cdpr/Cargo.toml --out "$wheels" >&2
"$py" -m pip install --quiet --disable-pip-version-check --no-input --no-deps --force-reinstall "$wheels"/cdpr-*.whl >&2
if [ "${1:-}" = "--test" ]; then
  shift
  # From a directory of its own: `import cdpr` is the installed wheel, not python/cdpr/cdpr.
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
  cd "$work"
  "$py" -m pytest -q -p no:cacheprovider "$repo/python/cdpr/tests" "$@" >&2
fi
echo "$py"
