#!/usr/bin/env bash
# Runs the rig: disturbance-proc, controller-proc and plant-proc side by side over iceoryx2.
#   scripts/rig.sh [--duration S] [--mode realtime|lockstep] [--out DIR] [--config FILE] [--gains FILE] [--rig NAME]
#                  [--no-record] [--record-every N] [--live PORT]
# Builds in release mode if needed, starts the processes in order, waits for the plant to end
# the run, stops everything (also on Ctrl-C or when a process fails), prints the summary.
# Records the run into DIR/run.mcap (docs/recording.md; --no-record: not); --live serves it to
# Foxglove while it runs. Exit code: 0 when every process succeeded, else non-zero.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
duration=""; mode=realtime; out=""; config=(); gains=(); rig="rig-$$"; record=1; record_every=1; live=()
while [ $# -gt 0 ]; do
  case "$1" in
    --duration) duration="$2"; shift 2 ;;
    --mode) mode="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --config) config=(--config "$2"); shift 2 ;;
    --gains) gains=(--gains "$2"); shift 2 ;;
    --rig) rig="$2"; shift 2 ;;
    --no-record) record=0; shift ;;
    --record-every) record_every="$2"; shift 2 ;;
    --live) live=(--live "$2"); shift 2 ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    *) echo "rig.sh: unknown argument: $1 (see --help)" >&2; exit 2 ;;
  esac
done
case "$mode" in realtime|lockstep) ;; *) echo "rig.sh: --mode must be realtime or lockstep, not '$mode'" >&2; exit 2 ;; esac
[ -n "$out" ] || out="runs/$(date +%Y%m%d-%H%M%S)-$mode"
mkdir -p "$out"
build_rig

pids=()
stop_all() {
  for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
}
trap 'echo "rig.sh: stopping" >&2; stop_all' INT TERM

"$bin/disturbance-proc" --rig "$rig" "${config[@]}" 2>"$out/disturbance.log" & dpid=$!; pids+=("$dpid")
"$bin/controller-proc" --rig "$rig" "${config[@]}" "${gains[@]}" 2>"$out/controller.log" & cpid=$!; pids+=("$cpid")
plant_args=(--rig "$rig" --mode "$mode" --out "$out" "${config[@]}" "${gains[@]}")
[ -n "$duration" ] && plant_args+=(--duration "$duration")
[ "$record" -eq 1 ] && plant_args+=(--record "$out/run.mcap" --record-every "$record_every")
plant_args+=("${live[@]}")
"$bin/plant-proc" "${plant_args[@]}" >"$out/summary.txt" 2>"$out/plant.log" & ppid=$!; pids+=("$ppid")

status=0
wait "$ppid" || status=$?
end_peers "$cpid" "$dpid"
cat "$out/summary.txt"
for log in plant controller disturbance; do
  if [ -s "$out/$log.log" ] && [ "$status" -ne 0 ]; then sed "s/^/$log: /" "$out/$log.log" >&2; fi
done
[ "$status" -eq 0 ] || echo "rig.sh: a process failed (exit $status); logs in $out" >&2
exit "$status"
