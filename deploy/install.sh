#!/usr/bin/env bash
# Install the seaskin gateway on a Debian-based ROV companion computer (as root):
#   sudo deploy/install.sh            # venv in /opt/seaskin/venv, units, user, keys
# To serve a top-side over the tether, name the router's tether address for the keys:
#   sudo SEASKIN_KEYS_ARGS="--san 192.168.2.2 --endpoint tls/192.168.2.2:7447" deploy/install.sh
# Edge install only (numpy, python-can, cantools, onnxruntime, zenoh, pymavlink, mcap):
# never torch. Idempotent: existing config and keys are kept.
set -euo pipefail

SRC="$(cd "$(dirname "$0")/.." && pwd)"
PREFIX=/opt/seaskin
ETC=/etc/seaskin
PY="${PYTHON:-python3}"

[ "$(id -u)" -eq 0 ] || { echo "install.sh: run as root" >&2; exit 2; }

echo "== user and folders"
install -D -m 0644 "$SRC/deploy/seaskin.sysusers" /usr/lib/sysusers.d/seaskin.conf
systemd-sysusers /usr/lib/sysusers.d/seaskin.conf
install -d -m 0755 "$PREFIX" "$ETC"
install -d -m 0750 -g seaskin "$ETC/secrets"

echo "== python environment (edge extra, no torch)"
[ -x "$PREFIX/venv/bin/python" ] || "$PY" -m venv "$PREFIX/venv"
"$PREFIX/venv/bin/pip" install --quiet --upgrade pip
"$PREFIX/venv/bin/pip" install --quiet "$SRC[edge]"
if "$PREFIX/venv/bin/python" -c "import torch" 2>/dev/null; then
    echo "install.sh: torch is installed in $PREFIX/venv; the edge install must not have it" >&2
    exit 1
fi
if [ -d "$SRC/models" ]; then
    cp -r "$SRC/models" "$PREFIX/"
fi

echo "== configuration and keys"
[ -f "$ETC/rov.toml" ] || install -m 0644 "$SRC/deploy/rov.toml" "$ETC/rov.toml"
if [ ! -f "$ETC/secrets/mavlink.key" ]; then
    "$PREFIX/venv/bin/seaskin-gateway" keys generate --out "$ETC/secrets" \
        --endpoint tls/localhost:7447 ${SEASKIN_KEYS_ARGS:-}
    rm -f "$ETC/secrets/ca.key"   # the CA key stays with whoever issues certificates
fi
chgrp -R seaskin "$ETC/secrets"
chmod 0750 "$ETC/secrets"
chmod 0640 "$ETC/secrets"/*

echo "== systemd units"
for unit in seaskin-gateway.service seaskin-router.service seaskin-can0.service; do
    install -m 0644 "$SRC/deploy/$unit" "/etc/systemd/system/$unit"
done
systemd-analyze verify /etc/systemd/system/seaskin-*.service
systemctl daemon-reload
systemctl enable --now seaskin-can0.service seaskin-router.service seaskin-gateway.service
systemctl --no-pager status seaskin-gateway.service || true
echo "installed; logs: journalctl -u seaskin-gateway -f"
