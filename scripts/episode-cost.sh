#!/usr/bin/env bash
# Instructions per 20 s episode of the tuner's path (table-fed), on the paper's plant and the
# realistic one, one episode at a time (scalar) and in SIMD lanes (cdpr_model::batch), counted
# by valgrind's callgrind: a count that is the same on a busy machine, unlike a time. Each is
# counted for two numbers of episodes, so the start-up cancels out. Valgrind does not run
# AVX-512: the lanes are counted on their AVX2 path (what a processor without AVX-512 runs).
#   scripts/episode-cost.sh
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
command -v valgrind >/dev/null || scripts/setup.sh valgrind
cargo build --release --locked -q -p cdpr-model --example episodes
bin=target/release/examples/episodes
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" "$1" "$2" "$3" 2>&1 |
    sed -n 's/.*I *refs: *//p' | tr -d ,
}
# Lanes are counted in whole lane groups (cdpr_model::batch::LANES episodes each: on AVX2 two
# half groups), and in one narrow group (batch::NARROW episodes, what the tuner runs on a plant
# read without encoders) against none.
lanes=$(batch_lanes)
narrow=$((lanes / 4))
printf '%-10s %-7s %16s\n' plant path "instr/episode"
for plant in paper realistic; do
  for path in scalar lanes "lanes$narrow"; do
    case "$path" in
      scalar) few=1 many=3 ;;
      lanes) few=$lanes many=$((2 * lanes)) ;;
      *) few=0 many=$narrow ;;
    esac
    a=$(count "$plant" "$few" "${path%%[0-9]*}")
    b=$(count "$plant" "$many" "${path%%[0-9]*}")
    printf '%-10s %-7s %16d\n' "$plant" "$path" $(((b - a) / (many - few)))
  done
done
