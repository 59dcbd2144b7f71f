#!/usr/bin/env bash
# Loop latency (docs/performance.md, "Loop latency"): the control-loop round trip
# plant publishes measurement k -> controller computes and publishes its command -> plant takes
# it, measured by cstr-plant --latency-out (steady clock, write() to take()), against a raw
# Fast DDS ping-pong with the same wire types, topics and QoS profiles (cstr-bench-pingpong), in
# two dispatch modes: work on an application thread woken by a WaitSet (as our services do) and
# work inside the listener callback (the least Fast DDS allows). Shared memory
# (deploy/qos/cstr_qos_shm.xml: builtin transports, same-host data goes over SHM) and UDPv4 only
# (deploy/qos/cstr_qos.xml, the deployed profiles). The runs of one repeat are interleaved so that they share the
# machine's load; ratios are taken per repeat, then the median. Then allocations per sample of
# the plant and controller loop threads (LD_PRELOAD counter, N and 2N lock-step samples).
# Builds nothing. Usage: scripts/bench_latency.sh [build-dir]
#   env: SAMPLES=10000 REPEATS=3 TIME_SCALE=2 (model min per wall s: 5 ms period) WARMUP=200
#        OUT=out/bench_latency DOMAIN_BASE=60 FIG=docs/figures/latency_cdf.png
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${1:-build}
BIN="$BUILD/bin"
LIB="$BUILD/lib"
SAMPLES=${SAMPLES:-10000}
REPEATS=${REPEATS:-3}
TIME_SCALE=${TIME_SCALE:-2}
WARMUP=${WARMUP:-200}
OUT=${OUT:-out/bench_latency}
DOMAIN_BASE=${DOMAIN_BASE:-60}
FIG=${FIG:-$ROOT/docs/figures/latency_cdf.png}
PY=/usr/bin/python3
for b in cstr-plant cstr-controller cstr-bench-pingpong; do
  [ -x "$BIN/$b" ] || { echo "bench_latency: $BIN/$b not built" >&2; exit 2; }
done
[ -f "$LIB/libcstr_alloc_count.so" ] || { echo "bench_latency: $LIB/libcstr_alloc_count.so not built" >&2; exit 2; }
mkdir -p "$OUT"
PERIOD_MS=$("$PY" -c "print(0.01 / $TIME_SCALE * 1e3)")  # 0.01 model min per sample
TOTAL=$((SAMPLES + WARMUP))
# The plant starts publishing before the controller has matched: a few hundred spare samples.
DURATION=$("$PY" -c "print(($TOTAL + 300) * 0.01)")

PIDS=()
cleanup() {
  for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap cleanup EXIT
# shellcheck source=lib/process.sh
. "$ROOT/scripts/lib/process.sh"
stop() { stop_process "$1" 15; }

domain=$DOMAIN_BASE
next_domain() { domain=$((DOMAIN_BASE + (domain - DOMAIN_BASE + 1) % 100)); }

ours() {  # transport qos out
  next_domain; fastdds shm clean >/dev/null 2>&1 || true
  "$BIN/cstr-controller" --id pid --algorithm pid --domain "$domain" --qos "$2" --time-scale "$TIME_SCALE" \
    --log-level warn > "$3.controller.log" 2>&1 &
  local c=$!; PIDS+=("$c")
  "$BIN/cstr-plant" --domain "$domain" --qos "$2" --time-scale "$TIME_SCALE" --duration "$DURATION" \
    --latency-out "$3" --stats-out "$3.json" --log-level warn > "$3.plant.log" 2>&1
  stop "$c"
}
raw() {  # dispatch qos out
  next_domain; fastdds shm clean >/dev/null 2>&1 || true
  "$BIN/cstr-bench-pingpong" --role pong --dispatch "$1" --domain "$domain" --qos "$2" --period-ms "$PERIOD_MS" \
    > "$3.pong.log" 2>&1 &
  local p=$!; PIDS+=("$p")
  "$BIN/cstr-bench-pingpong" --role ping --dispatch "$1" --domain "$domain" --qos "$2" --period-ms "$PERIOD_MS" \
    --samples "$TOTAL" --out "$3" > "$3.ping.log" 2>&1
  stop "$p"
}

echo "bench_latency: $SAMPLES samples (+$WARMUP warm-up) per run, period $PERIOD_MS ms, $REPEATS repeats"
for rep in $(seq 1 "$REPEATS"); do
  for transport in shm udp; do
    qos="$ROOT/deploy/qos/cstr_qos_shm.xml"
    [ "$transport" = udp ] && qos="$ROOT/deploy/qos/cstr_qos.xml"
    echo "bench_latency: repeat $rep, $transport (load $(cut -d' ' -f1 /proc/loadavg))"
    ours "$transport" "$qos" "$OUT/ours_${transport}_$rep.rtt"
    raw waitset "$qos" "$OUT/raw-waitset_${transport}_$rep.rtt"
    raw listener "$qos" "$OUT/raw-listener_${transport}_$rep.rtt"
    PIDS=()
  done
done

# Heap allocations per sample on the loop threads: lock-step, N and 2N samples, the difference.
alloc_run() {  # samples -> "plant_main plant_all controller_main controller_all"
  next_domain; fastdds shm clean >/dev/null 2>&1 || true
  LD_PRELOAD="$LIB/libcstr_alloc_count.so" "$BIN/cstr-controller" --id pid --algorithm pid --domain "$domain" \
    --log-level warn > "$OUT/alloc_controller_$1.log" 2>&1 &
  local c=$!; PIDS+=("$c")
  LD_PRELOAD="$LIB/libcstr_alloc_count.so" "$BIN/cstr-plant" --domain "$domain" --lockstep --lockstep-timeout 60 \
    --duration "$("$PY" -c "print($1 * 0.01)")" --log-level warn > "$OUT/alloc_plant_$1.log" 2>&1
  stop "$c"
  PIDS=()
  echo "$(awk '/alloc-count/ {print $3, $5}' "$OUT/alloc_plant_$1.log") $(awk '/alloc-count/ {print $3, $5}' "$OUT/alloc_controller_$1.log")"
}
alloc_raw() {  # samples -> "ping_main ping_all pong_main pong_all" (waitset mode: the work is on main)
  next_domain; fastdds shm clean >/dev/null 2>&1 || true
  LD_PRELOAD="$LIB/libcstr_alloc_count.so" "$BIN/cstr-bench-pingpong" --role pong --domain "$domain" \
    --qos "$ROOT/deploy/qos/cstr_qos.xml" > "$OUT/alloc_pong_$1.log" 2>&1 &
  local p=$!; PIDS+=("$p")
  LD_PRELOAD="$LIB/libcstr_alloc_count.so" "$BIN/cstr-bench-pingpong" --role ping --domain "$domain" \
    --qos "$ROOT/deploy/qos/cstr_qos.xml" --samples "$1" --period-ms 1 > "$OUT/alloc_ping_$1.log" 2>&1
  stop "$p"
  PIDS=()
  echo "$(awk '/alloc-count/ {print $3, $5}' "$OUT/alloc_ping_$1.log") $(awk '/alloc-count/ {print $3, $5}' "$OUT/alloc_pong_$1.log")"
}
echo "bench_latency: allocation counts (lock-step 1000 and 2000 samples)"
a1=$(alloc_run 1000); a2=$(alloc_run 2000)
r1=$(alloc_raw 1000); r2=$(alloc_raw 2000)
echo "$a1 | $a2 | $r1 | $r2" > "$OUT/alloc.txt"

"$PY" "$ROOT/scripts/lib/bench_latency_report.py" "$OUT" "$REPEATS" "$WARMUP" "$SAMPLES" "$PERIOD_MS" "$FIG"
