#!/usr/bin/env bash
# Makes sure the Debian packages the build needs are present. As root it installs what is
# missing; otherwise it prints the exact apt-get line and fails.
# Usage: scripts/ensure-deps.sh [extra-package ...]
set -euo pipefail
pkgs=(cmake g++ make libeigen3-dev libstb-dev doctest-dev nlohmann-json3-dev "$@")
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -eq 0 ]; then
  echo "ensure-deps: installing ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  echo "ensure-deps: missing Debian packages. Run:" >&2
  echo "  sudo apt-get install -y ${missing[*]}" >&2
  exit 1
fi
