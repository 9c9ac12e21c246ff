#!/usr/bin/env bash
# Where the instructions of the tuner's episodes go, source line by source line: valgrind's
# callgrind over one lane group (cdpr_model::batch::LANES episodes, the AVX2 path) or one
# scalar episode, annotated by callgrind_annotate. A line that runs far more instructions than
# its arithmetic asks is where the compiler's code went astray (CHANGELOG.md's lab notebook, "The step
# without AVX-512": an address chosen per element, a closure left as a call). Counts, not
# times: the same on a busy machine.
#   scripts/episode-lines.sh [paper|realistic] [lanes|scalar] [LINES]
# Prints the LINES (default 40) costliest lines, in instructions per episode. The counts
# include the run's start-up (the waypoint table, divided among the episodes; for a figure
# per episode without it, scripts/episode-cost.sh), and leave out code inlined from the
# standard library (`mul_add`, `clamp`, iterators: its sources are not on the machine), which
# the totals per file at the top of callgrind_annotate's report count.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib.sh
usage="usage: scripts/episode-lines.sh [paper|realistic] [lanes|scalar] [LINES]"
[ $# -le 3 ] || {
  echo "$usage" >&2
  exit 2
}
plant=${1:-paper} path=${2:-lanes} top=${3:-40}
case "$plant" in paper | realistic) ;; *)
  echo "episode-lines: plant '$plant': paper or realistic" >&2
  exit 2
  ;;
esac
case "$path" in lanes | scalar) ;; *)
  echo "episode-lines: path '$path': lanes or scalar" >&2
  exit 2
  ;;
esac
[[ "$top" =~ ^[1-9][0-9]*$ ]] || {
  echo "episode-lines: LINES '$top': a positive whole number" >&2
  exit 2
}
command -v valgrind >/dev/null || scripts/setup.sh valgrind
cargo build --release --locked -q -p cdpr-model --example episodes
if [ "$path" = lanes ]; then
  episodes=$(batch_lanes)
else
  episodes=1
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if ! valgrind --tool=callgrind --dump-instr=yes --callgrind-out-file="$tmp/out" \
  target/release/examples/episodes "$plant" "$episodes" "$path" >/dev/null 2>"$tmp/log"; then
  echo "episode-lines: valgrind failed:" >&2
  cat "$tmp/log" >&2
  exit 1
fi
if ! callgrind_annotate --auto=yes --show-percs=no "$tmp/out" >"$tmp/annotated" 2>"$tmp/log"; then
  echo "episode-lines: callgrind_annotate failed:" >&2
  cat "$tmp/log" >&2
  exit 1
fi
printf '%14s  %s\n' "instr/episode" "source line ($plant, $path, $episodes episodes)"
# The annotated sources: a file's lines start at 1, "-- line N" starts a later chunk at line
# N, each source line reads "count  code" ("." for none); a call under a line ("=>") is not a
# line of its own. sed, not head: head would leave sort writing to a closed pipe.
awk -v n="$episodes" -v root="$PWD/" '
  /^-- Auto-annotated source: / { file = $4; sub("^" root, "", file); line = 1; next }
  /^-- line [0-9]+ -/ { line = $3; next }
  file != "" && /^ *([0-9][0-9,]*|\.)  / {
    if ($2 == "=>") next
    count = $1
    code = $0; sub(/^ *([0-9][0-9,]*|\.)  /, "", code); sub(/^ +/, "", code)
    if (code ~ /^(events annotated|<counts for|<bogus line|[0-9]+% of events)/) next
    if (count != ".") { gsub(",", "", count); printf "%14.0f  %s:%d  %s\n", count / n, file, line, code }
    line++
  }' "$tmp/annotated" |
  sort -rn | sed -n "1,${top}p"
