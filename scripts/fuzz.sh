#!/usr/bin/env bash
# Builds the libFuzzer targets with clang + ASan + UBSan and runs each for a
# given time on its seed corpus (fuzz/corpus/<name>/, kept in the repository;
# inputs that once crashed are added there as regression seeds).
#
#   bash scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
shift || true
build=build-fuzz
CC=clang CXX=clang++ cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DHEADFIT_FUZZ=ON -DHEADFIT_BUILD_TESTS=OFF \
  -DCMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  mapfile -t targets < <(sed -n 's/^headfit_add_fuzzer(\(fuzz_[a-z_0-9]*\) .*/\1/p' fuzz/CMakeLists.txt)
fi
cmake --build "$build" -j "$(nproc)" --target "${targets[@]}"
for t in "${targets[@]}"; do
  corpus="fuzz/corpus/${t#fuzz_}"
  work="$build/corpus/${t#fuzz_}"
  mkdir -p "$work" "$build/crashes"
  echo "== $t for ${seconds}s (seeds: $corpus)"
  "$build/fuzz/$t" -max_total_time="$seconds" -artifact_prefix="$build/crashes/$t-" \
    -print_final_stats=1 "$work" "$corpus"
done
