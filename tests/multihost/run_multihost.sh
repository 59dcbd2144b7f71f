#!/usr/bin/env bash
# ctest driver of scripts/multihost.sh (tests/multihost/CMakeLists.txt, label multihost).
#   run_multihost.sh scenario  BIN_DIR OUT_DIR   the whole scenario must pass;
#   run_multihost.sh interrupt BIN_DIR OUT_DIR   SIGTERM to the script once the loop runs across
#                                                the hosts: it must exit 143 and clean up.
# Either way, afterwards no namespace of the run may be left and no process it started may be
# alive (scripts/multihost.sh lists them in OUT_DIR/pids.txt). Exit 77 = skipped (no netns).
set -uo pipefail
mode="$1" bin="$2" out="$3"
root="$(cd "$(dirname "$0")/../.." && pwd)"
rm -rf "$out"
mkdir -p "$out"

"$root/scripts/multihost.sh" --bin "$bin" --out "$out" &
pid=$!
if [ "$mode" = interrupt ]; then
  for _ in $(seq 600); do
    grep -q "loop closed across the hosts" "$out/multihost.log" 2>/dev/null && break
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.1
  done
  kill -TERM "$pid" 2>/dev/null
fi
wait "$pid"
rc=$?
echo "run_multihost: scripts/multihost.sh exited with $rc"
[ $rc -eq 77 ] && exit 77

fail=0
left=$("$root/scripts/lib/netns.sh" list "cstr$pid-" | wc -l)
if [ "$left" != 0 ]; then echo "run_multihost: FAIL: $left namespace(s) cstr$pid-* left behind"; fail=1; fi
if [ -f "$out/pids.txt" ]; then
  while read -r name p; do
    if [ -e "/proc/$p" ] && [ "$(awk '{print $3}' "/proc/$p/stat" 2>/dev/null)" != Z ] &&
       tr '\0' ' ' <"/proc/$p/cmdline" 2>/dev/null | grep -q "$out\|cstr-\|discovery"; then
      echo "run_multihost: FAIL: $name (pid $p) is still running"; fail=1
    fi
  done <"$out/pids.txt"
  echo "run_multihost: $(wc -l <"$out/pids.txt") processes started, none left running"
else
  echo "run_multihost: FAIL: no $out/pids.txt"; fail=1
fi

case "$mode" in
  scenario) [ $rc -eq 0 ] || fail=1 ;;
  interrupt) [ $rc -eq 143 ] || { echo "run_multihost: FAIL: expected exit 143 after SIGTERM"; fail=1; } ;;
esac
exit $fail
