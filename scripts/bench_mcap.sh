#!/usr/bin/env bash
# MCAP export benchmark (not a test): a synthetic 1-hour, 100 Hz record of one loop (360 000
# measurements and the 360 000 commands answering them, chained by the recorder's Store), then
# `export --mcap` of it against `export --csv` of the same window and rows (one CSV per topic, as
# CSV holds one table). ROUNDS times, interleaved; the median of each is reported.
# Usage: scripts/bench_mcap.sh [build-dir] [rows] [rounds]
set -euo pipefail
BUILD=${1:-build}
ROWS=${2:-360000}
ROUNDS=${3:-3}
HIST="$BUILD/bin/cstr-historian"
[ -x "$HIST" ] || { echo "bench_mcap: $HIST not built" >&2; exit 2; }
command -v jq >/dev/null || { echo "bench_mcap: jq is missing" >&2; exit 2; }
TMP=$(mktemp -d "${TMPDIR:-/tmp}/bench_mcap.XXXXXX")
trap 'rm -rf "$TMP"' EXIT

echo "machine : $(nproc) vCPU, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
echo "software: $("$HIST" --version)"
echo "load    : $(cut -d' ' -f1-3 /proc/loadavg) (1, 5, 15 min) at start"
"$HIST" bench --mode batched --rows "$ROWS" --loops 1 --commands --out "$TMP/hour.db" --log-level warn > /dev/null
MSGS=$(( 2 * ROWS ))
echo "record  : $ROWS measurements + $ROWS commands ($(du -m "$TMP/hour.db" | cut -f1) MB database)"

now() { date +%s.%N; }
for r in $(seq "$ROUNDS"); do
  t0=$(now)
  "$HIST" export --db "$TMP/hour.db" --mcap "$TMP/hour.mcap" --overwrite --log-level warn --json > "$TMP/mcap.json"
  t1=$(now)
  "$HIST" export --db "$TMP/hour.db" --topic measurement --csv "$TMP/m.csv" --overwrite --log-level warn 2> /dev/null
  "$HIST" export --db "$TMP/hour.db" --topic command --csv "$TMP/c.csv" --overwrite --log-level warn 2> /dev/null
  t2=$(now)
  # export --mcap verifies the chain first; the time of verification alone, to separate the two.
  "$HIST" verify --db "$TMP/hour.db" > /dev/null
  t3=$(now)
  [ "$(jq .messages "$TMP/mcap.json")" -eq "$MSGS" ] || { echo "bench_mcap: mcap has $(jq .messages "$TMP/mcap.json") messages, expected $MSGS" >&2; exit 1; }
  jq -nc --argjson t0 "$t0" --argjson t1 "$t1" --argjson t2 "$t2" --argjson t3 "$t3" \
    --argjson mb "$(stat -c %s "$TMP/hour.mcap")" --argjson cb "$(( $(stat -c %s "$TMP/m.csv") + $(stat -c %s "$TMP/c.csv") ))" \
    '{mcap_s: ($t1 - $t0), csv_s: ($t2 - $t1), verify_s: ($t3 - $t2), mcap_bytes: $mb, csv_bytes: $cb}' >> "$TMP/results.jsonl"
done
jq -rs --argjson n "$MSGS" '
  def median: sort | .[(length / 2 | floor)];
  (map(.mcap_s) | median) as $m | (map(.csv_s) | median) as $c | (map(.verify_s) | median) as $v
  | .[0] as $f
  | "export  : median of \(length) rounds, wall time, \($n) messages",
    "  --mcap : \($m * 1000 | round) ms (\($v * 1000 | round) ms of it verifying the chain), \($f.mcap_bytes / 1e6 * 10 | round / 10) MB, \($f.mcap_bytes / 1e6 / $m | round) MB/s, \($n / $m | round) messages/s",
    "  --csv  : \($c * 1000 | round) ms (two tables, not verified), \($f.csv_bytes / 1e6 * 10 | round / 10) MB, \($f.csv_bytes / 1e6 / $c | round) MB/s, \($n / $c | round) rows/s",
    "  ratio  : MCAP takes \($m / $c * 100 | round / 100) x the CSV time; without verification \(($m - $v) / $c * 100 | round / 100) x"
' "$TMP/results.jsonl"
