#!/usr/bin/env bash
# Installs the npm packages the test suite's Node clients use (tests/node/package-lock.json:
# Foxglove's @foxglove/ws-protocol and ws) into tests/node/node_modules, and Node itself from
# Debian if the machine lacks it. Prints node's path as its only stdout line:
#   NODE=$(scripts/node-env.sh) && "$NODE" tests/node/foxglove-client.mjs --port 8765 --topics /state
# Idempotent: a stamp holds the lock file's hash, so a re-run on a complete install does nothing.
set -euo pipefail
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
dir=$repo/tests/node
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  "$repo/scripts/setup.sh" nodejs npm
fi
stamp=$dir/node_modules/.cdpr-stamp
want=$(sha256sum "$dir/package-lock.json" | cut -d' ' -f1)
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "node-env: npm ci in $dir" >&2
  (cd "$dir" && npm ci --no-audit --no-fund --silent >&2)
  echo "$want" > "$stamp"
fi
command -v node
