#!/usr/bin/env bash
# A soak run: the rig for a long time on the two cores, with the paper's disturbance.
#   scripts/soak.sh [--duration S] [--load] [--out DIR] [--rig NAME] [--placement same-cpu|split|none] [--record-every N] [--chaos [--seed N]]
# Default 600 s; hours work (the plant keeps no per-tick data, only histograms and interval logs;
# DIR/run.mcap records every N-th tick, default 100 (10 Hz, about 18 KB/s); 0: no recording).
# Placement (measured best here, see docs/soak-and-profiling.md): plant-proc and controller-proc on one CPU
# with SCHED_FIFO 80 and locked memory; disturbance-proc, the tuner's pushes and --load's
# stress-ng unpinned. Every 10 s: one HdrHistogram interval per stage (DIR/<stage>.hlog), a
# line of DIR/intervals.csv, each process's resident memory (DIR/rss.csv) and a progress line.
# Once a minute tuner-proc pushes the running gains again (live gains exercised, no change).
# Each process's heap (a counting allocator) and RSS every 10 s: DIR/heap-<process>.csv.
# --chaos: disturbance-proc injects random faults of the catalogue and the launcher kills
# (SIGKILL), stops (SIGSTOP/SIGCONT) and restarts controller-proc and disturbance-proc at
# random, on the plan of --seed (default 1), printed and kept in DIR/chaos-plan.txt to replay
# a failure; no gains pushes; the verdict in DIR/chaos.txt, and a non-zero exit if it fails.
# At the end (or on Ctrl-C): DIR/report.json, soak.json, soak.txt and the PNG plots.
# Builds, then runs the launcher: rig-proc soak (same arguments).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
for a in "$@"; do case "$a" in -h|--help) sed -n '2,18p' "$0"; exit 0 ;; esac; done
if [[ " $* " == *" --load "* ]]; then build_rig stress-ng; else build_rig; fi
exec "$bin/rig-proc" soak "$@"
