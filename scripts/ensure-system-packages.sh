#!/usr/bin/env bash
# Make sure the Debian packages ErrP Lab needs are present; install the missing ones with apt
# when we may (root, or sudo without a password), otherwise say exactly what to install.
# Usage: scripts/ensure-system-packages.sh BINARY:PACKAGE ...
set -euo pipefail
missing=()
for pair in "$@"; do
  binary=${pair%%:*}; package=${pair##*:}
  command -v "$binary" >/dev/null 2>&1 || missing+=("$package")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "ErrP Lab needs these Debian packages: ${missing[*]}"
if [ "$(id -u)" -eq 0 ]; then apt=(apt-get)
elif command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then apt=(sudo apt-get)
else
  echo "Please install them, e.g.: sudo apt-get install ${missing[*]}" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
"${apt[@]}" update -q
"${apt[@]}" install -y -q --no-install-recommends "${missing[@]}"
