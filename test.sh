#!/usr/bin/env bash
# Builds and runs fathom's whole test suite twice: a Release build, then an ASan+UBSan build.
# Installs missing Debian packages first. Idempotent.
set -euo pipefail
cd "$(dirname "$0")"
.ci/install-deps.sh

jobs=${FATHOM_JOBS:-$(nproc)}

echo "== Release build =="
cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build/release -j "$jobs"
(cd build/release && ctest --output-on-failure -j "$jobs")

echo "== Sanitizer build (ASan + UBSan) =="
cmake -S . -B build/sanitize -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DFATHOM_SANITIZE=ON \
  -DFATHOM_BUILD_BENCH=OFF >/dev/null
cmake --build build/sanitize -j "$jobs"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
export LSAN_OPTIONS=${LSAN_OPTIONS:-suppressions=$(pwd)/.ci/lsan.supp}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
log=build/sanitize/ctest-output.log
if ! (cd build/sanitize && ctest --output-on-failure -j "$jobs") 2>&1 | tee "$log"; then
  # LeakSanitizer's own stop-the-world tracer now and then crashes at a process's exit
  # ("Tracer caught signal 11 ... LeakSanitizer has encountered a fatal error"; upstream
  # google/sanitizers#1353). That is not a finding, so when it is in the log the failed tests
  # run once more; any real failure fails again.
  grep -q "LeakSanitizer has encountered a fatal error" "$log" || exit 1
  echo "LeakSanitizer's tracer crashed (google/sanitizers#1353): rerunning the failed tests once"
  (cd build/sanitize && ctest --output-on-failure --rerun-failed)
fi

echo "== Fuzz smoke passes of the .fvb reader and the TF JSON parser (libFuzzer) =="
tests/fuzz/run_smoke.sh build/release/cli/fathom "${FATHOM_FUZZ_RUNS:-20000}"
echo "all tests passed in both builds"
