#!/usr/bin/env bash
# Install the Debian packages headless EGL rendering needs, only when they are missing.
set -eu
missing=()
for pkg in libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "installing headless rendering packages: ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; else SUDO=; fi
$SUDO apt-get update -qq && $SUDO apt-get install -y -qq "${missing[@]}"
