#!/usr/bin/env bash
# Debian packages zgrasp needs: libusb (open3d), the Vulkan loader, and Mesa's lavapipe
# (CPU Vulkan) from the bookworm-backports suite, since bookworm's Mesa 22 lacks
# descriptorBindingPartiallyBound that SAPIEN 3 needs. Idempotent; safe to run again.
set -euo pipefail

PACKAGES="libusb-1.0-0 libvulkan1 libegl1 libgl1 docker-compose"

# Done already when every package is there and lavapipe is Mesa 25 or newer.
installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }
mesa_major() { dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | sed 's/^[0-9]*://; s/\..*//'; }
ready() {
  command -v dpkg-query >/dev/null 2>&1 || return 1
  for p in $PACKAGES mesa-vulkan-drivers; do installed "$p" || return 1; done
  [ "$(mesa_major)" -ge 25 ] 2>/dev/null
}
ready && exit 0

if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO=sudo; else
    echo "setup-system: not root and no sudo; install libusb-1.0-0, libvulkan1 and mesa-vulkan-drivers (>= 25) yourself" >&2
    exit 0
  fi
else
  SUDO=""
fi

if ! command -v apt-get >/dev/null 2>&1; then
  echo "setup-system: no apt-get; install libusb-1.0, a Vulkan loader and a Vulkan driver yourself" >&2
  exit 0
fi

export DEBIAN_FRONTEND=noninteractive
codename=$(. /etc/os-release && echo "${VERSION_CODENAME:-}")
backports_list=/etc/apt/sources.list.d/zgrasp-backports.sources

# Reuse the mirror the machine already uses for its main suite: no host is named here.
main_uris() {
  if [ -f /etc/apt/sources.list.d/debian.sources ]; then
    awk -v s="$codename" '/^URIs:/{u=$2} /^Suites:/{for(i=2;i<=NF;i++) if($i==s){print u; exit}}' \
      /etc/apt/sources.list.d/debian.sources
  elif [ -f /etc/apt/sources.list ]; then
    awk -v s="$codename" '$1=="deb" && $3==s {print $2; exit}' /etc/apt/sources.list
  fi
}

if [ "$codename" = "bookworm" ] && [ ! -f "$backports_list" ]; then
  uri=$(main_uris)
  if [ -n "$uri" ]; then
    printf 'Types: deb\nURIs: %s\nSuites: bookworm-backports\nComponents: main\nSigned-By: /usr/share/keyrings/debian-archive-keyring.gpg\n' \
      "$uri" | $SUDO tee "$backports_list" >/dev/null
  fi
fi

$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends $PACKAGES >/dev/null
if [ -f "$backports_list" ]; then
  $SUDO apt-get install -y -qq --no-install-recommends -t bookworm-backports mesa-vulkan-drivers >/dev/null
else
  $SUDO apt-get install -y -qq --no-install-recommends mesa-vulkan-drivers >/dev/null
fi

ready || { echo "setup-system: lavapipe from Mesa >= 25 is not installed; SAPIEN cannot render on the CPU" >&2; exit 1; }
echo "setup-system: Debian packages ready"
