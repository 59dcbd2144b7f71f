#!/usr/bin/env bash
# Network namespaces for the tests that run the services on separate "hosts": scripts/multihost.sh
# (sources this file) and the NetFaults tests of tests/integration/test_faults.cpp (run it as
# `netns.sh COMMAND ARGS...`). One copy of how a namespace is made, joined, probed and removed.
# Needs CAP_NET_ADMIN and CAP_SYS_ADMIN (root in a container is enough).
#
#   probe NAME                        exit 0 if namespaces can be made here; else the reason on stdout, exit 1
#   add NS                            a namespace with its loopback up
#   veth NS_A IF_A ADDR_A NS_B IF_B [ADDR_B]
#                                     a veth pair IF_A in NS_A - IF_B in NS_B, both up; ADDR = a.b.c.d/len or ""
#   del NS...                         SIGKILL what still runs inside each namespace, then remove it
#   clean-stale PREFIX                remove the namespaces PREFIX<pid>-* whose pid no longer exists
#                                     (a run killed before it could clean up)
#   list PREFIX                       the names of the namespaces PREFIX*, one a line

netns_probe() {
  local err
  if ! err=$(ip netns add "$1" 2>&1); then
    echo "ip netns add failed (needs CAP_NET_ADMIN and CAP_SYS_ADMIN): $err"
    return 1
  fi
  ip netns del "$1"
}

netns_add() {
  ip netns add "$1" && ip -n "$1" link set lo up
}

netns_veth() {
  local ns_a="$1" if_a="$2" addr_a="$3" ns_b="$4" if_b="$5" addr_b="${6:-}"
  ip link add "$if_a" netns "$ns_a" type veth peer name "$if_b" netns "$ns_b" || return 1
  if [ -n "$addr_a" ]; then ip -n "$ns_a" addr add "$addr_a" dev "$if_a" || return 1; fi
  if [ -n "$addr_b" ]; then ip -n "$ns_b" addr add "$addr_b" dev "$if_b" || return 1; fi
  ip -n "$ns_a" link set "$if_a" up && ip -n "$ns_b" link set "$if_b" up
}

netns_list() {
  ip netns list 2>/dev/null | awk -v p="$1" 'index($1, p) == 1 { print $1 }'
}

netns_del() {
  local ns p rc=0
  # The processes first: a namespace with a process in it outlives `ip netns del`.
  for ns in "$@"; do
    for p in $(ip netns pids "$ns" 2>/dev/null); do kill -KILL "$p" 2>/dev/null; done
  done
  for ns in "$@"; do ip netns del "$ns" 2>/dev/null || rc=1; done
  return $rc
}

netns_clean_stale() {
  local ns pid
  for ns in $(netns_list "$1"); do
    pid=${ns#"$1"}
    pid=${pid%%-*}
    case "$pid" in '' | *[!0-9]*) continue ;; esac
    [ -e "/proc/$pid" ] || netns_del "$ns"
  done
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  set -uo pipefail
  cmd="${1:-}"
  shift || true
  case "$cmd" in
    probe) netns_probe "$@" ;;
    add) netns_add "$@" ;;
    veth) netns_veth "$@" ;;
    del) netns_del "$@" ;;
    clean-stale) netns_clean_stale "$@" ;;
    list) netns_list "$@" ;;
    *) echo "netns.sh: unknown command '$cmd'; allowed: probe, add, veth, del, clean-stale, list" >&2; exit 2 ;;
  esac
fi
