#!/bin/sh
# BlueOS extension entrypoint: bring can0 up at 1 Mbit/s if it is down (host network,
# NET_ADMIN), seed the config on first start, then run the gateway (the container's
# restart policy restarts it; logs go to docker's json-file log, shown by BlueOS).
set -eu
CONF=/etc/seaskin/rov.toml
[ -f "$CONF" ] || cp /usr/share/seaskin/blueos.toml "$CONF"
if ip link show can0 >/dev/null 2>&1 && ! ip link show can0 | grep -q "state UP"; then
    ip link set can0 type can bitrate 1000000 restart-ms 100 || true
    ip link set can0 txqueuelen 1000 up || true
fi
exec seaskin-gateway run --config "$CONF"
