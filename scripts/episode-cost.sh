#!/usr/bin/env bash
# Instructions per 20 s episode of the tuner's path (table-fed), on the paper's plant and the
# realistic one, counted by valgrind's callgrind: a count that is the same on a busy machine,
# unlike a time. One and three episodes are counted, so the start-up cancels out.
#   scripts/episode-cost.sh
set -euo pipefail
cd "$(dirname "$0")/.."
command -v valgrind >/dev/null || scripts/setup.sh valgrind
cargo build --release --locked -q -p cdpr-model --example episodes
bin=target/release/examples/episodes
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$bin" "$1" "$2" 2>&1 |
    sed -n 's/.*I *refs: *//p' | tr -d ,
}
printf '%-10s %16s\n' plant "instr/episode"
for plant in paper realistic; do
  one=$(count "$plant" 1)
  three=$(count "$plant" 3)
  printf '%-10s %16d\n' "$plant" $(((three - one) / 2))
done
