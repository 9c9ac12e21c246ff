#!/usr/bin/env bash
# A soak run: the rig for a long time on the two cores, with the paper's disturbance.
#   scripts/soak.sh [--duration S] [--load] [--out DIR] [--rig NAME] [--placement same-cpu|split|none] [--record-every N]
# Default 600 s; hours work (the plant keeps no per-tick data, only histograms and interval logs;
# DIR/run.mcap records every N-th tick, default 100 (10 Hz, about 18 KB/s); 0: no recording).
# Placement (measured best here, see docs/soak-and-profiling.md): plant-proc and controller-proc on one CPU
# with SCHED_FIFO 80 and locked memory; disturbance-proc, the tuner's pushes and --load's
# stress-ng unpinned. Every 10 s: one HdrHistogram interval per stage (DIR/<stage>.hlog), a
# line of DIR/intervals.csv, each process's resident memory (DIR/rss.csv) and a progress line.
# Once a minute tuner-proc pushes the running gains again (live gains exercised, no change).
# At the end (or on Ctrl-C): DIR/report.json, soak.json, soak.txt and the PNG plots.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
duration=600; load=0; out=""; rig="soak-$$"; placement=same-cpu; record_every=100
while [ $# -gt 0 ]; do
  case "$1" in
    --duration) duration="$2"; shift 2 ;;
    --load) load=1; shift ;;
    --out) out="$2"; shift 2 ;;
    --rig) rig="$2"; shift 2 ;;
    --placement) placement="$2"; shift 2 ;;
    --record-every) record_every="$2"; shift 2 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "soak.sh: unknown argument: $1 (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$duration" =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "soak.sh: --duration must be a number of seconds, not '$duration'" >&2; exit 2; }
[ -n "$out" ] || out="runs/soak-$(date +%Y%m%d-%H%M%S)"
mkdir -p "$out"
if [ "$load" -eq 1 ]; then build_rig stress-ng; else build_rig; fi

last_cpu=$(( $(nproc) - 1 ))
case "$placement" in
  same-cpu) pcpu=$last_cpu; ccpu=$last_cpu; prio=80; text="plant-proc and controller-proc on CPU $last_cpu, SCHED_FIFO 80, memory locked; disturbance-proc and tuner unpinned" ;;
  split) pcpu=0; ccpu=$last_cpu; prio=80; text="plant-proc on CPU 0, controller-proc on CPU $last_cpu, SCHED_FIFO 80, memory locked; disturbance-proc and tuner unpinned" ;;
  none) pcpu=-1; ccpu=-1; prio=0; text="all processes unpinned, normal scheduling" ;;
  *) echo "soak.sh: --placement must be same-cpu, split or none, not '$placement'" >&2; exit 2 ;;
esac
[ "$load" -eq 1 ] && text="$text; background load: stress-ng --cpu 2 --cpu-load 50"
rig_config "$out/rig.toml" "$pcpu" "$ccpu" "$prio"
"$bin/tuner-proc" print-config | awk '/^\[gains\]/ {on=1; next} /^\[/ {on=0} on' > "$out/gains.toml"

pids=(); helpers=()
stop_all() { for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done; }
trap 'echo "soak.sh: stopping (the report is still written)" >&2; stop_all' INT TERM

if [ "$load" -eq 1 ]; then
  stress-ng --cpu 2 --cpu-load 50 --timeout "$(( ${duration%.*} + 60 ))s" --quiet & helpers+=($!)
fi
"$bin/disturbance-proc" --rig "$rig" --config "$out/rig.toml" 2>"$out/disturbance.log" & dpid=$!; pids+=("$dpid")
"$bin/controller-proc" --rig "$rig" --config "$out/rig.toml" 2>"$out/controller.log" & cpid=$!; pids+=("$cpid")
[[ "$record_every" =~ ^[0-9]+$ ]] || { echo "soak.sh: --record-every must be a whole number of ticks, not '$record_every'" >&2; exit 2; }
record=()
[ "$record_every" -gt 0 ] && record=(--record "$out/run.mcap" --record-every "$record_every")
"$bin/plant-proc" --rig "$rig" --config "$out/rig.toml" --duration "$duration" --intervals 10 --out "$out" "${record[@]}" \
  >"$out/summary.txt" 2> >(tee "$out/plant.log" >&2) & ppid=$!; pids+=("$ppid")

# Resident memory of each process every 10 s, the tuner's push once a minute (1 s steps, so
# the helper ends within a second of the plant).
(
  echo "t_s,process,rss_kib"
  s=0
  while kill -0 "$ppid" 2>/dev/null; do
    if [ $((s % 10)) -eq 0 ]; then
      for pair in "plant-proc:$ppid" "controller-proc:$cpid" "disturbance-proc:$dpid"; do
        rss=$(awk '/^VmRSS:/ {print $2}' "/proc/${pair#*:}/status" 2>/dev/null || true)
        [ -z "$rss" ] || echo "$s,${pair%%:*},$rss"
      done
    fi
    if [ $((s % 60)) -eq 5 ]; then
      "$bin/tuner-proc" push "$out/gains.toml" --rig "$rig" >>"$out/tuner.log" 2>&1 || echo "push at $s s failed" >>"$out/tuner.log"
    fi
    sleep 1; s=$((s + 1))
  done
) > "$out/rss.csv" & helpers+=($!)

status=0
wait "$ppid" || status=$?
end_peers "$cpid" "$dpid"
for h in "${helpers[@]}"; do kill "$h" 2>/dev/null || true; wait "$h" 2>/dev/null || true; done
cat "$out/summary.txt"
if [ -s "$out/report.json" ]; then
  "$bin/tuner-proc" soak-report "$out" --placement "$text" || status=$?
fi
[ "$status" -eq 0 ] || echo "soak.sh: a process failed (exit $status); logs in $out" >&2
exit "$status"
