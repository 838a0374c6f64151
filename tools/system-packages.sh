#!/bin/sh
# Install the Debian packages listed in system-packages.txt that are missing.
# Does nothing (and needs no network) when all are installed already.
set -eu
cd "$(dirname "$0")/.."
list=$(grep -v '^[[:space:]]*#' system-packages.txt | tr -s ' \n' ' ')
missing=""
for p in $list; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
[ -z "$missing" ] && exit 0
echo "installing Debian packages:$missing"
if [ "$(id -u)" -eq 0 ]; then SUDO=""; elif command -v sudo >/dev/null; then SUDO="sudo"; else
    echo "error: Debian packages missing ($missing) and neither root nor sudo to install them" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
# shellcheck disable=SC2086
$SUDO apt-get install -y -qq --no-install-recommends $missing >/dev/null
echo "installed:$missing"
