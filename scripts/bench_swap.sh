#!/usr/bin/env bash
# Swap and failover timing (docs/performance.md, "Swap and failover"), at the default 10 ms
# sample period, one loop, a PID and a hybrid controller and cstr-supervisor:
#   swap:     TRIALS x `cstrctl swap` (pid -> hybrid -> pid ...). Per trial: the supervisor's time
#             from the request to the first measurement whose input came from the new controller
#             (reply body elapsed_ms), the whole cstrctl command's wall time (its own DDS start-up
#             and discovery of the supervisor included) and the bump u(k) - u(k-1).
#   failover: TRIALS x kill -9 of the active controller. Per trial: time from the kill to the
#             plant's first integration with the standby's command (the plant's controller.changed
#             event, logged when it applies it) and the bump; the killed controller is restarted
#             (it comes back as standby) and given 3 s before the next kill.
# Prints p50/p90/max tables and draws histograms. Builds nothing.
# Usage: scripts/bench_swap.sh [build-dir]
#   env: TRIALS=100 OUT=out/bench_swap DOMAIN_BASE=40 FIG=docs/figures/swap_failover.png
#        SWAPS=TRIALS FAILOVERS=TRIALS (0: skip that phase and summarise the results already in OUT)
#        WITHOUT_SUPERVISOR=0 (1: failover by ownership alone, priorities counting down; no swaps)
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${1:-build}
BIN="$BUILD/bin"
TRIALS=${TRIALS:-100}
SWAPS=${SWAPS:-$TRIALS}
FAILOVERS=${FAILOVERS:-$TRIALS}
OUT=${OUT:-out/bench_swap}
DOMAIN_BASE=${DOMAIN_BASE:-40}
FIG=${FIG:-$ROOT/docs/figures/swap_failover.png}
WITHOUT_SUPERVISOR=${WITHOUT_SUPERVISOR:-0}
PY=/usr/bin/python3
need=(cstr-plant cstr-controller)
[ "$WITHOUT_SUPERVISOR" = 1 ] || need+=(cstr-supervisor cstrctl)
for b in "${need[@]}"; do
  [ -x "$BIN/$b" ] || { echo "bench_swap: $BIN/$b not built" >&2; exit 2; }
done
mkdir -p "$OUT"

PIDS=()
cleanup() {
  for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap cleanup EXIT
# shellcheck source=lib/process.sh
. "$ROOT/scripts/lib/process.sh"
stop() { stop_process "$1" 10; }
now_local() { date +%Y-%m-%dT%H:%M:%S.%6N; }  # the services' log stamps are local time too

declare -A CTRL_PID ALG PRIO
ALG[pid]=pid; ALG[hybrid]=hybrid
PRIO[pid]=10; PRIO[hybrid]=5
start_controller() {  # id domain log
  local extra=()
  [ "$1" = hybrid ] && extra=(--set switching=sat --set phi=0.5)
  "$BIN/cstr-controller" --domain "$2" --id "$1" --algorithm "${ALG[$1]}" --priority "${PRIO[$1]}" \
    "${extra[@]}" --log-level info >> "$3" 2>&1 &
  CTRL_PID[$1]=$!; PIDS+=("$!")
}
start_loop() {  # domain tag: plant, both controllers, supervisor
  fastdds shm clean >/dev/null 2>&1 || true
  "$BIN/cstr-plant" --domain "$1" --setpoint 1.15 --log-level info > "$OUT/$2.plant.log" 2>&1 &
  PLANT=$!; PIDS+=("$PLANT")
  start_controller pid "$1" "$OUT/$2.pid.log"
  start_controller hybrid "$1" "$OUT/$2.hybrid.log"
  if [ "$WITHOUT_SUPERVISOR" != 1 ]; then
    "$BIN/cstr-supervisor" --domain "$1" --initial-controller pid --log-level info > "$OUT/$2.supervisor.log" 2>&1 &
    SUP=$!; PIDS+=("$SUP")
    for _ in $(seq 1 60); do
      "$BIN/cstrctl" --domain "$1" --json --timeout 2 status 2>/dev/null | "$PY" -c \
        "import json,sys; b=json.load(sys.stdin)['body']; sys.exit(0 if b['active']['id']=='pid' else 1)" 2>/dev/null && return 0
      sleep 0.5
    done
    echo "bench_swap: the supervisor never reported pid active" >&2; exit 1
  fi
  for _ in $(seq 1 300); do grep -q "controller.active\|applies our commands" "$OUT/$2.pid.log" 2>/dev/null && return 0; sleep 0.1; done
  echo "bench_swap: pid never became active" >&2; exit 1
}

# ---- swaps ------------------------------------------------------------------------------------
if [ "$WITHOUT_SUPERVISOR" != 1 ] && [ "$SWAPS" -gt 0 ]; then
  : > "$OUT/swap.jsonl"
  domain=$DOMAIN_BASE
  start_loop "$domain" swap
  sleep 2
  echo "bench_swap: $SWAPS swaps (load $(cut -d' ' -f1 /proc/loadavg))"
  for i in $(seq 1 "$SWAPS"); do
    target=hybrid; [ $((i % 2)) = 0 ] && target=pid
    t0=$(date +%s%N)
    reply=$("$BIN/cstrctl" --domain "$domain" --json --timeout 10 swap "$target" 2>/dev/null || true)
    t1=$(date +%s%N)
    echo "$reply" | "$PY" -c "
import json, sys
try: r = json.load(sys.stdin)
except ValueError: r = {'ok': False}
b = r.get('body') or {}
print(json.dumps({'trial': $i, 'to': '$target', 'ok': r.get('ok'), 'elapsed_ms': b.get('elapsed_ms'), 'bump': b.get('bump'),
                  'cli_ms': ($t1 - $t0) / 1e6}))" >> "$OUT/swap.jsonl"
    sleep 0.5  # 50 samples under the new controller before the next swap
  done
  for p in "$SUP" "${CTRL_PID[pid]}" "${CTRL_PID[hybrid]}" "$PLANT"; do stop "$p"; done
  PIDS=()
fi

# ---- failovers --------------------------------------------------------------------------------
if [ "$FAILOVERS" -gt 0 ]; then
  : > "$OUT/failover.jsonl"
  domain=$((DOMAIN_BASE + 1))
  # Without a supervisor there is no epoch: a restarted controller must come back weaker than the
  # one now in charge, so priorities count down from 999.
  [ "$WITHOUT_SUPERVISOR" = 1 ] && { PRIO[pid]=999; PRIO[hybrid]=998; }
  start_loop "$domain" failover
  sleep 2
  active=pid
  echo "bench_swap: $FAILOVERS failovers (load $(cut -d' ' -f1 /proc/loadavg))"
  for i in $(seq 1 "$FAILOVERS"); do
    standby=hybrid; [ "$active" = hybrid ] && standby=pid
    before=$(grep -c "controller.changed" "$OUT/failover.plant.log" || true)
    killed_at=$(now_local)
    kill -9 "${CTRL_PID[$active]}"
    wait "${CTRL_PID[$active]}" 2>/dev/null || true
    line=""
    for _ in $(seq 1 100); do
      n=$(grep -c "controller.changed" "$OUT/failover.plant.log" || true)
      if [ "$n" -gt "$before" ]; then line=$(grep "controller.changed" "$OUT/failover.plant.log" | sed -n "$((before + 1))p"); break; fi
      sleep 0.05
    done
    failsafe=$(grep -c "failsafe.enter" "$OUT/failover.plant.log" || true)
    "$PY" "$ROOT/scripts/lib/bench_swap_failover_trial.py" "$i" "$active" "$standby" "$killed_at" "$line" "$failsafe" >> "$OUT/failover.jsonl"
    # The killed controller comes back: as standby (the supervisor's epoch, or a lower priority).
    [ "$WITHOUT_SUPERVISOR" = 1 ] && PRIO[$active]=$((PRIO[$standby] - 1))
    start_controller "$active" "$domain" "$OUT/failover.$active.log"
    active=$standby
    sleep 3
  done
  for p in "${PIDS[@]}"; do stop "$p"; done  # the plant, the supervisor and every restart
  PIDS=()
fi

"$PY" "$ROOT/scripts/lib/bench_swap_report.py" "$OUT" "$FIG" "$WITHOUT_SUPERVISOR"
