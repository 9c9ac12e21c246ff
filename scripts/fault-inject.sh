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
# script sets only the placement, the negative-tension rule, the bumpless start and, if
# given, --plant's setting. DIR/rig.toml is the configuration the runs used, every key.
# Prints a table per scenario (tuner-proc fault-report) and writes DIR/faults.json;
# DIR/<scenario>/ holds each run's report.json and logs.
set -euo pipefail
caller=$PWD
cd "$(dirname "$0")/.."
. scripts/lib.sh
out=""; duration=10; plant=""; config=""; wanted=()
all=(kill-controller stop-controller drop-5pct delay-3 noise-1mm payload-20pct cable-slack nan-state)
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --duration) duration="$2"; shift 2 ;;
    --plant) plant="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    all) wanted+=("${all[@]}"); shift ;;
    -*) echo "fault-inject.sh: unknown option: $1 (see --help)" >&2; exit 2 ;;
    *) case " ${all[*]} " in *" $1 "*) wanted+=("$1") ;; *) echo "fault-inject.sh: unknown scenario '$1'; one of: ${all[*]} all" >&2; exit 2 ;; esac; shift ;;
  esac
done
[ ${#wanted[@]} -gt 0 ] || { echo "fault-inject.sh: name a scenario (or all); see --help" >&2; exit 2; }
[[ "$duration" =~ ^[0-9]+$ ]] && [ "$duration" -ge 6 ] || { echo "fault-inject.sh: --duration must be a whole number of seconds, at least 6" >&2; exit 2; }
[ -n "$plant" ] || [ -n "$config" ] || plant=paper
case "$plant" in paper) setting=(--set realism.setting=ideal) ;; realistic) setting=(--set realism.setting=realistic) ;; "") setting=() ;; *) echo "fault-inject.sh: --plant must be paper or realistic, not '$plant'" >&2; exit 2 ;; esac
base=()
if [ -n "$config" ]; then
  case "$config" in /*) ;; *) config="$caller/$config" ;; esac
  [ -f "$config" ] || { echo "fault-inject.sh: --config $config: no such file" >&2; exit 2; }
  base=(--config "$config")
fi
[ -n "$out" ] || out="runs/faults-$(date +%Y%m%d-%H%M%S)"
mkdir -p "$out"
build_rig
# The soak's placement (plant and controller on the last CPU at SCHED_FIFO 80, where permitted):
# a stall of the machine then stalls both, and the plant's wait for late ticks (rig.late-plant)
# keeps the loop closed through it.
cpu=$(($(nproc) - 1))
"$bin/tuner-proc" print-config "${base[@]}" --set rig.plant-cpu=$cpu --set rig.controller-cpu=$cpu \
  --set rig.fifo-priority=80 --set rig.lock-memory=true --set rig.negative-tensions=refuse \
  --set controller.bumpless-start=true "${setting[@]}" > "$out/rig.toml" \
  || { echo "fault-inject.sh: the configuration was refused (above)" >&2; exit 2; }

pids=()
trap 'echo "fault-inject.sh: stopping" >&2; for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done; exit 130' INT TERM

run_scenario() {
  local name=$1 dir="$out/$1" fault=() rig="faults-$$-$1"
  mkdir -p "$dir"
  case "$name" in
    drop-5pct) fault=(--fault "kind=drop;start-s=2;duration-s=6;probability=0.05") ;;
    delay-3) fault=(--fault "kind=delay;start-s=2;duration-s=6;ticks=3") ;;
    noise-1mm) fault=(--fault "kind=noise;start-s=2;duration-s=6;sigma-m=0.001") ;;
    payload-20pct) fault=(--fault "kind=payload;start-s=2;duration-s=6;factor=1.2") ;;
    cable-slack) fault=(--fault "kind=slack;start-s=4;duration-s=0.1;cable=0") ;;
    nan-state) fault=(--fault "kind=nan;start-s=4;duration-s=0.05") ;;
  esac
  local cfg=(--config "$out/rig.toml")
  "$bin/disturbance-proc" --rig "$rig" "${cfg[@]}" --seed 1 "${fault[@]}" 2>"$dir/disturbance.log" & local dpid=$!
  "$bin/controller-proc" --rig "$rig" "${cfg[@]}" 2>"$dir/controller.log" & local cpid=$!
  "$bin/plant-proc" --rig "$rig" "${cfg[@]}" --duration "$duration" --out "$dir" --trace >"$dir/summary.txt" 2>"$dir/plant.log" & local ppid=$!
  pids=("$dpid" "$cpid" "$ppid")
  case "$name" in
    kill-controller)
      sleep 4; kill -KILL "$cpid"; wait "$cpid" 2>/dev/null || true
      echo "killed controller-proc $cpid (SIGKILL) at about 4 s" >>"$dir/actions.log"
      sleep 0.05
      "$bin/controller-proc" --rig "$rig" "${cfg[@]}" 2>>"$dir/controller.log" & cpid=$!; pids+=("$cpid")
      echo "started controller-proc $cpid" >>"$dir/actions.log" ;;
    stop-controller)
      sleep 4; kill -STOP "$cpid"; sleep 0.05; kill -CONT "$cpid"
      echo "stopped controller-proc $cpid for 50 ms (SIGSTOP, SIGCONT) at about 4 s" >>"$dir/actions.log" ;;
  esac
  status=0
  wait "$ppid" || status=$?
  end_peers "$cpid" "$dpid"
  [ "$status" -eq 0 ] || { echo "fault-inject.sh: $name: a process failed (exit $status); logs in $dir" >&2; return "$status"; }
}

failed=0
for name in "${wanted[@]}"; do
  echo "fault-inject.sh: $name" >&2
  run_scenario "$name" || failed=1
done
"$bin/tuner-proc" fault-report "$out" "${wanted[@]}" || failed=1
exit "$failed"
