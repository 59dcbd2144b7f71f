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
# CSTR_CI_EXCLUDE=REGEX leaves matching tests out (e.g. '^NetFaults\.' where no netns can be made).
if [ -n "${CSTR_CI_EXCLUDE:-}" ]; then
  ctest --preset default -E "$CSTR_CI_EXCLUDE" "$@"
else
  ctest --preset default "$@"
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
  ctest --preset asan -L 'unit|fuzz|cli'
  ctest --preset asan -L integration -R 'ControlLoop\.|BadInput\.Rogue|SupervisorTest\.|Faults\.Kill'
elif [ "$sanitizer" != none ]; then
  echo "check.sh: CSTR_CHECK_SANITIZER = '${sanitizer}' is unknown; allowed: asan, none" >&2
  exit 2
fi
