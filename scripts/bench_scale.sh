#!/usr/bin/env bash
# Scale (docs/performance.md, "Scale"): one cstr-plant hosting N loops and one cstr-controller
# serving the same N loops, at 10 Hz and 100 Hz wall. Per run: CPU per loop-sample of each
# process (from /proc/PID/stat over a steady window), RSS, threads, fail-safe samples and the
# deadline misses both readers count, late plant ticks, discovery (first match, every loop
# commanded), loop round trip p50/p99. Repeats each point and reports medians.
# SHARDS=K splits the N loops over K plant/controller pairs of N/K loops, each pair on a DDS
# domain of its own (docs/operations.md, "More than 10 loops per process"); CPU, memory and
# counts are then the sums over the 2K processes.
# Builds nothing. Usage: scripts/bench_scale.sh [build-dir]
#   env: LOOPS="1 10 100 1000" RATES="10 100" REPEATS=3 WALL=20 WARM=6 OUT=out/bench_scale
#        QOS=deploy/qos/cstr_qos_scale.xml TRANSPORT=udp|shm DOMAIN_BASE=100 SHARDS=1
#        APPEND=1 (add to OUT/runs.jsonl, e.g. more N for the knee) AGGREGATE_ONLY=1 (tables only)
#        FIG=docs/figures/scale.png
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${1:-build}
BIN="$BUILD/bin"
LOOPS=${LOOPS:-"1 10 100 1000"}
RATES=${RATES:-"10 100"}
REPEATS=${REPEATS:-3}
WALL=${WALL:-20}   # wall seconds per run
WARM=${WARM:-6}    # CPU window starts here (discovery and first samples excluded)
OUT=${OUT:-out/bench_scale}
QOS=${QOS:-$ROOT/deploy/qos/cstr_qos_scale.xml}
TRANSPORT=${TRANSPORT:-udp}
DOMAIN_BASE=${DOMAIN_BASE:-100}
SHARDS=${SHARDS:-1}
[[ "$SHARDS" =~ ^[1-9][0-9]*$ ]] || { echo "bench_scale: SHARDS = '$SHARDS' is not a positive integer" >&2; exit 2; }
for n in $LOOPS; do
  [ $((n % SHARDS)) -eq 0 ] || { echo "bench_scale: N = $n is not a multiple of SHARDS = $SHARDS" >&2; exit 2; }
done
PY=/usr/bin/python3
for b in cstr-plant cstr-controller; do
  [ -x "$BIN/$b" ] || { echo "bench_scale: $BIN/$b not built" >&2; exit 2; }
done
mkdir -p "$OUT"
# udp (default): the deployed transport, UDPv4 only; shm: the scale file's shared memory as well.
case "$TRANSPORT" in
  udp) sed 's|<userTransports><transport_id>cstr_shm_scale</transport_id>|<userTransports>|' "$QOS" > "$OUT/qos_udp.xml"
       QOS="$OUT/qos_udp.xml" ;;
  shm) ;;
  *) echo "bench_scale: TRANSPORT = '$TRANSPORT' is unknown; allowed: udp, shm" >&2; exit 2 ;;
esac
RESULTS="$OUT/runs.jsonl"
FIG=${FIG:-$ROOT/docs/figures/scale.png}
[ "${APPEND:-0}" = 1 ] || [ "${AGGREGATE_ONLY:-0}" = 1 ] || : > "$RESULTS"

# The scale profiles must be the project's profiles plus the documented additions only.
"$PY" "$ROOT/scripts/lib/bench_scale_qos_drift.py" "$ROOT/deploy/qos/cstr_qos.xml" "$QOS" || { echo "bench_scale: $QOS drifted from cstr_qos.xml" >&2; exit 2; }

PIDS=()
cleanup() {
  for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  for p in "${PIDS[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap cleanup EXIT

# CPU seconds of every thread of a process, at nanosecond resolution (schedstat), where
# /proc/PID/stat counts 10 ms ticks.
# Each takes PIDs and sums over them (the shards' processes).
cpu_s() { for p in "$@"; do cat /proc/"$p"/task/*/schedstat 2>/dev/null; done | awk '{ns += $1} END {printf "%.6f", ns / 1e9}'; }
peak_rss_kb() { for p in "$@"; do cat "/proc/$p/status" 2>/dev/null; done | awk '$1 == "VmHWM:" {t += $2} END {print t + 0}'; }
threads() { for p in "$@"; do cat "/proc/$p/status" 2>/dev/null; done | awk '$1 == "Threads:" {t += $2} END {print t + 0}'; }
now_s() { date +%s.%N; }
# stop_process PID SECONDS: the services write their stats before the DDS teardown, so each
# gets SECONDS for a clean exit; STOPPED says whether it had to be killed.
# shellcheck source=lib/process.sh
. "$ROOT/scripts/lib/process.sh"

run=0
[ "${AGGREGATE_ONLY:-0}" = 1 ] && REPEATS=0
for rep in $(seq 1 "$REPEATS"); do
  for rate in $RATES; do
    for n in $LOOPS; do
      run=$((run + 1))
      ts=$("$PY" -c "print($rate / 100)")  # period 0.01 model min: time scale = rate / 100
      tag="n${n}_r${rate}_rep${rep}"
      [ "$SHARDS" = 1 ] || tag="${tag}_k${SHARDS}"
      per=$((n / SHARDS))
      fastdds shm clean >/dev/null 2>&1 || true
      load=$(cut -d' ' -f1 /proc/loadavg)
      ppids=(); cpids=()
      t_start=$(now_s)
      for k in $(seq 1 "$SHARDS"); do
        domain=$((DOMAIN_BASE + ((run - 1) * SHARDS + k) % 120))  # Fast DDS allows domain ids up to 232
        stag=$tag; [ "$SHARDS" = 1 ] || stag="${tag}_s$k"
        "$BIN/cstr-controller" --id pid --algorithm pid --loops "$per" --domain "$domain" --qos "$QOS" \
          --time-scale "$ts" --log-level warn --stats-out "$OUT/$stag.controller.json" > "$OUT/$stag.controller.log" 2>&1 &
        cpids+=("$!"); PIDS+=("$!")
        "$BIN/cstr-plant" --loops "$per" --domain "$domain" --qos "$QOS" --time-scale "$ts" --log-level warn \
          --stats-out "$OUT/$stag.plant.json" --latency-out "$OUT/$stag.rtt" \
          --latency-capacity $((per * rate * (WALL + 5) < 500000 ? per * rate * (WALL + 5) : 500000)) \
          > "$OUT/$stag.plant.log" 2>&1 &
        ppids+=("$!"); PIDS+=("$!")
      done
      sleep "$WARM"
      # Each CPU window is timed itself: with many processes the sampling takes a moment.
      tp0=$(now_s); p0=$(cpu_s "${ppids[@]}"); tc0=$(now_s); c0=$(cpu_s "${cpids[@]}")
      sleep $((WALL - WARM - 1))
      tp1=$(now_s); p1=$(cpu_s "${ppids[@]}"); tc1=$(now_s); c1=$(cpu_s "${cpids[@]}")
      prss=$(peak_rss_kb "${ppids[@]}"); crss=$(peak_rss_kb "${cpids[@]}")
      pthr=$(threads "${ppids[@]}"); cthr=$(threads "${cpids[@]}")
      sleep 1
      t_kill=$(now_s)
      # All at once, so none counts another's absence as a deadline miss.
      kill -TERM "${ppids[@]}" "${cpids[@]}" 2>/dev/null || true
      pstop=clean; cstop=clean
      for p in "${ppids[@]}"; do stop_process "$p" 20; [ "$STOPPED" = clean ] || pstop=$STOPPED; done
      for p in "${cpids[@]}"; do stop_process "$p" 20; [ "$STOPPED" = clean ] || cstop=$STOPPED; done
      SHARDS=$SHARDS "$PY" "$ROOT/scripts/lib/bench_scale_run.py" "$OUT" "$tag" "$n" "$rate" "$rep" "$load" "$p0" "$p1" "$c0" "$c1" "$prss" "$crss" "$pthr" "$cthr" \
        "$pstop" "$cstop" "$tp0" "$tp1" "$tc0" "$tc1" "$t_start" "$t_kill" >> "$RESULTS"
      tail -1 "$RESULTS" | "$PY" -c "import json,sys; r=json.loads(sys.stdin.read()); print('bench_scale: N=%(n)d %(rate_hz)d Hz rep %(rep)s: plant %(plant_cpu_us_per_loop_sample).1f us, controller %(controller_cpu_us_per_loop_sample).1f us per loop-sample, fail-safe %(failsafe_samples)s, late ticks %(late_ticks)s, load %(load1)s' % r)"
      rm -f "$OUT/$tag".rtt "$OUT/$tag"_s*.rtt  # large; the percentiles are in runs.jsonl
      PIDS=()
    done
  done
done

# Medians per (N, rate): the table for docs/performance.md and the scale curve.
"$PY" "$ROOT/scripts/lib/bench_scale_report.py" "$RESULTS" "$OUT" "$FIG"
