#!/usr/bin/env bash
# Makes what a secured deployment needs, into DIR (default deploy/secrets, git-ignored):
#   ca.pem, ca.key        a private certificate authority (every service trusts ca.pem)
#   router.pem, router.key the router's TLS certificate, valid for localhost, router,
#                          127.0.0.1 and every extra name or IP given after DIR
#   credentials.txt       the router's user:password dictionary, one random password per role
#   <role>.env            SOCRATES_ZENOH_USER / SOCRATES_ZENOH_PASSWORD for each role
# Roles: robot perception search approach console cli. Existing files are kept unless
# FORCE=1, so re-running does not invalidate a deployed system.
#
#   bash deploy/make-secrets.sh deploy/secrets workstation.lab 192.168.1.20
set -euo pipefail
dir="${1:-deploy/secrets}"
shift || true
mkdir -p "$dir"
chmod 700 "$dir"
cd "$dir"
days=825

if [ ! -f ca.pem ] || [ "${FORCE:-0}" = 1 ]; then
  openssl req -x509 -newkey rsa:3072 -nodes -keyout ca.key -out ca.pem -days "$days" \
    -subj "/CN=socrates deployment CA" 2>/dev/null
fi

if [ ! -f router.pem ] || [ "${FORCE:-0}" = 1 ]; then
  san="DNS:localhost,DNS:router,IP:127.0.0.1"
  for name in "$@"; do
    if [[ "$name" =~ ^[0-9.]+$ || "$name" == *:* ]]; then san="$san,IP:$name"; else san="$san,DNS:$name"; fi
  done
  openssl req -newkey rsa:3072 -nodes -keyout router.key -out router.csr -subj "/CN=router" 2>/dev/null
  printf 'subjectAltName=%s\nextendedKeyUsage=serverAuth\nbasicConstraints=CA:FALSE\n' "$san" > router.ext
  openssl x509 -req -in router.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out router.pem \
    -days "$days" -extfile router.ext 2>/dev/null
  rm -f router.csr router.ext ca.srl
fi

if [ ! -f credentials.txt ] || [ "${FORCE:-0}" = 1 ]; then
  : > credentials.txt
  for role in robot perception search approach console cli; do
    password="$(openssl rand -hex 16)"
    printf '%s:%s\n' "$role" "$password" >> credentials.txt
    printf 'SOCRATES_ZENOH_USER=%s\nSOCRATES_ZENOH_PASSWORD=%s\n' "$role" "$password" > "$role.env"
  done
fi
chmod 600 ./*.key credentials.txt ./*.env
echo "secrets in $(pwd): ca.pem router.pem router.key credentials.txt <role>.env"
