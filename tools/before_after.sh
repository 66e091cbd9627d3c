#!/usr/bin/env bash
# Two builds of sunsky measured in one run on one machine, taking turns: the loop's budgets
# (`sunsky bench`: its within-run ratios and counts), the evaluation against the path tracer
# (`sunsky eval --path-traced`: its results compared value by value) and photo mode's wall time
# (`insert --photo`, `estimate --photo --sky auto` and `estimate --photo --sun-search refine`,
# each run in turn).
#
#   tools/before_after.sh OLD_BIN NEW_BIN PATH_TRACED_DIR OUT [ROUNDS]
#
# PATH_TRACED_DIR: what ci/path-traced-references made. OUT: logs, reports and timings.
# Run it on an otherwise idle machine; every figure it prints names the binary it came from.
set -euo pipefail
old=${1:?usage: tools/before_after.sh OLD_BIN NEW_BIN PATH_TRACED_DIR OUT [ROUNDS]}
new=${2:?}
pt=${3:?}
out=${4:?}
rounds=${5:-10}
cd "$(dirname "$0")/.."
mkdir -p "$out"
export SUNSKY_DEVICE="${SUNSKY_DEVICE-llvmpipe}"
bins=(old new)
declare -A path=([old]="$old" [new]="$new")
stamp() { date +%H:%M:%S; }

echo "== $(stamp) photo mode's wall time (three turns each, alternating)"
for turn in 1 2 3; do
  for b in "${bins[@]}"; do
    for job in insert estimate sun-search; do
      log="$out/photo-$job-$b-$turn.log"
      start=$(date +%s.%N)
      case $job in
        insert) "${path[$b]}" insert scenes/wall_holes.toml --photo "$pt/wall_holes/photo.exr" \
                  --truth "$pt/wall_holes/photo_object.exr" --out "$out/insert-$b-$turn" --json >"$log" 2>&1 || true ;;
        estimate) "${path[$b]}" estimate scenes/wall_holes.toml --photo "$pt/wall_holes/photo.exr" \
                  --sky auto --json >"$log" 2>&1 || true ;;
        sun-search) "${path[$b]}" estimate scenes/wall_holes.toml --photo "$pt/wall_holes/photo.exr" \
                  --sun-search refine --json >"$log" 2>&1 || true ;;
      esac
      end=$(date +%s.%N)
      printf '%s %s %s %.2f\n' "$job" "$b" "$turn" "$(echo "$end - $start" | bc)" | tee -a "$out/photo-times.txt"
    done
  done
done

echo "== $(stamp) sunsky bench --rounds $rounds (alternating)"
for b in "${bins[@]}"; do
  "${path[$b]}" bench --rounds "$rounds" --json >"$out/bench-$b.json" 2>"$out/bench-$b.log" || true
  "${path[$b]}" bench --rounds 5 --width 320 --height 240 --bounces 2 --json >"$out/bench-bounces-$b.json" \
    2>"$out/bench-bounces-$b.log" || true
done

echo "== $(stamp) sunsky eval --path-traced (alternating)"
for b in "${bins[@]}"; do
  "${path[$b]}" eval --path-traced "$pt" --path-traced-only --quiet --out "$out/eval-$b" >"$out/eval-$b.log" 2>&1 || true
done
echo "== $(stamp) done: $out"
