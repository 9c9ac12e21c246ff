#!/usr/bin/env bash
# Runs the rig: disturbance-proc, controller-proc and plant-proc side by side over iceoryx2.
#   scripts/rig.sh [--duration S] [--mode realtime|lockstep] [--out DIR] [--config FILE] [--gains FILE] [--rig NAME]
#                  [--no-record] [--record-every N] [--live PORT]
#                  [--plant sim|ethercat-sim] [--drives FILE] [--bus-capture FILE] [--inject WHEN:WHAT]
# Builds in release mode if needed, then runs the launcher (rig-proc run), which starts the
# processes in order, waits for the plant to end the run, stops everything (also on Ctrl-C or
# when a process fails), prints the summary and draws DIR/run.png. Records the run into
# DIR/run.mcap (docs/recording.md; --no-record: not); --live serves it to Foxglove while it
# runs. Exit code: 0 when every process succeeded, else non-zero (report.json then says which
# process ended how). --plant ethercat-sim (root): bridge-proc over EtherCAT to emulated
# CiA 402 drives on a veth pair in a namespace of its own (docs/ethercat.md).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
for a in "$@"; do case "$a" in -h|--help) sed -n '2,12p' "$0"; exit 0 ;; esac; done
build_rig
exec "$bin/rig-proc" run "$@"
