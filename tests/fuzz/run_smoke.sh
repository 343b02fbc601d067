#!/usr/bin/env bash
# Builds the libFuzzer targets of the parsers of untrusted bytes with clang (when it is
# installed): the .fvb reader and the transfer-function JSON parser. Runs a short,
# deterministic smoke pass of each (fixed seed, fixed number of runs), seeded with real .fvb
# files and with TF files of every kind. Usage: run_smoke.sh FATHOM_EXE [RUNS]. For
# open-ended fuzzing run a built target by hand with -max_total_time (and, for the TF target,
# -dict=tests/fuzz/tf_json.dict).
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
  "$root"/core/src/{error,isa,math,volume,parallel,huge_pages}.cpp -ltbb -lz -ldeflate -o "$work/fuzz"
mkdir -p "$work/corpus"
"$fathom" phantom --dims 20,18,40 --spacing 20,20,45 -o "$work/p.nrrd" >/dev/null
"$fathom" pack "$work/p.nrrd" -o "$work/corpus/lossless.fvb" >/dev/null
"$fathom" pack "$work/p.nrrd" -o "$work/corpus/lossy.fvb" --lossy --max-error 20 >/dev/null
TMPDIR="$work" "$work/fuzz" -seed=1 -runs="$runs" -max_len=65536 -timeout=10 -rss_limit_mb=2048 \
  "$work/corpus" 2>"$work/log" || { tail -40 "$work/log"; exit 1; }
grep -E "^#[0-9]+.*DONE|Done [0-9]+ runs" "$work/log" | tail -1
echo "fuzz smoke (.fvb reader): no crash in $runs runs"

clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -I"$root/core/include" \
  "$root/tests/fuzz/tf_json_fuzz.cpp" "$root"/core/src/{transfer_function,color,error,math}.cpp \
  -o "$work/tf_fuzz"
mkdir -p "$work/tf_corpus"
cat >"$work/tf_corpus/components.json" <<'JSON'
{"name": "bone and vessels", "description": "free text", "reference_step_mm": 1.0,
 "components": [{"type": "ramp", "from": 200, "to": 700, "alpha": 0.8, "color": [1, 1, 1]},
  {"type": "trapezoid", "lo": 150, "top_lo": 250, "top_hi": 450, "hi": 600, "alpha": 0.5,
   "color": "#d03020"}],
 "points": [{"value": -1000, "color": [0, 0, 0], "alpha": 0}]}
JSON
cat >"$work/tf_corpus/points.json" <<'JSON'
{"name": "p", "reference_step_mm": 0.5, "points": [{"value": 0, "alpha": 0},
 {"value": 10, "alpha": 1, "color": "#ff00aa"}, {"value": 10, "alpha": 0.2}]}
JSON
cat >"$work/tf_corpus/falling.json" <<'JSON'
{"components": [{"type": "ramp", "from": 100, "to": 0, "alpha": 0.6},
 {"type": "ramp", "from": 50, "to": 60, "alpha": 1, "color": [0.2, 0.9, 0.1]},
 {"type": "trapezoid", "lo": 0, "top_lo": 0, "top_hi": 30, "hi": 30, "alpha": 0.9}]}
JSON
"$work/tf_fuzz" -seed=1 -runs="$runs" -max_len=4096 -timeout=10 -rss_limit_mb=2048 \
  -dict="$root/tests/fuzz/tf_json.dict" "$work/tf_corpus" 2>"$work/tf_log" ||
  { tail -40 "$work/tf_log"; exit 1; }
grep -E "Done [0-9]+ runs" "$work/tf_log" | tail -1
echo "fuzz smoke (TF JSON): no crash and no broken property in $runs runs"
