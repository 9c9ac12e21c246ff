#!/usr/bin/env bash
# Fault scenarios on the rig: scripts/fault-inject.sh [--out DIR] [--duration S] [--plant paper|realistic] [--config FILE] SCENARIO...
# Scenarios: kill-controller, stop-controller, drop-5pct, delay-3, noise-1mm, payload-20pct,
# cable-slack, nan-state, or all. Each runs the robust fuzzy PID with the paper's gains and
# disturbance for 10 s (the fault at 2-8 s, or at 4 s for the short ones and the process
# faults), plant and controller placed as in the soak, with the defaults' control stack
# (docs/winches.md), a bumpless start and a plant that refuses negative tensions.
# --plant paper (the default without --config): on the paper's plant (the true state, ideal
# winches), where each fault's effect stands alone; --plant realistic: on the realistic plant
# (encoders, winch lag, loop delay), where sensor faults reach the controller through the
# cable lengths. --config FILE: the runs' configuration (gains, controller, plant); the
# launcher sets only the placement, the negative-tension rule, the bumpless start and, if
# given, --plant's setting. DIR/rig.toml is the configuration the runs used, every key.
# Prints a table per scenario (tuner-proc fault-report) and writes DIR/faults.json;
# DIR/<scenario>/ holds each run's report.json and logs. Builds, then runs the launcher:
# rig-proc faults (same arguments; --config relative to where you are).
set -euo pipefail
caller=$PWD
cd "$(dirname "$0")/.."
. scripts/lib.sh
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    --config) case "${2:-}" in /*|"") args+=("$1" "${2:-}") ;; *) args+=("$1" "$caller/$2") ;; esac; shift 2 || shift ;;
    *) args+=("$1"); shift ;;
  esac
done
build_rig
exec "$bin/rig-proc" faults "${args[@]}"
