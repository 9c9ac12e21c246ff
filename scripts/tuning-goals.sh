#!/usr/bin/env bash
# The tuner's speed goals sampled over a while, since this machine's speed swings within an
# hour: ROUNDS rounds (default 12), each the paper's full budget twice on 2 threads and then
# criterion's group `tuner_path` on one core (scalar and lanes in the same run); then the
# paper's budget on one thread and the realistic full budget (5 realisations). Prints each
# run as it ends and, at the end, best, median and worst of each figure, per episode for
# criterion, and whether every gains file of the paper's budget was the same.
#   scripts/tuning-goals.sh [ROUNDS]
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${1:-12}"
case "$rounds" in '' | *[!0-9]* | 0) echo "tuning-goals.sh: ROUNDS must be a whole number above 0, not '$rounds'" >&2; exit 2 ;; esac
scripts/setup.sh
cargo build --release --locked -q -p tuner-proc
cargo bench --locked -q -p cdpr-model --bench episode --no-run 2>/dev/null
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
tuner=target/release/tuner-proc
"$tuner" print-config --paper > "$work/paper.toml"
log="$work/runs.tsv"

# timed NAME ARGS...: runs the tuner, appends "NAME<TAB>wall s<TAB>gains md5" to the log.
timed() {
  local name=$1 t0 t1
  shift
  t0=$(date +%s%N)
  "$tuner" tune "$@" --out "$work/gains.toml" > /dev/null 2> "$work/tune.err" ||
    { echo "tuning-goals.sh: tune $* failed:" >&2; cat "$work/tune.err" >&2; exit 1; }
  t1=$(date +%s%N)
  printf '%s\t%s\t%s\n' "$name" "$(awk -v ns=$((t1 - t0)) 'BEGIN { printf "%.2f", ns / 1e9 }')" "$(md5sum < "$work/gains.toml" | cut -c1-32)" | tee -a "$log"
}

for r in $(seq "$rounds"); do
  timed paper_budget --config "$work/paper.toml" --seed 7 --threads 2
  timed paper_budget --config "$work/paper.toml" --seed 7 --threads 2
  taskset -c 1 cargo bench --locked -q -p cdpr-model --bench episode -- tuner_path > /dev/null 2>&1
  for est in target/criterion/tuner_path/*/new/estimates.json; do
    name=$(basename "$(dirname "$(dirname "$est")")")
    # The group's median in ns for a batch of x<N> episodes, as ms per episode.
    ms=$(python3 -c 'import json,sys; e=json.load(open(sys.argv[1])); print("%.4f" % (e["median"]["point_estimate"] / 1e6 / int(sys.argv[2])))' "$est" "${name##*_x}")
    printf 'criterion_%s\t%s\t-\n' "$name" "$ms" | tee -a "$log"
  done
done
timed paper_budget_1_thread --config "$work/paper.toml" --seed 7 --threads 1
timed realistic_full_budget --realisations 5 --saturation-penalty 1 --seed 7 --threads 2

python3 - "$log" <<'PY'
import statistics, sys
rows = [line.rstrip("\n").split("\t") for line in open(sys.argv[1])]
by = {}
for name, value, md5 in rows:
    by.setdefault(name, []).append((float(value), md5))
print(f"\n{'figure (criterion: per episode)':32} {'runs':>4} {'best':>9} {'median':>9} {'worst':>9}")
for name, vs in by.items():
    xs = [v for v, _ in vs]
    unit = "s" if "budget" in name else "ms"
    best, median, worst = (f"{x:.3f} {unit}" for x in (min(xs), statistics.median(xs), max(xs)))
    print(f"{name:32} {len(xs):4} {best:>9} {median:>9} {worst:>9}")
paper = {m for n, vs in by.items() if n.startswith("paper_budget") for _, m in vs}
print(f"paper's budget gains files: {'all the same' if len(paper) == 1 else 'DIFFER'} ({', '.join(sorted(m[:8] for m in paper))})")
PY
