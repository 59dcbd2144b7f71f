#!/usr/bin/env bash
# The test command: installs what is missing, builds, runs the whole test suite through ctest.
# `.ci/run` calls exactly this. Usage: scripts/check.sh [ctest args...]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cmake --preset default
cmake --build --preset default
# Stale shared-memory segments of killed processes would slow discovery down.
fastdds shm clean >/dev/null 2>&1 || true
# ctest, and when it fails the tail of each failed test's output after its summary: a CI log cut
# to its head and tail still says why (scripts/lib/ctest_failures.py).
run_ctest() {
  local dir=$1
  shift
  local rc=0
  ctest "$@" || rc=$?
  if [ "$rc" -ne 0 ]; then python3 scripts/lib/ctest_failures.py "$dir" 30 || true; fi
  return "$rc"
}
# CSTR_CI_EXCLUDE=REGEX leaves matching tests out (e.g. '^NetFaults\.' where no netns can be made).
if [ -n "${CSTR_CI_EXCLUDE:-}" ]; then
  run_ctest build --preset default -E "$CSTR_CI_EXCLUDE" "$@"
else
  run_ctest build --preset default "$@"
fi

# Sanitizer step (docs/reliability.md, "Sanitizers"), on by default (CI runs it):
# CSTR_CHECK_SANITIZER=asan builds the core, the services and the tests with AddressSanitizer +
# UndefinedBehaviorSanitizer (preset asan, build-asan) and runs the unit tests, the fuzz corpus
# replays, the CLI tests and the integration tests of the control loop, hostile input, the
# supervisor and the kill -9 fault run (docs/reliability.md, "Sanitizers").
# CSTR_CHECK_SANITIZER=none skips it. The whole suite under ASan and TSan: docs/reliability.md.
sanitizer=${CSTR_CHECK_SANITIZER:-asan}
if [ "$sanitizer" = asan ]; then
  cmake --preset asan
  cmake --build --preset asan
  fastdds shm clean >/dev/null 2>&1 || true
  # The test preset sets ASAN_OPTIONS, LSAN_OPTIONS and UBSAN_OPTIONS (CMakePresets.json).
  # new_delete_type_mismatch=0 there: Fast DDS 2.9.1 itself deletes a StatisticsReaderImpl
  # through the wrong type (seen in every service at shutdown); everything else aborts the test.
  # mpc's long closed-loop studies and the 1,200-instance solver comparison run in the release
  # phase only: under ASan they took 15 min of CPU (a quarter of CI) to run again what the short
  # mpc tests (a setpoint step, the fall-back, the take-over, the bit-exact replay, the forecast)
  # run through the same controller and solver code. So do the three re-executions of a 400-sample
  # mpc record (40 s each under ASan, 0.3 s in release); the re-execution's own code runs under
  # ASan in the pid and cascade-smc ones.
  asan_long='^Mpc\.(MaximumYield(Holds|Loses)|IsOffsetFree|TheEconomicTarget|HoldsTheLowBranch|ComesBack|Reaches)|^QpSolver\.MatchesNlopt|^HistorianCore\.Reexecution.*Mpc'
  run_ctest build-asan --preset asan -L 'unit|fuzz|cli' -E "$asan_long"
  run_ctest build-asan --preset asan -L integration -R 'ControlLoop\.|BadInput\.Rogue|SupervisorTest\.|Faults\.Kill'
elif [ "$sanitizer" != none ]; then
  echo "check.sh: CSTR_CHECK_SANITIZER = '${sanitizer}' is unknown; allowed: asan, none" >&2
  exit 2
fi
