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
ctest --preset default "$@"
