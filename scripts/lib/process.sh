# Sourced by the benchmark scripts. stop_process PID SECONDS: SIGTERM, then SIGKILL if PID is
# still alive after SECONDS, then reap it. Sets STOPPED to "clean" or "killed".
stop_process() {
  kill -TERM "$1" 2>/dev/null || true
  STOPPED=clean
  for _ in $(seq 1 $(($2 * 10))); do
    [ "$(awk '{print $3}' "/proc/$1/stat" 2>/dev/null || echo Z)" = Z ] && break
    sleep 0.1
  done
  if [ "$(awk '{print $3}' "/proc/$1/stat" 2>/dev/null || echo Z)" != Z ]; then
    kill -9 "$1" 2>/dev/null || true
    STOPPED=killed
  fi
  wait "$1" 2>/dev/null || true
}
