#!/usr/bin/env bash
# Historian ingest benchmark (not a test). In the same run, on the same synthetic measurement
# rows (ROUNDS times, interleaved, so that load from other processes hits every contender):
#   ours      cstr-historian's batched, SHA-256-chained Store (the recorder's storage path)
#   insert    a plain table, one INSERT per transaction (autocommit), same WAL/synchronous
#   cli       the sqlite3 CLI's .import of the same rows as CSV into a plain table
# then, once, end to end over DDS: `record` on a private domain while `replay --rate max`
# republishes the batched database (every sample, no loss allowed), and verify's speed.
# Usage: scripts/bench_historian.sh [build-dir] [rows] [rounds] [e2e-rows]
set -euo pipefail
BUILD=${1:-build}
ROWS=${2:-1000000}
ROUNDS=${3:-3}
E2E_ROWS=${4:-200000}
INSERT_ROWS=$(( ROWS / 10 ))  # one transaction per row is slow; its rate does not depend on the count
HIST="$BUILD/bin/cstr-historian"
[ -x "$HIST" ] || { echo "bench_historian: $HIST not built" >&2; exit 2; }
command -v sqlite3 >/dev/null || { echo "bench_historian: the sqlite3 CLI is missing (apt-get install sqlite3)" >&2; exit 2; }
TMP=$(mktemp -d "${TMPDIR:-/tmp}/bench_historian.XXXXXX")
REC_PID=""
cleanup() {
  if [ -n "$REC_PID" ] && kill -0 "$REC_PID" 2>/dev/null; then kill -INT "$REC_PID"; wait "$REC_PID" || true; fi
  rm -rf "$TMP"
}
trap cleanup EXIT
RESULTS="$TMP/results.jsonl"

# The same columns as the historian's measurement table, without the chain.
PLAIN_SQL="CREATE TABLE measurement_plain (session INTEGER, recv_ns INTEGER, src_ns INTEGER, writer INTEGER,
  dds_seq INTEGER, loop_id TEXT, seq INTEGER, model_time REAL, wall_ns INTEGER, c_a REAL, c_b REAL, c_af REAL,
  setpoint REAL, u_applied REAL, applied_controller TEXT, applied_command_seq INTEGER, mode TEXT);"

echo "machine : $(nproc) vCPU, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), $(free -g | awk '/Mem:/ {print $2}') GiB"
echo "software: $(sqlite3 --version | cut -d' ' -f1) (sqlite3), $(openssl version | cut -d' ' -f1-2), $("$HIST" --version)"
echo "load    : $(cut -d' ' -f1-3 /proc/loadavg) (1, 5, 15 min) at start"
echo "rows    : $ROWS (batched, cli), $INSERT_ROWS (one INSERT per transaction), $ROUNDS rounds"
echo

for r in $(seq "$ROUNDS"); do
  "$HIST" bench --mode batched --rows "$ROWS" --out "$TMP/batched-$r.db" --log-level warn --json |
    jq -c '. + {contender: "ours"}' >> "$RESULTS"
  "$HIST" bench --mode per-insert --rows "$INSERT_ROWS" --out "$TMP/insert-$r.db" --log-level warn --json |
    jq -c '. + {contender: "insert"}' >> "$RESULTS"
  "$HIST" bench --mode csv --rows "$ROWS" --out "$TMP/rows-$r.csv" --log-level warn > /dev/null
  sqlite3 "$TMP/cli-$r.db" "PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL; $PLAIN_SQL" > /dev/null
  /usr/bin/time -f '%e %U %S' -o "$TMP/time" \
    sqlite3 "$TMP/cli-$r.db" "PRAGMA synchronous = NORMAL;" ".mode csv" ".import $TMP/rows-$r.csv measurement_plain"
  read -r wall user sys < "$TMP/time"
  n=$(sqlite3 "$TMP/cli-$r.db" "SELECT count(*) FROM measurement_plain")
  jq -nc --argjson n "$n" --argjson w "$wall" --argjson u "$user" --argjson s "$sys" \
    '{contender: "cli", rows: $n, seconds: $w, cpu_seconds: ($u + $s), rows_per_s: ($n / $w)}' >> "$RESULTS"
  rm -f "$TMP/rows-$r.csv" "$TMP/insert-$r.db"* "$TMP/cli-$r.db"*
  [ "$r" -lt "$ROUNDS" ] && rm -f "$TMP/batched-$r.db"*
done
# The FULL synchronous level (fsync at each commit), once.
"$HIST" bench --mode batched --rows "$ROWS" --synchronous full --out "$TMP/full.db" --log-level warn --json |
  jq -c '. + {contender: "ours-full"}' >> "$RESULTS"
rm -f "$TMP/full.db"*

# Verification speed on the last batched database.
/usr/bin/time -f '%e' -o "$TMP/time" "$HIST" verify --db "$TMP/batched-$ROUNDS.db" > "$TMP/verify.out"
jq -nc --argjson n "$((ROWS + 3))" --argjson w "$(cat "$TMP/time")" \
  '{contender: "verify", rows: $n, seconds: $w, rows_per_s: ($n / $w)}' >> "$RESULTS"

# End to end over DDS: replay as fast as possible into a recorder, nothing may be lost.
"$HIST" bench --mode batched --rows "$E2E_ROWS" --loops 100 --out "$TMP/e2e-src.db" --log-level warn > /dev/null
DOMAIN=$(( 150 + RANDOM % 70 ))
fastdds shm clean > /dev/null 2>&1 || true
# CPU seconds (user + system) a process has used so far, from /proc.
cpu_of() { awk -v t="$(getconf CLK_TCK)" '{ printf "%.2f", ($14 + $15) / t }' "/proc/$1/stat"; }
"$HIST" record --domain "$DOMAIN" --db "$TMP/e2e-dst.db" --log-level warn > "$TMP/rec.out" 2> "$TMP/rec.err" &
REC_PID=$!
for _ in $(seq 100); do [ -f "$TMP/e2e-dst.db" ] && break; sleep 0.1; done
cpu_before=$(cpu_of "$REC_PID")
/usr/bin/time -f '%e %U %S' -o "$TMP/rep.time" \
  "$HIST" replay --db "$TMP/e2e-src.db" --domain "$DOMAIN" --rate max --topic measurement --wait-readers 1 \
  --probe 0.5 --log-level warn --json > "$TMP/rep.out"
sleep 1  # the last commit (the commit latency bound is 200 ms)
cpu_after=$(cpu_of "$REC_PID")
kill -INT "$REC_PID"
wait "$REC_PID" || true
REC_PID=""
stored=$(sqlite3 "$TMP/e2e-dst.db" "SELECT count(*) FROM measurement")
lost=$(sqlite3 "$TMP/e2e-dst.db" "SELECT coalesce(sum(count), 0) FROM gap WHERE kind IN ('loss', 'outage')")
read -r rwall ruser rsys < "$TMP/rep.time"
jq -nc --argjson n "$stored" --argjson lost "$lost" --argjson sent "$E2E_ROWS" --slurpfile rep "$TMP/rep.out" \
  --argjson cpu "$(echo "$cpu_after - $cpu_before" | bc)" --argjson rcpu "$(echo "$ruser + $rsys" | bc)" \
  '{contender: "e2e", sent: $sent, rows: $n, lost: $lost, seconds: $rep[0].wall_s,
    rows_per_s: ($n / $rep[0].wall_s), recorder_cpu_s: $cpu, replayer_cpu_s: $rcpu,
    replay_speed_vs_recording: $rep[0].speed}' >> "$RESULTS"

echo "load    : $(cut -d' ' -f1-3 /proc/loadavg) at the end"
echo
/usr/bin/python3 "$(dirname "$0")/lib/bench_historian_summary.py" "$RESULTS"
