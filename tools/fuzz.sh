#!/usr/bin/env bash
# Build and run the libFuzzer harnesses of firmware/tests/fuzz (`make fuzz`).
# Each harness is built with clang's -fsanitize=fuzzer,address,undefined and
# runs for FUZZ_SECONDS (default 20) on its corpus under build/fuzz/corpus/
# (kept between runs, so a long run goes on where the last one stopped).
# Exits non-zero when a harness finds a crash, a sanitizer report or an
# assertion (the failing input is left in build/fuzz/). Prints the exec
# count of each harness. Needs clang with libFuzzer (Debian: apt-get install
# clang-14 libclang-rt-14-dev); not part of `make test`.
set -euo pipefail
cd "$(dirname "$0")/.."
FUZZ_SECONDS="${FUZZ_SECONDS:-20}"
CXX_FUZZ="${CXX_FUZZ:-}"
if [ -z "$CXX_FUZZ" ]; then
  for c in clang++ clang++-19 clang++-16 clang++-15 clang++-14; do
    if command -v "$c" >/dev/null 2>&1; then CXX_FUZZ="$c"; break; fi
  done
fi
if [ -z "$CXX_FUZZ" ]; then
  echo "make fuzz: no clang++ found; install it (Debian: apt-get install clang-14 libclang-rt-14-dev)" >&2
  exit 2
fi
FW=firmware
OUT=build/fuzz
mkdir -p "$OUT"
FLAGS=(-std=c++11 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
       -DRTOD_NATIVE -I"$FW/rtod_link/src" -I"$FW/romeo_ble" -I"$FW/huzzah32")
LINK=("$FW/rtod_link/src/rtod_link.cpp" "$FW/rtod_link/src/rtod_auth.cpp")
declare -A SRC=(
  [frame_decoder]=""
  [datagram]=""
  [bridge]="$FW/huzzah32/bridge.cpp"
  [romeo_rx]="$FW/romeo_ble/drive.cpp"
)
status=0
for h in frame_decoder datagram bridge romeo_rx; do
  exe="$OUT/fuzz_$h"
  # shellcheck disable=SC2086
  "$CXX_FUZZ" "${FLAGS[@]}" "$FW/tests/fuzz/fuzz_$h.cpp" "${LINK[@]}" ${SRC[$h]} -o "$exe"
  mkdir -p "$OUT/corpus/$h"
  log="$OUT/fuzz_$h.log"
  if ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
      "$exe" -max_total_time="$FUZZ_SECONDS" -artifact_prefix="$OUT/$h-" -print_final_stats=1 \
      "$OUT/corpus/$h" >"$log" 2>&1; then
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 || true)
    echo "fuzz_$h: ok, ${execs:-?} execs in ${FUZZ_SECONDS} s (${cov:-cov ?})"
  else
    echo "fuzz_$h: FAILED (see $log)" >&2
    tail -30 "$log" >&2
    status=1
  fi
done
exit $status
