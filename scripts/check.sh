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

# Opt-in sanitizer step (docs/reliability.md, "Sanitizers"): CSTR_CHECK_SANITIZER=asan builds the
# core, the services and the tests with AddressSanitizer + UndefinedBehaviorSanitizer
# (preset asan, build-asan) and runs the unit tests, the fuzz corpus replays and the integration
# tests that exercise hostile input and the control loop.
if [ "${CSTR_CHECK_SANITIZER:-}" = asan ]; then
  cmake --preset asan
  cmake --build --preset asan --target cstr_unit_tests cstr-plant cstr-controller cstr_integration_tests \
    fuzz_replay_controller_config fuzz_replay_qos_xml fuzz_replay_supervisor_request fuzz_replay_historian_row \
    fuzz_replay_historian_file fuzz_replay_historian_time_window
  fastdds shm clean >/dev/null 2>&1 || true
  export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:detect_stack_use_after_return=1
  export LSAN_OPTIONS=suppressions=$PWD/tests/lsan.supp:print_suppressions=0
  export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
  ctest --test-dir build-asan --output-on-failure -j2 --timeout 600 -L 'unit|fuzz'
  ctest --test-dir build-asan --output-on-failure -j2 --timeout 600 -L integration -R 'ControlLoop\.|BadInput\.Rogue'
elif [ -n "${CSTR_CHECK_SANITIZER:-}" ]; then
  echo "check.sh: CSTR_CHECK_SANITIZER = '${CSTR_CHECK_SANITIZER}' is unknown; allowed: asan" >&2
  exit 2
fi
