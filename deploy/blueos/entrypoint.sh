#!/bin/sh
# BlueOS extension entrypoint: bring can0 up at 1 Mbit/s if it is down (host network,
# NET_ADMIN), seed the settings on first start, then run the gateway (the container's
# restart policy restarts it; stdout/stderr go to docker's json-file log, shown by
# BlueOS; [blueos] log_folder also writes /etc/seaskin/logs/gateway.log).
#
# Settings: /etc/seaskin (= /usr/blueos/extensions/seaskin on the host, persistent).
# rov.toml is written atomically (a temporary file, then rename) and only when absent;
# settings-version records the default's version. A newer image never overwrites the
# user's rov.toml: it writes its default beside it as rov.toml.v<N>.
set -eu
DIR=/etc/seaskin
CONF=$DIR/rov.toml
DEFAULT=/usr/share/seaskin/blueos.toml
VERSION=$(sed -n 's/^# settings-version: *//p' "$DEFAULT")
mkdir -p "$DIR/logs"
seed() {  # seed <target>: atomic copy of the default
    cp "$DEFAULT" "$1.tmp.$$" && mv -f "$1.tmp.$$" "$1"
}
if [ ! -f "$CONF" ]; then
    seed "$CONF"
    printf '%s\n' "$VERSION" > "$DIR/settings-version.tmp.$$"
    mv -f "$DIR/settings-version.tmp.$$" "$DIR/settings-version"
elif [ "$(cat "$DIR/settings-version" 2>/dev/null || echo 1)" != "$VERSION" ]; then
    [ -f "$CONF.v$VERSION" ] || seed "$CONF.v$VERSION"
    echo "seaskin: settings version $VERSION available as $CONF.v$VERSION; $CONF kept" >&2
fi
if ip link show can0 >/dev/null 2>&1 && ! ip link show can0 | grep -q "state UP"; then
    ip link set can0 type can bitrate 1000000 restart-ms 100 || true
    ip link set can0 txqueuelen 1000 up || true
fi
exec seaskin-gateway run --config "$CONF"
