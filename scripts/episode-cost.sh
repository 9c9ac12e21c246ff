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
# Lanes are counted in whole lane groups (cdpr_model::batch::LANES episodes each).
lanes=$(batch_lanes)
printf '%-10s %-7s %16s\n' plant path "instr/episode"
for plant in paper realistic; do
  for path in scalar lanes; do
    if [ "$path" = scalar ]; then few=1 many=3; else few=$lanes many=$((2 * lanes)); fi
    a=$(count "$plant" "$few" "$path")
    b=$(count "$plant" "$many" "$path")
    printf '%-10s %-7s %16d\n' "$plant" "$path" $(((b - a) / (many - few)))
  done
done
