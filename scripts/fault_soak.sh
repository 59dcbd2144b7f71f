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

python3 - "$report" "$((end - start))" <<'PY' | tee "$out/summary.txt"
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
print(f"fault soak: {len(rows)} faults in {sys.argv[2]} s")
kinds = {}
for r in rows:
    k = r["kind"].split("(")[0] if r["kind"].startswith("controller") else r["kind"]
    kinds.setdefault(k, []).append(r)
def q(v, p):
    v = sorted(v); return v[min(len(v) - 1, int(p * len(v)))]
print(f"{'kind':<34}{'n':>5}{'time min':>10}{'p50':>9}{'p90':>9}{'max':>9}{'|bump| max':>12}{'fail-safe':>11}{'hist. missing':>15}")
for k, rs in sorted(kinds.items()):
    t = [float(r["takeover_ms"]) for r in rs]
    b = [abs(float(r["bump"])) for r in rs]
    f = sum(int(r["failsafe_samples"]) for r in rs)
    hm = [int(r["historian_missing"]) for r in rs if int(r["historian_missing"]) >= 0]
    print(f"{k:<34}{len(rs):>5}{min(t):>10.1f}{q(t, .5):>9.1f}{q(t, .9):>9.1f}{max(t):>9.1f}{max(b):>12.2e}{f:>11}"
          f"{(str(sum(hm)) if hm else '-'):>15}")
print("time: controller = kill -9 to the first sample under the standby [ms]; supervisor/historian = restart to "
      "recovered; net.cut = cut to the first fail-safe sample. historian.missing: samples the historian lacks per "
      "downtime.")
PY
echo "fault_soak.sh: report in $out"
exit $status
