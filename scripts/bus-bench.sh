#!/usr/bin/env bash
# The EtherCAT bridge's benchmark (a benchmark, not a test; needs root):
#   sudo scripts/bus-bench.sh [--frames N] [--seconds S] [--config FILE] [--out DIR]
# 1. a bare raw-socket ping-pong at 1 kHz over a veth pair (drives-sim-proc --echo in a
#    namespace of its own), 2. the bridge's bus exchange on such a pair (--plant ethercat-sim,
#    real time), 3. sensor to actuator of that run beside a plant-proc run on the same settings.
# Prints one table of percentiles (us) and writes DIR/bench.json. Builds in release mode.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
for a in "$@"; do case "$a" in -h|--help) sed -n '2,8p' "$0"; exit 0 ;; esac; done
build_rig iproute2
exec "$bin/rig-proc" bus-bench "$@"
