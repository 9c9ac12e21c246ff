#!/usr/bin/env bash
# The paper's Table 3, reproduced offline on the paper's plant (the main job is scripts/rig.sh).
# Extra arguments go to `tuner-proc reproduce` (e.g. --json, --config FILE, --gains FILE).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo build --release --locked -q -p tuner-proc
exec target/release/tuner-proc reproduce "$@"
