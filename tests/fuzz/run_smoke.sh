#!/usr/bin/env bash
# Builds the .fvb reader fuzz target with clang's libFuzzer (when clang is installed) and runs
# a short, deterministic smoke pass (fixed seed, fixed number of runs) seeded with real .fvb
# files. Usage: run_smoke.sh FATHOM_EXE [RUNS]. For open-ended fuzzing run the built target by
# hand with -max_total_time.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
fathom=$1
runs=${2:-20000}
if ! command -v clang++ >/dev/null; then
  echo "fuzz smoke: clang++ not installed; skipped"
  exit 0
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The AVX2 inverse is the one file with its own ISA flag, as in the CMake build. Clang ignores
# the GCC target pragma of block_decode.cpp, so its "BMI2" decoder is baseline code here.
clang++ -std=c++20 -O1 -g -DFATHOM_FUZZING -fsanitize=fuzzer-no-link,address,undefined -mavx2 \
  -I"$root/core/include" -I"$root/codec/include" -c "$root/codec/src/wavelet_avx2.cpp" \
  -o "$work/wavelet_avx2.o"
clang++ -std=c++20 -O1 -g -DFATHOM_FUZZING -fsanitize=fuzzer,address,undefined -Wno-unknown-pragmas \
  -I"$root/core/include" -I"$root/codec/include" "$root/tests/fuzz/fvb_reader_fuzz.cpp" \
  "$root"/codec/src/{wavelet,block_codec,block_decode,cpu,crc32c,fvb_index,fvb_reader}.cpp "$work/wavelet_avx2.o" \
  "$root"/core/src/{error,isa,math,volume,parallel,huge_pages}.cpp -ltbb -lz -o "$work/fuzz"
mkdir -p "$work/corpus"
"$fathom" phantom --dims 20,18,40 --spacing 20,20,45 -o "$work/p.nrrd" >/dev/null
"$fathom" pack "$work/p.nrrd" -o "$work/corpus/lossless.fvb" >/dev/null
"$fathom" pack "$work/p.nrrd" -o "$work/corpus/lossy.fvb" --lossy --max-error 20 >/dev/null
TMPDIR="$work" "$work/fuzz" -seed=1 -runs="$runs" -max_len=65536 -timeout=10 -rss_limit_mb=2048 \
  "$work/corpus" 2>"$work/log" || { tail -40 "$work/log"; exit 1; }
grep -E "^#[0-9]+.*DONE|Done [0-9]+ runs" "$work/log" | tail -1
echo "fuzz smoke: no crash in $runs runs"
