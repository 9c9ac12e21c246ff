#!/usr/bin/env bash
# The rig's latency against the machine's own limit.
#   scripts/profile-latency.sh [--duration S] [--load] [--out DIR]
# 1. cyclictest (rt-tests, installed if missing) at the rig's period (1000 us), priority
#    (SCHED_FIFO 80) and CPU (the last one, where plant-proc and controller-proc run);
# 2. the rig for the same time with the same settings (scripts/rig.sh), with a second
#    cyclictest on the same CPU one SCHED_FIFO step above (so it never queues behind the rig):
#    the machine's wake-up latency in the same minutes, which the comparison uses (this VM's
#    host stalls come and go, so step 1 alone often sees other stalls than the rig);
# 3. the bare iceoryx2 round trip, pinned the same way.
# --load adds stress-ng (--cpu 2 --cpu-load 50) in the background of all three.
# Prints the percentiles side by side (and what the rig adds beyond cyclictest's wake-up
# latency); DIR (default runs/profile-<date>) gets profile.json, profile.txt, profile.png.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
duration=30; load=0; out=""
while [ $# -gt 0 ]; do
  case "$1" in
    --duration) duration="$2"; shift 2 ;;
    --load) load=1; shift ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
    *) echo "profile-latency.sh: unknown argument: $1 (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$duration" =~ ^[0-9]+$ ]] && [ "$duration" -gt 0 ] || { echo "profile-latency.sh: --duration must be a whole number of seconds, not '$duration'" >&2; exit 2; }
[ -n "$out" ] || out="runs/profile-$(date +%Y%m%d-%H%M%S)$([ "$load" -eq 1 ] && echo -load)"
mkdir -p "$out/rig"
pkgs=(rt-tests); [ "$load" -eq 1 ] && pkgs+=(stress-ng)
build_rig "${pkgs[@]}"
cargo build --release --locked -q -p cdpr-rig --example bare_roundtrip
cpu=$(( $(nproc) - 1 )); prio=80; period_us=1000
settings="period $period_us us, SCHED_FIFO $prio, CPU $cpu (plant-proc and controller-proc), $duration s each"
[ "$load" -eq 1 ] && settings="$settings, background load stress-ng --cpu 2 --cpu-load 50"
rig_config "$out/rig.toml" "$cpu" "$cpu" "$prio"

stress=""
cleanup() { [ -z "$stress" ] || { kill "$stress" 2>/dev/null || true; wait "$stress" 2>/dev/null || true; }; }
trap cleanup EXIT
trap 'echo "profile-latency.sh: stopped" >&2; exit 130' INT TERM
if [ "$load" -eq 1 ]; then
  stress-ng --cpu 2 --cpu-load 50 --timeout "$(( 3 * duration + 120 ))s" --quiet & stress=$!
  sleep 1
fi

echo "profile-latency.sh: 1/3 cyclictest, $duration s ($settings)" >&2
cyclictest -m -p "$prio" -a "$cpu" -i "$period_us" -l "$(( duration * 1000000 / period_us ))" -q -h 20000 > "$out/cyclictest.txt"
echo "profile-latency.sh: 2/3 the rig, $duration s" >&2
cyclictest -m -p "$((prio + 1))" -a "$cpu" -i "$period_us" -l "$(( (duration + 3) * 1000000 / period_us ))" -q -h 20000 > "$out/cyclictest-during.txt" & during=$!
scripts/rig.sh --duration "$duration" --config "$out/rig.toml" --out "$out/rig" > "$out/rig.txt"
wait "$during"
echo "profile-latency.sh: 3/3 the bare iceoryx2 round trip, $duration s" >&2
taskset -c "$cpu" chrt -f "$prio" "$bin/examples/bare_roundtrip" "$duration" "$period_us" "$out/bare.hgrm" > "$out/bare.txt"
"$bin/tuner-proc" latency-report "$out" --settings "$settings"
