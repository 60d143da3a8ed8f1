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
HARNESSES=(frame_decoder datagram bridge romeo_rx)
# the harnesses run FUZZ_JOBS at a time (default: one per core; each is one
# single-threaded process for FUZZ_SECONDS, so on 2 cores the four take
# 2 x FUZZ_SECONDS instead of 4 x), each on its own corpus; their lines print
# in the order above
FUZZ_JOBS="${FUZZ_JOBS:-$(nproc 2>/dev/null || echo 1)}"
for h in "${HARNESSES[@]}"; do
  # shellcheck disable=SC2086
  "$CXX_FUZZ" "${FLAGS[@]}" "$FW/tests/fuzz/fuzz_$h.cpp" "${LINK[@]}" ${SRC[$h]} -o "$OUT/fuzz_$h" &
done
for h in "${HARNESSES[@]}"; do wait -n || { echo "make fuzz: a harness did not build" >&2; exit 2; }; done
fuzz_one() {   # one harness for FUZZ_SECONDS; its verdict line into $OUT/fuzz_$1.result
  local h=$1 exe="$OUT/fuzz_$1" log="$OUT/fuzz_$1.log"
  mkdir -p "$OUT/corpus/$h"
  if ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
      "$exe" -max_total_time="$FUZZ_SECONDS" -artifact_prefix="$OUT/$h-" -print_final_stats=1 \
      "$OUT/corpus/$h" >"$log" 2>&1; then
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 || true)
    echo "fuzz_$h: ok, ${execs:-?} execs in ${FUZZ_SECONDS} s (${cov:-cov ?})" >"$OUT/fuzz_$h.result"
  else
    echo "FAILED" >"$OUT/fuzz_$h.result"
  fi
}
running=0
for h in "${HARNESSES[@]}"; do
  if [ "$running" -ge "$FUZZ_JOBS" ]; then wait -n || true; running=$((running - 1)); fi
  rm -f "$OUT/fuzz_$h.result"
  fuzz_one "$h" &
  running=$((running + 1))
done
wait
status=0
for h in "${HARNESSES[@]}"; do
  if [ "$(cat "$OUT/fuzz_$h.result" 2>/dev/null)" = FAILED ] || [ ! -s "$OUT/fuzz_$h.result" ]; then
    echo "fuzz_$h: FAILED (see $OUT/fuzz_$h.log)" >&2
    tail -30 "$OUT/fuzz_$h.log" >&2
    status=1
  else
    cat "$OUT/fuzz_$h.result"
  fi
done
exit $status
