#!/usr/bin/env bash
# End-to-end benchmark: wall time and peak memory (max RSS, COLMAP's child
# processes included) of each stage on the 12 sample photos (1024x768),
# medians over RUNS runs in fresh workspaces.
#
#   bash bench/e2e.sh [RUNS]        (default 3; HEADFIT=path/to/headfit)
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-3}"
headfit="${HEADFIT:-build/headfit}"
photos="${PHOTOS:-sample_data/photos}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
stages=(ingest landmarks reconstruct calibrate fit report)
for r in $(seq "$runs"); do
  work="$tmp/work$r"
  "$headfit" run "$photos" -o "$work" --to ingest -q > /dev/null
  for s in "${stages[@]}"; do
    /usr/bin/time -f "$s %e %M" -a -o "$tmp/times.txt" "$headfit" "$s" "$work" --force -q > /dev/null
  done
  echo "run $r/$runs done" >&2
done
awk -v runs="$runs" '
  { t[$1] = t[$1] " " $2; m[$1] = m[$1] " " $3; order[$1] = NR <= 6 ? NR : order[$1] }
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
    printf "headfit own stages (all but reconstruct/COLMAP): %.2f s = %.1f%% of total; medians of %d runs\n", own, 100 * own / total, runs
  }' "$tmp/times.txt"
