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
  [ "$1" = hybrid ] && extra=(--set switching=sat)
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
    "$PY" - "$i" "$active" "$standby" "$killed_at" "$line" "$failsafe" >> "$OUT/failover.jsonl" <<'PY'
import datetime, json, re, sys
i, killed, standby, killed_at, line, failsafe = sys.argv[1:]
t_kill = datetime.datetime.fromisoformat(killed_at)
m = re.match(r"(\S+) .*controller\.changed: '([^']+)' replaces '([^']+)' at sample (\d+), bump (\S+) 1/min", line)
r = {"trial": int(i), "killed": killed, "standby": standby, "failsafe_enter_total": int(failsafe)}
if m:
    r.update({"new": m.group(2), "old": m.group(3), "sample": int(m.group(4)), "bump": float(m.group(5)),
              "takeover_ms": (datetime.datetime.fromisoformat(m.group(1)) - t_kill).total_seconds() * 1e3})
print(json.dumps(r))
PY
    # The killed controller comes back: as standby (the supervisor's epoch, or a lower priority).
    [ "$WITHOUT_SUPERVISOR" = 1 ] && PRIO[$active]=$((PRIO[$standby] - 1))
    start_controller "$active" "$domain" "$OUT/failover.$active.log"
    active=$standby
    sleep 3
  done
  for p in "${PIDS[@]}"; do stop "$p"; done  # the plant, the supervisor and every restart
  PIDS=()
fi

"$PY" - "$OUT" "$FIG" "$WITHOUT_SUPERVISOR" <<'PY'
import json, subprocess, sys
out, fig, without = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
swaps = [json.loads(l) for l in open(f"{out}/swap.jsonl")]
fails = [json.loads(l) for l in open(f"{out}/failover.jsonl")]
def pct(v, q): s = sorted(v); return s[min(len(s) - 1, int(q * len(s)))]
def row(name, v, unit, fmt="%.1f"):
    if not v: return f"| {name} | 0 | - | - | - | - |"
    return f"| {name} | {len(v)} | {fmt % pct(v, .5)} | {fmt % pct(v, .9)} | {fmt % max(v)} | {unit} |"
print("| measure | trials | p50 | p90 | max | unit |\n|---|---|---|---|---|---|")
ok = [s for s in swaps if s.get("ok") and s.get("elapsed_ms") is not None]
if swaps:
    print(row("swap: request to first sample under the new controller (supervisor)", [s["elapsed_ms"] for s in ok], "ms", "%.0f"))
    print(row("swap: whole `cstrctl swap` command (start-up, discovery, reply)", [s["cli_ms"] for s in ok], "ms", "%.0f"))
    print(row("swap: |bump| u(k) - u(k-1)", [abs(s["bump"]) for s in ok], "1/min", "%.2e"))
fo = [f for f in fails if "takeover_ms" in f]
print(row("failover: kill -9 to the first sample integrated with the standby's command", [f["takeover_ms"] for f in fo], "ms"))
print(row("failover: |bump|", [abs(f["bump"]) for f in fo], "1/min", "%.2e"))
print(f"\nswaps answered ok: {len(ok)} of {len(swaps)}; failovers seen: {len(fo)} of {len(fails)}; "
      f"fail-safe entries during the failover run: {fails[-1]['failsafe_enter_total'] if fails else 0}")
# Histograms, 2 x 2 (or 1 x 2 without swaps).
def hist(values, bins):
    if not values: return []
    lo, hi = min(values), max(values)
    w = (hi - lo) / bins or 1.0
    counts = [0] * bins
    for v in values: counts[min(bins - 1, int((v - lo) / w))] += 1
    return [(lo + (k + 0.5) * w, c, w) for k, c in enumerate(counts)]
panels = []
if ok:
    panels.append(("swap: request to first sample under the new controller [ms]", [s["elapsed_ms"] for s in ok]))
    panels.append(("swap: |bump| [1/min]", [abs(s["bump"]) for s in ok]))
panels.append(("failover: kill -9 to first sample under the standby [ms]", [f["takeover_ms"] for f in fo]))
panels.append(("failover: |bump| [1/min]", [abs(f["bump"]) for f in fo]))
with open(f"{out}/hist.dat", "w") as d:
    for _, v in panels:
        for x, c, w in hist(v, 25): d.write(f"{x} {c} {w}\n")
        d.write("\n\n")
rows = (len(panels) + 1) // 2
gp = [f"set terminal pngcairo noenhanced size 1000,{380 * rows} font 'sans,10'", f"set output '{fig}'",
      f"set multiplot layout {rows},2 title 'Swap and failover, {len(ok)} swaps and {len(fo)} failovers, 10 ms sample period'",
      "set style fill solid 0.6", "set grid", "unset key", "set ylabel 'trials'",
      "set yrange [0:*]"]  # autoscale would start at the smallest count and hide its bins
for i, (title, _) in enumerate(panels):
    gp += [f"set xlabel '{title}'", f"plot '{out}/hist.dat' index {i} using 1:2:3 with boxes lc rgb '#1f77b4'"]
gp.append("unset multiplot")
open(f"{out}/hist.gp", "w").write("\n".join(gp) + "\n")
subprocess.run(["gnuplot", f"{out}/hist.gp"], check=False)
print(f"histograms: {fig}")
PY
