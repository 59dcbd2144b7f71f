#!/usr/bin/env bash
# Static checks of the deployment files (deploy/): Docker does not run on the project's machines,
# and systemd is not the init of a build sandbox, so nothing here is started; each file is parsed
# and checked against the rules below and against the rest of the repository.
#
#  systemd  deploy/systemd/*.service: `systemd-analyze verify` judges the syntax (sections, keys,
#           values, ExecStart executable; the template instantiated as @pid and @hybrid, ExecStart
#           pointed at the built executables or at stubs); then the project's policy, which no
#           tool knows: restart policy, ordering after network-online.target and the discovery
#           server, the host's EnvironmentFile, --config of an existing example, --domain
#           ${CSTR_DOMAIN}, Type=notify with a WatchdogSec of 1..60 s (the services ping it from
#           their loop thread).
#  env      deploy/systemd/env/*.env: KEY=VALUE lines; CSTR_DOMAIN in 0..232, the same on every
#           host; FASTRTPS_DEFAULT_PROFILES_FILE names a UDP-only profiles file of the repository;
#           ROS_DISCOVERY_SERVER lists the discovery servers of deploy/discovery/ by id.
#  xml      every deploy/**/*.xml is well-formed (python3 xml, the security templates too); the
#           discovery servers' GUID
#           prefixes follow their ids; the client profile (deploy/discovery/cstr_qos_client.xml)
#           lists the same servers and has the endpoint profiles of deploy/qos/cstr_qos.xml.
#  docker   deploy/docker/Dockerfile: hadolint when installed, and always a rule checker of the
#           hadolint rules that apply (DL3000 DL3002 DL3003 DL3004 DL3006 DL3007 DL3009 DL3014
#           DL3015 DL3020 DL3025 DL4006) plus ours: Debian 12 bases, the build stage runs
#           scripts/setup.sh, every COPY source exists, the runtime stage installs the package of
#           every shared library the built executables load (ldd + dpkg -S, when they are built).
#  compose  deploy/docker/compose.yaml parses (python3-yaml) and runs the four services and two
#           discovery servers with a restart policy, UDP-only profiles (or ipc: host), existing
#           configs, ROS_DISCOVERY_SERVER matching the servers' addresses and ports, and a
#           healthcheck testing the age of each service's --health-file.
#  shell    shellcheck of the deployment scripts, when shellcheck is installed.
#
# Usage: scripts/check_deploy.sh [--bin DIR] [--sync]
#   --bin DIR  built executables (default build/bin): systemd-analyze resolves them, ldd reads them
#   --sync     first copy deploy/qos/cstr_qos.xml's endpoint profiles into cstr_qos_client.xml
# Exit code 0 when every check passes, 1 otherwise.
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
bin="$root/build/bin"
sync=0
while [ $# -gt 0 ]; do
  case "$1" in
    --bin) bin="$2"; shift 2 ;;
    --sync) sync=1; shift ;;
    -h | --help) sed -n '2,/^set -uo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "check_deploy: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
exec python3 "$here/lib/check_deploy.py" "$root" "$bin" "$sync"
