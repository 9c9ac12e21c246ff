#!/usr/bin/env bash
# Which of two revisions runs the tuner's path faster, measured so that the machine's drift
# cancels: both builds of the `episodes` example run at the same time, one on each core, and
# swap cores every round. On this shared machine two criterion runs minutes apart differ by
# +-15% on unchanged code; a pair run side by side does not drift apart.
#   scripts/episode-ab.sh OLD NEW [paper|realistic] [EPISODES] [ROUNDS]
# OLD and NEW are git revisions (NEW may be "work": the working tree). Prints each round's
# microseconds per episode (lanes path, AVX-512 where the processor has it), the medians, and
# the median of the rounds' NEW/OLD ratios (each from one round, so a slow minute cancels).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -lt 2 ]; then
  echo "usage: scripts/episode-ab.sh OLD NEW [paper|realistic] [EPISODES] [ROUNDS]" >&2
  exit 2
fi
old=$1 new=$2 plant=${3:-paper} episodes=${4:-640} rounds=${5:-8}
case "$plant" in paper | realistic) ;; *)
  echo "episode-ab: plant '$plant': paper or realistic" >&2
  exit 2
  ;;
esac
[ "$(nproc)" -ge 2 ] || { echo "episode-ab: needs two cores" >&2; exit 1; }
tmp=$(mktemp -d)
cleanup() {
  for tree in "$tmp"/tree-*; do
    [ -d "$tree" ] && git worktree remove --force "$tree" >/dev/null 2>&1 || true
  done
  rm -rf "$tmp"
}
trap cleanup EXIT
# One target directory for both builds: the dependencies are compiled once.
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$PWD/target/ab}
build() { # revision, name
  local src=$PWD
  if [ "$1" != work ]; then
    git rev-parse --verify -q "$1^{commit}" >/dev/null || {
      echo "episode-ab: '$1' is no revision" >&2
      exit 2
    }
    src=$tmp/tree-$2
    git worktree add -q --detach "$src" "$1"
  fi
  (cd "$src" && cargo build --release --locked -q -p cdpr-model --example episodes)
  cp "$CARGO_TARGET_DIR/release/examples/episodes" "$tmp/$2"
}
build "$old" old
build "$new" new
run() { # binary, core
  local start end
  start=$(date +%s%N)
  taskset -c "$2" "$tmp/$1" "$plant" "$episodes" lanes >/dev/null
  end=$(date +%s%N)
  echo "$1 $(((end - start) / 1000 / episodes))"
}
for round in $(seq "$rounds"); do
  a=$((round % 2))
  run old $a >"$tmp/r-old" &
  run new $((1 - a)) >"$tmp/r-new" &
  wait
  cat "$tmp/r-old" "$tmp/r-new"
done | awk -v plant="$plant" '
  { us[$1] = us[$1] " " $2; n[$1]++; v[$1, n[$1]] = $2 }
  $1 == "new" { n["ratio"]++; v["ratio", n["ratio"]] = $2 / v["old", n["old"]] }
  function median(k,   i, j, t, m) {
    m = n[k]
    for (i = 1; i <= m; i++) s[i] = v[k, i]
    for (i = 1; i <= m; i++) for (j = i + 1; j <= m; j++) if (s[j] < s[i]) { t = s[i]; s[i] = s[j]; s[j] = t }
    return m % 2 ? s[(m + 1) / 2] : (s[m / 2] + s[m / 2 + 1]) / 2
  }
  END {
    printf "%s plant, microseconds per episode, one per round:\n", plant
    printf "  old:%s  median %d\n", us["old"], median("old")
    printf "  new:%s  median %d\n", us["new"], median("new")
    printf "  new / old: %.3f (median of the rounds)\n", median("ratio")
  }'
