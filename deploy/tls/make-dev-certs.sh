#!/usr/bin/env bash
# Development credentials for a seiko-teleop deployment: a CA, one certificate per identity,
# random passwords, and the Zenoh configs of deploy/zenoh/ filled in with both.
#
#   deploy/tls/make-dev-certs.sh OUT_DIR [--install-dir DIR] [SAN ...]
#
#   OUT_DIR        where everything is written (created; must not be inside a git work tree,
#                  so that private keys are never one `git add` away from a commit)
#   --install-dir  the directory the files will live in on the machines (default: OUT_DIR).
#                  The generated configs name certificate paths under it, e.g.
#                  --install-dir /etc/seiko/tls
#   SAN            extra subjectAltName entries of the router's certificate: the names the
#                  operator station dials, e.g. DNS:robot.lan IP:192.168.1.20. localhost,
#                  127.0.0.1 and ::1 are always in (robot-side processes dial localhost).
#
# Identities (certificate CN = seiko-<name>, Zenoh user = <name>):
#   router    the Zenoh router on the robot computer (TLS server)
#   robot     `seiko robot`, the only identity allowed to publish seiko/*/reference
#   adapter   `seiko adapter`, publishes joints/state and wrenches
#   operator  `seiko operator`, the only identity allowed to publish seiko/*/cmd/**
#   monitor   read-only observers (dashboards, recorders)
#
# Output: ca.pem, ca.key (keep ca.key on the machine that issues certificates, never on a
# robot), <name>.pem + <name>.key for each identity, users.txt (the router's user:password
# dictionary), zenoh/<name>.json5. Keys and users.txt are mode 0600.
#
# These are development credentials: a real deployment issues its certificates from the
# organisation's CA and stores passwords with the same care as the keys.
set -euo pipefail

usage() { sed -n '5,15p' "$0" | sed 's/^# \{0,1\}//' >&2; exit "${1:-2}"; }

OUT=""
INSTALL=""
SANS=()
while (($#)); do
    case "$1" in
        --install-dir) INSTALL="${2:?--install-dir needs a directory}"; shift 2 ;;
        -h|--help) usage 0 ;;
        DNS:*|IP:*) SANS+=("$1"); shift ;;
        -*) echo "unknown option $1" >&2; usage ;;
        *) if [[ -z "$OUT" ]]; then OUT="$1"; shift; else echo "unexpected argument $1 (SANs start with DNS: or IP:)" >&2; usage; fi ;;
    esac
done
[[ -n "$OUT" ]] || usage
command -v openssl >/dev/null || { echo "openssl not found (apt-get install openssl)" >&2; exit 1; }

created=""
[[ -d "$OUT" ]] || { mkdir -p "$OUT"; created=yes; }
OUT="$(cd "$OUT" && pwd)"
INSTALL="${INSTALL:-$OUT}"
if git -C "$OUT" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    [[ -z "$created" ]] || rmdir "$OUT"
    echo "refusing to write private keys inside a git work tree: $OUT" >&2
    exit 1
fi
TEMPLATES="$(cd "$(dirname "${BASH_SOURCE[0]}")/../zenoh" && pwd)"
umask 077
DAYS=365

# P-256 keys: small, fast handshakes, supported by rustls (Zenoh's TLS stack).
new_key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

new_key "$OUT/ca.key"
openssl req -x509 -new -key "$OUT/ca.key" -sha256 -days "$DAYS" -subj "/O=seiko-teleop/CN=seiko-dev-ca" \
    -addext "basicConstraints=critical,CA:TRUE,pathlen:0" \
    -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -addext "subjectKeyIdentifier=hash" \
    -out "$OUT/ca.pem"

# issue NAME EXTENDED_KEY_USAGE SUBJECT_ALT_NAMES
issue() {
    local name="$1" usage="$2" san="$3" ext
    ext="$(mktemp)"
    printf '%s\n' \
        "basicConstraints=critical,CA:FALSE" \
        "keyUsage=critical,digitalSignature" \
        "extendedKeyUsage=$usage" \
        "subjectAltName=$san" \
        "authorityKeyIdentifier=keyid" \
        "subjectKeyIdentifier=hash" >"$ext"
    new_key "$OUT/$name.key"
    openssl req -new -key "$OUT/$name.key" -subj "/O=seiko-teleop/CN=seiko-$name" -out "$OUT/$name.csr"
    openssl x509 -req -in "$OUT/$name.csr" -CA "$OUT/ca.pem" -CAkey "$OUT/ca.key" -CAcreateserial \
        -sha256 -days "$DAYS" -extfile "$ext" -out "$OUT/$name.pem" 2>/dev/null
    rm -f "$OUT/$name.csr" "$ext"
}

# The router is the TLS server: its SANs are every name a client may dial (Zenoh verifies the
# name by default). It also gets clientAuth so that routers can later be chained with mTLS.
router_san="DNS:localhost,IP:127.0.0.1,IP:::1"
for san in "${SANS[@]}"; do router_san+=",$san"; done
issue router "serverAuth,clientAuth" "$router_san"
# Clients present their certificate to the router (mTLS); the CN is the identity the router's
# access control matches. Client certificates are never verified against a host name.
for name in robot adapter operator monitor; do
    issue "$name" "clientAuth" "DNS:seiko-$name"
done
rm -f "$OUT/ca.srl"

# One random password per user; the router checks them against users.txt.
declare -A PASSWORD
: >"$OUT/users.txt"
for name in robot adapter operator monitor; do
    PASSWORD[$name]="$(openssl rand -hex 16)"
    printf '%s:%s\n' "$name" "${PASSWORD[$name]}" >>"$OUT/users.txt"
done

# The configs: the templates with the certificate directory and each user's password.
mkdir -p "$OUT/zenoh"
for name in router robot adapter operator monitor; do
    sed -e "s#/etc/seiko/tls/#$INSTALL/#g" -e "s#@PASSWORD@#${PASSWORD[$name]:-}#g" \
        "$TEMPLATES/$name.json5" >"$OUT/zenoh/$name.json5"
done
chmod 0644 "$OUT/ca.pem" "$OUT"/{router,robot,adapter,operator,monitor}.pem

echo "wrote development credentials to $OUT (configs name files under $INSTALL)"
echo "router certificate names: $router_san"
