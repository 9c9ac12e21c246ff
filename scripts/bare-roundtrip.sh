#!/usr/bin/env bash
# The bare iceoryx2 round trip (the rig's sample sizes and wake-up mode, no rig logic) on this
# machine, to hold the rig's own round trip against: scripts/bare-roundtrip.sh [SECONDS] [PERIOD_US] [event|spin]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo build --release --locked -q -p cdpr-rig --example bare_roundtrip
IOX2_LOG_LEVEL="${IOX2_LOG_LEVEL:-Error}" exec target/release/examples/bare_roundtrip "${1:-10}" "${2:-1000}" - "${3:-event}"
