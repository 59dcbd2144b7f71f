#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs the live one-host demo
# (plant, PID, hybrid in standby, supervisor, historian and the HMI on a private DDS domain).
# Usage: scripts/demo.sh [demo.py options, e.g. --hold 5, or --keep-running to use the HMI afterwards,
#        or --io modbus: the reactor is the virtual PLC cstr-vplc over Modbus TCP (docs/field_io.md)]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cmake --preset default
cmake --build --preset default
exec /usr/bin/python3 scripts/demo.py "$@"
