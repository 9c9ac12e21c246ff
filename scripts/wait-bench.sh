#!/usr/bin/env bash
# The wait strategies side by side, in one sitting: per round, the bare iceoryx2 round trip
# with events and polling (scripts/bare-roundtrip.sh), then a real-time rig run with
# rig.wait = "event" and one with "spin" (recording on, plant and controller pinned apart on
# CPUs 1 and 0 at SCHED_FIFO 50, as a rig would run; --config FILE lays a file under that).
# --baseline BIN_DIR adds, each round, an event run of another build's rig-proc (an A/B of the
# default against older code: `git worktree add /tmp/old REV`, build it there, pass
# /tmp/old/target/release).
# --rate HZ runs the loop (and the bare round trip) at HZ instead of 1000 (simulation.dt-s;
# the rig's budget, spin and polling window follow the period unless FILE sets them).
#   scripts/wait-bench.sh [--runs N] [--duration S] [--rate HZ] [--out DIR] [--config FILE] [--baseline BIN_DIR]
# Default 5 rounds of 20 s. Writes DIR/waits.csv (one line per run: sensor-to-actuator and
# round-trip percentiles in us, lost samples, misses and those without a cause, recording
# drops, the plant's polling CPU in ms, the host's steal time in ms, the CPU time plant-proc
# and controller-proc used in s) and DIR/summary.txt (each strategy's median over the rounds).
set -euo pipefail
cd "$(dirname "$0")/.."
runs=5; duration=20; rate=1000; out=""; base=""; baseline=""
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) runs="$2"; shift 2 ;;
    --duration) duration="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --config) base="$2"; shift 2 ;;
    --baseline) baseline="$2"; shift 2 ;;
    --rate) rate="$2"; shift 2 ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "wait-bench.sh: unknown argument: $1 (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$runs" =~ ^[1-9][0-9]*$ ]] || { echo "wait-bench.sh: --runs must be a positive whole number, not '$runs'" >&2; exit 2; }
[[ "$rate" =~ ^[1-9][0-9]*$ ]] && [ "$rate" -le 10000 ] || { echo "wait-bench.sh: --rate must be a whole number of Hz from 1 to 10000, not '$rate'" >&2; exit 2; }
period_us=$((1000000 / rate))
[ -z "$base" ] || [ -f "$base" ] || { echo "wait-bench.sh: no config file $base" >&2; exit 2; }
[ -z "$baseline" ] || [ -x "$baseline/rig-proc" ] || { echo "wait-bench.sh: no rig-proc in $baseline (--baseline takes the directory of another build's binaries)" >&2; exit 2; }
[ -n "$out" ] || out="runs/$(date +%Y%m%d-%H%M%S)-wait-bench"
mkdir -p "$out"
. scripts/lib.sh
build_rig
cargo build --release --locked -q -p cdpr-rig --example bare_roundtrip
# Each strategy's config: FILE's, with the rate's period and the placement merged in (and, for
# the baseline, without `wait`: older code does not know the key).
for wait in event spin baseline; do
  python3 - "$base" "$rate" "$wait" > "$out/$wait.toml" <<'PY'
import json, sys, tomllib
base, rate, wait = sys.argv[1], int(sys.argv[2]), sys.argv[3]
config = tomllib.load(open(base, "rb")) if base else {}
if rate != 1000:
    config.setdefault("simulation", {})["dt-s"] = 1.0 / rate
rig = config.setdefault("rig", {})
rig.update({"plant-cpu": 1, "controller-cpu": 0, "fifo-priority": 50})
if wait != "baseline":
    rig["wait"] = wait
def emit(table, path):
    plain = {k: v for k, v in table.items() if not isinstance(v, dict)}
    if path and plain:
        print("[" + ".".join(path) + "]")
    for k, v in plain.items():
        print(f"{k} = {json.dumps(v)}")
    for k, v in table.items():
        if isinstance(v, dict):
            emit(v, path + [k])
emit(config, [])
PY
done
strategies="event spin"; [ -z "$baseline" ] || strategies="baseline event spin"
echo "round,strategy,s2a_p50_us,s2a_p99_us,s2a_p999_us,s2a_max_us,rt_p50_us,rt_p99_us,lost,misses,unattributed,dropped,polling_ms,steal_ms,plant_cpu_s,controller_cpu_s" > "$out/waits.csv"
for i in $(seq 1 "$runs"); do
  for wait in event spin; do
    line=$(IOX2_LOG_LEVEL=Error target/release/examples/bare_roundtrip "$duration" "$period_us" - "$wait" | tail -1)
    python3 -c 'import json,sys; p=json.loads(sys.argv[1]); print(",".join(map(str,[sys.argv[2],"bare-"+sys.argv[3],"-","-","-","-",p["p50"],p["p99"],"-","-","-","-","-","-","-","-"])))' "$line" "$i" "$wait" >> "$out/waits.csv"
    tail -1 "$out/waits.csv"
  done
  for wait in $strategies; do
    dir="$out/$i-$wait"
    if [ "$wait" = baseline ]; then
      "$baseline/rig-proc" run --duration "$duration" --config "$out/baseline.toml" --out "$dir" >/dev/null
    else
      "$bin/rig-proc" run --duration "$duration" --config "$out/$wait.toml" --out "$dir" >/dev/null
    fi
    python3 - "$dir/report.json" "$i" "$wait" >> "$out/waits.csv" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
l = r["latency_us"]
s, t = l["sensor_to_actuator"], l["round_trip"]
causes = sum(r["misses_by_cause"].values())
rec = r.get("recording") or {}
poll = r.get("polling") or {}
steal = r.get("steal") or {}
cpu = r.get("cpu_s") or {}
print(",".join(str(x) for x in [sys.argv[2], "rig-" + sys.argv[3], s["p50"], s["p99"], s["p999"], s["max"],
      t["p50"], t["p99"], r["lost_samples"], r["deadline_misses"], r["deadline_misses"] - causes,
      rec.get("dropped", "-"), round(poll.get("polling_ms", 0.0), 1),
      round(steal["steal_ms"]) if "steal_ms" in steal else "-",
      round(cpu["plant-proc"], 2) if "plant-proc" in cpu else "-",
      round(cpu["controller-proc"], 2) if "controller-proc" in cpu else "-"]))
PY
    tail -1 "$out/waits.csv"
  done
done
python3 - "$out/waits.csv" > "$out/summary.txt" <<'PY'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
print("median over the rounds (us, counts, ms):")
for strategy in ["bare-event", "bare-spin", "rig-baseline", "rig-event", "rig-spin"]:
    mine = [r for r in rows if r["strategy"] == strategy]
    if not mine:
        continue
    med = {k: statistics.median(float(r[k]) for r in mine) for k in mine[0] if k not in ("round", "strategy") and mine[0][k] != "-"}
    print(strategy + ": " + ", ".join(f"{k} {v:g}" for k, v in med.items()))
PY
cat "$out/summary.txt"
echo "written: $out/waits.csv, $out/summary.txt"
