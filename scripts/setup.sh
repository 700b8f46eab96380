#!/usr/bin/env bash
# headfit set-up: installs the Debian packages (scripts/packages.txt), builds,
# and then does one job. Idempotent: installed packages and an existing build
# are reused.
#
#   bash scripts/setup.sh sample   # install + build + run on sample_data/photos
#   bash scripts/setup.sh test     # install + build + run the default tests,
#                                  # then the sanitizer job below
#   bash scripts/setup.sh sanitize # install + build the unit tests with ASan +
#                                  # UBSan in build-asan/ and run them (label unit)
#   bash scripts/setup.sh test-all # ... including the slow tests
#   bash scripts/setup.sh build    # install + build only
#
# Environment: BUILD_DIR (default build), ASAN_BUILD_DIR (default build-asan),
# JOBS (default nproc),
# WORK_DIR for `sample` (default work/sample), CMAKE_ARGS (extra flags).
set -euo pipefail

cd "$(dirname "$0")/.."
job="${1:-build}"
build_dir="${BUILD_DIR:-build}"
jobs="${JOBS:-$(nproc)}"

install_packages() {
  mapfile -t packages < <(sed -e 's/#.*//' -e '/^\s*$/d' scripts/packages.txt)
  local missing=()
  for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" ||
      missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    echo "setup: all ${#packages[@]} Debian packages present"
    return
  fi
  echo "setup: installing ${#missing[@]} Debian package(s): ${missing[*]}"
  local sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -q
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
}

build() {
  # shellcheck disable=SC2086
  cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release ${CMAKE_ARGS:-}
  cmake --build "$build_dir" -j "$jobs"
}

# The unit tests (only their targets, not the CLI, bench or e2e) built with
# AddressSanitizer + UndefinedBehaviorSanitizer at -O1, run once; any
# report (memory error, leak, undefined behaviour) fails the job. A separate
# build dir, so the normal build stays optimised. clang, because it compiles
# this over 2x faster than GCC (fitting/fit.cc: 7 s vs 17 s of CPU) and its
# UBSan also checks float-to-int overflow. Line tables only (-g1) are enough
# for the reports' file:line stacks and save about a fifth of the build.
sanitize() {
  local dir="${ASAN_BUILD_DIR:-build-asan}"
  # Also for the build: gtest discovery runs the instrumented test binaries.
  # (Reports are symbolised by llvm-symbolizer, package llvm.)
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:check_initialization_order=1"
  export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1"
  export LSAN_OPTIONS="suppressions=$PWD/scripts/lsan.supp:print_suppressions=0"
  # shellcheck disable=SC2086
  CC=clang CXX=clang++ cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" -DHEADFIT_SANITIZE=ON \
    ${CMAKE_ARGS:-}
  cmake --build "$dir" -j "$jobs" --target headfit_unit_tests
  ctest --test-dir "$dir" --output-on-failure -j "$jobs" -L unit
}

case "$job" in
  build)
    install_packages
    build
    ;;
  sample)
    install_packages
    build
    work="${WORK_DIR:-work/sample}"
    "$build_dir/headfit" run sample_data/photos -o "$work"
    echo "setup: results in $work (report: $work/report/index.html)"
    ;;
  test)
    install_packages
    build
    ctest --test-dir "$build_dir" --output-on-failure -j "$jobs" -LE slow
    sanitize
    ;;
  sanitize)
    install_packages
    sanitize
    ;;
  test-all)
    install_packages
    build
    ctest --test-dir "$build_dir" --output-on-failure -j "$jobs"
    ;;
  *)
    echo "usage: bash scripts/setup.sh [build|sample|test|test-all|sanitize]" >&2
    exit 2
    ;;
esac
