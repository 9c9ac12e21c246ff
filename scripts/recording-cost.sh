#!/usr/bin/env bash
# What recording costs the loop: alternating real-time rig runs without and with the
# recording (scripts/rig.sh --no-record, then its default run.mcap), in the same minutes.
#   scripts/recording-cost.sh [--runs N] [--duration S] [--out DIR]
# Default 3 pairs of 20 s runs. Prints one line per run (sensor-to-actuator and round-trip
# p50/p99 in us, deadline misses, entries the recorder dropped) and writes DIR/cost.csv.
# Compare the spread between the runs with recording to the spread among the runs without.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=3; duration=20; out=""
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) runs="$2"; shift 2 ;;
    --duration) duration="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    -h|--help) sed -n '2,7p' "$0"; exit 0 ;;
    *) echo "recording-cost.sh: unknown argument: $1 (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$runs" =~ ^[1-9][0-9]*$ ]] || { echo "recording-cost.sh: --runs must be a positive whole number, not '$runs'" >&2; exit 2; }
[ -n "$out" ] || out="runs/$(date +%Y%m%d-%H%M%S)-recording-cost"
mkdir -p "$out"
echo "run,recording,s2a_p50_us,s2a_p99_us,rt_p50_us,rt_p99_us,misses,dropped" > "$out/cost.csv"
for i in $(seq 1 "$runs"); do
  for rec in off on; do
    dir="$out/$i-$rec"
    args=(--duration "$duration" --out "$dir")
    [ "$rec" = off ] && args+=(--no-record)
    scripts/rig.sh "${args[@]}" >/dev/null
    python3 - "$dir/report.json" "$i" "$rec" >> "$out/cost.csv" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
l = r["latency_us"]
rec = r.get("recording") or {}
print(",".join(str(x) for x in [sys.argv[2], sys.argv[3],
      l["sensor_to_actuator"]["p50"], l["sensor_to_actuator"]["p99"],
      l["round_trip"]["p50"], l["round_trip"]["p99"], r["deadline_misses"], rec.get("dropped", "-")]))
PY
    tail -1 "$out/cost.csv"
  done
done
echo "written: $out/cost.csv"
