#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz with clang (ASan + UBSan, coverage in every library)
# in build-fuzz and runs each for a bounded time.
#
#   scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET ...]
#
# SECONDS_PER_TARGET defaults to 60; TARGETs default to all: controller_config qos_xml
# supervisor_request historian_row historian_file historian_time_window. New interesting inputs
# are kept in build-fuzz/fuzz-work/<target>/corpus; the seeds in tests/fuzz/corpus/<target>/ are
# read, not written. Every crash, leak or timeout is copied to tests/fuzz/corpus/<target>/ as a
# regression input (ctest replays those in every build: fuzz.<target>.corpus), so fix it, then
# keep it. Exit status 1 if any target found something.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
[ $# -gt 0 ] && shift
[[ "$secs" =~ ^[0-9]+$ ]] || { echo "fuzz.sh: SECONDS_PER_TARGET = '$secs' is not a number" >&2; exit 2; }
all=(controller_config qos_xml supervisor_request historian_row historian_file historian_time_window)
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=("${all[@]}")
command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ is not installed" >&2; exit 2; }

mkdir -p build-fuzz
cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ -DCSTR_FUZZ=ON \
  -DCSTR_SANITIZE=address,undefined,fuzzer-no-link >build-fuzz/configure.log 2>&1 ||
  { cat build-fuzz/configure.log; exit 1; }
cmake --build build-fuzz -j2 --target "${targets[@]/#/fuzz_}"

# Each target's limits: whole database files need larger inputs than the text parsers.
max_len() { case "$1" in historian_file) echo 262144 ;; qos_xml) echo 65536 ;; *) echo 4096 ;; esac; }
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
found=0
summary=()
for t in "${targets[@]}"; do
  work=build-fuzz/fuzz-work/$t
  mkdir -p "$work/corpus"
  seeds=tests/fuzz/corpus/$t
  echo "== fuzz_$t for ${secs}s"
  rc=0
  build-fuzz/bin/fuzz_"$t" -max_total_time="$secs" -max_len="$(max_len "$t")" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$work/" "$work/corpus" "$seeds" >"$work/log.txt" 2>&1 || rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$work/log.txt" | grep -o '[0-9]*$' || echo 0)
  cov=$(grep -o 'cov: [0-9]*' "$work/log.txt" | tail -1 | grep -o '[0-9]*' || echo 0)
  artifacts=$(find "$work" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'timeout-*' -o -name 'oom-*' \) | wc -l)
  if [ "$rc" -ne 0 ] || [ "$artifacts" -gt 0 ]; then
    found=1
    for a in "$work"/crash-* "$work"/leak-* "$work"/timeout-* "$work"/oom-*; do
      [ -f "$a" ] && cp "$a" "$seeds/" && echo "   kept $(basename "$a") in $seeds/ (fix it: ctest -R fuzz.$t replays it)"
    done
    grep -m3 -E 'ERROR|SUMMARY|runtime error|deadly signal|uncaught' "$work/log.txt" || true
  fi
  summary+=("$(printf '%-24s %10s execs  cov %6s  exit %3s  artifacts %s' "$t" "$execs" "$cov" "$rc" "$artifacts")")
done
printf '%s\n' "== fuzz.sh: ${secs}s per target" "${summary[@]}"
exit $found
