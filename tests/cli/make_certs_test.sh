#!/usr/bin/env bash
# scripts/make_certs.sh's roles and TLS certificates (ctest cli.make_certs): the hmi and viewer
# grants publish what they must and nothing else, cstr-hmi gets the hmi role by name, a TLS server
# certificate chains to the identity CA with serverAuth and the SANs asked for, and a bad --san or
# an unknown name is refused with exit 2, naming what is allowed.
set -uo pipefail
SCRIPT="$(cd "$(dirname "$0")/../.." && pwd)/scripts/make_certs.sh"
DIR=$(mktemp -d)
trap 'rm -rf "$DIR"' EXIT
failures=0
check() {  # name condition...
  local name=$1
  shift
  if "$@"; then echo "ok    $name"; else echo "FAIL  $name"; failures=$((failures + 1)); fi
}
publishes() {  # permissions.xml -> the topics of its <publish> blocks, one a line
  sed -n '/<publish>/,/<\/publish>/p' "$1" | sed -n 's|.*<topic>\(.*\)</topic>.*|\1|p'
}

"$SCRIPT" "$DIR" cstr-hmi viewer:dash tls-server:cstr-hmi --san DNS:ops-host,DNS:localhost,IP:127.0.0.1 >"$DIR/log" 2>&1
check "make_certs.sh cstr-hmi viewer:dash tls-server:cstr-hmi --san ... exits 0" [ $? -eq 0 ]
check "cstr-hmi has the hmi role (OU=hmi)" \
  grep -q "OU=hmi" <(openssl x509 -in "$DIR/cstr-hmi_cert.pem" -noout -subject -nameopt RFC2253)
check "the hmi grant publishes requests only" [ "$(publishes "$DIR/cstr-hmi_permissions.xml")" = "cstr/request" ]
check "the viewer grant publishes nothing" [ -z "$(publishes "$DIR/dash_permissions.xml")" ]
check "the viewer grant reads the replies" grep -q "<topic>cstr/reply</topic>" "$DIR/dash_permissions.xml"
check "the viewer grant verifies against the permissions CA" \
  openssl smime -verify -text -in "$DIR/dash_permissions.smime" -CAfile "$DIR/permissions_ca.pem" -out /dev/null
check "the TLS certificate is a server certificate of the identity CA" \
  openssl verify -CAfile "$DIR/identity_ca.pem" -purpose sslserver "$DIR/cstr-hmi_tls_cert.pem"
text=$(openssl x509 -in "$DIR/cstr-hmi_tls_cert.pem" -noout -text)
check "its SANs are the ones asked for" grep -q "DNS:ops-host, DNS:localhost, IP Address:127.0.0.1" <<<"$text"
check "its key usage is serverAuth" grep -q "TLS Web Server Authentication" <<<"$text"
check "its key matches it" [ "$(openssl pkey -in "$DIR/cstr-hmi_tls_key.pem" -pubout)" = \
  "$(openssl x509 -in "$DIR/cstr-hmi_tls_cert.pem" -noout -pubkey)" ]

refused() {  # pattern args...: exit 2 and stderr matching the pattern
  local pattern=$1 out rc
  shift
  out=$("$SCRIPT" "$DIR" "$@" 2>&1)
  rc=$?
  [ "$rc" -eq 2 ] && grep -q -- "$pattern" <<<"$out"
}
check "a --san without DNS:/IP: is refused (exit 2) naming the form" \
  refused "allowed: a comma-separated list of DNS:NAME and IP:ADDRESS" --san example.com tls-server:x
check "an unknown name is refused (exit 2) listing the roles" refused "hmi, viewer" cstr-gui
echo "$failures failure(s)"
[ "$failures" -eq 0 ]
