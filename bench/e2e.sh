#!/usr/bin/env bash
# End-to-end benchmark on the 12 sample photos (1024x768), medians over RUNS
# runs in fresh workspaces:
#  1. `headfit run` (the one command users run): wall time of the whole run,
#     peak memory (max RSS, COLMAP's child processes included) and each
#     stage's own duration from its manifest.json;
#  2. every stage as a separate command (`headfit <stage> W --force`): wall
#     time and peak memory per stage, process start-up and model loading
#     included each time.
#
#   bash bench/e2e.sh [RUNS]        (default 3; HEADFIT=path/to/headfit,
#                                    HEADFIT_ARGS="--set k=v ..." for every call)
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-3}"
headfit="${HEADFIT:-build/headfit}"
photos="${PHOTOS:-sample_data/photos}"
read -r -a extra <<< "${HEADFIT_ARGS:-}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
stages=(ingest landmarks reconstruct calibrate fit report)

median() { sort -g | awk '{ a[NR] = $1 } END { print NR % 2 ? a[(NR + 1) / 2] : (a[NR / 2] + a[NR / 2 + 1]) / 2 }'; }
stage_duration() {  # manifest.json -> duration_s
  sed -n 's/.*"duration_s": *\([0-9.eE+-]*\).*/\1/p' "$1" | head -1
}

for r in $(seq "$runs"); do
  work="$tmp/run$r"
  /usr/bin/time -f "%e %M" -o "$tmp/run_time$r.txt" "$headfit" run "$photos" -o "$work" -q "${extra[@]}" > /dev/null
  for s in "${stages[@]}"; do
    echo "$s $(stage_duration "$work/$s/manifest.json")" >> "$tmp/run_stages.txt"
  done
  echo "headfit run $r/$runs done" >&2
done

echo "1. headfit run (one process), medians of $runs runs"
printf "%-12s %10s\n" "stage" "wall s"
own=0
for s in "${stages[@]}"; do
  t=$(awk -v s="$s" '$1 == s { print $2 }' "$tmp/run_stages.txt" | median)
  printf "%-12s %10.2f\n" "$s" "$t"
  [ "$s" = reconstruct ] || own=$(awk -v a="$own" -v b="$t" 'BEGIN { print a + b }')
done
total=$(cat "$tmp"/run_time*.txt | awk '{ print $1 }' | median)
peak=$(cat "$tmp"/run_time*.txt | awk '{ print $2 / 1024 }' | median)
printf "%-12s %10.2f   (peak %.1f MiB)\n" "total" "$total" "$peak"
awk -v own="$own" -v total="$total" 'BEGIN {
  printf "headfit own stages (all but reconstruct/COLMAP): %.2f s = %.1f%% of the run\n\n", own, 100 * own / total }'

for r in $(seq "$runs"); do
  work="$tmp/work$r"
  "$headfit" run "$photos" -o "$work" --to ingest -q "${extra[@]}" > /dev/null
  for s in "${stages[@]}"; do
    /usr/bin/time -f "$s %e %M" -a -o "$tmp/times.txt" "$headfit" "$s" "$work" --force -q "${extra[@]}" > /dev/null
  done
  echo "stage by stage $r/$runs done" >&2
done
echo "2. stage by stage (one process per stage), medians of $runs runs"
awk -v runs="$runs" '
  { t[$1] = t[$1] " " $2; m[$1] = m[$1] " " $3 }
  function median(list,   a, n, i, j, x) {
    n = split(list, a, " ")
    for (i = 2; i <= n; i++) { x = a[i]; for (j = i - 1; j >= 1 && a[j] > x; j--) a[j + 1] = a[j]; a[j + 1] = x }
    return n % 2 ? a[(n + 1) / 2] : (a[n / 2] + a[n / 2 + 1]) / 2
  }
  END {
    printf "%-12s %10s %12s\n", "stage", "wall s", "peak MiB"
    total = 0; own = 0; peak = 0
    split("ingest landmarks reconstruct calibrate fit report", names, " ")
    for (k = 1; k <= 6; k++) {
      s = names[k]; wt = median(t[s]); mem = median(m[s]) / 1024
      printf "%-12s %10.2f %12.1f\n", s, wt, mem
      total += wt; if (s != "reconstruct") own += wt; if (mem > peak) peak = mem
    }
    printf "%-12s %10.2f %12.1f\n", "total", total, peak
    printf "headfit own stages (all but reconstruct/COLMAP): %.2f s = %.1f%% of total\n", own, 100 * own / total
  }' "$tmp/times.txt"
