#!/usr/bin/env bash
# Long fault soak by one command: the fault-injection tests of tests/integration/test_faults.cpp
# for many cycles, every figure of every fault in one CSV, and a summary per fault kind
# (take-over time distribution, input bumps, fail-safe samples, samples missing in the historian).
#
#   scripts/fault_soak.sh [CYCLES] [BUILD_DIR]
#
# CYCLES (default 100): kill -9 / restart cycles of the controllers; the supervisor and the
# historian get CYCLES/2 each, interleaved in the same live run. The network tests (cut link,
# delay, loss in network namespaces; root or CAP_NET_ADMIN, else they skip) run CYCLES/10 times.
# BUILD_DIR (default build-rel) must hold the built services and cstr_integration_tests:
#   cmake -S . -B build-rel -DCMAKE_BUILD_TYPE=RelWithDebInfo
#   cmake --build build-rel -j2 --target cstr-plant cstr-controller cstr-supervisor cstr-historian cstr_integration_tests
# Output: BUILD_DIR/fault-soak-<time>/{faults.csv,summary.txt,*.log}. Exit status: that of the tests.
set -euo pipefail
cd "$(dirname "$0")/.."
cycles=${1:-100}
build=${2:-build-rel}
[[ "$cycles" =~ ^[0-9]+$ ]] && [ "$cycles" -ge 1 ] || { echo "fault_soak.sh: CYCLES = '$cycles' is not a positive integer" >&2; exit 2; }
tests=$build/bin/cstr_integration_tests
[ -x "$tests" ] || { echo "fault_soak.sh: $tests is missing; build it first (see the header of this script)" >&2; exit 2; }
out=$build/fault-soak-$(date +%Y%m%d-%H%M%S)
mkdir -p "$out"
report=$out/faults.csv
echo "kind,cycle,takeover_ms,bump,failsafe_samples,probe_missing,historian_missing" >"$report"
fastdds shm clean >/dev/null 2>&1 || true

status=0
start=$(date +%s)
CSTR_FAULT_CYCLES=$cycles CSTR_FAULT_REPORT=$(realpath "$report") \
  "$tests" --gtest_filter='Faults.KillAndRestartEveryServiceDuringALiveRun' 2>&1 | tee "$out/kill.log" || status=1
net_repeat=$(( cycles / 10 > 0 ? cycles / 10 : 1 ))
CSTR_FAULT_REPORT=$(realpath "$report") CSTR_NET_QOS_EXPERIMENT=1 \
  "$tests" --gtest_filter='NetFaults.*' --gtest_repeat="$net_repeat" 2>&1 | tee "$out/net.log" || status=1
end=$(date +%s)

python3 scripts/lib/fault_soak_summary.py "$report" "$((end - start))" | tee "$out/summary.txt"
echo "fault_soak.sh: report in $out"
exit $status
