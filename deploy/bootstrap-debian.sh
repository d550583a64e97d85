#!/usr/bin/env bash
# Debian packages the test suite drives for real: headless Chromium (dashboard tests),
# iproute2 (`ip netns` for cut-link tests), systemd (`systemd-analyze verify`).
# Installs only what is missing; needs root (CI and the dev machines run as root).
set -euo pipefail
need=()
command -v chromium >/dev/null 2>&1 || need+=(chromium)
command -v chromedriver >/dev/null 2>&1 || need+=(chromium-driver)
command -v ip >/dev/null 2>&1 || need+=(iproute2)
command -v systemd-analyze >/dev/null 2>&1 || need+=(systemd)
if [ ${#need[@]} -eq 0 ]; then
  echo "debian packages: all present"
  exit 0
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "debian packages missing: ${need[*]} (run as root, or: sudo apt-get install ${need[*]})" >&2
  echo "the tests that need them will be skipped" >&2
  exit 0
fi
echo "installing debian packages: ${need[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
