#!/usr/bin/env bash
# Installs every Debian package the project needs; does nothing when all are present.
# Idempotent: `apt-get update` runs at most once, and only if something is missing.
set -euo pipefail

PACKAGES=(
  build-essential cmake pkg-config
  libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools
  libeigen3-dev libsundials-dev libspdlog-dev libgtest-dev libgmock-dev
  libsqlite3-dev sqlite3 libssl-dev openssl
  libcli11-dev nlohmann-json3-dev libyaml-cpp-dev
  gnuplot-nox python3-scipy python3-yaml iproute2
  stress-ng linux-perf
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "setup: installing ${missing[*]}"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
