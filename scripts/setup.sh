#!/usr/bin/env bash
# Installs every Debian package the project needs, and the pinned npm packages (the
# independent MCAP reader of tests/mcap, uPlot for cstr-hmi's page, puppeteer-core for its browser
# test); does nothing when all are present.
# Idempotent: `apt-get update` runs at most once, and only if something is missing.
set -euo pipefail

# prometheus-cpp-dev: --metrics; libsystemd-dev: sd_notify (READY, watchdog); prometheus: promtool,
# which lints /metrics in ctest; libzstd-dev: zstd-compressed MCAP chunks (used when present);
# systemd: systemd-analyze verify of deploy/systemd in scripts/check_deploy.sh; libmodbus-dev (3.1.6):
# the Modbus TCP field I/O and the virtual PLC cstr-vplc (docs/field_io.md); libnlopt-cxx-dev: the
# independent oracle of the MPC's QP solver in the unit tests (the product does not link it).
PACKAGES=(
  build-essential cmake pkg-config
  libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools
  libeigen3-dev libsundials-dev libspdlog-dev libgtest-dev libnlopt-cxx-dev
  libsqlite3-dev sqlite3 libssl-dev openssl
  libcli11-dev nlohmann-json3-dev
  gnuplot-nox python3-scipy python3-yaml iproute2
  stress-ng linux-perf systemd
  libcivetweb-dev libboost-dev chromium sslscan
  prometheus-cpp-dev libsystemd-dev prometheus libzstd-dev libmodbus-dev
  clang-format clang-tidy
)
# node and npm run the MCAP export's independent reader (@mcap/core, tests/mcap); a node that
# did not come from Debian (nvm, NodeSource) is used as it is.
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then PACKAGES+=(nodejs npm); fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
else
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  echo "setup: installing ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The versions pinned in tests/mcap/package-lock.json; skipped when they are already there.
MCAP_DIR="$(cd "$(dirname "$0")/.." && pwd)/tests/mcap"
if [ ! -d "$MCAP_DIR/node_modules/@mcap/core" ]; then
  echo "setup: npm ci in $MCAP_DIR"
  # Only one test needs it: without the registry that test says it is skipped and why, and
  # the rest of the suite still runs.
  npm ci --prefix "$MCAP_DIR" --no-audit --no-fund --loglevel=error ||
    echo "setup: warning: npm ci in $MCAP_DIR failed; the MCAP reader test will be skipped" >&2
fi

# cstr-hmi's page serves uPlot from services/hmi/web/node_modules, and its browser test drives
# chromium with puppeteer-core (tests/hmi); both pinned by their package-lock.json.
ROOT_DIR="$(cd "$(dirname "$0")/.." && pwd)"
for dir_pkg in "services/hmi/web:uplot" "tests/hmi:puppeteer-core"; do
  dir="$ROOT_DIR/${dir_pkg%%:*}"
  if [ ! -d "$dir/node_modules/${dir_pkg#*:}" ]; then
    echo "setup: npm ci in $dir"
    npm ci --prefix "$dir" --no-audit --no-fund --loglevel=error ||
      echo "setup: warning: npm ci in $dir failed; cstr-hmi's page or its browser test will not work" >&2
  fi
done
