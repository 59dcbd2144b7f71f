#!/usr/bin/env bash
# Checks the example service configs of deploy/config/ against the executables that read them.
#
# No service has a "validate the config and exit" flag, so each example is proven by running it:
#  - good:      the executable starts with `--config FILE` on a private DDS domain and runs
#               cleanly (the plant for a bounded --duration, the historian for bounded --seconds; the controllers and
#               the supervisor for 2 s, then SIGTERM) and exits 0;
#  - bad value: the same file with one value out of range (period = -1, silence-periods = 0) or
#               domain = 999 exits with code 2 and a message naming the key;
#  - unknown:   the same file plus `no-such-key = 1` exits with code 2 naming the key;
#  - override:  a flag on the command line wins over the file (a bad period in the file, a good
#               --period on the command line: runs).
#  - field I/O: each deploy/config/field-io-*.toml register map is served by cstr-vplc for 1 s
#               (when it is built) and refused with an unknown key; the analyser's map takes
#               --c-af and --feed-step, and a step out of its range or on a written [c_af] is refused.
# Every process is started here, killed by its pid if still running, and reaped.
#
# Usage: scripts/check_configs.sh [BIN_DIR]      (default: build/bin)
set -uo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
bin="${1:-$root/build/bin}"
cfg="$root/deploy/config"
work="$(mktemp -d "${TMPDIR:-/tmp}/cstr-check-configs.XXXXXX")"
# Above the integration tests' domains (harness.hpp: 20..219), so a run never joins one of theirs.
domain=$((220 + $$ % 13))
qos="$root/deploy/qos/cstr_qos.xml"
failures=0
checks=0
pids=()

cleanup() {
  for p in "${pids[@]}"; do
    kill -KILL "$p" 2>/dev/null
    wait "$p" 2>/dev/null
  done
  rm -rf "$work"
}
trap cleanup EXIT

ok() { checks=$((checks + 1)); printf 'ok    %s\n' "$1"; }
fail() {
  checks=$((checks + 1)); failures=$((failures + 1))
  printf 'FAIL  %s\n' "$1"
  [ -n "${2:-}" ] && [ -f "$2" ] && sed 's/^/      | /' "$2" | tail -n 15
}

for exe in cstr-plant cstr-controller cstr-supervisor cstr-historian; do
  if [ ! -x "$bin/$exe" ]; then
    echo "check_configs: $bin/$exe is missing (build it first)" >&2
    exit 2
  fi
done

# The command that runs example $1 with config file $2, as its systemd unit does: the executable
# and --config FILE (the historian's file keeps its keys in a [record] table).
command_of() {
  case "$1" in
    plant) echo "$bin/cstr-plant --config $2" ;;
    controller-pid | controller-hybrid | controller-cascade) echo "$bin/cstr-controller --config $2" ;;
    supervisor) echo "$bin/cstr-supervisor --config $2" ;;
    historian) echo "$bin/cstr-historian --config $2 record" ;;
  esac
}
scratch_flags() {
  case "$1" in
    historian) echo "--db $work/$1.db" ;;
    *) echo "" ;;
  esac
}
# Bounded runs exit by themselves; the others are stopped after 2 s.
bounded_flags() {
  case "$1" in
    plant) echo "--duration 1" ;;   # model minutes = 1 s at time-scale 1
    historian) echo "--seconds 2" ;;   # wall seconds
    *) echo "" ;;
  esac
}
# A value the service must refuse, as "key value message-regex".
bad_value_of() {
  case "$1" in
    supervisor) echo "silence-periods 0 silence[-_]periods" ;;
    *) echo "period -1 period" ;;
  esac
}

# run_clean NAME LOG CMD...: runs CMD; bounded commands must exit 0 by themselves within 30 s,
# the others must still run after 2 s and exit 0 on SIGTERM.
run_clean() {
  local name="$1" log="$2" bounded="$3"
  shift 3
  "$@" >"$log" 2>&1 &
  local pid=$! rc
  pids+=("$pid")
  if [ "$bounded" = yes ]; then
    local waited=0
    while kill -0 "$pid" 2>/dev/null && [ $waited -lt 300 ]; do sleep 0.1; waited=$((waited + 1)); done
    if kill -0 "$pid" 2>/dev/null; then
      kill -KILL "$pid"; wait "$pid" 2>/dev/null
      fail "$name: still running after 30 s" "$log"; return
    fi
  else
    sleep 2
    if ! kill -0 "$pid" 2>/dev/null; then
      wait "$pid"; rc=$?
      fail "$name: exited with $rc within 2 s" "$log"; return
    fi
    kill -TERM "$pid"
  fi
  wait "$pid"; rc=$?
  if [ $rc -ne 0 ]; then fail "$name: exit code $rc, expected 0" "$log"; return; fi
  if grep -qE ': (error|fatal):' "$log"; then fail "$name: an error was reported" "$log"; return; fi
  ok "$name"
}

# refused NAME LOG REGEX CMD...: CMD must exit 2 and print a message matching REGEX.
refused() {
  local name="$1" log="$2" regex="$3" rc
  shift 3
  timeout 30 "$@" >"$log" 2>&1
  rc=$?
  if [ $rc -ne 2 ]; then fail "$name: exit code $rc, expected 2" "$log"; return; fi
  if ! grep -qiE "$regex" "$log"; then fail "$name: the message does not name '$regex'" "$log"; return; fi
  ok "$name: $(grep -iE "$regex" "$log" | head -n 1)"
}

# Replaces (or adds) `key = value` in a copy of a config file.
with_value() {
  local src="$1" key="$2" value="$3" dst="$4"
  if grep -qE "^${key}[[:space:]]*=" "$src"; then
    sed -E "s|^${key}[[:space:]]*=.*|${key} = ${value}|" "$src" >"$dst"
  else
    { cat "$src"; echo "${key} = ${value}"; } >"$dst"
  fi
}

fastdds shm clean >/dev/null 2>&1 || true
echo "check_configs: examples in $cfg, executables in $bin, DDS domain $domain"
for name in plant controller-pid controller-hybrid controller-cascade supervisor historian; do
  file="$cfg/$name.toml"
  if [ ! -f "$file" ]; then fail "$name: $file is missing"; continue; fi
  read -r -a scratch <<<"$(scratch_flags "$name")"
  read -r -a bounded <<<"$(bounded_flags "$name")"
  is_bounded=no
  [ ${#bounded[@]} -gt 0 ] && is_bounded=yes
  common=(--domain "$domain" --qos "$qos" "${scratch[@]}")

  # 1. the example as it is
  read -r -a cmd <<<"$(command_of "$name" "$file")"
  run_clean "$name.toml runs" "$work/$name.good.log" "$is_bounded" "${cmd[@]}" "${common[@]}" "${bounded[@]}"

  # 2. one bad value
  read -r key value regex <<<"$(bad_value_of "$name")"
  with_value "$file" "$key" "$value" "$work/$name.bad.toml"
  read -r -a cmd <<<"$(command_of "$name" "$work/$name.bad.toml")"
  refused "$name.toml with $key = $value is refused" "$work/$name.bad.log" "$regex" \
    "${cmd[@]}" "${common[@]}" "${bounded[@]}"

  # 3. a domain out of range (checked while parsing, before any DDS entity exists)
  with_value "$file" domain 999 "$work/$name.domain.toml"
  read -r -a cmd <<<"$(command_of "$name" "$work/$name.domain.toml")"
  refused "$name.toml with domain = 999 is refused" "$work/$name.domain.log" "domain" \
    "${cmd[@]}" --qos "$qos" "${scratch[@]}" "${bounded[@]}"

  # 4. an unknown key
  { cat "$file"; echo "no-such-key = 1"; } >"$work/$name.unknown.toml"
  read -r -a cmd <<<"$(command_of "$name" "$work/$name.unknown.toml")"
  refused "$name.toml with an unknown key is refused" "$work/$name.unknown.log" "no-such-key" \
    "${cmd[@]}" "${common[@]}" "${bounded[@]}"
done

# 5. command-line flags override the file
with_value "$cfg/plant.toml" period -1 "$work/override.toml"
run_clean "plant: --period on the command line overrides period = -1 in the file" "$work/override.log" yes \
  "$bin/cstr-plant" --config "$work/override.toml" --period 0.01 --domain "$domain" --qos "$qos" --duration 1

# 6. an enumerated value
with_value "$cfg/plant.toml" failsafe '"maybe"' "$work/failsafe.toml"
refused "plant.toml with failsafe = \"maybe\" is refused" "$work/failsafe.log" "failsafe" \
  "$bin/cstr-plant" --config "$work/failsafe.toml" --domain "$domain" --qos "$qos" --duration 1

# The field I/O register maps (docs/field_io.md): cstr-vplc serves each for 1 s, and refuses one
# with an unknown key; the analyser's map takes --feed-step, and refuses a step outside its range.
if [ -x "$bin/cstr-vplc" ]; then
  port=$((15100 + $$ % 800))
  vplc=("$bin/cstr-vplc" --listen "127.0.0.1:$port" --seconds 1)
  for file in "$cfg"/field-io-*.toml; do
    name="$(basename "$file")"
    run_clean "$name serves" "$work/$name.good.log" yes "${vplc[@]}" --io-config "$file"
    { cat "$file"; echo "no-such-key = 1"; } >"$work/$name.unknown.toml"
    refused "$name with an unknown key is refused" "$work/$name.unknown.log" "no-such-key" \
      "${vplc[@]}" --io-config "$work/$name.unknown.toml"
  done
  analyser="$cfg/field-io-vplc-analyser.toml"
  run_clean "field-io-vplc-analyser.toml with --feed-step serves" "$work/analyser.step.log" yes \
    "${vplc[@]}" --io-config "$analyser" --c-af 10.5 --feed-step 0.2:11
  refused "field-io-vplc-analyser.toml with --feed-step 0.2:25 is refused" "$work/analyser.bad.log" \
    "feed-step.*25.*out of range" "${vplc[@]}" --io-config "$analyser" --feed-step 0.2:25
  refused "field-io-vplc.toml (a written C_Af) with --feed-step is refused" "$work/holding.step.log" \
    "feed-step.*not an input register" "${vplc[@]}" --io-config "$cfg/field-io-vplc.toml" --feed-step 0.2:11
fi

echo "check_configs: $((checks - failures)) of $checks checks passed"
[ $failures -eq 0 ]
