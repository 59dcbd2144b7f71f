#!/usr/bin/env bash
# DDS Security material for the CSTR services (Fast DDS builtin PKI-DH, Access-Permissions,
# AES-GCM-GMAC). Usage:
#
#   scripts/make_certs.sh OUTDIR [--san LIST] [NAME | ROLE:NAME | tls-server:NAME ...]
#
# Creates in OUTDIR (once; later runs reuse them and only add the names given):
#   identity_ca.pem        the identity CA: it certifies who a participant is
#   permissions_ca.pem     a SEPARATE permissions CA: it signs the governance and what each
#                          participant may do. With one CA for both, any certificate holder could
#                          sign a permissions document for itself with its own key, and Fast DDS
#                          2.9.1 would accept it (the signature chains to the trusted CA).
#   governance.smime       deploy/security/governance.xml with the domain ranges, signed
#   private/               the two CA keys: keep them off the hosts that run services
# and per NAME:
#   NAME_cert.pem, NAME_key.pem   identity certificate (subject CN=NAME, OU=ROLE, O=CSTR control)
#                                  and its private key, issued by the identity CA
#   NAME_permissions.smime         deploy/security/permissions/ROLE.xml for that subject, signed
#
# NAME is the participant name, which is what `--security DIR` looks for (DIR/NAME_cert.pem ...):
# the plant's and the supervisor's --name, the controller's --id, the historian's --name
# (record: "historian", replay: "historian-replay"); cstrctl always uses "cstrctl", cstr-hmi
# "cstr-hmi". Under security a request's tool must be its writer's CN, so cstrctl and cstr-hmi
# keep those names (the supervisor refuses and alarms on a request whose tool is not its CN).
# ROLE is plant | controller | supervisor | historian | historian-replay | cstrctl | hmi | viewer
# | identity. hmi: reads measurements and replies, writes requests and nothing else (no events,
# commands, setpoints, epochs, tuning). viewer: reads the loop's state and replies, writes
# nothing, not even a request (a read-only dashboard: viewer:NAME). identity = certificate and
# key only, no permissions: for tests that forge their own. Without a ROLE, NAME must be one
# whose role is known: plant, supervisor, historian, historian-replay, cstrctl, cstr-hmi, and the
# controller ids pid, imc-pid, smc, hybrid. Any other controller id needs controller:ID: an
# unknown name is refused rather than given a role by guess.
# Without names: plant pid hybrid supervisor historian historian-replay cstrctl cstr-hmi.
#
# tls-server:NAME issues an HTTPS server certificate from the same identity CA (so clients trust
# identity_ca.pem, e.g. curl --cacert): NAME_tls_cert.pem and NAME_tls_key.pem (subject
# CN=NAME, OU=tls-server; extendedKeyUsage serverAuth; EC P-256), for cstr-hmi's --tls-cert and
# --tls-key. Its subject alternative names are --san LIST, a comma-separated list of DNS:NAME and
# IP:ADDRESS (what clients connect to; e.g. --san DNS:ops-host,DNS:localhost,IP:127.0.0.1);
# default DNS:localhost,IP:127.0.0.1. It is not a DDS identity: no permissions.
#
# Environment: CSTR_LIVE_DOMAINS (default 0-199) and CSTR_REPLAY_DOMAINS (default 200-232) are
# the domain ranges of the governance and of the grants; CSTR_CERT_DAYS (default 3650) the
# validity of certificates and grants.
set -euo pipefail

usage() { sed -n '2,44p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "make_certs.sh: error: $*" >&2; exit 2; }

[ $# -ge 1 ] || { usage >&2; exit 2; }
case "$1" in -h | --help) usage; exit 0 ;; esac
OUT=$1
shift
SAN="DNS:localhost,IP:127.0.0.1"
NAMES=()
while [ $# -gt 0 ]; do
  case "$1" in
    --san)
      [ $# -ge 2 ] || die "--san needs a value; allowed: DNS:NAME and IP:ADDRESS, comma-separated"
      SAN=$2
      shift 2
      ;;
    --san=*) SAN=${1#--san=}; shift ;;
    -*) die "option '$1' is unknown; allowed: --san LIST" ;;
    *) NAMES+=("$1"); shift ;;
  esac
done
SAN_ITEM='(DNS:[A-Za-z0-9*]([A-Za-z0-9.-]{0,252})|IP:[0-9A-Fa-f:.]{2,45})'
[[ "$SAN" =~ ^$SAN_ITEM(,$SAN_ITEM)*$ ]] ||
  die "--san = '$SAN' is invalid; allowed: a comma-separated list of DNS:NAME and IP:ADDRESS (e.g. DNS:localhost,IP:127.0.0.1)"
set -- ${NAMES[@]+"${NAMES[@]}"}
command -v openssl >/dev/null || die "openssl is not installed"

SRC="$(cd "$(dirname "$0")/.." && pwd)/deploy/security"
[ -f "$SRC/governance.xml" ] || die "$SRC/governance.xml is missing"
DAYS=${CSTR_CERT_DAYS:-3650}
[[ "$DAYS" =~ ^[0-9]+$ ]] && [ "$DAYS" -ge 1 ] || die "CSTR_CERT_DAYS = '$DAYS' is not a positive integer"

range() {  # "A-B" -> "A B", checked
  local name=$1 text=$2
  [[ "$text" =~ ^([0-9]+)-([0-9]+)$ ]] || die "$name = '$text' is not MIN-MAX"
  local lo=${BASH_REMATCH[1]} hi=${BASH_REMATCH[2]}
  [ "$lo" -le "$hi" ] && [ "$hi" -le 232 ] || die "$name = '$text' is invalid; allowed: MIN <= MAX <= 232"
  echo "$lo $hi"
}
read -r LIVE_MIN LIVE_MAX <<<"$(range CSTR_LIVE_DOMAINS "${CSTR_LIVE_DOMAINS:-0-199}")"
read -r REPLAY_MIN REPLAY_MAX <<<"$(range CSTR_REPLAY_DOMAINS "${CSTR_REPLAY_DOMAINS:-200-232}")"
if [ "$LIVE_MAX" -ge "$REPLAY_MIN" ] && [ "$REPLAY_MAX" -ge "$LIVE_MIN" ]; then
  die "the live domains $LIVE_MIN-$LIVE_MAX and the replay domains $REPLAY_MIN-$REPLAY_MAX overlap"
fi

mkdir -p "$OUT/private"
chmod 700 "$OUT/private"
OUT=$(cd "$OUT" && pwd)
PRIV=$OUT/private
ORG="CSTR control"

# EC P-256 keys and ECDSA-SHA256 signatures: what PKI-DH supports, and cheaper to handshake
# with than RSA.
newkey() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; chmod 600 "$1"; }

make_ca() {  # base subject keyusage
  local base=$1 subject=$2 usage=$3
  [ -f "$PRIV/${base}_key.pem" ] && [ -f "$OUT/$base.pem" ] && return 0
  newkey "$PRIV/${base}_key.pem"
  openssl req -new -x509 -sha256 -days "$DAYS" -key "$PRIV/${base}_key.pem" -subj "$subject" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,$usage" \
    -out "$OUT/$base.pem" 2>/dev/null
  echo "make_certs.sh: created $base ($subject)"
}
make_ca identity_ca "/O=$ORG/CN=CSTR Identity CA" keyCertSign,cRLSign
# The permissions CA signs the documents itself: S/MIME verification wants digitalSignature.
make_ca permissions_ca "/O=$ORG/CN=CSTR Permissions CA" keyCertSign,cRLSign,digitalSignature

NOT_BEFORE=$(date -u -d '-1 day' +%Y-%m-%dT%H:%M:%S)
NOT_AFTER=$(date -u -d "+$DAYS days" +%Y-%m-%dT%H:%M:%S)

fill() {  # template -> stdout, with the domain ranges and the grant fields
  sed -e "s|@LIVE_MIN@|$LIVE_MIN|g" -e "s|@LIVE_MAX@|$LIVE_MAX|g" \
      -e "s|@REPLAY_MIN@|$REPLAY_MIN|g" -e "s|@REPLAY_MAX@|$REPLAY_MAX|g" \
      -e "s|@NAME@|${2:-}|g" -e "s|@SUBJECT@|${3:-}|g" \
      -e "s|@NOT_BEFORE@|$NOT_BEFORE|g" -e "s|@NOT_AFTER@|$NOT_AFTER|g" "$1"
}
sign() {  # xml smime: S/MIME signature by the permissions CA (what Fast DDS verifies), checked
  openssl smime -sign -text -in "$1" -out "$2" -signer "$OUT/permissions_ca.pem" \
    -inkey "$PRIV/permissions_ca_key.pem" -md sha256
  openssl smime -verify -text -in "$2" -CAfile "$OUT/permissions_ca.pem" -out /dev/null 2>/dev/null ||
    die "$2 does not verify against permissions_ca.pem"
}

fill "$SRC/governance.xml" >"$OUT/governance.xml"
sign "$OUT/governance.xml" "$OUT/governance.smime"

role_of() {
  case "$1" in
    plant | supervisor | historian | historian-replay | cstrctl) echo "$1" ;;
    cstr-hmi) echo hmi ;;
    pid | imc-pid | smc | hybrid) echo controller ;;
    *) echo "" ;;
  esac
}

ROLES="plant, controller, supervisor, historian, historian-replay, cstrctl, hmi, viewer, identity, tls-server"

# An HTTPS server certificate from the identity CA: for a browser or curl, not for DDS.
make_tls_server() {  # name
  local name=$1
  newkey "$OUT/${name}_tls_key.pem"
  openssl req -new -sha256 -key "$OUT/${name}_tls_key.pem" -subj "/O=$ORG/OU=tls-server/CN=$name" \
    -out "$PRIV/${name}_tls.csr" 2>/dev/null
  openssl x509 -req -sha256 -days "$DAYS" -in "$PRIV/${name}_tls.csr" -CA "$OUT/identity_ca.pem" \
    -CAkey "$PRIV/identity_ca_key.pem" -CAserial "$PRIV/identity_ca.srl" -CAcreateserial \
    -extfile <(printf 'basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth\nsubjectAltName=%s\n' "$SAN") \
    -out "$OUT/${name}_tls_cert.pem" 2>/dev/null || die "openssl could not issue the TLS certificate of '$name' (--san $SAN)"
  rm -f "$PRIV/${name}_tls.csr"
  openssl verify -CAfile "$OUT/identity_ca.pem" -purpose sslserver "$OUT/${name}_tls_cert.pem" >/dev/null ||
    die "${name}_tls_cert.pem does not verify as a TLS server certificate against identity_ca.pem"
  echo "make_certs.sh: $name (tls-server, $SAN): ${name}_tls_cert.pem ${name}_tls_key.pem"
}

[ $# -gt 0 ] || set -- plant pid hybrid supervisor historian historian-replay cstrctl cstr-hmi
for arg in "$@"; do
  if [[ "$arg" == *:* ]]; then
    role=${arg%%:*}
    name=${arg#*:}
  else
    name=$arg
    role=$(role_of "$name")
    [ -n "$role" ] || die "'$name' has no known role; write ROLE:$name (ROLE: $ROLES)"
  fi
  # The name becomes a file name and a certificate subject: the services' identifier rule.
  [[ "$name" =~ ^[A-Za-z0-9_-]{1,32}$ ]] || die "name '$name' is invalid; allowed: 1..32 characters of [A-Za-z0-9_-]"
  case "$role" in
    plant | controller | supervisor | historian | historian-replay | cstrctl | hmi | viewer | identity) ;;
    tls-server) make_tls_server "$name"; continue ;;
    *) die "role '$role' of '$name' is unknown; allowed: $ROLES" ;;
  esac

  newkey "$OUT/${name}_key.pem"
  openssl req -new -sha256 -key "$OUT/${name}_key.pem" -subj "/O=$ORG/OU=$role/CN=$name" -out "$PRIV/$name.csr" 2>/dev/null
  openssl x509 -req -sha256 -days "$DAYS" -in "$PRIV/$name.csr" -CA "$OUT/identity_ca.pem" \
    -CAkey "$PRIV/identity_ca_key.pem" -CAserial "$PRIV/identity_ca.srl" -CAcreateserial \
    -extfile <(printf 'basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature,keyAgreement\n') \
    -out "$OUT/${name}_cert.pem" 2>/dev/null
  rm -f "$PRIV/$name.csr"
  if [ "$role" != identity ]; then
    # The grant's subject is the certificate's, as Fast DDS prints it (RFC 2253): they match exactly.
    subject=$(openssl x509 -in "$OUT/${name}_cert.pem" -noout -subject -nameopt RFC2253 | sed 's/^subject=//')
    fill "$SRC/permissions/$role.xml" "$name" "$subject" >"$OUT/${name}_permissions.xml"
    sign "$OUT/${name}_permissions.xml" "$OUT/${name}_permissions.smime"
  fi
  echo "make_certs.sh: $name ($role): ${name}_cert.pem ${name}_key.pem$([ "$role" != identity ] && echo " ${name}_permissions.smime")"
done
