#!/usr/bin/env sh
# Issue the TLS certificates of a tla-edge site (the production router profile, router-tls.json5):
# a site CA, the router's server certificate and one client certificate per user, whose common
# name is the user name (the router's access control binds each user name to its certificate).
#
#   deploy/zenoh/make-certs.sh OUT_DIR CREDENTIALS_FILE [ROUTER_NAMES]
#
# OUT_DIR            written: ca.pem ca.key (keep ca.key offline), router.pem router.key,
#                    <user>.pem <user>.key for every user of CREDENTIALS_FILE
# CREDENTIALS_FILE   the router's user:password dictionary (only the user names are read)
# ROUTER_NAMES       subjectAltName of the router certificate, default
#                    DNS:router,DNS:tla-router,DNS:tla-router.tla-edge.svc,
#                    DNS:tla-router.tla-edge.svc.cluster.local,DNS:localhost,IP:127.0.0.1
#                    (add the names and addresses devices use to reach the router)
#
# Existing files are kept: run it again after adding users to issue only the new ones. Keys are
# EC P-256 (PKCS#8), certificates last DAYS days (default 825). Needs openssl >= 1.1.1.
set -eu

if [ "$#" -lt 2 ]; then
    sed -n '2,18p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
fi
out=$1
credentials=$2
names=${3:-DNS:router,DNS:tla-router,DNS:tla-router.tla-edge.svc,DNS:tla-router.tla-edge.svc.cluster.local,DNS:localhost,IP:127.0.0.1}
days=${DAYS:-825}

[ -r "$credentials" ] || { echo "make-certs: cannot read $credentials" >&2; exit 2; }
mkdir -p "$out"
umask 077

key() { # key FILE: a new EC P-256 private key in PKCS#8
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1"
}

if [ ! -f "$out/ca.pem" ]; then
    key "$out/ca.key"
    openssl req -x509 -new -key "$out/ca.key" -sha256 -days "$days" -subj "/CN=tla-edge site CA" \
        -addext "basicConstraints=critical,CA:TRUE" \
        -addext "keyUsage=critical,keyCertSign,cRLSign" -out "$out/ca.pem"
    echo "make-certs: CA $out/ca.pem"
fi

issue() { # issue NAME EXTENSIONS: NAME.pem/NAME.key signed by the CA
    [ -f "$out/$1.pem" ] && return 0
    key "$out/$1.key"
    openssl req -new -key "$out/$1.key" -subj "/CN=$1" -out "$out/$1.csr"
    printf '%s\n' "$2" > "$out/$1.ext"
    openssl x509 -req -in "$out/$1.csr" -CA "$out/ca.pem" -CAkey "$out/ca.key" -CAcreateserial \
        -sha256 -days "$days" -extfile "$out/$1.ext" -out "$out/$1.pem" 2>/dev/null
    rm -f "$out/$1.csr" "$out/$1.ext"
    echo "make-certs: $out/$1.pem"
}

issue router "basicConstraints=critical,CA:FALSE
keyUsage=critical,digitalSignature
extendedKeyUsage=serverAuth
subjectAltName=$names"

# one client certificate per user name (the part of each line before the first ':')
cut -d: -f1 "$credentials" | while read -r user; do
    [ -n "$user" ] || continue
    [ "$user" = router ] && { echo "make-certs: a user may not be called router" >&2; exit 2; }
    issue "$user" "basicConstraints=critical,CA:FALSE
keyUsage=critical,digitalSignature
extendedKeyUsage=clientAuth
subjectAltName=DNS:$user"
done
rm -f "$out/ca.srl"
chmod 0644 "$out"/*.pem
