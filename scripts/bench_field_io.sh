#!/usr/bin/env bash
# The field I/O's cost per period (docs/field_io.md, "Timing"): cstr-vplc on loopback at a free
# port, polled by cstr-field-bench at the map's period (100 Hz in the shipped example) for SECONDS,
# the Modbus backend's round trip (write D + read) beside the simulator backend's tick in the same
# run. The vPLC is killed by its pid and reaped on every exit.
# Usage: scripts/bench_field_io.sh [build-dir] [seconds] [json-out]
set -euo pipefail
BUILD=${1:-build}
SECONDS_RUN=${2:-30}
JSON=${3:-}
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
MAP="$ROOT/deploy/config/field-io-vplc.toml"
for exe in cstr-vplc cstr-field-bench; do
  [ -x "$BUILD/bin/$exe" ] || { echo "bench_field_io: $BUILD/bin/$exe not built (--target $exe)" >&2; exit 2; }
done
PORT=$(/usr/bin/python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
LOG=$(mktemp)
"$BUILD/bin/cstr-vplc" --io-config "$MAP" --listen "127.0.0.1:$PORT" >"$LOG" 2>&1 &
VPLC=$!
trap 'kill "$VPLC" 2>/dev/null || true; wait "$VPLC" 2>/dev/null || true; rm -f "$LOG"' EXIT
for _ in $(seq 500); do grep -q "listening on" "$LOG" && break; sleep 0.01; done
grep -q "listening on" "$LOG" || { cat "$LOG" >&2; echo "bench_field_io: cstr-vplc did not listen" >&2; exit 1; }
"$BUILD/bin/cstr-field-bench" --io-config "$MAP" --port "$PORT" --seconds "$SECONDS_RUN" --log-level warn \
  ${JSON:+--json "$JSON"}
