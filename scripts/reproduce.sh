#!/usr/bin/env bash
# The main job until the IPC rig exists: the paper's Table 3, reproduced.
# Extra arguments go to `tuner-proc reproduce` (e.g. --json, --config FILE, --gains FILE).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo build --release --locked -q -p tuner-proc
exec target/release/tuner-proc reproduce "$@"
