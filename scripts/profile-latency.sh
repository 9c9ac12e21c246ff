#!/usr/bin/env bash
# The rig's latency against the machine's own limit.
#   scripts/profile-latency.sh [--duration S] [--load] [--out DIR]
# 1. cyclictest (rt-tests, installed if missing) at the rig's period (1000 us), priority
#    (SCHED_FIFO 80) and CPU (the last one, where plant-proc and controller-proc run);
# 2. the rig for the same time with the same settings (the main job), with a second
#    cyclictest on the same CPU one SCHED_FIFO step above (so it never queues behind the rig):
#    the machine's wake-up latency in the same minutes, which the comparison uses (this VM's
#    host stalls come and go, so step 1 alone often sees other stalls than the rig);
# 3. the bare iceoryx2 round trip, pinned the same way.
# --load adds stress-ng (--cpu 2 --cpu-load 50) in the background of all three.
# Prints the percentiles side by side (and what the rig adds beyond cyclictest's wake-up
# latency); DIR (default runs/profile-<date>) gets profile.json, profile.txt, profile.png.
# Builds, then runs the launcher: rig-proc profile (same arguments).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
for a in "$@"; do case "$a" in -h|--help) sed -n '2,14p' "$0"; exit 0 ;; esac; done
pkgs=(rt-tests); [[ " $* " == *" --load "* ]] && pkgs+=(stress-ng)
build_rig "${pkgs[@]}"
cargo build --release --locked -q -p cdpr-rig --example bare_roundtrip
exec "$bin/rig-proc" profile "$@"
