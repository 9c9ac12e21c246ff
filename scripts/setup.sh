#!/usr/bin/env bash
# Installs what a fresh machine lacks for cdpr-rig: the C libraries plotters draws text with,
# and any Debian packages named as arguments (scripts/setup.sh rt-tests stress-ng).
# Idempotent and quiet when everything is there.
set -euo pipefail
need=()
for pkg in libfontconfig1-dev libfreetype-dev fonts-dejavu-core pkg-config "$@"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  echo "setup: installing ${need[*]}" >&2
  if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}" >/dev/null
fi
