#!/usr/bin/env bash
# The whole CSTR scenario across three "hosts" built as Linux network namespaces, the way a plant
# network runs it (docs/operations.md): no multicast, discovery through two Fast DDS discovery
# servers (primary + backup), UDPv4 only, each service started like its systemd unit with its
# example config (deploy/config/) and its host's environment file (deploy/systemd/env/).
#
#   host "plant" 10.20.0.11  cstr-plant, backup discovery server (id 1, deploy/discovery/discovery-server-1.xml)
#   host "ctrl"  10.20.0.12  cstr-controller pid + hybrid
#   host "ops"   10.20.0.13  cstr-supervisor, cstr-historian, cstrctl, primary discovery server (id 0)
#
# The hosts are joined by a bridge in a fourth namespace (the "switch") that floods no multicast
# (mcast_snooping 0 and mcast_flood off on every port), and their interfaces are set multicast
# off: SIMPLE discovery cannot work there (checked: a cstrctl without the discovery servers finds
# nothing), everything goes through the servers. Shared memory would bypass the namespaces, so
# every participant uses a UDPv4-only profile.
#
# Scenario: start-up, setpoint step, live swap pid -> hybrid, kill -9 of the active controller and
# failover to pid, restart of the hybrid as standby, historian recording throughout; then the
# controllers' host is cut off (ip link set down): the plant must go fail-safe; the primary
# discovery server is killed meanwhile, and the link restored: control must resume (discovery
# again, through the backup server alone). The historian's record is verified and must show the
# fail-safe episode, its end and the failover.
#
# Every process is started here and killed by its pid (plus any process still found inside the
# namespaces) and reaped; the namespaces are removed; also on failure or interruption (trap EXIT).
#
# Usage: scripts/multihost.sh [--bin DIR] [--out DIR] [--client mixed|env|xml] [--cut S]
#   --client env:   every host uses ROS_DISCOVERY_SERVER with deploy/qos/cstr_qos.xml (the
#                   environment files as they are);
#   --client xml:   every host uses deploy/discovery/cstr_qos_client.xml (discovery client profile);
#   --client mixed: the ops host xml, the plant and controllers hosts env (default: both
#                   mechanisms at once).
#   --cut S:        seconds the controllers' host stays cut off (default 6, past the 3 s lease).
#   --kill-server 0|1|none: the discovery server killed during the cut (default 0, the primary).
#   --strict:       fail when a service aborts on the known Fast DDS assertion (default: restart
#                   it once, as systemd would, and say so).
# Exit codes: 0 passed, 1 failed, 2 bad arguments, 77 skipped (no network namespaces here).
set -uo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
# shellcheck source=/dev/null
. "$here/lib/netns.sh"  # netns_probe, netns_add, netns_veth, netns_del, netns_list
root="$(cd "$here/.." && pwd)"
bin="$root/build/bin"
out=""
client=mixed
cut_s=6
kill_server=0
strict=0
while [ $# -gt 0 ]; do
  case "$1" in
    --bin) bin="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --client) client="$2"; shift 2 ;;
    --cut) cut_s="$2"; shift 2 ;;
    --kill-server) kill_server="$2"; shift 2 ;;
    --strict) strict=1; shift ;;
    -h | --help) sed -n '2,/^set -uo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "multihost: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
case "$client" in mixed | env | xml) ;; *) echo "multihost: --client = '$client'; allowed: mixed, env, xml" >&2; exit 2 ;; esac
[ -n "$out" ] || out="$root/out/multihost/$(date +%Y%m%dT%H%M%S)-$$"
mkdir -p "$out"
out="$(cd "$out" && pwd)"

now_ms() { date +%s%3N; }
t0=$(now_ms)
secs() { printf '%d.%d' $(($1 / 1000)) $((($1 % 1000) / 100)); }  # ms -> "s.d"
elapsed() { secs $(($(now_ms) - t0)); }
log() { echo "$(date +%H:%M:%S) [$(elapsed) s] multihost: $*" | tee -a "$out/multihost.log"; }
die() { log "FAILED: $*"; exit 1; }
skip() { log "SKIPPED: $*"; exit 77; }

# --- preflight -------------------------------------------------------------------------------
for exe in cstr-plant cstr-controller cstr-supervisor cstrctl cstr-historian; do
  [ -x "$bin/$exe" ] || die "$bin/$exe is missing (build it first)"
done
# `fastdds discovery` is a thin Python wrapper that runs fast-discovery-server as a child; we
# run the same program directly, so that its pid is the one we kill and reap.
ds_cmd=()
if command -v fast-discovery-server >/dev/null; then
  ds_cmd=(fast-discovery-server)
elif command -v fastdds >/dev/null; then
  ds_cmd=(setsid fastdds discovery)  # own process group: killed as a group
else
  skip "no Fast DDS discovery server (fastdds-tools) installed"
fi
command -v ip >/dev/null || skip "iproute2 is not installed"

P="cstr$$"
SW="$P-sw"
HOSTS=(plant ctrl ops)
declare -A ADDR=([plant]=10.20.0.11 [ctrl]=10.20.0.12 [ops]=10.20.0.13)
declare -A ENVFILE=([plant]=plant-host.env [ctrl]=controllers-host.env [ops]=ops-host.env)
declare -A PID=()      # name -> pid of every process started here
declare -A GROUP=()    # name -> 1 if started in its own process group
declare -A HOST_OF=()  # name -> host, and ARGS_OF: its command (\x1f-separated), to restart it
declare -A ARGS_OF=()
restarts=()
made_ns=()

cleanup() {
  local rc=$?
  trap - EXIT INT TERM
  for name in "${!PID[@]}"; do
    local p=${PID[$name]}
    if [ -n "${GROUP[$name]:-}" ]; then kill -KILL -- "-$p" 2>/dev/null; fi
    kill -KILL "$p" 2>/dev/null
  done
  for name in "${!PID[@]}"; do wait "${PID[$name]}" 2>/dev/null; done
  # Anything else still inside our namespaces (started by a process of ours) goes too.
  [ ${#made_ns[@]} -eq 0 ] || netns_del "${made_ns[@]}"
  local left
  left=$(netns_list "$P-" | wc -l)
  [ "$left" = 0 ] || echo "multihost: warning: $left namespace(s) $P-* could not be removed" >&2
  log "cleaned up (processes killed and reaped, namespaces removed); logs in $out"
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# Can we make namespaces at all (root / CAP_SYS_ADMIN + CAP_NET_ADMIN)?
why=$(netns_probe "$P-probe") || skip "$why"
netns_clean_stale cstr  # namespaces cstr<pid>-* of runs killed before their cleanup

# --- the network ---------------------------------------------------------------------------
log "building hosts ${HOSTS[*]} as namespaces $P-* joined by a bridge without multicast"
netns_add "$SW" || die "ip netns add $SW"
made_ns+=("$SW")
ip -n "$SW" link add br0 type bridge mcast_snooping 0 || die "cannot create the bridge"
ip -n "$SW" link set br0 up
for h in "${HOSTS[@]}"; do
  ns="$P-$h"
  netns_add "$ns" || die "ip netns add $ns"
  made_ns+=("$ns")
  netns_veth "$ns" eth0 "${ADDR[$h]}/24" "$SW" "p-$h" || die "cannot create the veth of $h"
  ip -n "$SW" link set "p-$h" master br0
  # The switch floods no multicast to this port (with snooping off, multicast is flooded or not
  # at all): multicast SPDP announcements go nowhere. No process runs yet, so none saw it on.
  ip -n "$SW" link set dev "p-$h" type bridge_slave mcast_flood off || die "bridge port mcast_flood off not supported"
  ip -n "$ns" link set eth0 multicast off
done

# --- environment of each host: its environment file, with /opt/cstr mapped to this checkout ---
# The units read /etc/cstr/cstr.env = deploy/systemd/env/<host>.env (docs/operations.md).
declare -A HOSTENV=()
for h in "${HOSTS[@]}"; do
  vars=()
  while IFS= read -r line; do
    case "$line" in '' | '#'*) continue ;; esac
    key="${line%%=*}"
    value="${line#*=}"
    value="${value%\"}"; value="${value#\"}"
    value="${value//\/opt\/cstr/$root}"
    vars+=("$key=$value")
  done <"$root/deploy/systemd/env/${ENVFILE[$h]}"
  mode="$client"
  if [ "$client" = mixed ]; then
    if [ "$h" = ops ]; then mode="xml"; else mode="env"; fi
  fi
  if [ "$mode" = xml ]; then
    # The discovery-client profile instead of ROS_DISCOVERY_SERVER.
    filtered=()
    for v in "${vars[@]}"; do
      case "$v" in ROS_DISCOVERY_SERVER=* | FASTRTPS_DEFAULT_PROFILES_FILE=*) ;; *) filtered+=("$v") ;; esac
    done
    vars=("${filtered[@]}" "FASTRTPS_DEFAULT_PROFILES_FILE=$root/deploy/discovery/cstr_qos_client.xml")
  fi
  HOSTENV[$h]="${vars[*]}"
  log "host $h (${ADDR[$h]}): discovery via $mode: ${vars[*]}"
done
domain=$(for v in ${HOSTENV[ops]}; do case "$v" in CSTR_DOMAIN=*) echo "${v#CSTR_DOMAIN=}" ;; esac; done)
[ -n "$domain" ] || die "CSTR_DOMAIN missing from deploy/systemd/env/${ENVFILE[ops]}"

# start NAME HOST CMD...: runs CMD in HOST's namespace with HOST's environment; log in $out/NAME.log.
start() {
  local name="$1" h="$2"
  shift 2
  HOST_OF[$name]=$h
  ARGS_OF[$name]="$(printf '%s\x1f' "$@")"
  local envv=() v
  for v in ${HOSTENV[$h]}; do
    # As cstr-discovery.service (UnsetEnvironment=): a server's XML defines its participant, the
    # clients' profiles and server list must not apply to it.
    case "$name:$v" in discovery-*:ROS_DISCOVERY_SERVER=* | discovery-*:FASTRTPS_DEFAULT_PROFILES_FILE=*) continue ;; esac
    envv+=("$v")
  done
  ip netns exec "$P-$h" env -u ROS_DISCOVERY_SERVER -u FASTRTPS_DEFAULT_PROFILES_FILE "${envv[@]}" "$@" \
    >"$out/$name.log" 2>&1 &
  PID[$name]=$!
  [ "${1:-}" = setsid ] && GROUP[$name]=1
  echo "$name ${PID[$name]}" >>"$out/pids.txt"
  log "started $name on $h (pid ${PID[$name]}): $*"
}
stop() {  # SIGTERM, 10 s, then SIGKILL; returns the exit code
  local name="$1" p=${PID[$1]} rc target
  target=$p
  [ -n "${GROUP[$name]:-}" ] && target="-$p"
  kill -TERM -- "$target" 2>/dev/null
  for _ in $(seq 100); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
  kill -KILL -- "$target" 2>/dev/null
  wait "$p"; rc=$?
  unset "PID[$name]"
  return $rc
}
kill9() {
  local name="$1" p=${PID[$1]} target
  target=$p
  [ -n "${GROUP[$name]:-}" ] && target="-$p"
  kill -KILL -- "$target"; wait "$p" 2>/dev/null
  unset "PID[$name]"
  log "kill -9 $name (pid $p)"
}
alive() { kill -0 "${PID[$1]}" 2>/dev/null; }

# ctl ARGS...: cstrctl on the ops host; its JSON reply in $out/ctl.json; the exit code returned.
ctl() {
  local envv
  read -r -a envv <<<"${HOSTENV[ops]}"
  ip netns exec "$P-ops" env -u ROS_DISCOVERY_SERVER -u FASTRTPS_DEFAULT_PROFILES_FILE "${envv[@]}" \
    "$bin/cstrctl" --domain "$domain" --timeout 10 --json "$@" >"$out/ctl.json" 2>"$out/ctl.err"
}
# field EXPR: a value of the last reply (python expression on `r`, the parsed JSON); "" if absent.
field() {
  python3 "$here/lib/multihost_field.py" "$1" "$out/ctl.json"
}
status_field() { ctl status >/dev/null 2>&1; field "$1"; }
# wait_until DESC TIMEOUT_S COMMAND...: polls COMMAND (every 0.2 s) until it succeeds.
wait_until() {
  local desc="$1" limit="$2"
  shift 2
  local start_t
  start_t=$(now_ms)
  while true; do
    if "$@"; then
      waited=$(secs $(($(now_ms) - start_t)))
      return 0
    fi
    [ $(($(now_ms) - start_t)) -lt $((limit * 1000)) ] || die "timed out after $limit s waiting for $desc"
    sleep 0.2
  done
}
# A service that died fails the run, with one exception: Debian's Fast DDS 2.9.1 is built with
# assertions, and a reader that re-matches a writer after a network partition can abort in
# StatefulReader::NotifyChanges ("Assertion `false == aux_ch->isRead' failed", seen in the
# supervisor). The systemd units restart every service (Restart=always), so we do the same, once
# per service, and report it loudly; --strict fails instead.
services_alive() {
  local n rc args
  for n in plant pid hybrid supervisor historian; do
    if [ -n "${PID[$n]:-}" ] && ! alive "$n"; then
      wait "${PID[$n]}"; rc=$?
      unset "PID[$n]"
      if [ "$strict" = 0 ] && [ $rc = 134 ] && grep -q "StatefulReader.*NotifyChanges.*isRead' failed" "$out/$n.log" &&
         ! printf '%s\n' "${restarts[@]}" | grep -qx "$n"; then
        restarts+=("$n")
        log "WARNING: $n aborted on the Fast DDS 2.9.1 assertion in StatefulReader::NotifyChanges; restarting it as its unit would (Restart=always)"
        mv "$out/$n.log" "$out/$n.aborted.log"
        IFS=$'\x1f' read -r -a args <<<"${ARGS_OF[$n]}"
        start "$n" "${HOST_OF[$n]}" "${args[@]}"
        continue
      fi
      die "$n exited with $rc; its log: $(tail -n 5 "$out/$n.log")"
    fi
  done
}
mode_is() { services_alive; [ "$(status_field "r['body']['plant']['mode']")" = "$1" ]; }
active_is() { services_alive; ctl status >/dev/null 2>&1 && [ "$(field "r['body']['active']['id']")" = "$1" ] &&
  [ "$(field "r['body']['plant']['applied_controller']")" = "$1" ] && [ "$(field "r['body']['plant']['mode']")" = normal ]; }
controller_alive() { services_alive; ctl status >/dev/null 2>&1 &&
  [ "$(field "[c.get('alive') for c in r['body']['controllers'] if c.get('id') == '$1'][0]")" = True ]; }
seq_now() { status_field "r['body']['plant']['seq']"; }
resumed() { services_alive; ctl status >/dev/null 2>&1 && [ "$(field "r['body']['plant']['mode']")" = normal ] &&
  [ -n "$(field "r['body']['plant']['applied_controller']")" ] && [ -n "$(field "r['body']['active']['id']")" ]; }

declare -A T=()  # measured times

# --- discovery servers -----------------------------------------------------------------------
mkdir -p "$out/discovery-1"
start discovery-0 ops "${ds_cmd[@]}" -i 0 -x "$root/deploy/discovery/discovery-server-0.xml"
# The backup server keeps its discovery database in its working directory.
pushd "$out/discovery-1" >/dev/null || die "cd $out/discovery-1"
start discovery-1 plant "${ds_cmd[@]}" -i 1 -x "$root/deploy/discovery/discovery-server-1.xml"
popd >/dev/null || die "popd"
wait_until "the discovery servers" 10 grep -q "Server is running" "$out/discovery-0.log"
wait_until "the backup discovery server" 10 grep -q "Server is running" "$out/discovery-1.log"

# --- the services, as their systemd units start them ------------------------------------------
cfg="$root/deploy/config"
fastdds shm clean >/dev/null 2>&1 || true
start historian ops "$bin/cstr-historian" --config "$cfg/historian.toml" record --domain "$domain" --db "$out/historian.db"
start plant plant "$bin/cstr-plant" --config "$cfg/plant.toml" --domain "$domain"
start pid ctrl "$bin/cstr-controller" --config "$cfg/controller-pid.toml" --domain "$domain"
start hybrid ctrl "$bin/cstr-controller" --config "$cfg/controller-hybrid.toml" --domain "$domain"
start supervisor ops "$bin/cstr-supervisor" --config "$cfg/supervisor.toml" --domain "$domain"

wait_until "the supervisor to put pid in charge across the hosts" 60 active_is pid
T[startup]=$(elapsed)
log "loop closed across the hosts: pid in charge, plant normal ($(elapsed) s after the start)"

# --- no multicast: without the discovery servers, nothing is found ----------------------------
ip netns exec "$P-plant" env -u ROS_DISCOVERY_SERVER -u FASTRTPS_DEFAULT_PROFILES_FILE \
  "CSTR_DOMAIN=$domain" "$bin/cstrctl" --domain "$domain" --qos "$root/deploy/qos/cstr_qos.xml" --timeout 2 status \
  >"$out/nodiscovery.log" 2>&1
rc=$?
[ $rc -eq 4 ] || die "a cstrctl with SIMPLE (multicast) discovery on the plant host answered $rc, expected 4 (no supervisor found): is multicast really off? $(cat "$out/nodiscovery.log")"
log "without the discovery servers a participant finds nothing (cstrctl exit 4, no supervisor): multicast is off"

# --- setpoint step -----------------------------------------------------------------------------
ctl setpoint 1.2 || die "cstrctl setpoint 1.2: $(cat "$out/ctl.json" "$out/ctl.err")"
log "setpoint 1.2 mol/L: $(field "r['message']")"
sp_is() { [ "$(status_field "round(r['body']['plant']['setpoint'], 6)")" = 1.2 ]; }
wait_until "the plant to apply setpoint 1.2" 10 sp_is
sleep 3
services_alive
log "C_B = $(status_field "round(r['body']['plant']['c_b'], 4)") mol/L after 3 s under pid"

# --- live swap ---------------------------------------------------------------------------------
# Under CPU starvation a standby's 300 ms status lease can lapse for a moment; the supervisor then
# refuses the swap ("not alive"): wait until it is alive and ask again (3 tries).
# "already in charge" (a no-op, exit 0) means an earlier try took effect after cstrctl gave up
# waiting, or ownership moved to hybrid by itself under load: either way hybrid is in charge.
for try in 1 2 3; do
  wait_until "hybrid alive before the swap" 20 controller_alive hybrid
  if ctl swap hybrid; then
    field "r['message']" | grep -q "already in charge" && T[swap_ms]="(already in charge)"
    break
  fi
  [ $try = 3 ] && die "cstrctl swap hybrid: $(cat "$out/ctl.json" "$out/ctl.err")"
  log "swap refused ($(field "r['message']")); again"
done
if [ -z "${T[swap_ms]:-}" ]; then
  T[swap_ms]=$(field "r['body'].get('elapsed_ms')")
  T[swap_bump]=$(field "r['body'].get('bump')")
fi
log "swap pid -> hybrid: $(field "r['message']")"
wait_until "hybrid in charge" 10 active_is hybrid
ctl controllers >/dev/null || die "cstrctl controllers"
phi=$(field "[c['parameters'].get('phi') for c in r['body']['controllers'] if c['id'] == 'hybrid'][0]")
[ "$phi" = 0.5 ] || die "hybrid runs with phi = '$phi', expected 0.5 from controller-hybrid.toml"
sleep 2

# --- failover ----------------------------------------------------------------------------------
kill9 hybrid
wait_until "failover to pid" 15 active_is pid
T[failover]=$waited
log "failover: pid in charge and applied $waited s after kill -9 (as seen through cstrctl)"

start hybrid ctrl "$bin/cstr-controller" --config "$cfg/controller-hybrid.toml" --domain "$domain"
wait_until "the restarted hybrid to be seen alive (standby)" 30 controller_alive hybrid
T[rejoin]=$waited
log "restarted hybrid discovered through the servers and alive as standby after $waited s"
sleep 1

# --- the controllers' host cut off ------------------------------------------------------------
ip -n "$P-ctrl" link set eth0 down || die "cannot cut the controllers' host"
log "controllers' host cut off (ip link set eth0 down)"
wait_until "the plant to go fail-safe" 10 mode_is failsafe
T[failsafe]=$waited
log "plant fail-safe, seen by the supervisor $waited s after the cut"
s1=$(seq_now)
# The primary discovery server goes down too: the hosts must find each other again through the
# backup server alone.
if [ "$kill_server" != none ]; then kill9 "discovery-$kill_server"; fi
sleep "$cut_s"
s2=$(seq_now)
{ [ -n "$s1" ] && [ -n "$s2" ] && [ "$s2" -gt "$s1" ]; } || die "the plant stopped sampling during the cut ($s1 -> $s2)"
mode_is failsafe || die "the plant left fail-safe while the controllers were cut off"
log "plant still sampling in fail-safe after ${cut_s} s (sample $s1 -> $s2), past every participant lease (3 s)"

ip -n "$P-ctrl" link set eth0 up || die "cannot restore the controllers' host"
log "link restored (discovery server $kill_server stays down)"
wait_until "control to resume after the link came back" 60 resumed
T[resume]=$waited
log "control resumed: $(field "r['body']['plant']['applied_controller']") applied, $(field "r['body']['active']['id']") active, $waited s after the link came back"
sleep 2
# Still in control (a single late command under CPU starvation may blip fail-safe for a sample:
# what matters is that control holds).
wait_until "the plant to stay under control" 10 mode_is normal

# --- the historian's record ------------------------------------------------------------------
stop historian
rc=$?
[ $rc -eq 0 ] || die "the historian exited with $rc: $(tail -n 5 "$out/historian.log")"
"$bin/cstr-historian" verify --db "$out/historian.db" >"$out/verify.log" 2>&1 || die "historian verify: $(cat "$out/verify.log")"
log "historian: $(tail -n 1 "$out/historian.log")"
"$bin/cstr-historian" export --db "$out/historian.db" --topic event --csv "$out/events.csv" 2>>"$out/verify.log" ||
  die "historian export event"
"$bin/cstr-historian" export --db "$out/historian.db" --topic measurement --csv "$out/measurement.csv" 2>>"$out/verify.log" ||
  die "historian export measurement"
for code in failsafe.enter failsafe.exit failover; do
  grep -q ",$code," "$out/events.csv" || grep -q "$code" "$out/events.csv" || die "no $code event in the historian's record"
done
summary=$(python3 "$here/lib/multihost_record_summary.py" "$out/measurement.csv")
log "historian record verified (hash chain intact); $summary; events failsafe.enter, failsafe.exit, failover present"

# --- done --------------------------------------------------------------------------------------
for n in supervisor pid hybrid plant discovery-1; do stop "$n"; done
T[total]=$(elapsed)
[ ${#restarts[@]} -eq 0 ] || log "WARNING: restarted after the Fast DDS assertion: ${restarts[*]}"
echo
echo "multihost: PASSED (client mode $client, domain $domain)"
printf '  %-46s %s\n' "loop closed after start [s]" "${T[startup]}" \
  "swap pid -> hybrid: elapsed [ms], bump [1/min]" "${T[swap_ms]}, ${T[swap_bump]:-}" \
  "failover after kill -9 (via cstrctl polling) [s]" "${T[failover]}" \
  "restarted standby seen alive [s]" "${T[rejoin]}" \
  "fail-safe seen after the cut [s]" "${T[failsafe]}" \
  "control resumed after the link came back [s]" "${T[resume]}" \
  "total [s]" "${T[total]}"
exit 0
