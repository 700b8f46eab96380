#!/usr/bin/env bash
# Builds the libFuzzer targets with clang + ASan + UBSan and runs each for a
# given time on its seed corpus (fuzz/corpus/<name>/, kept in the repository;
# inputs that once crashed are added there as regression seeds), with the
# token dictionary fuzz/dict/<name>.dict when there is one. When
# ../shared/data/lad exists, its .llm / .xml files (linked from
# build-fuzz/shared-seeds/, never copied into the repository) are run once
# first; with FUZZ_SHARED_SEEDS=1 they are also mutated (10x fewer execs/s:
# the files are 0.35-1.7 MB).
#
#   bash scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]
#
# Environment: JOBS (build parallelism, default nproc), FUZZ_SHARED_SEEDS.
# Exits non-zero if any target found a crash (inputs in build-fuzz/crashes/).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
shift || true
build=build-fuzz
jobs="${JOBS:-$(nproc)}"
CC=clang CXX=clang++ cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DHEADFIT_FUZZ=ON -DHEADFIT_BUILD_TESTS=OFF \
  -DCMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  mapfile -t targets < <(sed -n 's/^headfit_add_fuzzer(\(fuzz_[a-z_0-9]*\) .*/\1/p' fuzz/CMakeLists.txt)
fi
cmake --build "$build" -j "$jobs" --target "${targets[@]}"

# Extra seeds from the real LAD files, by target (name -> glob).
shared_lad=../shared/data/lad
declare -A shared_globs=([llm]="*.llm" [lad_xml]="*.xml" [tga]="*.tga")

failed=()
for t in "${targets[@]}"; do
  name="${t#fuzz_}"
  corpus="fuzz/corpus/$name"
  work="$build/corpus/$name"
  mkdir -p "$work" "$build/crashes"
  dirs=("$work" "$corpus")
  # -timeout: an input taking 10 s is a hang; -malloc_limit_mb: no reader may
  # allocate far beyond its input (the largest seed is 1.7 MB).
  flags=(-timeout=10 -malloc_limit_mb=512 -artifact_prefix="$build/crashes/$t-")
  [ -f "fuzz/dict/$name.dict" ] && flags+=(-dict="fuzz/dict/$name.dict")
  glob="${shared_globs[$name]:-}"
  if [ -n "$glob" ] && [ -d "$shared_lad" ]; then
    seeds="$build/shared-seeds/$name"
    mkdir -p "$seeds"
    for f in "$shared_lad"/$glob; do
      [ -e "$f" ] && ln -sf "$(realpath "$f")" "$seeds/"
    done
    echo "== $t on the real files in $shared_lad ($glob)"
    # Files as arguments run once each, whole (a corpus folder would cut them to 1 MB).
    "$build/fuzz/$t" "${flags[@]}" "$seeds"/* || { failed+=("$t"); continue; }
    [ "${FUZZ_SHARED_SEEDS:-0}" = 1 ] && dirs+=("$seeds")
  fi
  echo "== $t for ${seconds}s (seeds: ${dirs[*]:1})"
  if ! "$build/fuzz/$t" "${flags[@]}" -max_total_time="$seconds" -print_final_stats=1 \
      "${dirs[@]}"; then
    failed+=("$t")
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzz: crashes in ${failed[*]} (inputs in $build/crashes/)" >&2
  exit 1
fi
