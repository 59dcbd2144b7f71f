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
"$PY" - "$ROOT/deploy/qos/cstr_qos.xml" "$QOS" <<'PY' || { echo "bench_scale: $QOS drifted from cstr_qos.xml" >&2; exit 2; }
import sys, xml.etree.ElementTree as ET
NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"
# The documented additions (the file's header says why): resource limits, transports, and for
# hundreds of loops the history depth, publish mode and piggyback heartbeats.
ADDED = {NS + t for t in ("resourceLimitsQos", "userTransports", "useBuiltinTransports", "historyQos",
                          "publishMode", "disable_heartbeat_piggyback")}
def profiles(path):
    return {p.get("profile_name"): p for p in ET.parse(path).getroot().find(NS + "profiles") if p.get("profile_name")}
def canonical(e):
    if e.tag in ADDED: return []
    out = [(e.tag, (e.text or "").strip(), tuple(sorted(e.attrib.items())))]
    for c in e: out += canonical(c)
    return out
base, derived = profiles(sys.argv[1]), profiles(sys.argv[2])
bad = [n for n in base if n not in derived or canonical(base[n]) != canonical(derived[n])] + [n for n in derived if n not in base]
for n in bad: print("profile differs or is extra:", n, file=sys.stderr)
sys.exit(1 if bad else 0)
PY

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
      SHARDS=$SHARDS "$PY" - "$OUT" "$tag" "$n" "$rate" "$rep" "$load" "$p0" "$p1" "$c0" "$c1" "$prss" "$crss" "$pthr" "$cthr" \
        "$pstop" "$cstop" "$tp0" "$tp1" "$tc0" "$tc1" "$t_start" "$t_kill" >> "$RESULTS" <<'PY'
import json, os, sys
(out, tag, n, rate, rep, load, p0, p1, c0, c1, prss, crss, pthr, cthr, pstop, cstop,
 tp0, tp1, tc0, tc1, t_start, t_kill) = sys.argv[1:]
n, rate = int(n), int(rate)
window_p, window_c = float(tp1) - float(tp0), float(tc1) - float(tc0)
shards = int(os.environ.get("SHARDS", "1"))
tags = [tag] if shards == 1 else [f"{tag}_s{k}" for k in range(1, shards + 1)]
def load_json(path):
    try: return json.load(open(path))
    except (OSError, ValueError): return {}
def merged(kind):
    # Counts add up over the shards; start-up times are those of the slowest shard.
    parts = [load_json(f"{out}/{t}.{kind}.json") for t in tags]
    m = {}
    for p in parts:
        for k, v in p.items():
            if not isinstance(v, (int, float)): continue
            if k.endswith("_s"): m[k] = -1.0 if v < 0 or m.get(k, 0) < 0 else max(m.get(k, v), v)
            elif k == "samples": m[k] = min(m.get(k, v), v)
            else: m[k] = m.get(k, 0) + v
    return m
plant, ctl = merged("plant"), merged("controller")
rtt = []
for t in tags:
    if os.path.exists(f"{out}/{t}.rtt"):
        rtt += [float(x) for x in open(f"{out}/{t}.rtt") if x.strip()]
rtt.sort()
pct = lambda q: rtt[min(len(rtt) - 1, int(q * len(rtt)))] if rtt else None
# Loop-samples in a CPU window: the plant's achieved rate (its samples from the start to SIGTERM,
# of the slowest shard), which is the schedule unless the plant fell behind (late_ticks).
achieved = (plant.get("samples") or 0) / (float(t_kill) - float(t_start))
print(json.dumps({
    "n": n, "rate_hz": rate, "rep": rep, "load1": float(load), "achieved_hz": achieved,
    "plant_cpu_us_per_loop_sample": (float(p1) - float(p0)) * 1e6 / max(1.0, n * achieved * window_p),
    "controller_cpu_us_per_loop_sample": (float(c1) - float(c0)) * 1e6 / max(1.0, n * achieved * window_c),
    "plant_cpu_fraction": (float(p1) - float(p0)) / window_p, "controller_cpu_fraction": (float(c1) - float(c0)) / window_c,
    "plant_rss_mb": int(prss) / 1024, "controller_rss_mb": int(crss) / 1024,
    "plant_threads": int(pthr), "controller_threads": int(cthr),
    "samples": plant.get("samples"), "late_ticks": plant.get("late_ticks"),
    "failsafe_samples": plant.get("failsafe_samples"),
    "starting_samples": plant.get("starting_samples"),
    "command_deadline_missed": plant.get("command_deadline_missed"),
    "measurement_deadline_missed": ctl.get("measurement_deadline_missed"),
    "measurement_samples_lost": ctl.get("measurement_samples_lost"),
    "commands_sent": ctl.get("commands_sent"),
    "first_match_s": plant.get("first_match_s"), "all_commanded_s": plant.get("all_commanded_s"),
    "rtt_p50_us": pct(0.5), "rtt_p99_us": pct(0.99), "rtt_count": len(rtt),
    "plant_stop": pstop, "controller_stop": cstop, "shards": shards}))
PY
      tail -1 "$RESULTS" | "$PY" -c "import json,sys; r=json.loads(sys.stdin.read()); print('bench_scale: N=%(n)d %(rate_hz)d Hz rep %(rep)s: plant %(plant_cpu_us_per_loop_sample).1f us, controller %(controller_cpu_us_per_loop_sample).1f us per loop-sample, fail-safe %(failsafe_samples)s, late ticks %(late_ticks)s, load %(load1)s' % r)"
      rm -f "$OUT/$tag".rtt "$OUT/$tag"_s*.rtt  # large; the percentiles are in runs.jsonl
      PIDS=()
    done
  done
done

# Medians per (N, rate): the table for docs/performance.md and the scale curve.
"$PY" - "$RESULTS" "$OUT" "$FIG" <<'PY'
import json, statistics, subprocess, sys, collections
rows = [json.loads(l) for l in open(sys.argv[1])]
out, fig = sys.argv[2], sys.argv[3]
groups = collections.defaultdict(list)
for r in rows: groups[(r["rate_hz"], r.get("shards", 1), r["n"])].append(r)
def med(rs, k):
    v = [r[k] for r in rs if r.get(k) is not None]
    return statistics.median(v) if v else None
def f(x, fmt="%.1f"):
    return "-" if x is None else fmt % x
print("| rate | N | achieved Hz | plant CPU us/loop-sample | controller CPU us/loop-sample | plant CPU % | controller CPU % | "
      "RSS plant/ctl MB | fail-safe loop-samples | not under control % | deadline missed cmd/meas | samples lost | late ticks | first match s | all commanded s | RTT p50/p99 ms | load |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
curve = collections.defaultdict(list)
for (rate, shards, n), rs in sorted(groups.items()):
    curve_key = (rate, shards)
    p, c = med(rs, "plant_cpu_us_per_loop_sample"), med(rs, "controller_cpu_us_per_loop_sample")
    # Not under control: held by the fail-safe, or never commanded yet (starting).
    held = [(r["failsafe_samples"] + (r.get("starting_samples") or 0)) / max(1, n * r["samples"])
            for r in rs if r.get("failsafe_samples") is not None and r.get("samples")]
    curve[curve_key].append((n, p, c, 100 * statistics.median(held) if held else None))
    shown_n = str(n) if shards == 1 else f"{n} ({shards} x {n // shards})"
    print(f"| {rate} Hz | {shown_n} | {f(med(rs, 'achieved_hz'))} | {f(p)} | {f(c)} | {f(100 * med(rs, 'plant_cpu_fraction'), '%.0f')} | "
          f"{f(100 * med(rs, 'controller_cpu_fraction'), '%.0f')} | {f(med(rs, 'plant_rss_mb'), '%.0f')}/{f(med(rs, 'controller_rss_mb'), '%.0f')} | "
          f"{f(med(rs, 'failsafe_samples'), '%.0f')} | {f(curve[curve_key][-1][3], '%.1f')} | {f(med(rs, 'command_deadline_missed'), '%.0f')}/{f(med(rs, 'measurement_deadline_missed'), '%.0f')} | "
          f"{f(med(rs, 'measurement_samples_lost'), '%.0f')} | "
          f"{f(med(rs, 'late_ticks'), '%.0f')} | {f(med(rs, 'first_match_s'), '%.2f')} | {f(med(rs, 'all_commanded_s'), '%.2f')} | "
          f"{f(med(rs, 'rtt_p50_us') and med(rs, 'rtt_p50_us') / 1e3, '%.2f')}/{f(med(rs, 'rtt_p99_us') and med(rs, 'rtt_p99_us') / 1e3, '%.1f')} | "
          f"{f(med(rs, 'load1'), '%.1f')} |")
with open(f"{out}/scale.dat", "w") as d:
    for (rate, shards), pts in sorted(curve.items()):
        d.write(f"# {rate} Hz, {shards} pair(s): N plant_us controller_us not_under_control_percent\n")
        nan = lambda x: x if x is not None else "NaN"
        for n, p, c, h in pts: d.write(f"{n} {nan(p)} {nan(c)} {nan(h)}\n")
        d.write("\n\n")
cpu, held = [], []
for i, (rate, shards) in enumerate(sorted(curve)):
    label = f"{rate} Hz" if shards == 1 else f"{rate} Hz, {shards} pairs"
    cpu.append(f"'{out}/scale.dat' index {i} using 1:2 with linespoints title 'plant, {label}'")
    cpu.append(f"'{out}/scale.dat' index {i} using 1:3 with linespoints title 'controller, {label}'")
    held.append(f"'{out}/scale.dat' index {i} using 1:4 with linespoints title '{label}'")
# Two panels: what a loop-sample costs, and whether the loops are still controlled.
gp = f"""set terminal pngcairo noenhanced size 900,820 font 'sans,10'
set output '{fig}'
set multiplot layout 2,1 title 'N loops: one plant and one controller with N loops each, or K pairs with N/K each; 2 vCPU shared'
set logscale xy
set xlabel 'loops N'
set ylabel 'CPU [us] per loop-sample'
set grid
set key top right
plot {', '.join(cpu)}
unset logscale y
set yrange [0:100]
set ylabel 'loop-samples not under control [%]'
set key top left
plot {', '.join(held)}
unset multiplot
"""
open(f"{out}/scale.gp", "w").write(gp)
subprocess.run(["gnuplot", f"{out}/scale.gp"], check=False)
print(f"\nplot: {fig}; runs: {sys.argv[1]}")
PY
