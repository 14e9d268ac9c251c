#!/bin/sh
# Installs the Debian packages that building, testing and the demo need, and nothing else.
# As root it runs apt-get itself (updating the package lists first when they are empty);
# otherwise it stops with the exact command to run.
set -eu
packages="$*"
missing=""
for package in $packages; do
  status=$(dpkg-query -W -f='${Status}' "$package" 2>/dev/null || true)
  case "$status" in
    *"install ok installed"*) ;;
    *) missing="$missing $package" ;;
  esac
done
[ -z "$missing" ] && exit 0
echo "libifpm: missing Debian packages:$missing" >&2
if [ "$(id -u)" != 0 ]; then
  echo "libifpm: run as root:  apt-get update && apt-get install -y$missing" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
if [ -z "$(ls -A /var/lib/apt/lists 2>/dev/null | grep -v -e '^lock$' -e '^partial$' || true)" ]; then
  apt-get update
fi
# A stale list can name package versions that are gone: update once and retry.
apt-get install -y --no-install-recommends $missing || { apt-get update && apt-get install -y --no-install-recommends $missing; }
